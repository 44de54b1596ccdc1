"""One simulated experiment from a flat, serialisable configuration.

``RunConfig`` (declared in ``trocar.run_config``, re-exported here) names everything a run depends
on (robot, path, law and gains, plant, noise, model mismatch, trocar motion, seed);
``run_experiment`` builds the objects and calls ``trocar.sim.simulate``. ``trocar run``, ``trocar reproduce``, ``trocar compare`` and sweeps all go
through it, so a row of any table can be re-run from its configuration alone.
"""

from __future__ import annotations

import warnings
from dataclasses import replace
from pathlib import Path as FilePath
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from trocar.errors import ConfigurationError
from trocar.run_config import (  # noqa: F401 — re-exported: trocar.experiment is their public path
    DEFAULT_FILTER_HZ,
    DEFAULT_OBSERVER_CUTOFF_HZ,
    NOISE_CONDITIONS,
    PLANTS,
    TROCAR_MOTIONS,
    RunConfig,
)

if TYPE_CHECKING:
    from trocar.control.law import ControlLaw
    from trocar.paths import Path
    from trocar.robot.protocol import Robot
    from trocar.robot.robot import Robot as LoadedRobot
    from trocar.scenario import Scenario
    from trocar.sim.loop import SimResult
    from trocar.sim.plant import Plant
    from trocar.sim.sensors import JointSensor
    from trocar.trocar_motion import TrocarMotion

RECOMMENDED: dict[str, Any] = {
    "law": "hierarchical",
    "config": {
        "observer": "auto",
        "observer_compensation": True,
        "observer_tracking_index": 1.0,
        "observer_cutoff_hz": 3.0,
        "settle_s": 1.0,
    },
    "options": {
        "friction_compensation": True,
        "kp": [2000.0, 2000.0, 2000.0],
        "kd": [50.0, 50.0, 50.0],
        "kp_trocar": [2000.0, 2000.0],
        "kd_trocar": [50.0, 50.0],
    },
}
"""What ``--law recommended`` runs (``law_variant``): the hierarchical law with the model-based
observer and its disturbance compensation (``+dob``), an observer of tracking index 1 (instead of
0.1) whose disturbance estimate is compensated through a 3 Hz low-pass (instead of 2 Hz), task and
trocar gains kp 2000, kd 50 (ζ ≈ 0.56), engaged 1 s before the path (the hold lets the observer
settle on the model error). The trade it makes: a softer loop lets in less encoder noise, the
nominal model's error (MuJoCo runs the consistent repair of the published parameters) needs a
faster compensation, and a faster one lets noise in again; ``benchmarks/campaign_tuning_scan.py``
(docs/results/campaign/tuning_scan.txt) measures the neighbours on seeds 0–4; of its two best, the
better on seeds 100–119 was kept (the other: kp 1500 at 5 Hz; compared in a one-off campaign, so
those seeds took part in this last choice). Measured on seeds
100–119 (docs/results/campaign/recommended/), max(e, D): noise, both plants × 7 trocar placements ×
fixed/breathing × 3 paths (1680 runs): median 0.085 mm, p99 0.112 mm, worst 0.128 mm (the previous
choice — tracking index 3, 2 Hz, kp 3000 / kd 60, trocar kp 5000 / kd 60 —: p99 0.120, worst 0.130;
the defaults' best, ``hierarchical+dob``: p99 0.164, worst 0.226); ±20 % per-link model errors on
the nominal model (60 runs): worst 0.201 mm (previous 0.166; defaults 1.19 mm); on the identified
model: worst 0.105 mm (previous 0.118)."""


