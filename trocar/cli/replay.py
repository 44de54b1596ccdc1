"""``trocar replay LOG --html FILE``: a self-contained 3-D replay of a run, for any browser."""

from __future__ import annotations

import argparse


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "replay",
        help="write a self-contained HTML 3-D replay of a run log",
        description="Write one HTML file (three.js inlined, no network needed) that animates the "
        "run: links, instrument, trocar, desired path and real tip trace, with play/pause, a time "
        "slider, speed control and a readout of t, tracking error and D.",
    )
    p.add_argument("log", help="run log (.npz) written by `trocar run` or trocar.sim")
    p.add_argument(
        "--html", metavar="FILE", help="output HTML file (default: the log's name with .html)"
    )
    p.add_argument(
        "--robot",
        metavar="NAME|FILE",
        help="robot to draw (default: the one recorded in the log's metadata)",
    )
    p.add_argument(
        "--fps", type=float, default=50.0, help="frames per second of run time stored (default 50)"
    )
    p.set_defaults(func=_replay)


def _replay(args: argparse.Namespace) -> int:
    from pathlib import Path

    from trocar.report import robot_for_log
    from trocar.report.replay import write_replay_html
    from trocar.sim.log import load_log

    log = load_log(args.log)
    robot = robot_for_log(log, args.robot)
    out = Path(args.html) if args.html else Path(args.log).with_suffix(".html")
    info = write_replay_html(log, robot, out, fps=args.fps)
    print(f"{info.path}: {info.frames} frames, {info.size_bytes / 1e6:.2f} MB")
    return 0
