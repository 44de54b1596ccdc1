"""The measurements behind the best law's defaults and the Panda table of docs/urdf_robots.md.

For each law spec (NAME, NAME+observer, NAME+dob) and optional gain set, on line, circle and helix,
under the reference noise + filter and ±20 % plant masses/inertias: tracking max, D max [mm] and the
relative torque increment Σ_j RMS Δτ_j / τ_max,j, worst over the paths.

    .venv/bin/python benchmarks/best_law_tuning.py                       # D2M2, the default laws
    .venv/bin/python benchmarks/best_law_tuning.py --robot panda --posture 20 \\
        --law hierarchical+observer hierarchical+dob
    .venv/bin/python benchmarks/best_law_tuning.py --robot panda --posture 20 \\
        --law hierarchical+dob --gains kp=6000 kd=35 kp_trocar=6000 kd_trocar=35
    .venv/bin/python benchmarks/best_law_tuning.py --robot panda --posture 20 \\
        --law hierarchical+kdob --gains kp=2000 kd=45 kp_trocar=2000 kd_trocar=45   # Panda's best

The last line printed (``eq15-baseline``) is the baseline of the torque-increment target: eq. (15)
with null-space compensation (``decoupling-compensated``, friction compensated, the paper's gains) under the same
noise, worst over the same paths (``--no-baseline`` skips it).
"""

from __future__ import annotations

import argparse
import warnings

import numpy as np

from trocar.experiment import RunConfig, law_variant
from trocar.report.batch import run_batch
from trocar.robot import load_robot

CONDITIONS = {
    "noisy+filter": {},
    "mass+20%": dict(mass_scale=1.2, inertia_scale=1.2),
    "mass-20%": dict(mass_scale=0.8, inertia_scale=0.8),
}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--robot", default="d2m2")
    ap.add_argument("--law", nargs="+", default=["hierarchical", "hierarchical+observer"])
    ap.add_argument("--paths", nargs="+", default=["line", "circle", "helix"])
    ap.add_argument("--gains", nargs="*", default=[], metavar="NAME=VALUE")
    ap.add_argument(
        "--posture",
        type=float,
        help="joint-limit posture k: q_posture = mid-range, kp_posture = k / range² (7-dof arms)",
    )
    ap.add_argument("--workers", type=int)
    ap.add_argument("--no-baseline", action="store_true", help="skip the eq. (15) baseline runs")
    ap.add_argument(
        "--settle",
        type=float,
        default=0.0,
        help="engage the controller this long before the path [s] "
        "(RunConfig.settle_s; 0: at the path's start, as in the reference scenario)",
    )
    ap.add_argument("--seed", type=int, default=0, help="noise seed (0)")
    args = ap.parse_args(argv)
    warnings.simplefilter("ignore")
    robot = load_robot(args.robot)
    options = {"friction_compensation": True}
    options.update({k: float(v) for k, v in (g.split("=", 1) for g in args.gains)})
    if args.posture is not None:
        span = robot.q_max - robot.q_min
        options["q_posture"] = ((robot.q_min + robot.q_max) / 2).tolist()
        options["kp_posture"] = (args.posture / span**2).tolist()
    runs = [
        (spec, cond, RunConfig(robot=args.robot, path=path, noise="noisy+filter",
                               law_options=options, settle_s=args.settle, seed=args.seed,
                               **law_variant(spec), **kw))
        for spec in args.law
        for cond, kw in CONDITIONS.items()
        for path in args.paths
    ]  # fmt: skip
    baseline = [
        ("eq15-baseline", "noisy+filter",
         RunConfig(robot=args.robot, path=path, noise="noisy+filter", law="decoupling-compensated",
                   law_options={"friction_compensation": True}, settle_s=args.settle,
                   seed=args.seed))
        for path in ([] if args.no_baseline else args.paths)
    ]  # fmt: skip
    rows = run_batch([c for _, _, c in runs + baseline], workers=args.workers, progress=False)
    runs = runs + baseline
    print(
        f"robot {args.robot}, options {options if args.posture is None else args.gains}, "
        f"settle {args.settle:g} s, seed {args.seed}"
    )
    print(
        f"{'law':28s} {'condition':13s} {'tracking max':>13s} {'D max':>8s} {'Σ Δτ/τmax':>10s}  runs"
    )
    table = [(spec, cond) for spec in args.law for cond in CONDITIONS]
    if baseline:
        table.append(("eq15-baseline", "noisy+filter"))
    for spec, cond in table:
        sel = [r for (s, c, _), r in zip(runs, rows, strict=True) if s == spec and c == cond]
        done = [r for r in sel if r.get("metrics")]
        status = "/".join(sorted({r["status"] for r in sel}))
        if not done:
            print(f"{spec:28s} {cond:13s} {'—':>13s} {'—':>8s} {'—':>10s}  {status}")
            continue
        t = max(r["metrics"]["tracking_error_max_m"] for r in done) * 1e3
        d = max(r["metrics"]["trocar_distance_max_m"] for r in done) * 1e3
        inc = max(
            float(np.sum(np.asarray(r["metrics"]["torque_increment_rms"]) / robot.tau_max))
            for r in done
        )
        print(f"{spec:28s} {cond:13s} {t:10.4f} mm {d:8.4f} {inc:10.5f}  {status}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
