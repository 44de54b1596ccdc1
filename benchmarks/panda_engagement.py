"""Where a run's largest tip error happens: the engagement transient against the rest of the path.

For each law spec × gain set × path × condition (the reference noise + filter in every condition; the
mismatch conditions scale the plant's masses and inertias), prints the tracking-error max, when it
happens, the max after ``--after`` seconds, the RMS, and D max — the figures of
``docs/urdf_robots.md`` ("what limits the Panda"). A joint-limit posture ``kp_posture = k /
range²`` (``--posture``) as in ``best_law_tuning.py``.

    .venv/bin/python benchmarks/panda_engagement.py --law hierarchical+dob --paths circle
    .venv/bin/python benchmarks/panda_engagement.py --law hierarchical+observer --paths helix \\
        --conditions noisy+filter --seeds 0 1 --kp 1500 3000
"""

from __future__ import annotations

import argparse
import itertools
import warnings
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from trocar.experiment import RunConfig, law_variant, run_experiment
from trocar.robot import load_robot

CONDITIONS = {
    "noisy+filter": {},
    "mass+20%": dict(mass_scale=1.2, inertia_scale=1.2),
    "mass-20%": dict(mass_scale=0.8, inertia_scale=0.8),
}


def _one(job):
    robot_name, spec, path, cond, seed, kp, kd, posture, plant_dt, after, cutoff = job
    warnings.simplefilter("ignore")
    robot = load_robot(robot_name)
    span = robot.q_max - robot.q_min
    options = {"friction_compensation": True, "kp": kp, "kd": kd, "kp_trocar": kp, "kd_trocar": kd}
    if posture is not None:
        options["q_posture"] = ((robot.q_min + robot.q_max) / 2).tolist()
        options["kp_posture"] = (posture / span**2).tolist()
    extra = {} if cutoff is None else {"observer_cutoff_hz": cutoff}
    config = RunConfig(robot=robot_name, path=path, noise="noisy+filter", seed=seed,
                       plant_dt=plant_dt, law_options=options, **law_variant(spec),
                       **CONDITIONS[cond], **extra)  # fmt: skip
    r = run_experiment(config)
    t, e, D = np.asarray(r.log.t), np.asarray(r.log.e), np.asarray(r.log.D)
    i = int(np.nanargmax(e))
    late = t >= after
    return (job, e[i], t[i], float(np.nanmax(e[late])), float(np.sqrt(np.nanmean(e**2))),
            float(np.nanmax(D)), "diverged" if r.diverged else "ok")  # fmt: skip


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--robot", default="panda")
    ap.add_argument("--law", nargs="+", default=["hierarchical+dob"])
    ap.add_argument("--paths", nargs="+", default=["line", "circle", "helix"])
    ap.add_argument("--conditions", nargs="+", default=list(CONDITIONS), choices=list(CONDITIONS))
    ap.add_argument("--seeds", nargs="+", type=int, default=[0])
    ap.add_argument("--kp", nargs="+", type=float, default=[3000.0], help="tip and trocar K_p")
    ap.add_argument("--kd", nargs="+", type=float, default=[25.0], help="tip and trocar K_d")
    ap.add_argument("--posture", type=float, default=20.0, help="joint-limit posture k (20)")
    ap.add_argument("--plant-dt", type=float, default=1e-3, help="plant RK4 step [s] (1e-3)")
    ap.add_argument("--after", type=float, default=0.3, help="'max after' from this time [s]")
    ap.add_argument("--cutoff", type=float, help="+dob: low-pass of the compensation [Hz] (2)")
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args(argv)
    jobs = [
        (
            args.robot,
            spec,
            path,
            cond,
            seed,
            kp,
            kd,
            args.posture,
            args.plant_dt,
            args.after,
            args.cutoff,
        )  # fmt: skip
        for spec, kp, kd, path, cond, seed in itertools.product(
            args.law, args.kp, args.kd, args.paths, args.conditions, args.seeds
        )
    ]
    print(
        f"{'law':22s} {'K_p':>6s} {'K_d':>4s} {'path':6s} {'condition':12s} {'seed':>4s} "
        f"{'e max mm':>9s} {'at s':>6s} {f'max t≥{args.after:g}':>9s} {'RMS mm':>7s} "
        f"{'D max mm':>8s}"
    )
    with ProcessPoolExecutor(args.workers) as ex:
        for job, e, te, e_late, rms, d, status in ex.map(_one, jobs):
            _, spec, path, cond, seed, kp, kd = job[:7]
            print(
                f"{spec:22s} {kp:6.0f} {kd:4.0f} {path:6s} {cond:12s} {seed:4d} {e * 1e3:9.4f} "
                f"{te:6.3f} {e_late * 1e3:9.4f} {rms * 1e3:7.4f} {d * 1e3:8.4f}  {status}",
                flush=True,
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
