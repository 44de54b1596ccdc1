"""The online part of the recommended law (the model observer's disturbance estimate, which it
cancels): nothing to learn when the model is exact, a clear signal when it is not."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from trocar.control.observer import ObservedLaw
from trocar.experiment import RunConfig, build_law, law_variant
from trocar.robot import load_robot
from trocar.scenario import reference_scenario
from trocar.sim.loop import simulate
from trocar.sim.pinocchio_plant import PinocchioPlant
from trocar.sim.sensors import IdealSensor


def _disturbance_after_run(plant_robot, robot) -> tuple[float, float]:
    """Max |d̂| [m/s², rad/s²] and max |A d̄| [N, N·m] of the recommended law after 0.8 s of the
    reference line on ``plant_robot``, the controller on ``robot``, noise-free encoders."""
    config = replace(RunConfig(**law_variant("recommended")), duration=0.8)
    law = build_law(config, robot)
    assert isinstance(law, ObservedLaw) and law.compensate_disturbance
    scenario = reference_scenario(robot)
    d_seen, comp_seen = [], []
    inner_compute = law.compute

    def compute(q, qd, ref):
        out = inner_compute(q, qd, ref)
        d_seen.append(np.abs(law.observer.d).max())
        comp_seen.append(np.abs(robot.mass_matrix(q) @ law._d_filtered).max())
        return out

    law.compute = compute
    result = simulate(
        law,
        PinocchioPlant(plant_robot, dt=1e-4),
        scenario.path("line"),
        scenario.trocar(),
        sensor=IdealSensor(),
        control_dt=1e-3,
        q_guess=scenario.q_nom,
        max_steps=800,
    )
    assert result.diverged is None
    return max(d_seen[10:]), max(comp_seen[10:])


@pytest.fixture(scope="module")
def robot():
    return load_robot("d2m2")


def test_the_disturbance_estimate_is_zero_on_an_exact_model(robot):
    d_exact, comp_exact = _disturbance_after_run(robot, robot)
    d_wrong, comp_wrong = _disturbance_after_run(robot.scaled(1.2, 1.2), robot)
    # exact model: only the prediction's integration error is left (1 ms midpoint against the
    # plant's 0.1 ms RK4); a 20 % heavier robot: a disturbance the compensation must cancel
    assert d_exact < 1e-4, d_exact  # measured 2e-5
    assert comp_exact < 1e-4, comp_exact  # measured 1.5e-6 N·m
    assert d_wrong > 1000 * d_exact and comp_wrong > 1.0, (d_wrong, comp_wrong)
