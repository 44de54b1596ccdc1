"""``trocar serve`` / ``trocar master`` as a user runs them: bad options are one-line errors that
name the flag; SIGINT and SIGTERM end a session cleanly with statistics and log written; the
statistics are strict JSON; a version-1 packet gets its documented answer."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time

import pytest

from trocar.cli import main
from trocar.teleop.hostile import raw_command
from trocar.teleop.protocol import Codec

KEY = "cli-test-key-0123456789abcdef"


@pytest.fixture
def keyed(monkeypatch):
    monkeypatch.setenv("TROCAR_TELEOP_KEY", KEY)


@pytest.mark.parametrize(
    ("argv", "flag"),
    [
        (["serve", "--port", "70000"], "--port"),
        (["master", "line", "--port", "-1"], "--port"),
        (["serve", "--host", "0.0.0.0"], "--allow-remote"),
        (["serve", "--host", "no-such-host.invalid"], "cannot resolve"),
        (["serve", "--v-max", "-1"], "--v-max"),
        (["serve", "--watchdog-ms", "1e9"], "--watchdog-ms"),
        (["serve", "--workspace", "cube:1"], "--workspace"),
        (["serve", "--feedback-rate", "5000"], "--feedback-rate"),
        (["serve", "--torque-step", "-1"], "--torque-step"),
        (["serve", "--plant-dt", "3e-4"], "--plant-dt"),
        (["serve", "--max-age-ms", "0"], "--max-age-ms"),
        (["serve", "--scale", "0"], "--scale"),
        (["serve", "--duration", "-1"], "--duration"),
    ],
)
def test_bad_options_are_one_line_errors_naming_the_flag(keyed, capsys, argv, flag):
    assert main([*argv[:1], "--duration", "0.1", *argv[1:]]) == 1
    err = capsys.readouterr().err.strip()
    assert flag in err and "\n" not in err and "Traceback" not in err


def test_every_default_is_in_the_help(capsys):
    with pytest.raises(SystemExit):
        main(["serve", "--help"])
    text = capsys.readouterr().out
    for default in ("--scale", "--v-max", "--a-max", "--watchdog-ms", "--workspace"):
        assert default in text
    for value in (
        "(default: 1.0)",
        "(default: 0.25)",
        "(default: 3.0)",
        "(default: 30.0)",
        "(default: auto)",
    ):
        assert value in " ".join(text.split()), value


def test_the_law_help_offers_no_variant_that_serve_refuses(keyed, capsys):
    """``--law`` comes from the run schema, whose help offers NAME+observer, NAME+dob and
    recommended: ``trocar serve`` runs no observer and refuses them, so its help says so."""
    with pytest.raises(SystemExit):
        main(["serve", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    start = text.rindex("--law LAW")  # its help, after the usage line
    law_help = text[start : text.index("--kp KP", start)]
    assert "optionally" not in law_help and "no NAME+observer, NAME+dob or recommended" in law_help
    for variant in ("hierarchical+observer", "hierarchical+dob", "recommended"):
        assert main(["serve", "--law", variant, "--duration", "0.1"]) == 1
        assert "trocar serve does not run observer" in capsys.readouterr().err


def _free_port() -> int:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_ends_the_session_with_statistics_and_log(tmp_path, sig):
    port = _free_port()
    env = dict(os.environ, TROCAR_TELEOP_KEY=KEY, PYTHONUNBUFFERED="1")
    cmd = [
        sys.executable,
        "-m",
        "trocar",
        "serve",
        "--port",
        str(port),
        "--duration",
        "120",
        "--rate-mode",
        "sleep",
        "--log",
        str(tmp_path / "s.npz"),
        "--json",
        str(tmp_path / "s.json"),
    ]
    proc = subprocess.Popen(
        cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True
    )
    lines = []
    deadline = time.monotonic() + 240
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        lines.append(line)
        if "ready on" in line or not line:
            break
    assert any("ready on" in x for x in lines), "".join(lines)
    # a version-1 datagram: dropped, and the server says so once
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.sendto(raw_command(Codec(KEY.encode()), 1, 1, 0, [0.0] * 6, version=1), ("127.0.0.1", port))
    s.close()
    time.sleep(0.3)
    proc.send_signal(sig)
    out, _ = proc.communicate(timeout=60)
    assert proc.returncode == 0, out
    assert "protocol-version-1" in out
    assert f"ended by {sig.name}" in out
    text = (tmp_path / "s.json").read_text()
    assert "NaN" not in text
    stats = json.loads(text)
    assert stats["stopped_by"] == sig.name and stats["dropped"]["bad_version"] == 1
    assert stats["tracking_error_max_m"] is None  # never ran: undefined, written as null
    assert (tmp_path / "s.npz").exists() and (tmp_path / "s.teleop.npz").exists()
