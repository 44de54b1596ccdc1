"""``trocar compare``: every control law on the same paths, noise and model errors."""

from __future__ import annotations

import argparse

from trocar.cli.options import add_straightforward_flag


def register(sub: argparse._SubParsersAction) -> None:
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
    add_straightforward_flag(p)
    p.add_argument(
        "--seeds",
        type=int,
        metavar="N",
        help="robustness campaign instead of the table: N noise seeds × --plants × trocar "
        "placements × fixed and breathing trocars, summarised as distributions (median, p95, "
        "p99, worst); docs/results/campaign/",
    )
    p.add_argument(
        "--mismatch-draws",
        type=int,
        default=0,
        metavar="M",
        help="with --seeds: also M random per-link model errors of the plant, the controller on "
        "the nominal model and on the model identified from 10 s of noisy excitation (0)",
    )
    p.add_argument(
        "--plants", nargs="+", default=["pinocchio", "mujoco"], help="with --seeds: the plants"
    )
    p.add_argument(
        "--placements",
        nargs="+",
        metavar="NAME",
        help="with --seeds: trocar placements (default: all of trocar.report.campaign.PLACEMENTS)",
    )
    p.add_argument(
        "--first-seed",
        type=int,
        default=0,
        metavar="K",
        help="with --seeds: the seeds and draws start at K (run on seeds a law was not tuned on)",
    )
    p.add_argument(
        "--no-identify",
        action="store_true",
        help="with --mismatch-draws: skip the identified-model group",
    )
    p.add_argument(
        "--identify-plants",
        action="store_true",
        help="with --seeds: also run the noise group with the controller on the model identified "
        "from 10 s of noisy excitation of its plant (one identification per plant and seed)",
    )
    p.add_argument("--no-progress", action="store_true")
    p.set_defaults(func=_compare)


def _campaign(args: argparse.Namespace) -> int:
    from trocar.errors import ConfigurationError
    from trocar.report.campaign import CAMPAIGN_LAWS, PLACEMENTS, campaign, render_campaign

    if args.seeds < 1 or args.mismatch_draws < 0 or args.first_seed < 0:
        raise ConfigurationError(
            "--seeds must be >= 1, --mismatch-draws >= 0 and --first-seed >= 0"
        )
    from trocar.experiment import PLANTS

    bad_plants = [p for p in args.plants if p not in PLANTS]
    if bad_plants:
        raise ConfigurationError(f"--plants: unknown {bad_plants}; known: {', '.join(PLANTS)}")
    placements = tuple(args.placements) if args.placements else tuple(PLACEMENTS)
    unknown = [p for p in placements if p not in PLACEMENTS]
    if unknown:
        raise ConfigurationError(f"--placements: unknown {unknown}; known: {', '.join(PLACEMENTS)}")
    result = campaign(
        args.out,
        laws=tuple(args.laws) if args.laws else CAMPAIGN_LAWS,
        paths=tuple(args.paths),
        seeds=args.seeds,
        plants=tuple(args.plants),
        placements=placements,
        mismatch_draws=args.mismatch_draws,
        identify_draws=not args.no_identify,
        robot=args.robot,
        duration=args.duration,
        workers=args.workers,
        progress=not args.no_progress,
        prefer_compiled=not args.straightforward,
        first_seed=args.first_seed,
        settle_s=args.settle,
        identify_plants=args.identify_plants,
    )
    print(render_campaign(result["summary"]))
    print(f"written: {result['out']}/campaign.md, campaign.json, campaign.png")
    return 0


def _compare(args: argparse.Namespace) -> int:
    from trocar.report.compare import DEFAULT_LAWS, compare, render_markdown

    if args.seeds is not None:
        return _campaign(args)
    from trocar.errors import ConfigurationError

    given = [
        flag
        for flag, value, default in (
            ("--mismatch-draws", args.mismatch_draws, 0),
            ("--plants", args.plants, ["pinocchio", "mujoco"]),
            ("--placements", args.placements, None),
            ("--first-seed", args.first_seed, 0),
            ("--no-identify", args.no_identify, False),
            ("--identify-plants", args.identify_plants, False),
        )
        if value != default
    ]
    if given:
        raise ConfigurationError(f"{', '.join(given)}: campaign options, give --seeds N too")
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
