"""How soft a loop an identified model affords: the choice of ``RECOMMENDED_IDENTIFIED``'s gains.

Each plant of the noise group (the Pinocchio twin with D2M2's published parameters, MuJoCo with
their consistent repair) is identified once (10 s of noisy excitation, seed 7); then the noise
subset of the tuning scan (seeds 0–4 × both plants × placements reference, x+5cm, shallower 4cm ×
fixed/breathing × line, circle, helix: 180 runs) with the controller on its plant's identified
model, for three gain sets; max(e, D) [mm]. Recorded in
docs/results/campaign/identified_gains_scan.txt.

    .venv/bin/python benchmarks/identified_gains_scan.py
"""

from __future__ import annotations

import tempfile
import warnings
from dataclasses import replace
from pathlib import Path

import numpy as np

import trocar
from trocar.identification.excitation import optimise_excitation
from trocar.identification.identify import identify
from trocar.report.batch import run_batch
from trocar.report.campaign import plan_campaign
from trocar.symbolic.cache import compiled_model


def gains(kp: float, kd: float, kp_trocar: float, kd_trocar: float) -> dict:
    return {"kp": [kp] * 3, "kd": [kd] * 3, "kp_trocar": [kp_trocar] * 2,
            "kd_trocar": [kd_trocar] * 2}  # fmt: skip


VARIANTS = [
    ("recommended", gains(3000.0, 60.0, 5000.0, 60.0)),
    ("kp1000/45 tr1000/45", gains(1000.0, 45.0, 1000.0, 45.0)),
    ("kp500/32 tr1000/45", gains(500.0, 32.0, 1000.0, 45.0)),
]
"""Gain sets on ``recommended-identified``'s observer (tracking index 3, 2 Hz compensation);
"recommended" is ``RECOMMENDED`` as it was when this scan was run (kp 3000 / kd 60, trocar
kp 5000 / kd 60, with that same observer)."""


def main() -> int:
    warnings.simplefilter("ignore")
    nominal = trocar.load_robot("d2m2")
    module, _ = compiled_model(nominal)
    excitation, _ = optimise_excitation(nominal, module, seed=0)
    runs = plan_campaign(
        ["recommended-identified"], paths=("line", "circle", "helix"), seeds=5,
        plants=("pinocchio", "mujoco"),
        placements=("reference", "x+5cm", "shallower 4cm"), motions=("fixed", "breathing"),
    )  # fmt: skip
    with tempfile.TemporaryDirectory() as tmp:
        files = {}
        for plant in ("pinocchio", "mujoco"):
            result = identify(nominal, nominal, plant=plant, noise=True, seed=7,
                              excitation=excitation)  # fmt: skip
            files[plant] = str(Path(tmp) / f"d2m2_{plant}.toml")
            Path(files[plant]).write_text(result.robot_text)
        for label, options in VARIANTS:
            configs = [
                replace(c.with_options(**options), controller_robot=files[c.plant])
                for *_, c in runs
            ]
            rows = run_batch(configs, progress=False)
            v = np.array([
                1e3 * max(r["metrics"]["tracking_error_max_m"], r["metrics"]["trocar_distance_max_m"])
                if r["status"] == "ok" else np.inf
                for r in rows
            ])  # fmt: skip
            plant = np.array([c.plant for c in configs])
            print(
                f"{label:24s} n{len(v)} med {np.median(v):.4f} p95 {np.percentile(v, 95):.4f} "
                f"p99 {np.percentile(v, 99):.4f} worst {v.max():.4f} | mj worst "
                f"{v[plant == 'mujoco'].max():.4f} pin worst {v[plant == 'pinocchio'].max():.4f}",
                flush=True,
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
