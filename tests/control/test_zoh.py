"""Zero-order-hold compensation: same torque at rest, a smaller sampled-control error in motion."""

from __future__ import annotations

import numpy as np
import pytest

import trocar
from trocar.control.law import Reference
from trocar.control.registry import make_law
from trocar.control.zoh import ZohCompensated
from trocar.experiment import RunConfig, run_experiment


def test_first_call_at_rest_is_the_inner_law():
    robot = trocar.load_robot("d2m2")
    q = np.array([0.0, np.pi / 4, -np.pi / 2, 0.0, 0.0])
    ref = Reference.fixed(robot.tip_position(q), robot.tip_position(q) + [0.0, 0.0, 0.12])
    inner = make_law("decoupling-compensated", robot)
    law = ZohCompensated(make_law("decoupling-compensated", robot), 1e-3)
    np.testing.assert_allclose(
        law.compute(q, np.zeros(5), ref).tau, inner.compute(q, np.zeros(5), ref).tau
    )
    assert law.name == "decoupling-compensated+zoh"
    with pytest.raises(trocar.ConfigurationError, match="period"):
        ZohCompensated(inner, 0.0)


def test_zoh_compensation_cancels_the_first_order_hold_error():
    """Exact model, friction compensated, ideal sensing: the error left at 1 kHz is the hold's;
    evaluating the law at mid-period divides it by more than 5 on the circle."""
    base = RunConfig(path="circle", law="decoupling-compensated", duration=1.5).with_options(
        friction_compensation=True
    )
    plain = run_experiment(base).metrics.tracking_error_max_m
    compensated = run_experiment(RunConfig(**{**base.as_dict(), "zoh_compensation": True}))
    assert compensated.log.metadata["law"]["name"] == "decoupling-compensated+zoh"
    assert compensated.metrics.tracking_error_max_m < plain / 5, (compensated.metrics, plain)
