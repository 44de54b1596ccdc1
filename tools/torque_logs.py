"""Record the torque logs of the compiled loop's laws and variants, and compare two records bit
for bit: what a change of the kernels that claims "the same operations in the same order" must
not move.

    .venv/bin/python tools/torque_logs.py record OLD.npz     # on the code before the change
    .venv/bin/python tools/torque_logs.py record NEW.npz     # after it
    .venv/bin/python tools/torque_logs.py compare OLD.npz NEW.npz

Records the helix under noise + filter (seed 3) for eq. (15), the hierarchical and the augmented
laws, hierarchical+observer, hierarchical+dob+zoh and decoupling-compensated+zoh, on the Pinocchio
twin and on MuJoCo, with the compiled loop (12 runs, about a minute). ``compare`` prints, per run,
whether the two torque logs are equal bit for bit (their bytes) and else the largest relative
difference; exit status 1 when any differs.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

VARIANTS = {
    "eq15": dict(law="decoupling-compensated"),
    "hierarchical": dict(law="hierarchical"),
    "augmented": dict(law="augmented"),
    "hierarchical+observer": dict(law="hierarchical", observer="auto"),
    "hierarchical+dob+zoh": dict(
        law="hierarchical", observer="auto", observer_compensation=True, zoh_compensation=True
    ),
    "decoupling-compensated+zoh": dict(law="decoupling-compensated", zoh_compensation=True),
}
PLANTS = ("pinocchio", "mujoco")


def record(out: str) -> None:
    from trocar.experiment import RunConfig, run_experiment

    logs = {}
    for plant in PLANTS:
        for name, options in VARIANTS.items():
            config = RunConfig(
                path="helix", noise="noisy+filter", seed=3, fast=True, plant=plant, **options
            )
            logs[f"{plant}/{name}"] = run_experiment(config).log.tau
    np.savez(out, **logs)
    print(f"{len(logs)} torque logs in {out}")


def compare(old: str, new: str) -> int:
    a, b = np.load(old), np.load(new)
    bad = 0
    keys = sorted(set(a.files) | set(b.files))
    for key in keys:
        if key not in a.files or key not in b.files:
            print(f"{key}: only in {'new' if key in b.files else 'old'}")
            bad += 1
            continue
        x, y = a[key], b[key]
        if x.dtype == y.dtype and x.shape == y.shape and x.tobytes() == y.tobytes():
            print(f"{key}: identical {x.shape}")  # every bit: −0.0 is not 0.0, a NaN is itself
            continue
        bad += 1
        if x.shape != y.shape:
            print(f"{key}: shapes {x.shape} and {y.shape}")
        else:
            rel = np.max(np.abs(x - y) / np.maximum(np.abs(x), 1e-12))
            print(f"{key}: differs, largest relative difference {rel:.3e}")
    print(f"{len(keys)} runs, {bad} differ")
    return 1 if bad else 0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    sub = ap.add_subparsers(dest="command", required=True)
    sub.add_parser("record").add_argument("out")
    c = sub.add_parser("compare")
    c.add_argument("old")
    c.add_argument("new")
    args = ap.parse_args()
    if args.command == "record":
        record(args.out)
        return 0
    return compare(args.old, args.new)


if __name__ == "__main__":
    sys.exit(main())
