"""``trocar robot show|export``."""

from __future__ import annotations

import argparse


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("robot", help="inspect and export robot models")
    rsub = p.add_subparsers(dest="robot_command", metavar="ACTION", required=True)
    show = rsub.add_parser("show", help="print the DH table, parameters and consistency report")
    show.add_argument("robot", help="built-in name (d2m2) or path to a robot file (.toml)")
    show.add_argument(
        "--samples", type=int, default=200, help="configurations for the A(q) change (default 200)"
    )
    show.set_defaults(func=_show)
    exp = rsub.add_parser("export", help="write the robot as MJCF (MuJoCo) and/or URDF")
    exp.add_argument("robot", help="built-in name or path to a robot file")
    exp.add_argument(
        "--mjcf",
        metavar="FILE",
        help="MJCF output (repaired parameters when the published ones are inconsistent)",
    )
    exp.add_argument(
        "--urdf",
        metavar="FILE",
        help="URDF output (repaired parameters when the published ones are inconsistent)",
    )
    exp.set_defaults(func=_export)


def _show(args: argparse.Namespace) -> int:
    from trocar.robot.report import robot_report

    print(robot_report(args.robot, samples=args.samples))
    return 0


def _export(args: argparse.Namespace) -> int:
    from trocar.robot.export import export_robot

    if not args.mjcf and not args.urdf:
        from trocar.errors import ConfigurationError

        raise ConfigurationError("robot export: give --mjcf FILE and/or --urdf FILE")
    for line in export_robot(args.robot, mjcf=args.mjcf, urdf=args.urdf):
        print(line)
    return 0
