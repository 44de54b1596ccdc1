"""``trocar serve``: the robot side of teleoperation (real-time loop fed by UDP commands).

The options that mean a ``RunConfig`` field (robot, law and its options, plant step, noise) come
from its declarations (``trocar.cli.options``, the fields declared ``serve``); the plant names the
compiled twin too (``fast-chain``), ``--rate`` is the control period; the others (network, safety,
session, output) are the server's own.
"""

from __future__ import annotations

import argparse
from typing import TYPE_CHECKING

from trocar.cli.options import HelpFormatter, add_run_options, config_from_args

if TYPE_CHECKING:
    from trocar.run_config import RunConfig
    from trocar.teleop.safety import SafetyConfig
    from trocar.teleop.stats import SessionStats

EXIT_CODES = """exit status: 0 the session ended (its duration, or SIGINT / SIGTERM: statistics and log
are written either way), 1 a bad option or the robot failed (the log is still written)."""

_LAW_HELP = (
    "control law (`trocar run --list-laws` lists them); on its own: serve runs no observer, so "
    "no NAME+observer, NAME+dob or recommended"
)
"""The help of --law: the variants on the observer that ``trocar run`` offers are refused here."""
_OWN_FLAGS = ("plant", "control_dt")
"""Served fields with a flag of their own here: --plant (with the compiled twin), --rate."""


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "serve",
        help="run the robot side of teleoperation: 1 kHz control loop on the simulated plant",
        description="Listen for master commands over UDP (docs/teleop_protocol.md, protocol "
        "version 2) and run the control law on the simulated plant in real time. Binds 127.0.0.1 "
        "unless --allow-remote.",
        epilog=EXIT_CODES,
        formatter_class=HelpFormatter,
    )
    _add_network_options(p)
    _add_run_options(p)
    _add_safety_options(p)
    _add_output_options(p)
    p.set_defaults(func=_serve)


def _add_network_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--host", default="127.0.0.1", help="bind address")
    p.add_argument("--port", type=int, default=47000, help="UDP port")
    p.add_argument(
        "--allow-remote", action="store_true", help="allow binding a non-loopback address"
    )
    p.add_argument(
        "--key-file", help="pre-shared key file (else $TROCAR_TELEOP_KEY; there is no default key)"
    )
    p.add_argument("--duration", type=float, default=60.0, help="session length [s]")
    p.add_argument("--max-age-ms", type=float, default=100.0, help="stale-packet threshold [ms]")


def _served_fields() -> list[str]:
    from trocar.experiment import RunConfig
    from trocar.run_schema import declared

    return [
        n for n, p in declared(RunConfig).items() if p.serve and p.flags and n not in _OWN_FLAGS
    ]


def _add_run_options(p: argparse.ArgumentParser) -> None:
    """The run's options: the served RunConfig fields, the plant, the rates."""
    from trocar.experiment import PLANTS
    from trocar.run_config import COMPILED_PLANT, served_config

    fields = _served_fields()
    served = served_config()
    defaults = {n: getattr(served, n) for n in fields}
    add_run_options(p, fields, defaults=defaults, helps={"--law": _LAW_HELP})
    p.add_argument(
        "--law-impl",
        default="auto",
        choices=("auto", "fast", "python"),
        help="the law's implementation, whatever the plant: compiled kernels (trocar.fast, needs "
        "numba), plain Python (trocar.control), or auto (compiled when there is a kernel)",
    )
    p.add_argument(
        "--plant",
        default=COMPILED_PLANT,
        choices=(COMPILED_PLANT, *PLANTS),
        help="simulated plant: compiled RK4 on the published parameters, the same in Python, or "
        "MuJoCo (repaired parameters)",
    )
    p.add_argument("--rate", type=float, default=1000.0, help="control rate [Hz]")
    p.add_argument("--feedback-rate", type=float, default=500.0, help="feedback rate [Hz]")
    p.add_argument(
        "--rate-mode", default="hybrid", choices=("hybrid", "spin", "sleep"), help="rate keeper"
    )
    p.add_argument(
        "--start-at",
        metavar="PATH",
        help="start with the tip at the start of this scenario path (line, circle, helix)",
    )


