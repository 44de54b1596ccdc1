"""Teleoperation on loopback: `trocar serve` and `trocar master` as two processes.

Runs, by default:

1. ``rate``: the rate keeper alone, 1 kHz, each mode (sleep, spin, hybrid), ``--rate-seconds`` each.
2. ``nominal``: ``--duration`` s (default 60) at 1 kHz, the helix played forward and back.
   Targets: deadline misses < 0.5 %, p99 |period error| < 0.5 ms, command → torque
   latency p99 < 2 ms.
3. ``faulty``: the helix with 20 % loss and 50 ms delay: the robot still follows, the reference
   stays within its limits, D stays in the law's normal range (compared with an offline run of
   the same law on the same path).
4. ``silence``: the master stops for 0.5 s mid-helix: hold engaged within watchdog + one period,
   tip motion during the hold < 1 mm.

    .venv/bin/python benchmarks/teleop_loopback.py                 # everything (~100 s)
    .venv/bin/python benchmarks/teleop_loopback.py --only nominal --duration 20

Prints a table and writes JSON and logs to ``--out`` (default ``bench_out/teleop``).
"""

from __future__ import annotations

import argparse
import json
import os
import secrets
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
PY = sys.executable


def run_pair(name, out: Path, key_file: Path, port: int, serve_args, master_args, serve_s):
    """Start the server, then the master; wait for both; return their JSON statistics."""
    s_json, m_json = out / f"{name}.serve.json", out / f"{name}.master.json"
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    serve_cmd = [PY, "-m", "trocar", "serve", "--port", str(port), "--key-file", str(key_file)]
    serve_cmd += ["--duration", str(serve_s), "--log", str(out / f"{name}.npz")]
    serve_cmd += ["--json", str(s_json), *serve_args]
    master_cmd = [PY, "-m", "trocar", "master", "--port", str(port), "--key-file", str(key_file)]
    master_cmd += ["--json", str(m_json), "--wait", "120", *master_args]
    with (
        open(out / f"{name}.serve.txt", "w") as s_out,
        open(out / f"{name}.master.txt", "w") as m_out,
    ):
        server = subprocess.Popen(
            serve_cmd, stdout=s_out, stderr=subprocess.STDOUT, env=env, cwd=ROOT
        )
        master = subprocess.Popen(
            master_cmd, stdout=m_out, stderr=subprocess.STDOUT, env=env, cwd=ROOT
        )
        rc_m = master.wait(timeout=serve_s + 60)
        rc_s = server.wait(timeout=serve_s + 60)
    if rc_s or rc_m:
        raise RuntimeError(
            f"{name}: serve exited {rc_s}, master {rc_m}; see {out}/{name}.serve.txt and .master.txt"
        )
    return json.loads(s_json.read_text()), json.loads(m_json.read_text())


def bench_rate(seconds: float) -> list[dict]:
    import logging

    from trocar.teleop.rate import RateKeeper

    logging.getLogger("trocar.teleop.rate").setLevel(logging.ERROR)  # counted, not printed
    rows = []
    for mode in ("sleep", "spin", "hybrid"):
        rk = RateKeeper(1000, mode=mode, capacity=int(seconds * 1000) + 10)
        c0 = time.process_time()
        rk.reset()
        for _ in range(int(seconds * 1000)):
            rk.wait()
        cpu = (time.process_time() - c0) / seconds
        s = rk.stats()
        rows.append({"mode": mode, "cpu_fraction": cpu, **s._asdict()})
    return rows


def offline_reference(duration: float) -> dict:
    """The same law and plant on the helix, offline (no network): D and tracking for comparison."""
    from trocar.experiment import RunConfig, run_experiment

    r = run_experiment(RunConfig(path="helix", plant_dt=5e-4, duration=duration))
    return {
        "D_max_m": float(np.nanmax(r.log.D)),
        "D_rms_m": float(np.sqrt(np.nanmean(r.log.D**2))),
        "e_max_m": float(np.nanmax(r.log.e)),
        "tau_step_max": np.max(np.abs(np.diff(r.log.tau, axis=0)), axis=0).tolist(),
    }


