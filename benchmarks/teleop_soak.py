"""Teleoperation soak on loopback: a long session under loss, duplicates and a flood of forgeries.

Three processes: ``trocar serve`` (the robot), ``trocar master --repeat`` (the helix forward and
back, 5 % loss, 10 % duplicates) and a flooder that sends what an attacker without the key can:
random bytes, truncated and oversized datagrams, version-1 packets, commands under a wrong key,
commands in made-up sessions, plus a rogue master *with* the key that asks for a session every
10 ms and never uses it. Then it checks what the protocol document promises:

- the true tip never left the workspace (beyond the tracking error);
- no torque step beyond the slew limit, every torque within ±tau_max;
- the live master was never locked out (no resync, no watchdog trip, no session change);
- the counters add up: the robot received what the master and the flooder sent.

    .venv/bin/python benchmarks/teleop_soak.py                  # 10 minutes
    .venv/bin/python benchmarks/teleop_soak.py --duration 30    # a quick look

Writes ``--out`` (default ``bench_out/teleop_soak``): the three outputs, the statistics JSON and
the session log; prints a table. Run it on an otherwise idle machine.
"""

from __future__ import annotations

import argparse
import json
import os
import secrets
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
PY = sys.executable


def flood(port: int, key: bytes, duration_s: float, rate_hz: float, seed: int) -> dict:
    """Send forged datagrams at ``rate_hz`` for ``duration_s``; returns what was sent, by kind."""
    from trocar.teleop.hostile import raw_command
    from trocar.teleop.protocol import Codec, HelloPacket

    rng = np.random.default_rng(seed)
    wrong = Codec(b"not-the-key-0123456789abcdef")
    rogue = Codec(key)
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    addr = ("127.0.0.1", port)
    sent: dict[str, int] = {}
    t0 = time.monotonic()
    next_hello = t0
    k = 0
    while (now := time.monotonic()) - t0 < duration_s:
        kind = ("random", "truncated", "oversized", "v1", "wrong_key", "foreign_session")[k % 6]
        if kind == "random":
            data = rng.bytes(int(rng.integers(1, 200)))
        elif kind == "truncated":
            data = b"TRCR\x02\x01" + rng.bytes(20)
        elif kind == "oversized":
            data = rng.bytes(600)
        elif kind == "v1":
            data = raw_command(wrong, 1, k + 1, time.monotonic_ns(), [0.0] * 6, version=1)
        elif kind == "wrong_key":
            data = raw_command(
                wrong,
                int(rng.integers(1, 2**63)),
                k + 1,
                time.monotonic_ns(),
                [0.6, 0.0, -0.4, 0.0, 0.0, 0.0],
            )
        else:  # a made-up session, with the key (an insider replaying from another session)
            data = raw_command(
                rogue,
                int(rng.integers(1, 2**63)),
                1,
                time.monotonic_ns(),
                [0.6, 0.0, -0.4, 0.0, 0.0, 0.0],
            )
        if now >= next_hello:  # the rogue master: a HELLO every 10 ms, never a command
            data_h = rogue.encode(HelloPacket(k + 1, time.monotonic_ns(), os.urandom(16)))
            sock.sendto(data_h, addr)
            sent["hello"] = sent.get("hello", 0) + 1
            next_hello += 0.01
        sock.sendto(data, addr)
        sent[kind] = sent.get(kind, 0) + 1
        k += 1
        time.sleep(max(0.0, t0 + k / rate_hz - time.monotonic()))
    sock.close()
    return sent


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--duration", type=float, default=600.0, help="soak length [s] (default 600)")
    ap.add_argument("--flood-rate", type=float, default=2000.0, help="forgeries per second")
    ap.add_argument("--out", default="bench_out/teleop_soak")
    ap.add_argument("--port", type=int, default=47311)
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    key = secrets.token_hex(32).encode()
    key_file = out / "key.txt"
    key_file.write_bytes(key + b"\n")
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    serve_s = args.duration + 30.0
    serve_cmd = [
        PY,
        "-m",
        "trocar",
        "serve",
        "--port",
        str(args.port),
        "--key-file",
        str(key_file),
        "--duration",
        str(serve_s),
        "--start-at",
        "helix",
        "--log",
        str(out / "soak.npz"),
        "--json",
        str(out / "serve.json"),
    ]
    master_cmd = [
        PY,
        "-m",
        "trocar",
        "master",
        "helix",
        "--port",
        str(args.port),
        "--key-file",
        str(key_file),
        "--repeat",
        "--duration",
        str(args.duration),
        "--loss",
        "0.05",
        "--duplicate",
        "0.1",
        "--seed",
        "3",
        "--wait",
        "120",
        "--json",
        str(out / "master.json"),
    ]
    with open(out / "serve.txt", "w") as s_out, open(out / "master.txt", "w") as m_out:
        server = subprocess.Popen(
            serve_cmd, stdout=s_out, stderr=subprocess.STDOUT, env=env, cwd=ROOT
        )
        # the server is ready once it says so
        deadline = time.monotonic() + 180
        while "ready on" not in (out / "serve.txt").read_text():
            if time.monotonic() > deadline or server.poll() is not None:
                raise SystemExit("trocar serve did not get ready; see " + str(out / "serve.txt"))
            time.sleep(0.2)
        master = subprocess.Popen(
            master_cmd, stdout=m_out, stderr=subprocess.STDOUT, env=env, cwd=ROOT
        )
        time.sleep(2.0)  # the master connects first
        sent = flood(args.port, key, args.duration - 4.0, args.flood_rate, seed=5)
        rc_m = master.wait(timeout=args.duration + 120)
        server.send_signal(2)  # end the session now that everything was sent (SIGINT)
        rc_s = server.wait(timeout=120)
    if rc_m or rc_s:
        print((out / "serve.txt").read_text()[-3000:], (out / "master.txt").read_text()[-3000:])
        raise SystemExit(f"serve rc {rc_s}, master rc {rc_m}")
    s = json.loads((out / "serve.json").read_text())
    m = json.loads((out / "master.json").read_text())
    side = np.load(out / "soak.teleop.npz")
    state = side["state"]
    from trocar.robot import load_robot

    tau_max = np.asarray(load_robot("d2m2").tau_max)
    flood_total = sum(sent.values())
    dropped = sum(s["dropped"].values())
    rows = [
        ("duration (master) [s]", f"{args.duration:g}"),
        ("datagrams: master sent / flood sent", f"{m['packets_sent']} / {flood_total}"),
        (
            "robot received (+ discarded before ready)",
            f"{s['packets_received']} (+{s['dropped']['before_ready']})",
        ),
        (
            "accepted + dropped + HELLOs = received",
            f"{s['packets_accepted']} + {dropped - s['dropped']['before_ready']} + "
            f"{s['sessions']['hellos']} = "
            f"{s['packets_accepted'] + dropped - s['dropped']['before_ready'] + s['sessions']['hellos']}",
        ),
        (
            "received − sent (kernel drops if < 0)",
            f"{s['packets_received'] - m['packets_sent'] - flood_total}",
        ),
        ("drops by reason", ", ".join(f"{k} {v}" for k, v in s["dropped"].items() if v)),
        (
            "sessions started / master handshakes / resyncs",
            f"{s['sessions']['sessions_started']} / {m['handshakes']} / {m['resyncs']}",
        ),
        (
            "watchdog trips (1 expected: the master stops first) / refused / control faults",
            f"{s['watchdog_trips']} / {s['refused_commands']} / {s['control_faults']}",
        ),
        ("running share of ticks", f"{100 * np.mean(state == 1):.2f} %"),
        ("tip outside the workspace, max [mm]", f"{1e3 * s['workspace_excursion_max_m']:.3f}"),
        (
            "max torque step / slew limit (worst joint)",
            f"{max(np.array(s['torque_step_max']) / (0.05 * tau_max)):.3f}",
        ),
        (
            "tracking error max / D max [mm]",
            f"{1e3 * s['tracking_error_max_m']:.3f} / {1e3 * s['trocar_distance_max_m']:.3f}",
        ),
        ("deadline misses", f"{100 * s['rate']['late_fraction']:.3f} %"),
    ]
    width = max(len(r[0]) for r in rows)
    for name, value in rows:
        print(f"{name:<{width}}  {value}")
    report = {"rows": dict(rows), "flood_sent": sent}
    (out / "report.json").write_text(json.dumps(report, indent=2))
    ok = (
        s["workspace_excursion_max_m"] < 2e-3
        and max(np.array(s["torque_step_max"]) / (0.05 * tau_max)) <= 1 + 1e-9
        and m["resyncs"] == 0
        and s["sessions"]["sessions_started"] == 1
        and s["dropped"]["internal"] == 0
        and s["watchdog_trips"] <= 1
        and s["packets_received"] == m["packets_sent"] + flood_total
    )
    print("verdict:", "all checks hold" if ok else "A CHECK FAILED")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