RECOMMENDED_IDENTIFIED: dict[str, Any] = {
    "law": "hierarchical",
    "config": {
        "observer": "auto",
        "observer_compensation": True,
        "observer_tracking_index": 3.0,
        "observer_cutoff_hz": DEFAULT_OBSERVER_CUTOFF_HZ,
        "settle_s": 1.0,
    },
    "options": {
        "friction_compensation": True,
        "kp": [1000.0, 1000.0, 1000.0],
        "kd": [45.0, 45.0, 45.0],
        "kp_trocar": [1000.0, 1000.0],
        "kd_trocar": [45.0, 45.0],
    },
}
"""What ``--law recommended-identified`` runs: the hierarchical law with its observer (tracking
index 3) and disturbance compensation (2 Hz) and soft task gains (kp 1000, kd 45: ζ ≈ 0.71;
trocar kp 1000, kd 45), for a controller on an *accurate* model: identified (``trocar identify``,
``--controller-robot FILE``) or exact (a simulated plant of the controller's own file). With the
model error gone, the loop's bandwidth mostly lets encoder noise in, so a softer one is better:
under the reference encoder noise (seeds 100–119, 7 trocar placements, fixed and breathing, 3
paths; docs/results/campaign/identified_plants/) on the model identified from 10 s of noisy
excitation of the MuJoCo plant max(e, D) p99 0.090 mm, worst 0.095 mm (840 runs), on the twin's own
parameters p99 0.090, worst 0.094 mm (840); the Panda on its own model (both plants, reference
placement, 240 runs) p99 0.089, worst 0.091 mm (docs/results/campaign/panda_identified/); on the models identified from 20 random ±20 % per-link
plants (draws 100–119, 3 paths, 60 runs) median 0.069 mm, p99 = worst 0.087 mm (``RECOMMENDED``
there: worst 0.105 mm). On a wrong model it is the wrong choice — the model error needs
``RECOMMENDED``'s stiffer loop: the nominal D2M2 model on MuJoCo p99 0.172 mm (840 runs,
identified_plants/), ±20 % errors worst 0.388 mm (docs/results/campaign/recommended_identified/);
nor does the twin's
*identified* model reach it (p99 0.126 mm: the published parameters it simulates have no
physically consistent realisation, and the identification returns a consistent model). Chosen
on seeds 0–4: on a 180-run noise subset with the controller on each plant's identified model,
kp 1000 / kd 45 gave p99 0.112 mm against 0.116 (the previous ``RECOMMENDED``: kp 3000 / kd 60,
trocar kp 5000 / kd 60) and 0.189 (kp 500: its tail where the published parameters, which are not
physically consistent, differ most from the consistent identified model;
``benchmarks/identified_gains_scan.py``, docs/results/campaign/identified_gains_scan.txt)."""


def law_variant(spec: str) -> dict[str, Any]:
    """RunConfig fields for a law spec: ``"hierarchical"``, ``"hierarchical+observer"`` (the law
    on a model-based observer's estimates), ``"hierarchical+dob"`` (observer and disturbance
    compensation), ``"recommended"``: the law, its options (``law_options``) and the run
    settings the robustness campaign found best (``RECOMMENDED``), or ``"recommended-identified"``:
    the same for a controller on an identified or exact model (``RECOMMENDED_IDENTIFIED``)."""
    if spec in ("recommended", "recommended-identified"):
        chosen = RECOMMENDED if spec == "recommended" else RECOMMENDED_IDENTIFIED
        return {
            "law": chosen["law"],
            **chosen["config"],
            "law_options": dict(chosen["options"]),
        }
    name, _, suffix = spec.partition("+")
    if suffix == "":
        return {"law": name, "observer": None, "observer_compensation": False}
    if suffix == "observer":
        return {"law": name, "observer": "auto", "observer_compensation": False}
    if suffix == "dob":
        return {"law": name, "observer": "auto", "observer_compensation": True}
    raise ConfigurationError(
        f"unknown law variant {spec!r}: use NAME, NAME+observer, NAME+dob, recommended or "
        "recommended-identified"
    )


def build_trocar_motion(kind: str, p0: ArrayLike) -> TrocarMotion:
    """The trocar motion named ``kind`` around ``p0`` [m] (see ``RunConfig.trocar_motion``)."""
    from trocar.trocar_motion import BreathingTrocar, FixedTrocar, StepTrocar

    if kind == "fixed":
        return FixedTrocar(p0)
    if kind == "breathing":
        return BreathingTrocar(p0, amplitude=0.005, frequency=0.25, direction=(0.0, 0.0, 1.0))
    if kind == "step":
        return StepTrocar(p0, offset=(0.0, 0.005, 0.0), t_step=1.0, ramp=0.1)
    raise ConfigurationError(f"unknown trocar motion {kind!r}; choose from {TROCAR_MOTIONS}")


def build_sensor(config: RunConfig, robot: Robot) -> JointSensor:
    from trocar.sim.sensors import IdealSensor, Sensor

    if config.noise == "ideal":
        return IdealSensor()
    from trocar.sim.sensors import PRISMATIC_SIGMA, REVOLUTE_SIGMA

    cutoff = config.filter_cutoff_hz if config.noise == "noisy+filter" else None
    sigma = None
    if config.noise_sigma_scale != 1.0:
        prismatic = np.array([j.is_prismatic for j in robot.description.joints])
        sigma = np.where(prismatic, PRISMATIC_SIGMA, REVOLUTE_SIGMA) * config.noise_sigma_scale
    return Sensor(robot, seed=config.seed, filter_cutoff_hz=cutoff, sigma=sigma)


