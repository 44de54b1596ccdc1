"""``trocar plot LOG [--out FILE]``: a one-page summary figure of one run."""

from __future__ import annotations

import argparse


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "plot",
        help="draw one run: tracking error, D, torques, 3-D path (PNG, SVG or PDF)",
        description="Draw a one-page summary of a run log. The format follows the suffix of "
        "--out: .png (default), .svg or .pdf.",
    )
    p.add_argument("log", help="run log (.npz) written by `trocar run` or trocar.sim")
    p.add_argument(
        "--out", metavar="FILE", help="output figure (default: the log's name with .png)"
    )
    p.add_argument(
        "--robot",
        metavar="NAME|FILE",
        help="robot for the torque limits and units (default: the one in the log's metadata)",
    )
    p.set_defaults(func=_plot)


def _plot(args: argparse.Namespace) -> int:
    import sys
    from pathlib import Path

    from trocar.errors import ConfigurationError
    from trocar.report import robot_for_log
    from trocar.report.figures import plot_run
    from trocar.sim.log import load_log

    log = load_log(args.log)
    if args.robot:
        robot = robot_for_log(log, args.robot)
    else:
        try:
            robot = robot_for_log(log)
        except ConfigurationError as exc:  # the figure still draws, without limits and units
            print(f"trocar plot: warning: {exc}; torque limits not drawn", file=sys.stderr)
            robot = None
    out = Path(args.out) if args.out else Path(args.log).with_suffix(".png")
    written = plot_run(log, out, robot=robot)
    print(written.path)
    return 0
