"""The choice of the recommended law's observer and gains: each candidate run on a 180-run subset
of the campaign (seeds 0-4 × both plants × placements reference, x+5cm, shallower 4cm × fixed and
breathing trocars × line, circle, helix), max(e, D) [mm], overall and per plant. Recorded in
docs/results/campaign/tuning_scan.txt.

    .venv/bin/python benchmarks/campaign_tuning_scan.py

Every candidate is the hierarchical law with the model observer and its disturbance compensation,
friction compensated, engaged 1 s before the path; each sets the observer's tracking index, the
compensation's cutoff and the task and trocar gains (``gains``), so the file does not depend on
what ``RECOMMENDED`` is today.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from trocar.report.batch import run_batch
from trocar.report.campaign import plan_campaign


def gains(kp: float, kd: float, kp_trocar: float, kd_trocar: float) -> dict:
    return {"kp": [kp] * 3, "kd": [kd] * 3, "kp_trocar": [kp_trocar] * 2,
            "kd_trocar": [kd_trocar] * 2}  # fmt: skip


VARIANTS = [
    ("previous (idx 3, 2 Hz, 3000/60, tr 5000/60)", 3.0, 2.0, gains(3000.0, 60.0, 5000.0, 60.0)),
    ("chosen (idx 1, 3 Hz, 2000/50)", 1.0, 3.0, gains(2000.0, 50.0, 2000.0, 50.0)),
    ("idx 1, 5 Hz, 2000/50", 1.0, 5.0, gains(2000.0, 50.0, 2000.0, 50.0)),
    ("idx 0.5, 5 Hz, 2000/50", 0.5, 5.0, gains(2000.0, 50.0, 2000.0, 50.0)),
    ("idx 1, 5 Hz, 1500/48", 1.0, 5.0, gains(1500.0, 48.0, 1500.0, 48.0)),
    ("idx 1, 2 Hz, 1000/45 (soft)", 1.0, 2.0, gains(1000.0, 45.0, 1000.0, 45.0)),
    ("idx 1, 10 Hz, 1000/45 (soft)", 1.0, 10.0, gains(1000.0, 45.0, 1000.0, 45.0)),
]
"""(label, observer tracking index, compensation cutoff [Hz], law gains)."""


def main() -> int:
    runs = plan_campaign(
        ["recommended"], paths=("line", "circle", "helix"), seeds=5,
        plants=("pinocchio", "mujoco"), placements=("reference", "x+5cm", "shallower 4cm"),
        motions=("fixed", "breathing"),
    )  # fmt: skip
    for label, index, cutoff, options in VARIANTS:
        configs = [
            replace(c, observer_tracking_index=index, observer_cutoff_hz=cutoff).with_options(
                **options
            )
            for *_, c in runs
        ]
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
        plant = np.array([c.plant for c in configs])
        per_plant = " ".join(
            f"{p} p99 {np.percentile(v[plant == p], 99):.4f}" for p in ("pinocchio", "mujoco")
        )
        print(
            f"{label:44s} median {np.median(v):.4f} p95 {np.percentile(v, 95):.4f} "
            f"p99 {np.percentile(v, 99):.4f} worst {v.max():.4f} | {per_plant}",
            flush=True,
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
