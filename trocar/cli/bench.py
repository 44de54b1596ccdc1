"""``trocar bench``: control-step timings of the fast laws against straightforward baselines; with
``--closed-loop`` the real-time factor of the reference helix per plant and step (``simulate_fast``,
each step checked against a ten times finer one); with ``--sweep`` runs per minute on all cores."""

from __future__ import annotations

import argparse


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "bench",
        help="time the control step: fast laws vs straightforward baselines (same run)",
        description="Time the control step of every law with a fast implementation, and of a "
        "straightforward baseline, on the same states in the same run; print median and p99 per "
        "call [µs] and the ratio. The first run in a fresh environment compiles the kernels.",
    )
    p.add_argument(
        "--robot", default="d2m2", help="built-in robot name or robot file (default d2m2)"
    )
    p.add_argument(
        "--law",
        action="append",
        metavar="NAME",
        help="law to time (repeatable; default: every law with a fast implementation)",
    )
    p.add_argument("--calls", type=int, default=20000, help="timed calls of each fast entry point")
    p.add_argument("--baseline-calls", type=int, default=2000, help="timed calls of each baseline")
    p.add_argument(
        "--closed-loop",
        action="store_true",
        help="also time the closed loop on the reference helix per plant and plant step, each "
        "checked against a ten times finer step (takes minutes)",
    )
    p.add_argument(
        "--sweep",
        action="store_true",
        help="also measure sweep throughput: runs per minute of the reference line, one process "
        "and a process pool on all cores",
    )
    p.add_argument(
        "--sweep-runs",
        type=int,
        default=24,
        help="runs per process of the sweep measurement (default 24)",
    )
    p.add_argument(
        "--workers", type=int, default=None, help="processes of the pool (default: every core)"
    )
    p.add_argument(
        "--duration",
        type=float,
        default=None,
        help="cap on the simulated time of the closed-loop and sweep runs [s] (default: the whole "
        "helix / line)",
    )
    p.add_argument(
        "--symbolic",
        action="store_true",
        help="also time the generated numba model of the robot (trocar symbolic) beside the fast "
        "kernels' chain_dynamics, inside a compiled loop",
    )
    p.add_argument("--json", action="store_true", help="print one JSON document instead of a table")
    p.set_defaults(func=_bench)


def _bench(args: argparse.Namespace) -> int:
    import json

    from trocar import bench
    from trocar.errors import ConfigurationError

    if args.calls < 100 or args.baseline_calls < 100:
        raise ConfigurationError("--calls and --baseline-calls must be >= 100 (for a p99)")
    if args.sweep_runs < 1 or (args.workers is not None and args.workers < 1):
        raise ConfigurationError("--sweep-runs and --workers must be >= 1")
    report = {
        "control_step": bench.bench_control(
            args.robot, laws=args.law, calls=args.calls, baseline_calls=args.baseline_calls
        )
    }
    if not args.json:
        print(bench.format_table(report["control_step"]), flush=True)
    if args.closed_loop:
        report["closed_loop"] = bench.bench_closed_loop(
            duration=args.duration, baseline_duration=min(2.0, args.duration or 2.0)
        )
        if not args.json:
            print("\n" + bench.format_closed_loop(report["closed_loop"]), flush=True)
    if args.sweep:
        report["sweep"] = bench.bench_sweep(
            runs=args.sweep_runs, workers=args.workers, duration=args.duration
        )
        if not args.json:
            print("\n" + bench.format_sweep(report["sweep"]))
    if args.symbolic:
        from trocar.bench.symbolic import bench_symbolic, format_symbolic

        report["symbolic"] = bench_symbolic(args.robot)
        if not args.json:
            print("\n" + format_symbolic(report["symbolic"]))
    if args.json:
        print(json.dumps(report, indent=2))
    return 0