def build_plant(config: RunConfig, plant_robot: Robot, controller: Robot | None = None) -> Plant:
    """The plant of ``config`` for ``plant_robot``. On the compiled loop the Pinocchio twin takes
    the robot's generated dynamics when it runs the ``controller``'s own model (the observer has
    it generated anyway), the chain kernels otherwise (a plant drawn for one run would pay its
    generation for nothing): the choice depends on the configuration only, never on the cache."""
    if config.plant == "pinocchio" and config.fast:
        from trocar.fast.plant import FastChainPlant

        same = controller is not None and controller.description == plant_robot.description
        return FastChainPlant(plant_robot, dt=config.plant_dt, generated_dynamics=same)
    if config.plant == "pinocchio":
        from trocar.sim.pinocchio_plant import PinocchioPlant

        return PinocchioPlant(plant_robot, dt=config.plant_dt)
    from trocar.sim.mujoco_plant import MujocoPlant

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the repair is reported in the plant's describe()
        return MujocoPlant(plant_robot.description, dt=config.plant_dt)


def build_law(config: RunConfig, robot: Robot) -> ControlLaw:
    from trocar.control.guard import TrocarGuard
    from trocar.control.registry import make_law

    options = dict(config.law_options)
    if config.tau_limit and "tau_limit" not in options:
        options["tau_limit"] = robot.tau_max
    if config.fast:
        from trocar.fast.registry import make_fast_law

        law: ControlLaw = make_fast_law(config.law, robot, **options)
    else:
        law = make_law(config.law, robot, **options)
    if config.zoh_compensation:
        from trocar.control.zoh import ZohCompensated

        law = ZohCompensated(law, config.control_dt)
    if config.observer is not None:
        from trocar.control.observer import ModelObserver, ObservedLaw

        sigma_d = None if config.observer == "auto" else config.observer
        index: dict[str, Any] = {}
        if config.observer_tracking_index is not None:
            index["tracking_index"] = config.observer_tracking_index
        observer = ModelObserver(robot, config.control_dt, sigma_disturbance=sigma_d, **index)
        law = ObservedLaw(
            law,
            observer,
            compensate_disturbance=config.observer_compensation,
            compensation_cutoff_hz=config.observer_cutoff_hz,
        )
    if config.guard_d_limit is not None:
        law = TrocarGuard(law, d_limit=config.guard_d_limit)
    return law


REACHABILITY_SAMPLE_S = 0.05
"""Sampling period of the reachability check before a run [s] (the check also refuses a jump of
the solution between samples, so a coarse sampling still catches a branch change)."""


def check_reachable(
    robot: Robot, path: Path, trocar: TrocarMotion, q_guess: ArrayLike
) -> np.ndarray:
    """Start configuration of ``path`` (tip on its start, D = 0), after checking that the whole
    path can be followed within the joint limits with the instrument through the (possibly
    moving) trocar; ``UnreachablePathError`` says when, where and why otherwise."""
    from trocar.paths import check_path_reachable, solve_start_configuration

    p0 = trocar.sample(0.0)[0]
    q0 = solve_start_configuration(robot, path.sample(0.0).position, p0, q_guess)
    n = max(50, int(np.ceil(path.total_duration / REACHABILITY_SAMPLE_S)) + 1)
    check_path_reachable(robot, path, trocar, q0, n_samples=n)
    return np.asarray(q0, dtype=float)


def compiled_config(config: RunConfig) -> RunConfig | None:
    """``config`` on the compiled loop (``fast = True``) when it has one, else None.

    The compiled loop runs every law with a compiled kernel (``trocar.fast.fast_law_names()``),
    with or without its model observer (``+observer``) and disturbance compensation (``+dob``), on
    the Pinocchio plant (as ``FastChainPlant``, the same RK4) or MuJoCo, with any sensor of
    ``build_sensor``, with or without the zero-order-hold compensation (``+zoh``) and the trocar
    guard. The results are
    those of the straightforward loop to round-off (``tests/fast/test_loop.py``)."""
    if config.fast:
        return config
    if config.plant not in ("pinocchio", "mujoco"):
        return None
    try:
        from trocar.fast.registry import fast_law_names
    except ImportError:  # numba missing
        return None
    if config.law not in fast_law_names():
        return None
    return replace(config, fast=True)


