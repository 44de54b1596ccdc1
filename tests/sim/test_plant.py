"""Plant interface and the Pinocchio plant against analytic solutions."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from scipy.optimize import brentq

import trocar
from tests.sim.helpers import Q_NOM
from trocar.errors import ConfigurationError
from trocar.sim import PinocchioPlant, substep_count

G = 9.81


@pytest.fixture(scope="module")
def robot():
    return trocar.load_robot("d2m2")


def with_joint1_friction(description, fv, fs=0.0):
    j1 = description.joints[0]
    j1 = replace(j1, inertia=replace(j1.inertia, FV=fv, FS=fs))
    return replace(description, joints=(j1, *description.joints[1:]))


def equilibrium_posture(robot):
    """q with the gravity torque zero on joints 2..5; then the vertical axis decouples
    (A[0, j] = g_j / g for j ≥ 2, the same derivative of the centre-of-mass height)."""
    q = Q_NOM.copy()

    def g4(q4):
        qq = q.copy()
        qq[3] = q4
        return robot.gravity(qq)[3]

    q[3] = brentq(g4, -1.5, 1.5)
    return q


# -- divisor check -------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("duration", "dt", "n"),
    [(1e-3, 1e-4, 10), (1e-3, 1e-3, 1), (1e-3, 2.5e-4, 4), (0.01, 1e-4, 100)],
)
def test_substep_count_accepts_divisors(duration, dt, n):
    assert substep_count(duration, dt) == n


@pytest.mark.parametrize(
    ("duration", "dt"), [(1e-3, 3e-4), (1e-3, 2e-3), (1e-3, 1.5e-4), (1e-3, 0.0)]
)
def test_substep_count_refuses_non_divisors(duration, dt):
    with pytest.raises(ConfigurationError, match="divide|> 0"):
        substep_count(duration, dt)


def test_pinocchio_plant_refuses_step_not_dividing_duration(robot):
    plant = PinocchioPlant(robot, dt=3e-4)
    plant.reset(Q_NOM)
    with pytest.raises(ConfigurationError, match="does not divide"):
        plant.step(np.zeros(5), 1e-3)
    assert plant.time == 0.0  # nothing ran


def test_state_is_a_copy_and_reset_clears_time(robot):
    plant = PinocchioPlant(robot, dt=1e-4)
    plant.reset(Q_NOM)
    q, qd = plant.state()
    q[:] = 99.0
    assert np.array_equal(plant.state().q, Q_NOM)
    plant.step(robot.gravity(Q_NOM), 1e-3)
    assert plant.time == pytest.approx(1e-3, rel=1e-12)
    plant.reset(Q_NOM, np.ones(5) * 0.1)
    assert plant.time == 0.0
    assert np.array_equal(plant.state().qd, np.full(5, 0.1))


def test_bad_integrator_and_bad_tau_shape(robot):
    with pytest.raises(ConfigurationError, match="integrator"):
        PinocchioPlant(robot, integrator="euler-forward-magic")
    plant = PinocchioPlant(robot)
    plant.reset(Q_NOM)
    with pytest.raises(ConfigurationError, match="shape"):
        plant.step(np.zeros(4), 1e-3)


# -- free fall of the vertical axis vs the analytic solution -------------------------------------
def free_fall(t, x0, v0, m, m_eff, fv, fs=0.0):
    """m_eff ẍ = −m g − FV ẋ + FS (sliding down, ẋ < 0): x(t), ẋ(t)."""
    a = (m * G - fs) / m_eff
    c = fv / m_eff
    if c == 0:
        return x0 + v0 * t - 0.5 * a * t * t, v0 - a * t
    v_inf = -a / c
    e = math.exp(-c * t)
    return x0 + v_inf * t + (v0 - v_inf) * (1 - e) / c, v_inf + (v0 - v_inf) * e


@pytest.mark.parametrize("fv", [None, 50.0])
def test_free_fall_of_prismatic_joint_with_viscous_friction(robot, fv):
    desc = robot.description if fv is None else with_joint1_friction(robot.description, fv)
    rob = trocar.load_robot(desc)
    q0 = equilibrium_posture(rob)
    m = sum(j.inertia.M for j in desc.joints)  # every link rides on the vertical carriage
    m_eff = m + desc.joints[0].inertia.IA  # the rotor inertia adds to the inertia, not the weight
    plant = PinocchioPlant(rob, dt=1e-4)
    plant.reset(q0)
    for _ in range(30):  # 0.3 s of zero torque in 10 ms holds
        plant.step(np.zeros(5), 0.01)
    q, qd = plant.state()
    x, v = free_fall(0.3, q0[0], 0.0, m, m_eff, desc.joints[0].inertia.FV)
    assert q[0] == pytest.approx(x, abs=1e-9)
    assert qd[0] == pytest.approx(v, abs=1e-9)
    np.testing.assert_allclose(q[1:], q0[1:], atol=1e-9)  # the arm does not move
    # the friction matters at this tolerance: the frictionless solution is far away
    x_nofric, _ = free_fall(0.3, q0[0], 0.0, m, m_eff, 0.0)
    assert abs(x_nofric - x) > 1e-4


def test_coulomb_friction_while_sliding(robot):
    desc = with_joint1_friction(robot.description, fv=5.0, fs=60.0)
    rob = trocar.load_robot(desc)
    q0 = equilibrium_posture(rob)
    v0 = -0.2  # sliding down the whole time: |ẋ| ≫ coulomb_velocity, tanh(ẋ/v_c) = −1
    m = sum(j.inertia.M for j in desc.joints)
    m_eff = m + desc.joints[0].inertia.IA
    plant = PinocchioPlant(rob, dt=1e-4)
    plant.reset(q0, np.array([v0, 0, 0, 0, 0]))
    plant.step(np.zeros(5), 0.2)
    q, qd = plant.state()
    x, v = free_fall(0.2, q0[0], v0, m, m_eff, 5.0, 60.0)
    assert q[0] == pytest.approx(x, abs=1e-9)
    assert qd[0] == pytest.approx(v, abs=1e-9)


def test_rk4_converges_at_fourth_order(robot):
    """Global error of RK4 against a 16x finer step: halving dt divides it by about 16."""
    q0 = Q_NOM
    tau = robot.gravity(Q_NOM) + np.array([5.0, 2.0, 1.0, 0.5, 0.2])

    def run(dt):
        p = PinocchioPlant(robot, dt=dt)
        p.reset(q0)
        p.step(tau, 0.2)
        return np.concatenate(p.state())

    ref = run(1e-3 / 64)
    e1 = np.max(np.abs(run(1e-3 / 2) - ref))
    e2 = np.max(np.abs(run(1e-3 / 4) - ref))
    assert 10 < e1 / e2 < 22
