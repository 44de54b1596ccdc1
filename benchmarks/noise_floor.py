"""Where the recommended law's error under noise comes from, on D2M2 (the figures of the
robustness campaign's README and of docs/identification.md that are not distributions).

1. Ideal encoders against the reference ones, and each joint's encoder noise alone (the others
   at 1e-9 of theirs; quantization stays): tracking RMS [µm], over seeds 100–102 × line, helix,
   Pinocchio plant, reference placement (6 runs a row: a decomposition, not an acceptance figure).
2. The observer's prediction: midpoint (the default) against Euler, max(e, D) median and worst over
   seeds 100–102 × 3 paths on each plant.
3. A consistent identified model of an inconsistent plant: each plant identified once (10 s of
   noisy excitation, seed 7), ideal encoders, the helix at the shallower placement: tracking max
   under recommended and recommended-identified.

    .venv/bin/python benchmarks/noise_floor.py          # about 3 min on 2 idle cores
"""

from __future__ import annotations

import tempfile
import warnings
from dataclasses import replace
from pathlib import Path

import numpy as np

import trocar.experiment as experiment
from trocar.control.observer import ModelObserver
from trocar.experiment import RunConfig, law_variant, run_experiment
from trocar.report.campaign import plan_campaign
from trocar.sim.sensors import PRISMATIC_SIGMA, REVOLUTE_SIGMA, Sensor

CACHE: dict = {}


def _run(config: RunConfig):
    return run_experiment(config, robots=CACHE, prefer_compiled=True).metrics


def noise_decomposition() -> None:
    build_sensor = experiment.build_sensor

    def rows(scale: np.ndarray | None) -> float:
        def sensor(config, robot):
            prismatic = np.array([j.is_prismatic for j in robot.description.joints])
            sigma = np.where(prismatic, PRISMATIC_SIGMA, REVOLUTE_SIGMA) * scale
            return Sensor(robot, seed=config.seed, filter_cutoff_hz=config.filter_cutoff_hz,
                          sigma=sigma)  # fmt: skip

        experiment.build_sensor = build_sensor if scale is None else sensor
        try:
            rms = [
                _run(
                    RunConfig(**law_variant("recommended"), noise="noisy+filter", path=p, seed=s)
                ).tracking_error_rms_m  # fmt: skip
                for s in (100, 101, 102)
                for p in ("line", "helix")
            ]
        finally:
            experiment.build_sensor = build_sensor
        return 1e6 * float(np.mean(rms))

    ideal = [
        _run(RunConfig(**law_variant("recommended"), path=p)).tracking_error_max_m
        for p in ("line", "helix")
    ]
    print(f"ideal encoders: tracking max {1e6 * max(ideal):.1f} µm")
    print(f"reference encoders: tracking RMS {rows(None):.1f} µm")
    print(f"quantization only: tracking RMS {rows(np.full(5, 1e-9)):.1f} µm")
    for j in range(5):
        scale = np.full(5, 1e-9)
        scale[j] = 1.0
        print(f"joint {j + 1}'s noise alone (+ quantization): tracking RMS {rows(scale):.1f} µm")


def prediction() -> None:
    defaults = ModelObserver.__init__.__defaults__
    assert defaults is not None
    for kind in ("midpoint", "euler"):
        ModelObserver.__init__.__defaults__ = tuple(
            kind if d == "midpoint" else d for d in defaults
        )
        try:
            for plant in ("pinocchio", "mujoco"):
                v = [
                    max(m.tracking_error_max_m, m.trocar_distance_max_m)
                    for s in (100, 101, 102)
                    for p in ("line", "circle", "helix")
                    for m in [
                        _run(
                            RunConfig(
                                **law_variant("recommended"),
                                noise="noisy+filter",
                                path=p,
                                seed=s,
                                plant=plant,
                            )
                        )
                    ]  # fmt: skip
                ]
                print(f"prediction {kind:8s} {plant:9s}: max(e, D) median "
                      f"{1e3 * np.median(v):.4f} mm, worst {1e3 * max(v):.4f} mm")  # fmt: skip
        finally:
            ModelObserver.__init__.__defaults__ = defaults


def identified_inconsistent_plant() -> None:
    import trocar
    from trocar.identification.excitation import optimise_excitation
    from trocar.identification.identify import identify
    from trocar.symbolic.cache import compiled_model

    nominal = trocar.load_robot("d2m2")
    module, _ = compiled_model(nominal)
    excitation, _ = optimise_excitation(nominal, module, seed=0)
    with tempfile.TemporaryDirectory() as tmp:
        files = {}
        for plant in ("pinocchio", "mujoco"):
            result = identify(nominal, nominal, plant=plant, noise=True, seed=7,
                              excitation=excitation)  # fmt: skip
            files[plant] = Path(tmp) / f"d2m2_{plant}.toml"
            files[plant].write_text(result.robot_text)
        for spec in ("recommended", "recommended-identified"):
            runs = plan_campaign([spec], paths=("helix",), seeds=1, placements=("shallower 4cm",),
                                 motions=("fixed",))  # fmt: skip
            for *_, c in runs:
                m = _run(replace(c, noise="ideal", controller_robot=str(files[c.plant])))
                print(f"identified model, ideal encoders, helix, shallower 4cm, {spec}, {c.plant}: "
                      f"tracking max {1e3 * m.tracking_error_max_m:.3f} mm")  # fmt: skip


def main() -> int:
    warnings.simplefilter("ignore")
    noise_decomposition()
    prediction()
    identified_inconsistent_plant()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