def fmt_ms(x):
    return f"{x * 1e3:.3f}"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--duration", type=float, default=60.0, help="nominal run length [s]")
    ap.add_argument("--rate-seconds", type=float, default=5.0)
    ap.add_argument("--only", choices=("rate", "nominal", "faulty", "silence"), action="append")
    ap.add_argument("--out", default="bench_out/teleop")
    ap.add_argument("--port", type=int, default=47311)
    ap.add_argument("--rate-mode", default="hybrid", choices=("hybrid", "spin", "sleep"))
    ap.add_argument(
        "--serve-args", default="", help="extra options for `trocar serve`, e.g. '--plant mujoco'"
    )
    ap.add_argument(
        "--pin", action="store_true", help="pin the server to CPU 0 and the master to CPU 1"
    )
    args = ap.parse_args(argv)
    todo = args.only or ["rate", "nominal", "faulty", "silence"]
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    key_file = out / "key.txt"
    key_file.write_text(secrets.token_hex(32))
    report: dict = {"cpus": os.cpu_count(), "load_avg_start": os.getloadavg()}
    rm = ["--rate-mode", args.rate_mode]
    serve_extra = args.serve_args.split() + (["--cpu", "0"] if args.pin else [])
    master_extra = ["--cpu", "1"] if args.pin else []
    print(f"teleop loopback benchmark; {os.cpu_count()} CPUs, load average {os.getloadavg()}")

    if "rate" in todo:
        rows = bench_rate(args.rate_seconds)
        report["rate"] = rows
        print(f"\n[rate keeper alone, 1 kHz, {args.rate_seconds:g} s per mode]")
        print(
            f"{'mode':8s} {'cpu %':>6s} {'late %':>7s} {'p99 |err| ms':>13s} {'max period ms':>14s}"
        )
        for r in rows:
            print(
                f"{r['mode']:8s} {100 * r['cpu_fraction']:6.0f} {100 * r['late_fraction']:7.2f} "
                f"{fmt_ms(r['period_error_p99_s']):>13s} {fmt_ms(r['period_max_s']):>14s}"
            )

    if "nominal" in todo:
        d = args.duration
        s, m = run_pair(
            "nominal",
            out,
            key_file,
            args.port,
            ["--start-at", "helix", *rm, *serve_extra],
            ["helix", "--repeat", "--duration", str(d), *rm, *master_extra],
            d + 3.0,
        )
        report["nominal"] = {"serve": s, "master": m}
        r = s["rate"]
        print(
            f"\n[nominal: {d:g} s helix at 1 kHz]  (targets: misses < 0.5 %, p99 < 0.5 ms, latency p99 < 2 ms)"
        )
        print(
            f"  server: deadline misses {100 * r['late_fraction']:.3f} % ({r['late_ticks']} of {r['ticks']}, "
            f"skipped {r['skipped_ticks']}), p99 |period error| {fmt_ms(r['period_error_p99_s'])} ms, "
            f"max period {fmt_ms(r['period_max_s'])} ms"
        )
        print(
            f"  command→torque latency: read→torque p99 {fmt_ms(s['latency_p99_s'])} ms, "
            f"send→torque p99 {fmt_ms(s['latency_e2e_p99_s'])} ms (median {fmt_ms(s['latency_e2e_median_s'])})"
        )
        print(
            f"  law compute median {fmt_ms(s['compute_median_s'])} ms, p99 {fmt_ms(s['compute_p99_s'])} ms; "
            f"tracking max {s['tracking_error_max_m'] * 1e3:.3f} mm; D max {s['trocar_distance_max_m'] * 1e3:.3f} mm; "
            f"watchdog trips {s['watchdog_trips']}"
        )
        mr = m["rate"]
        print(
            f"  master: misses {100 * mr['late_fraction']:.3f} %, p99 |period error| "
            f"{fmt_ms(mr['period_error_p99_s'])} ms"
        )

    if "faulty" in todo:
        s, m = run_pair(
            "faulty",
            out,
            key_file,
            args.port + 1,
            ["--start-at", "helix", *rm, *serve_extra],
            ["helix", "--loss", "0.2", "--delay-ms", "50", "--seed", "1", *rm, *master_extra],
            12.0,
        )
        ref = offline_reference(8.5)
        report["faulty"] = {"serve": s, "master": m, "offline": ref}
        print("\n[faulty: helix, 20 % loss, 50 ms delay]")
        print(
            f"  packets accepted {s['packets_accepted']} of {m['commands']} sent "
            f"(lost by the injector {m['faults'].get('lost')}); dropped {{{', '.join(f'{k}: {v}' for k, v in s['dropped'].items() if v)}}}"
        )
        print(
            f"  tracking max {s['tracking_error_max_m'] * 1e3:.3f} mm (RMS {s['tracking_error_rms_m'] * 1e3:.3f}); "
            f"D max {s['trocar_distance_max_m'] * 1e3:.3f} mm (RMS {s['trocar_distance_rms_m'] * 1e3:.3f}) "
            f"vs offline D max {ref['D_max_m'] * 1e3:.3f} mm"
        )
        print(
            "  max torque step per tick: "
            + ", ".join(f"{x:.2f}" for x in s["torque_step_max"])
            + "  (offline: "
            + ", ".join(f"{x:.2f}" for x in ref["tau_step_max"])
            + ")"
        )
        print(
            f"  slew-limited ticks {s['torque_limited_ticks']} (limit: 5 % of tau_max per tick); "
            "the reference's |v| ≤ 0.25 m/s and |a| ≤ 3 m/s² hold by construction"
        )
        print(
            f"  watchdog trips {s['watchdog_trips']} (the end of the stream makes one), "
            f"deadline misses {100 * s['rate']['late_fraction']:.3f} %"
        )

    if "silence" in todo:
        s, m = run_pair(
            "silence",
            out,
            key_file,
            args.port + 2,
            ["--start-at", "helix", *rm, *serve_extra],
            ["helix", "--silence", "3.0", "0.5", *rm, *master_extra],
            12.0,
        )
        report["silence"] = {"serve": s, "master": m}
        print(
            "\n[silence: the master stops for 0.5 s at t = 3 s]  (targets: hold ≤ 31 ms, motion < 1 mm)"
        )
        for ev in s["hold_events"]:
            print(
                f"  hold at t={ev['t_s']:.3f} s, {ev['since_last_command_s'] * 1e3:.1f} ms after the last "
                f"command (robot clock; wall clock {ev['since_last_command_wall_s'] * 1e3:.1f} ms); held {ev['hold_length_s']:.3f} s; tip motion during the hold "
                f"{ev['tip_motion_after_m'] * 1e3:.3f} mm"
            )
        print(
            f"  engagements {s['engagements']} (re-enabled after the silence: {s['engagements'] >= 2})"
        )

    report["load_avg_end"] = os.getloadavg()
    (out / "report.json").write_text(json.dumps(report, indent=2, default=str))
    print(f"\nwritten: {out / 'report.json'}; load average at the end {os.getloadavg()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