def _add_safety_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--scale", type=float, default=1.0, help="motion scale master → robot [-]")
    p.add_argument("--v-max", type=float, default=0.25, help="tip speed limit [m/s]")
    p.add_argument("--a-max", type=float, default=3.0, help="tip acceleration limit [m/s²]")
    p.add_argument("--j-max", type=float, help="tip jerk limit [m/s³]")
    p.add_argument(
        "--watchdog-ms",
        type=float,
        default=30.0,
        help="no valid command for this long: hold [ms]; also the silence after which a new "
        "master session may take over",
    )
    p.add_argument(
        "--workspace",
        default="auto",
        metavar="auto|none|sphere:X,Y,Z,R|box:X0,Y0,Z0,X1,Y1,Z1",
        help="where the tip target may go (base frame, metres); auto: the box bounding the "
        "scenario's reference paths, grown by 2 cm (printed at start); none: no limit",
    )
    p.add_argument(
        "--workspace-margin",
        type=float,
        default=0.05,
        help="targets up to this far outside the workspace are clamped, farther ones refused "
        "(hold, fault workspace) [m]",
    )
    p.add_argument(
        "--hold-through-overruns",
        action="store_true",
        help="integrate the held torque over skipped late ticks (as a real robot) instead of "
        "pausing the simulated world",
    )
    p.add_argument(
        "--torque-step",
        type=float,
        default=0.05,
        help="torque slew limit per tick, as a fraction of tau_max",
    )


def _add_output_options(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--log", metavar="FILE.npz", help="write the session log here (also on SIGINT / SIGTERM)"
    )
    p.add_argument(
        "--json", metavar="FILE", help="write the statistics here (strict JSON, null for undefined)"
    )
    p.add_argument(
        "--cpu",
        type=int,
        metavar="N",
        help="pin this process to CPU core N (Linux sched_setaffinity), away from the other side",
    )


def served_config_from_args(args: argparse.Namespace) -> RunConfig:
    """The ``RunConfig`` ``trocar serve`` runs: the served options, the plant (``fast``: its
    compiled twin) and the control period 1/--rate."""
    import math

    from trocar.errors import ConfigurationError
    from trocar.run_config import COMPILED_PLANT

    if not (math.isfinite(args.rate) and args.rate > 0):
        raise ConfigurationError(f"--rate must be > 0 [Hz], got {args.rate:g}")
    compiled = args.plant == COMPILED_PLANT
    return config_from_args(
        args,
        plant="pinocchio" if compiled else args.plant,
        fast=compiled,
        control_dt=1.0 / float(args.rate),
    )


def _serve(args: argparse.Namespace) -> int:
    from trocar.errors import SimulationDiverged
    from trocar.teleop.protocol import load_key
    from trocar.teleop.safety import SafetyConfig
    from trocar.teleop.server import StopEvent, check_port, serve, stop_on_signals

    check_port(args.port)
    if args.cpu is not None:
        from trocar.teleop.rate import pin_to_cpu

        pin_to_cpu(args.cpu)
    key = load_key(key_file=args.key_file)
    config = served_config_from_args(args)
    safety = _safety(SafetyConfig, args)
    with stop_on_signals(StopEvent()) as stop:
        try:
            stats = serve(
                key=key,
                config=config,
                law_impl=args.law_impl,
                host=args.host,
                port=args.port,
                allow_remote=args.allow_remote,
                duration_s=args.duration,
                feedback_hz=args.feedback_rate,
                start_path=args.start_at,
                safety=safety,
                workspace=args.workspace,
                max_age_s=args.max_age_ms * 1e-3,
                rate_mode=args.rate_mode,
                log_path=args.log,
                hold_through_overruns=args.hold_through_overruns,
                torque_step_fraction=args.torque_step or None,
                stop=stop,
            )
        except SimulationDiverged as exc:
            partial = getattr(exc, "stats", None)
            if partial is not None:
                _report(partial, args.json)
            raise
    _report(stats, args.json)
    return 0


def _report(stats: SessionStats, json_path: str | None) -> None:
    import json

    print(stats.summary())
    if json_path:
        with open(json_path, "w") as fh:
            json.dump(stats.as_dict(), fh, indent=2, allow_nan=False)


def _safety(SafetyConfig: type[SafetyConfig], args: argparse.Namespace) -> SafetyConfig:
    """The safety options, each error naming its flag."""
    from trocar.errors import ConfigurationError

    flags = {
        "scale": "--scale",
        "v_max": "--v-max",
        "a_max": "--a-max",
        "j_max": "--j-max",
        "watchdog_s": "--watchdog-ms",
        "workspace_margin": "--workspace-margin",
    }
    try:
        return SafetyConfig(
            scale=args.scale,
            v_max=args.v_max,
            a_max=args.a_max,
            j_max=args.j_max,
            watchdog_s=args.watchdog_ms * 1e-3,
            workspace_margin=args.workspace_margin,
        )
    except ConfigurationError as exc:
        text = str(exc)
        for name, flag in flags.items():
            if f"option {name} " in text or text.startswith(f"{name} "):
                raise ConfigurationError(f"{flag}: {text}") from None
        raise
