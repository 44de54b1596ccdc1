"""``trocar identify``: identify a robot's dynamic model on a simulated plant, write a robot file."""

from __future__ import annotations

import argparse


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "identify",
        help="identify the base parameters, friction and a physically consistent model of a "
        "(simulated) robot; write a robot file for --controller-robot",
        description="Optimise a Fourier excitation for the base parameters, run it on the plant "
        "robot (it stands for the real one: only its measured joint positions and the commanded "
        "torques are used), estimate the base parameters by weighted least squares, fit a "
        "physically consistent model, check it on a second excitation, and write it as a robot "
        "file. The instrument moves freely (identification before insertion). "
        "docs/identification.md.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    p.add_argument("--robot", default="d2m2", metavar="PLANT",
                   help="the plant robot (built-in name or robot file): the truth")  # fmt: skip
    p.add_argument(
        "--nominal",
        default=None,
        metavar="ROBOT",
        help="the model known beforehand (geometry, limits, prior); default: the plant's file",
    )
    p.add_argument(
        "--perturb",
        type=int,
        default=None,
        metavar="SEED",
        help="draw a per-link model error on the plant (masses, first moments, inertias ±20 %%, "
        "friction ±50 %%) from SEED, so that the nominal model is wrong",
    )
    p.add_argument("--plant", default="pinocchio", choices=("pinocchio", "mujoco"))
    p.add_argument("--noise", action="store_true", help="the reference encoders (else exact)")
    p.add_argument("--seed", type=int, default=0, help="excitation and noise seed")
    p.add_argument("--period", type=float, default=10.0, help="excitation period [s]")
    p.add_argument("--periods", type=int, default=1, help="periods recorded")
    p.add_argument("--harmonics", type=int, default=5, help="Fourier harmonics per joint")
    p.add_argument("--out", required=True, metavar="FILE", help="identified robot file (.toml)")
    p.add_argument("--report", metavar="FILE", help="also write the JSON report here")
    p.add_argument("--json", action="store_true", help="print the JSON report")
    p.set_defaults(func=_identify)


def _identify(args: argparse.Namespace) -> int:
    import json
    from pathlib import Path

    from trocar import load_robot
    from trocar.errors import ConfigurationError
    from trocar.identification.identify import identify, perturbed_description
    from trocar.robot.inertia import check_description
    from trocar.validate import json_safe

    if args.period <= 0 or args.periods < 1 or args.harmonics < 2:
        raise ConfigurationError("--period must be > 0 s, --periods >= 1, --harmonics >= 2")
    nominal = load_robot(args.nominal or args.robot)
    plant = load_robot(args.robot)
    if args.perturb is not None:
        plant = load_robot(perturbed_description(plant, args.perturb))
    result = identify(
        nominal, plant, plant=args.plant, noise=args.noise, seed=args.seed,
        period_s=args.period, periods=args.periods, harmonics=args.harmonics,
    )  # fmt: skip
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(result.robot_text)
    identified = load_robot(out)  # the file loads, and:
    consistent = all(c.consistent for c in check_description(identified.description))
    summary = json_safe(result.summary())
    summary["file"] = str(out)
    summary["file_physically_consistent"] = consistent
    if args.report:
        Path(args.report).write_text(json.dumps(summary, indent=2) + "\n")
    if args.json:
        print(json.dumps(summary, indent=2))
        return 0
    val = summary["validation"]
    print(
        f"identified {plant.name} ({args.plant} plant, {'noisy' if args.noise else 'exact'} "
        f"encoders, {args.periods * args.period:g} s): condition number "
        f"{summary['condition_number']:.1f}"
    )
    print(f"{'base parameter':14s} {'identified':>12s} {'truth':>12s} {'rel. std':>9s}")
    for p in summary["base_parameters"]:
        rs = "—" if p["relative_std"] is None else f"{100 * p['relative_std']:.2f} %"
        print(f"{p['name']:14s} {p['consistent']:12.5g} {p['truth']:12.5g} {rs:>9s}")
    worst = summary["worst_relative_error_well_identified"]
    print(
        f"well identified (rel. std < 1 %): {summary['well_identified']} of "
        f"{len(summary['base_parameters'])}, worst error against the truth "
        + ("—" if worst is None else f"{100 * worst:.2f} %")
    )
    for label in ("consistent", "wls", "nominal"):
        v = val[label]
        print(
            f"validation torque RMS error, {label:10s}: {100 * v['total']:.2f} % of the RMS "
            f"torque (worst joint {100 * v['worst_joint']:.2f} %)"
        )
    print(f"physically consistent: {consistent}; robot file: {out}")
    return 0
