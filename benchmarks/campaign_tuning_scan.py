"""What moving the recommended law's gains does: each variant run on a 180-run subset of the
campaign (seeds 0-4 × both plants × placements reference, x+5cm, shallower 4cm × fixed and
breathing trocars × line, circle, helix), max(e, D) [mm]. Recorded in
docs/results/campaign/tuning_scan.txt.

    .venv/bin/python benchmarks/campaign_tuning_scan.py
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from trocar.report.batch import run_batch
from trocar.report.campaign import plan_campaign

VARIANTS = [
    ("recommended", {}, {}),
    ("idx 5", {"observer_tracking_index": 5.0}, {}),
    ("kp 2500 kd 55", {}, {"kp": [2500.0] * 3, "kd": [55.0] * 3}),
    ("kp 3500 kd 65", {}, {"kp": [3500.0] * 3, "kd": [65.0] * 3}),
    ("kptr 4000 kdtr 50", {}, {"kp_trocar": [4000.0] * 2, "kd_trocar": [50.0] * 2}),
]
"""(label, RunConfig fields, law options) changed from ``trocar.experiment.RECOMMENDED``."""


def main() -> int:
    runs = plan_campaign(
        ["recommended"], paths=("line", "circle", "helix"), seeds=5,
        plants=("pinocchio", "mujoco"), placements=("reference", "x+5cm", "shallower 4cm"),
        motions=("fixed", "breathing"),
    )  # fmt: skip
    for label, fields, options in VARIANTS:
        configs = [replace(c, **fields).with_options(**options) for *_, c in runs]
        rows = run_batch(configs, progress=False)
        v = np.array(
            [
                1e3
                * max(r["metrics"]["tracking_error_max_m"], r["metrics"]["trocar_distance_max_m"])
                if r["status"] == "ok"
                else np.inf
                for r in rows
            ]
        )
        print(
            f"{label:34s} n {len(v)} median {np.median(v):.4f} p95 {np.percentile(v, 95):.4f} "
            f"p99 {np.percentile(v, 99):.4f} worst {v.max():.4f} frac<=0.1 {np.mean(v <= 0.1):.3f}",
            flush=True,
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
