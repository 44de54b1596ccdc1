"""Sweep throughput: runs per minute of the reference line on one process and on all cores.

    .venv/bin/python benchmarks/bench_sweep.py                 # 1000 runs, the whole line
    .venv/bin/python benchmarks/bench_sweep.py --runs 200 --duration 0.5 --json

The reference line (D2M2, eq. (15) with null-space compensation, ideal sensors, Pinocchio plant at
1e-4 s, 1 kHz control, 2.391 s simulated) is run ``--runs`` times through ``run_sweep`` on a
``LocalExecutor`` with every core, and ``--single-runs`` times through the same ``run_sweep`` on a
``SerialExecutor`` (one process) before and after it; both rates count everything a user waits
for (expansion, pool start, Parquet parts, merge). The runs differ only by their derived seed,
which ideal sensors ignore. Target: all-cores rate ≥ 90 % of workers × single rate.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time


def _spec(runs: int, duration: float | None):
    from trocar.sweep import parse_sweep

    data = {"sweep": {"robot": "d2m2", "paths": ["line"], "laws": ["decoupling-compensated"]}}
    if runs > 1:
        data["sweep"]["replicates"] = runs
    if duration is not None:
        data["fixed"] = {"duration": duration}
    return parse_sweep(data, source="<bench_sweep>")


def _rate(spec, executor, out, progress=False) -> tuple[float, float, float]:
    """(runs per minute, wall time [s], mean CPU time of a run's thread [s])."""
    from trocar.sweep import run_sweep

    t0 = time.perf_counter()
    outcome = run_sweep(spec, out, executor, progress=progress, figure=False, csv=False)
    wall = time.perf_counter() - t0
    if outcome.n_ran != spec.n_runs or outcome.n_failed:
        raise RuntimeError(f"bench: {outcome.n_ran} runs, {outcome.n_failed} failed")
    cpu = sum(outcome.table.column("cpu_time_s").to_pylist())
    busy = sum(outcome.table.column("wall_time_s").to_pylist())
    _STATS[out] = (busy / (executor.workers * wall), cpu / busy)
    return spec.n_runs / wall * 60.0, wall, cpu / spec.n_runs


_STATS: dict = {}
"""out dir -> (worker busy fraction: Σ run wall / (workers × wall), CPU share of a run while it
runs: Σ CPU / Σ run wall; < 1 when other processes take the cores)."""


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--runs", type=int, default=1000, help="runs on all cores (1000)")
    p.add_argument("--single-runs", type=int, default=12, help="runs on one process, x2 (12)")
    p.add_argument("--workers", type=int, default=os.cpu_count() or 1, help="(all cores)")
    p.add_argument(
        "--duration", type=float, help="cap on the simulated time [s] (none: whole line)"
    )
    p.add_argument("--json", action="store_true", help="print one JSON document")
    p.add_argument("--progress", action="store_true", help="progress bar for the all-cores part")
    args = p.parse_args(argv)

    from dataclasses import replace

    from trocar.sweep import LocalExecutor, SerialExecutor
    from trocar.sweep.executors import Task, run_task, warm

    single_spec = _spec(args.single_runs, args.duration)
    all_spec = _spec(args.runs, args.duration)
    # Loaded robot and imported modules once per process, as in a sweep: out of the rates.
    warm(["d2m2"])
    run_task(Task(-1, "", replace(single_spec.runs()[0].config, duration=0.01)))
    load0 = os.getloadavg()
    with tempfile.TemporaryDirectory() as tmp:
        single_before, _, cpu0 = _rate(single_spec, SerialExecutor(), f"{tmp}/single0")
        with LocalExecutor(args.workers, robot_names=["d2m2"]) as ex:
            all_rate, all_wall, cpu_all = _rate(all_spec, ex, f"{tmp}/all", args.progress)
        single_after, _, cpu1 = _rate(single_spec, SerialExecutor(), f"{tmp}/single1")
    load1 = os.getloadavg()
    single = 0.5 * (single_before + single_after)
    ratio = all_rate / (args.workers * single)
    result = {
        "scenario": "reference line, decoupling-compensated, ideal, pinocchio 1e-4 s",
        "duration_cap_s": args.duration,
        "runs_all_cores": args.runs,
        "workers": args.workers,
        "runs_per_min_single": round(single, 2),
        "runs_per_min_single_before_after": [round(single_before, 2), round(single_after, 2)],
        "runs_per_min_all_cores": round(all_rate, 2),
        "all_cores_wall_s": round(all_wall, 1),
        "ratio_to_workers_x_single": round(ratio, 3),
        "target_ratio": 0.9,
        "cpu_s_per_run_single": round(0.5 * (cpu0 + cpu1), 4),
        "cpu_s_per_run_all_cores": round(cpu_all, 4),
        "worker_busy_fraction_all_cores": round(_STATS[f"{tmp}/all"][0], 3),
        "cpu_share_while_running_single": round(_STATS[f"{tmp}/single0"][1], 3),
        "cpu_share_while_running_all_cores": round(_STATS[f"{tmp}/all"][1], 3),
        "load_average_1min_before_after": [round(load0[0], 2), round(load1[0], 2)],
    }
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        cap = "whole line" if args.duration is None else f"capped at {args.duration} s"
        print(f"reference line ({cap}); {args.workers} workers")
        print(
            f"single process : {single:8.2f} runs/min "
            f"(before {single_before:.2f}, after {single_after:.2f}; {args.single_runs} runs each)"
        )
        print(f"all cores      : {all_rate:8.2f} runs/min ({args.runs} runs in {all_wall:.0f} s)")
        print(
            f"ratio          : {ratio:8.3f} of {args.workers} x single (target >= 0.9)  "
            f"[load avg {load0[0]:.2f} -> {load1[0]:.2f}]"
        )
        print(
            f"CPU per run    : {0.5 * (cpu0 + cpu1):8.3f} s single, {cpu_all:.3f} s on all cores "
            "(equal: no per-run overhead; a low ratio then means the cores were shared)"
        )
        busy, share = _STATS[f"{tmp}/all"]
        print(
            f"all cores      : workers busy {busy:.2f} of the time; a run got {share:.2f} of a "
            f"core while running (single: {_STATS[f'{tmp}/single0'][1]:.2f})"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
