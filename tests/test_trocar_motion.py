"""Trocar motions: velocity and acceleration against finite differences, the step's conventions,
composition, validation."""

from __future__ import annotations

import json

import numpy as np
import pytest

from trocar.errors import ConfigurationError
from trocar.trocar_motion import (
    BreathingTrocar,
    FixedTrocar,
    StepTrocar,
    TrocarState,
    as_trocar_motion,
    compose,
)

P0 = np.array([0.60174787, -0.03606245, -0.285])
H = 1e-6  # [s]


def _fd(motion, times):
    for t in times:
        v_fd = (motion.position(t + H) - motion.position(t - H)) / (2 * H)
        a_fd = (motion.velocity(t + H) - motion.velocity(t - H)) / (2 * H)
        np.testing.assert_allclose(motion.velocity(t), v_fd, atol=1e-8, err_msg=f"t={t}")
        np.testing.assert_allclose(motion.acceleration(t), a_fd, atol=1e-6, err_msg=f"t={t}")


def test_fixed_trocar_does_not_move():
    m = FixedTrocar(P0)
    s = m.sample(3.0)
    assert isinstance(s, TrocarState)
    np.testing.assert_array_equal(s.position, P0)
    np.testing.assert_array_equal(s.velocity, np.zeros(3))
    assert m.is_fixed
    pos, vel = m.sample(1.0)  # unpacks as (position, velocity), the contract
    assert pos.shape == vel.shape == (3,)


def test_breathing_velocity_and_acceleration_match_finite_differences():
    m = BreathingTrocar(P0, amplitude=0.005, frequency=0.25, direction=(0, 1, 1), phase=0.3)
    times = np.linspace(0.0, 6.0, 37)
    _fd(m, times)
    disp = np.array([m.displacement(t) for t in np.linspace(0, 4, 401)])
    assert np.abs(np.linalg.norm(disp, axis=1)).max() == pytest.approx(0.005, rel=1e-4)
    np.testing.assert_allclose(np.cross(disp, [0, 1, 1]), 0.0, atol=1e-15)  # along direction
    # the default: 5 mm vertical at 0.25 Hz, peak speed 2π f A
    d = BreathingTrocar(P0)
    np.testing.assert_allclose(d.velocity(0.0), [0, 0, 2 * np.pi * 0.25 * 0.005], atol=1e-15)
    np.testing.assert_allclose(d.position(1.0), P0 + [0, 0, 0.005], atol=1e-15)  # quarter period


def test_pure_step_is_right_continuous_with_zero_velocity():
    m = StepTrocar(P0, offset=(0.01, 0, 0), t_step=1.0)
    np.testing.assert_array_equal(m.position(0.999999), P0)
    np.testing.assert_array_equal(m.position(1.0), P0 + [0.01, 0, 0])
    for t in (0.5, 1.0, 1.5):
        np.testing.assert_array_equal(m.velocity(t), np.zeros(3))
    np.testing.assert_array_equal(m.impulse, [0.01, 0, 0])


def test_ramped_step_matches_finite_differences_and_is_continuous():
    m = StepTrocar(P0, offset=(0.0, 0.01, -0.005), t_step=1.0, ramp=0.5)
    _fd(m, np.linspace(0.61, 1.91, 27))  # avoid the ramp ends, where the jerk jumps
    np.testing.assert_allclose(m.position(1.0), P0, atol=1e-15)
    np.testing.assert_allclose(m.position(1.5), P0 + [0, 0.01, -0.005], atol=1e-15)
    for t in (1.0, 1.5):
        np.testing.assert_allclose(m.velocity(t), 0.0, atol=1e-15)
    speed = max(np.linalg.norm(m.velocity(t)) for t in np.linspace(1.0, 1.5, 1001))
    assert speed == pytest.approx(1.875 * np.linalg.norm([0.01, 0.005]) / 0.5, rel=1e-5)
    np.testing.assert_array_equal(m.impulse, np.zeros(3))


def test_composition_adds_displacements():
    step = StepTrocar(P0, offset=(0.02, 0, 0), t_step=2.0, ramp=1.0)
    breath = BreathingTrocar(P0, amplitude=0.004, frequency=0.3)
    m = step + breath
    for t in (0.0, 1.3, 2.4, 5.0):
        np.testing.assert_allclose(
            m.position(t), step.position(t) + breath.position(t) - P0, atol=1e-15
        )
    _fd(m, np.linspace(0.1, 4.0, 23))
    triple = compose(m, BreathingTrocar(P0, amplitude=0.001, frequency=1.0))
    assert len(triple.others) == 2 and not triple.is_fixed
    json.dumps(triple.describe())


def test_as_trocar_motion_and_describe():
    m = as_trocar_motion([0.1, 0.2, 0.3])
    assert isinstance(m, FixedTrocar)
    assert as_trocar_motion(m) is m
    for motion in (m, BreathingTrocar(P0), StepTrocar(P0, (0, 0, 0.01), 1.0)):
        d = json.loads(json.dumps(motion.describe()))
        assert d["kind"] in ("fixed", "breathing", "step")


@pytest.mark.parametrize(
    "call, words",
    [
        (lambda: FixedTrocar([0, 0]), "3 finite"),
        (lambda: BreathingTrocar(P0, amplitude=-0.001), "amplitude"),
        (lambda: BreathingTrocar(P0, frequency=0.0), "frequency"),
        (lambda: BreathingTrocar(P0, direction=(0, 0, 0)), "direction"),
        (lambda: StepTrocar(P0, (0, 0, 0.01), t_step=-1.0), "t_step"),
        (lambda: StepTrocar(P0, (0, 0, 0.01), 1.0, ramp=float("nan")), "ramp"),
        (lambda: compose(FixedTrocar(P0), "not a motion"), "TrocarMotion"),
    ],
)
def test_bad_arguments(call, words):
    with pytest.raises(ConfigurationError, match=words):
        call()
