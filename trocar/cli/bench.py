"""``trocar bench``: control-step timings of the fast laws against straightforward baselines."""

from __future__ import annotations


def register(sub) -> None:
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
        help="also time the closed loop on the reference helix (MuJoCo plant; takes minutes)",
    )
    p.add_argument(
        "--duration",
        type=float,
        default=None,
        help="cap on the simulated time of the closed-loop runs [s] (default: the whole helix)",
    )
    p.add_argument("--json", action="store_true", help="print one JSON document instead of a table")
    p.set_defaults(func=_bench)


def _bench(args) -> int:
    import json

    from trocar.errors import ConfigurationError
    from trocar.fast import bench

    if args.calls < 100 or args.baseline_calls < 100:
        raise ConfigurationError("--calls and --baseline-calls must be >= 100 (for a p99)")
    report = {
        "control_step": bench.bench_control(
            args.robot, laws=args.law, calls=args.calls, baseline_calls=args.baseline_calls
        )
    }
    if not args.json:
        print(bench.format_table(report["control_step"]), flush=True)
    if args.closed_loop:
        report["closed_loop"] = bench.bench_closed_loop(duration=args.duration)
        if not args.json:
            print("\n" + bench.format_closed_loop(report["closed_loop"]))
    if args.json:
        print(json.dumps(report, indent=2))
    return 0
