"""Recorded master logs: read back, interpolated, refused when malformed; what ``stream_master``
records plays back."""

from __future__ import annotations

import numpy as np
import pytest

from trocar.errors import ConfigurationError
from trocar.teleop.master import RecordedMaster

KEY = b"master-test-key-0123456789"


def test_recorded_master_interpolates(tmp_path):
    t = np.linspace(0, 1, 11)
    p = np.stack([t, 2 * t, 0 * t], 1)
    f = tmp_path / "m.npz"
    np.savez(f, t=t + 5.0, position=p)
    m = RecordedMaster(f)
    assert m.total_duration == pytest.approx(1.0)
    s = m.sample(0.25)
    assert np.allclose(s.position, [0.25, 0.5, 0])
    assert np.allclose(s.velocity, [1, 2, 0])
    assert np.allclose(m.sample(9.0).position, p[-1])  # held at the end


def test_recorded_master_reads_a_sim_log_and_refuses_bad_files(tmp_path):
    t = np.linspace(0, 1, 5)
    f = tmp_path / "sim.npz"
    np.savez(f, t=t, x_d=np.zeros((5, 3)), xd_d=np.zeros((5, 3)))
    assert RecordedMaster(f).total_duration == 1.0
    g = tmp_path / "bad.npz"
    np.savez(g, t=t, position=np.zeros((4, 3)))
    with pytest.raises(ConfigurationError):
        RecordedMaster(g)
    with pytest.raises(ConfigurationError):
        RecordedMaster(tmp_path / "missing.npz")


def test_ping_pong_is_continuous_and_reverses_velocity():
    from trocar.teleop.master import MasterSample, PingPong

    class Ramp:
        total_duration = 2.0

        def sample(self, t):
            t = min(max(t, 0.0), 2.0)
            return MasterSample(np.array([t, 0.0, 0.0]), np.array([1.0, 0.0, 0.0]))

    pp = PingPong(Ramp())
    assert np.allclose(pp.sample(1.5).position, [1.5, 0, 0])
    assert np.allclose(pp.sample(2.5).position, [1.5, 0, 0])  # on the way back
    assert pp.sample(2.5).velocity[0] == -1.0
    assert np.allclose(pp.sample(4.25).position, [0.25, 0, 0])
    assert pp.total_duration == float("inf")


def test_a_recorded_stream_plays_back(tmp_path, virtual_clock):
    """``stream_master(record=...)`` writes a master log that ``RecordedMaster`` reads: the tail
    that holds the last point after the end used to repeat its time, and the log was refused."""
    import socket

    from trocar.teleop.master import MasterSample, stream_master

    class Arc:
        total_duration = 0.1

        def sample(self, t):
            p = np.array([np.cos(20 * t), np.sin(20 * t), t])
            return MasterSample(p, np.array([-20 * np.sin(20 * t), 20 * np.cos(20 * t), 1.0]))

    sink = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)  # where the commands go
    sink.bind(("127.0.0.1", 0))
    try:
        stats = stream_master(
            Arc(),
            key=KEY,
            port=sink.getsockname()[1],
            wait_for_robot_s=None,
            rate_mode="sleep",
            tail_s=0.2,
            record=tmp_path / "sent.npz",
        )
    finally:
        sink.close()
    assert stats.rate.ticks > 250  # the tail ran too: 0.3 s at 1 kHz
    played = RecordedMaster(tmp_path / "sent.npz")
    assert played.total_duration == pytest.approx(Arc.total_duration)
    sent = np.load(tmp_path / "sent.npz")
    assert np.all(np.diff(sent["t"]) > 0) and sent["t"].size > 90
    for t in sent["t"][::7]:
        assert np.allclose(played.sample(t).position, Arc().sample(t).position, atol=1e-12)
        assert np.allclose(played.sample(t).velocity, Arc().sample(t).velocity, atol=1e-12)
    assert np.allclose(played.sample(1.0).position, Arc().sample(0.1).position)  # held at the end