def run_experiment(
    config: RunConfig,
    log_path: str | FilePath | None = None,
    robots: dict[Any, LoadedRobot] | None = None,
    prefer_compiled: bool = False,
) -> SimResult:
    """Build and run ``config``; returns ``trocar.sim.loop.SimResult`` (divergence recorded, not
    raised). ``robots``: optional cache dict of loaded robots, reused across runs.
    ``prefer_compiled``: run it on the compiled loop when it has one (``compiled_config``); the
    log's metadata says which loop ran (``loop``) and holds the configuration that ran."""
    from trocar.sim.loop import simulate

    if prefer_compiled:
        config = compiled_config(config) or config
    controller, plant_robot, operated = _robots(config, {} if robots is None else robots)
    scenario, path, trocar = _task(config, operated)
    law = build_law(config, controller)
    plant = build_plant(config, plant_robot, controller)
    sensor = build_sensor(config, controller)
    q0 = None
    if config.check_reachable:
        q0 = check_reachable(controller, path, trocar, scenario.q_nom)
    if config.fast:
        from trocar.fast.loop import simulate_fast as simulate
    return simulate(
        law,
        plant,
        path,
        trocar,
        sensor=sensor,
        control_dt=config.control_dt,
        q0=q0,
        q_guess=scenario.q_nom,
        max_steps=_max_steps(config),
        log_path=log_path,
        metadata={
            "config": config.as_dict(),
            "scenario": scenario.describe(),
            "metrics_from_s": config.settle_s,
        },
    )


def _robots(config: RunConfig, cache: dict) -> tuple[Robot, Robot, Robot]:
    """(the controller's model, the plant's robot with its model error and scaling, the operated
    robot as its file describes it), loaded once per name into ``cache``."""
    from trocar.robot import load_robot

    def robot_for(name: str) -> Robot:
        if name not in cache:
            cache[name] = load_robot(name)
        return cache[name]

    controller = robot_for(config.controller_robot or config.robot)
    operated = plant_robot = robot_for(config.robot)
    if config.model_error_seed is not None:
        key = (config.robot, "model_error_seed", config.model_error_seed)
        if key not in cache:
            from trocar.robot.robot import perturbed_description

            cache[key] = load_robot(perturbed_description(plant_robot, config.model_error_seed))
        plant_robot = cache[key]
    if config.mass_scale != 1.0 or config.inertia_scale != 1.0:
        plant_robot = plant_robot.scaled(config.mass_scale, config.inertia_scale)
    return controller, plant_robot, operated


def _task(config: RunConfig, operated: Robot) -> tuple[Scenario, Path, TrocarMotion]:
    """The scenario (the trocar placed as ``config`` says), the path and the trocar motion, both
    delayed by the settle phase. The scenario is the operated robot's (the plant's file): a
    controller model of another name (an identified model of the same robot) runs the same task."""
    from trocar.scenario import reference_scenario

    reference = reference_scenario(operated)
    scenario = reference
    if config.trocar is not None:
        scenario = replace(scenario, p_tr=np.asarray(config.trocar, dtype=float))
    if config.trocar_depth != 0.0:  # raise the trocar, keep the paths where they are in the base
        up = np.array([0.0, 0.0, config.trocar_depth])
        scenario = replace(
            scenario,
            p_tr=scenario.p_tr + up,
            line_start_from_trocar=scenario.line_start_from_trocar - up,
            circle_center_from_trocar=scenario.circle_center_from_trocar - up,
            helix_center_from_trocar=scenario.helix_center_from_trocar - up,
        )
    path = scenario.path(config.path)
    moved = not np.array_equal(scenario.p_tr, reference.p_tr)
    if config.trocar_motion == "fixed" and scenario.trocar_motion is not None and not moved:
        trocar = scenario.trocar()  # the scenario file's own [trocar.motion]
    else:
        # the preset of the configuration runs; the scenario's motion (if any) is dropped from
        # the scenario too, so that the log's scenario record says what ran
        scenario = replace(scenario, trocar_motion=None)
        trocar = build_trocar_motion(config.trocar_motion, scenario.p_tr)
    if config.settle_s > 0:
        from trocar.paths import DelayedPath
        from trocar.trocar_motion import DelayedTrocar

        path = DelayedPath(path, config.settle_s)
        trocar = DelayedTrocar(trocar, config.settle_s)
    return scenario, path, trocar


def _max_steps(config: RunConfig) -> int | None:
    """The tick cap of ``config.duration`` [s] of path time (after the settle phase)."""
    if config.duration is None:
        return None
    capped = config.duration + config.settle_s  # the cap counts path time
    return int(np.floor(capped / config.control_dt + 1e-9)) + 1
