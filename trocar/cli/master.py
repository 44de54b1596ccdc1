"""``trocar master``: a simulated master streaming a path or a recorded master log over UDP."""

from __future__ import annotations

import argparse


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "master",
        help="stream a path (line, circle, helix, CSV) or a recorded master log to `trocar serve`",
        description="A simulated master: connects (protocol version 2 handshake), then streams "
        "the tip path at --rate to the robot over UDP, with optional delay, jitter, loss, "
        "duplication and reordering (seeded). Reconnects by itself when the robot's feedback stops.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    p.add_argument(
        "source",
        help="line | circle | helix | FILE.csv (waypoints) | FILE.npz (recorded master log)",
    )
    p.add_argument("--host", default="127.0.0.1", help="robot address")
    p.add_argument("--port", type=int, default=47000, help="robot UDP port")
    p.add_argument("--key-file", help="pre-shared key file (else $TROCAR_TELEOP_KEY)")
    p.add_argument("--robot", default="d2m2", help="robot whose scenario defines the paths")
    p.add_argument("--rate", type=float, default=1000.0, help="command rate [Hz]")
    p.add_argument("--duration", type=float, help="stream this long [s] (default: the source's)")
    p.add_argument("--delay-ms", type=float, default=0.0, help="fixed one-way delay [ms]")
    p.add_argument("--jitter-ms", type=float, default=0.0, help="uniform extra delay [0, J] ms")
    p.add_argument("--loss", type=float, default=0.0, help="packet loss probability")
    p.add_argument("--duplicate", type=float, default=0.0, help="duplication probability")
    p.add_argument("--reorder", type=float, default=0.0, help="reordering probability")
    p.add_argument("--reorder-ms", type=float, default=3.0, help="hold of a reordered packet [ms]")
    p.add_argument("--seed", type=int, default=0, help="seed of the fault injector")
    p.add_argument(
        "--silence",
        nargs=2,
        type=float,
        metavar=("START_S", "LENGTH_S"),
        help="send nothing in this window, then re-enable",
    )
    p.add_argument(
        "--no-auto-reenable",
        action="store_true",
        help="do not re-enable when the robot reports a watchdog hold",
    )
    p.add_argument(
        "--rate-mode", default="hybrid", choices=("hybrid", "spin", "sleep"), help="rate keeper"
    )
    p.add_argument("--wait", type=float, default=10.0, help="wait this long for the robot [s]")
    p.add_argument(
        "--repeat", action="store_true", help="play the path forward and back until --duration"
    )
    p.add_argument("--record", metavar="FILE.npz", help="record what was sent (a master log)")
    p.add_argument("--json", metavar="FILE", help="write the statistics as JSON here")
    p.add_argument("-v", "--verbose", action="store_true", help="print the feedback once a second")
    p.add_argument(
        "--cpu",
        type=int,
        metavar="N",
        help="pin this process to CPU core N (Linux sched_setaffinity), away from the other side",
    )
    p.set_defaults(func=_master)


def _master(args: argparse.Namespace) -> int:
    if args.cpu is not None:
        from trocar.teleop.rate import pin_to_cpu

        pin_to_cpu(args.cpu)
    import dataclasses
    import json

    from trocar.teleop.faults import FaultConfig
    from trocar.teleop.master import RecordedMaster, stream_master
    from trocar.teleop.protocol import load_key
    from trocar.teleop.server import check_port

    check_port(args.port)
    key = load_key(key_file=args.key_file)
    source: object  # sample(t) -> position (and velocity): a recording, a path, a ping-pong
    if args.source.lower().endswith(".npz"):
        source = RecordedMaster(args.source)
    else:
        from trocar.robot import load_robot
        from trocar.scenario import reference_scenario

        source = reference_scenario(load_robot(args.robot)).path(args.source)
    if args.repeat:
        from trocar.errors import ConfigurationError
        from trocar.teleop.master import PingPong

        if args.duration is None:
            raise ConfigurationError("--repeat needs --duration")
        source = PingPong(source)
    faults = FaultConfig(
        delay_s=args.delay_ms * 1e-3,
        jitter_s=args.jitter_ms * 1e-3,
        loss=args.loss,
        duplicate=args.duplicate,
        reorder=args.reorder,
        reorder_delay_s=args.reorder_ms * 1e-3,
        seed=args.seed,
    )
    stats = stream_master(
        source,
        key=key,
        host=args.host,
        port=args.port,
        rate_hz=args.rate,
        duration_s=args.duration,
        faults=faults,
        silence=tuple(args.silence) if args.silence else None,
        auto_reenable=not args.no_auto_reenable,
        wait_for_robot_s=args.wait,
        rate_mode=args.rate_mode,
        record=args.record,
        verbose=args.verbose,
    )
    print(stats.summary())
    if args.json:
        from trocar.teleop.stats import json_safe

        d = dataclasses.asdict(stats)
        d["rate"] = stats.rate._asdict()
        with open(args.json, "w") as fh:
            json.dump(json_safe(d), fh, indent=2, allow_nan=False)
    return 0
