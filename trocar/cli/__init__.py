"""The ``trocar`` command line. Argument parsing only: each subcommand calls one library function.

Each subcommand lives in ``trocar/cli/<name>.py`` and defines ``register(subparsers)``; heavy
imports happen inside the command's function so that ``trocar --help`` stays instant.
"""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import sys

from trocar.errors import TrocarError

COMMANDS = (
    "robot",
    "run",
    "reproduce",
    "compare",
    "plot",
    "replay",
    "bench",
    "serve",
    "master",
    "sweep",
    "symbolic",
    "identify",
)


def build_parser() -> argparse.ArgumentParser:
    from trocar import __version__

    parser = argparse.ArgumentParser(
        prog="trocar",
        description="Operational-space control of a robot holding an instrument through a trocar.",
    )
    parser.add_argument("--version", action="version", version=f"trocar {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMANDS:
        modname = f"trocar.cli.{name}"
        if importlib.util.find_spec(modname) is None:
            continue
        importlib.import_module(modname).register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point; returns the exit status (0 success, 1 a trocar error, 2 bad usage)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except TrocarError as exc:
        print(f"trocar {args.command}: error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"trocar {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
