"""A short teleoperation session on loopback, end to end: master thread → UDP → server loop →
law → plant → log. No timing assertions (the machine is shared): only that the pieces connect,
bad packets are counted, and the robot follows."""

from __future__ import annotations

import socket
import threading

import numpy as np
import pytest

from trocar.cli import main
from trocar.errors import ConfigurationError
from trocar.sim.log import load_log
from trocar.teleop.master import TeleopTimeoutError, stream_master
from trocar.teleop.protocol import Codec, CommandPacket, RobotState
from trocar.teleop.server import open_socket, serve

KEY = b"loopback-test-key-0123456789abcdef"


@pytest.fixture(scope="module")
def session(tmp_path_factory):
    from trocar.robot import load_robot
    from trocar.scenario import reference_scenario

    out = tmp_path_factory.mktemp("teleop")
    path = reference_scenario(load_robot("d2m2")).path("line")
    sock = open_socket("127.0.0.1", 0)
    port = sock.getsockname()[1]
    result = {}

    def master():
        # garbage and a packet under the wrong key first: both must be counted and dropped
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.sendto(b"\x00" * 10, ("127.0.0.1", port))
        bad = CommandPacket(1, 0, (0.0, 0.0, 0.0), session=1)
        s.sendto(Codec(b"another-key-0123456789").encode(bad), ("127.0.0.1", port))
        s.close()
        result["master"] = stream_master(
            path, key=KEY, port=port, duration_s=1.2, rate_mode="sleep", tail_s=0.05
        )
        # a new master process (fresh session, sequences from 1) takes over after the first
        result["second"] = stream_master(
            path, key=KEY, port=port, duration_s=0.5, rate_mode="sleep", tail_s=0.05
        )

    th = threading.Thread(target=master, daemon=True)
    stats = serve(
        key=KEY,
        sock=sock,
        duration_s=3.5,
        start_path="line",
        rate_mode="sleep",
        log_path=out / "session.npz",
        ready=th.start,
        announce=None,
    )
    th.join(timeout=20)
    sock.close()
    result["serve"] = stats
    return stats, result.get("master"), out, result


def test_session_connects_and_counts_bad_packets(session):
    stats, master, _, _ = session
    assert master is not None and master.commands > 100
    assert stats.packets_accepted > 100
    assert stats.engagements >= 1
    assert stats.dropped["unauthenticated"] == 1
    assert stats.dropped["truncated"] == 1
    assert master.feedback_received > 0


def test_a_second_master_takes_over(session):
    stats, _, _, result = session
    second = result["second"]
    assert second.handshakes == 1 and second.feedback_received > 0
    assert stats.sessions["sessions_started"] == 2
    assert stats.engagements >= 2


def test_robot_follows_the_master_through_the_trocar(session):
    stats, _, out, _ = session
    log = load_log(out / "session.npz")
    side = np.load(out / "session.teleop.npz")
    running = side["state"] == int(RobotState.RUNNING)
    assert running.any()
    travelled = np.linalg.norm(log.x_d[running][-1] - log.x_d[running][0])
    assert travelled > 0.02  # the line moves the tip several cm in 1.2 s
    assert np.all(np.isfinite(log.tau))
    # loose bounds (a loaded machine makes the robot catch up at the smoother's limits); a broken
    # law, mapping or smoother misses them by far
    assert stats.tracking_error_max_m < 0.01
    assert stats.trocar_distance_max_m < 0.05
    # the reference never steps: speed and acceleration within the smoother's limits
    assert np.max(np.linalg.norm(log.xd_d, axis=1)) <= 0.25 + 1e-9
    assert np.max(np.linalg.norm(log.xdd_d, axis=1)) <= 3.0 + 1e-9
    # the master ended: the watchdog holds the robot at the end
    assert side["state"][-1] == int(RobotState.HOLDING)
    assert "deadline misses" in stats.summary()


def test_non_loopback_bind_is_refused():
    with pytest.raises(ConfigurationError, match="allow-remote"):
        open_socket("0.0.0.0", 0)


def test_master_times_out_loudly_without_a_robot():
    from trocar.teleop.master import RecordedMaster  # noqa: F401  (import check)

    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))  # a port where nobody answers
    port = s.getsockname()[1]

    class Still:
        total_duration = 0.1

        def sample(self, t):
            return type("S", (), {"position": np.zeros(3), "velocity": np.zeros(3)})()

    with pytest.raises(TeleopTimeoutError, match="trocar serve"):
        stream_master(Still(), key=KEY, port=port, wait_for_robot_s=0.2)
    s.close()


def test_cli_needs_a_key(monkeypatch, capsys):
    monkeypatch.delenv("TROCAR_TELEOP_KEY", raising=False)
    assert main(["serve", "--duration", "0.1"]) == 1
    assert "key" in capsys.readouterr().err
    assert main(["master", "line", "--duration", "0.1"]) == 1
