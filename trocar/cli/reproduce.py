"""``trocar reproduce --out DIR``: the paper's experiments, figures, metrics.json and report.md."""

from __future__ import annotations

import argparse

from trocar.cli.options import add_straightforward_flag


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "reproduce", help="run the paper's experiments on D2M2 and write figures and report.md"
    )
    p.add_argument("--out", default="reproduce", help="output folder (default: ./reproduce)")
    p.add_argument("--workers", type=int, help="parallel processes (default: all cores)")
    p.add_argument("--quick", action="store_true", help="a shorter α sweep (3 values)")
    p.add_argument("--duration", type=float, help="cap each run at this simulated time [s]")
    add_straightforward_flag(p)
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=_reproduce)


def _reproduce(args: argparse.Namespace) -> int:
    from trocar.report.reproduce import reproduce

    result = reproduce(
        args.out,
        workers=args.workers,
        progress=not args.no_progress,
        quick=args.quick,
        duration=args.duration,
        prefer_compiled=not args.straightforward,
    )
    print(f"{result['n_runs']} runs; report: {result['out']}/report.md")
    for f in result["figures"]:
        print(f"figure: {result['out']}/{f}")
    return 0
