"""``trocar symbolic ROBOT --out DIR``: the symbolic models of a robot as code and as a report."""

from __future__ import annotations

import argparse
import sys

CHECK_TOLERANCE = 1e-8
"""Largest error of a generated function against Pinocchio (relative to max(1, |reference|))
that ``--check`` accepts; the generated code reaches ~1e-13."""


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "symbolic",
        help="generate the symbolic models of a robot (dynamics, base parameters, regressor) as "
        "NumPy, numba and C code",
        description="Generate, with sympy, the geometric, kinematic and dynamic models of a robot "
        "(customised Newton-Euler), its base inertial parameters and its identification model "
        "(regressor), as a NumPy module, a numba module and C (header + source), with operation "
        "counts and a Markdown / LaTeX report. Documentation: docs/symbolic.md.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    p.add_argument("robot", help="built-in robot name (d2m2, panda) or robot file (.toml)")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder (created)")
    p.add_argument(
        "--check",
        type=int,
        default=100,
        metavar="N",
        help="check every generated function against Pinocchio at N random states (0: skip)",
    )
    p.add_argument(
        "--compile",
        action="store_true",
        help="also compile the C model (cc -std=c99 -Wall -Wextra -Werror) and check it the same way",
    )
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.set_defaults(func=_symbolic)


def _symbolic(args: argparse.Namespace) -> int:
    import json

    from trocar import load_robot
    from trocar.errors import ConfigurationError
    from trocar.symbolic import generate
    from trocar.symbolic.check import CModel, compare_with_pinocchio, compile_c, load_module

    if args.check < 0:
        raise ConfigurationError(f"--check: must be >= 0, got {args.check}")
    robot = load_robot(args.robot)
    model, files = generate(robot, args.out)
    summary = model.summary()
    checks = {}
    if args.check:
        checks["numpy"] = compare_with_pinocchio(load_module(files["numpy"]), robot, args.check)
    if args.compile:
        lib = compile_c(files["c_source"])
        prefix = files["c_source"].stem.removesuffix("_model")
        cmodel = CModel(lib, prefix, robot.nq, len(model.base.parameters))
        checks["c"] = compare_with_pinocchio(cmodel, robot, max(args.check, 1))
        files["library"] = lib
    summary["checks"] = checks
    summary["files"] = {k: str(v) for k, v in files.items()}
    if args.json:
        print(json.dumps(summary, indent=2))
        bad = any(not max(e.values()) <= CHECK_TOLERANCE for e in checks.values())
        return 1 if bad else 0
    base = summary["base_parameters"]
    print(f"{robot.name}: {robot.nq} joints; models in {summary['seconds']['total']:.1f} s")
    print(
        f"base parameters: {base['count']} of {base['standard']} standard (numerical rank of "
        f"the regressor: {base['numerical_rank']}); names: {' '.join(base['names'])}"
    )
    print(f"{'function':24s} {'mult':>6s} {'add':>6s} {'sin/cos/sign':>12s}")
    for name, ops in summary["operations"].items():
        print(
            f"{name:24s} {ops['multiplications']:6d} {ops['additions']:6d} {ops['functions']:12d}"
        )
    failed = False
    for kind, errors in checks.items():
        name = max(errors, key=lambda k: errors[k])
        states = args.check if kind == "numpy" else max(args.check, 1)
        print(
            f"check against Pinocchio ({kind}, {states} states): worst error {errors[name]:.1e} "
            f"({name})"
        )
        failed |= not errors[name] <= CHECK_TOLERANCE
    for kind, path in files.items():
        print(f"  {kind:10s} {path}")
    if failed:
        print(
            f"trocar symbolic: error: a generated function differs from Pinocchio by more than "
            f"{CHECK_TOLERANCE:g} (relative); the files are written, do not use them",
            file=sys.stderr,
        )
        return 1
    return 0
