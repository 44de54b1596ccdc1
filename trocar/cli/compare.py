"""``trocar compare``: every control law on the same paths, noise and model errors."""

from __future__ import annotations


def register(sub) -> None:
    p = sub.add_parser("compare", help="compare the control laws side by side (table + figure)")
    p.add_argument("--out", default="compare", help="output folder (default: ./compare)")
    p.add_argument("--robot", default="d2m2", help="robot: built-in name or file (d2m2)")
    p.add_argument(
        "--laws",
        nargs="+",
        help="law specs: NAME, NAME+observer or NAME+dob (default: the paper's two readings, "
        "every law beyond it, and the observer variants)",
    )
    p.add_argument("--paths", nargs="+", default=["line", "circle", "helix"])
    p.add_argument("--workers", type=int, help="parallel processes (default: all cores)")
    p.add_argument(
        "--duration", type=float, help="cap each run at this much path time [s] (after --settle)"
    )
    p.add_argument(
        "--settle",
        type=float,
        default=0.0,
        metavar="S",
        help="engage each controller S seconds before its path; metrics over the path (0)",
    )
    p.add_argument(
        "--straightforward",
        action="store_true",
        help="run every configuration on the straightforward Python loop (default: the compiled "
        "loop wherever the configuration has one; the same results to round-off)",
    )
    p.add_argument("--no-progress", action="store_true")
    p.set_defaults(func=_compare)


def _compare(args) -> int:
    from trocar.report.compare import DEFAULT_LAWS, compare, render_markdown

    laws = tuple(args.laws) if args.laws else DEFAULT_LAWS
    result = compare(
        args.out,
        laws=laws,
        paths=tuple(args.paths),
        workers=args.workers,
        progress=not args.no_progress,
        duration=args.duration,
        robot=args.robot,
        settle_s=args.settle,
        prefer_compiled=not args.straightforward,
    )
    print(render_markdown(result["rows"], result["summary"]))
    print(f"written: {result['out']}/compare.md, compare.json, compare.png, logs/")
    return 0
