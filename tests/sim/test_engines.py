"""Pinocchio plant vs MuJoCo plant on the SAME (repaired) description; MuJoCo vs analytic."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import trocar
import trocar.robot.mjcf  # noqa: F401  (a broken import must fail, not skip)
from tests.sim.helpers import Q_NOM, FixedPoint
from tests.sim.test_plant import equilibrium_posture, free_fall, with_joint1_friction
from trocar.errors import ConfigurationError
from trocar.robot import RepairedParametersWarning
from trocar.sim import MujocoPlant, PinocchioPlant, simulate

# Tolerance of the engine comparison, max over q [m, rad] and q̇ [m/s, rad/s] after 0.5 s.
# Both plants integrate the same ODE with classical RK4 at the same step, so truncation errors
# cancel; what is left is round-off and the two engines' different dynamics algorithms (ABA vs
# MuJoCo's CRB + sparse factorisation): measured 3e-14. 1e-9 leaves 4 orders of margin, is 8
# orders below the motion (0.1 rad, 1 rad/s), and 5 orders below the effect of the inertia repair
# (checked below), so a wrong inertia, armature, damping or gravity in either engine fails it.
TOL = 1e-9


@pytest.fixture(scope="module")
def published():
    return trocar.load_robot("d2m2")


@pytest.fixture(scope="module")
def mj_and_pin(published):
    with pytest.warns(RepairedParametersWarning, match="REPAIRED"):
        mj = MujocoPlant(published.description, dt=1e-4)
    same = trocar.load_robot(mj.description)  # the repaired description MuJoCo was built from
    return mj, PinocchioPlant(same, dt=1e-4), same


def open_loop(plant, robot, T=0.5):
    g0 = robot.gravity(Q_NOM)
    amp = np.array([20.0, 2.0, 1.0, 0.3, 0.1])
    plant.reset(Q_NOM)
    out = []
    for k in range(int(round(T / 1e-3))):
        plant.step(g0 + amp * np.sin(2 * np.pi * 2 * k * 1e-3 + np.arange(5)), 1e-3)
        out.append(np.concatenate(plant.state()))
    return np.array(out)


def test_repair_is_reported(mj_and_pin):
    mj, _, _ = mj_and_pin
    d = mj.describe()
    assert d["repaired"] and d["repair"] and d["robot_modifications"]
    assert d["integrator"] == "rk4" and d["torque_input"].startswith("data.ctrl")


def test_open_loop_agreement_on_the_same_description(mj_and_pin, published):
    mj, pin_plant, same = mj_and_pin
    a = open_loop(mj, same)
    b = open_loop(pin_plant, same)
    assert np.max(np.abs(a[-1, :5] - Q_NOM)) > 0.05  # the run moves
    assert np.max(np.abs(a - b)) < TOL
    # the comparison can tell models apart: the published (unrepaired) parameters are far off
    c = open_loop(PinocchioPlant(published, dt=1e-4), published)
    assert np.max(np.abs(c - a)) > 1e4 * TOL


def test_mujoco_tip_site_matches_the_kinematics(mj_and_pin):
    mj, _, same = mj_and_pin
    mj.reset(Q_NOM + np.array([0.05, 0.3, -0.2, 0.4, -0.5]))
    np.testing.assert_allclose(mj.tip_position(), same.tip_position(mj.state().q), atol=1e-12)


def test_mujoco_refuses_step_not_dividing_duration(published):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RepairedParametersWarning)
        mj = MujocoPlant(published.description, dt=3e-4)
    mj.reset(Q_NOM)
    with pytest.raises(ConfigurationError, match="does not divide"):
        mj.step(np.zeros(5), 1e-3)
    assert mj.time == 0.0


@pytest.mark.parametrize("integrator", ["rk4", "euler"])
def test_mujoco_free_fall_with_viscous_friction(published, integrator):
    desc = with_joint1_friction(published.description, 50.0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RepairedParametersWarning)
        mj = MujocoPlant(desc, dt=1e-4, integrator=integrator)
    rob = trocar.load_robot(mj.description)
    q0 = equilibrium_posture(rob)
    m = sum(j.inertia.M for j in mj.description.joints)
    m_eff = m + mj.description.joints[0].inertia.IA
    mj.reset(q0)
    mj.step(np.zeros(5), 0.3)
    q, qd = mj.state()
    x, v = free_fall(0.3, q0[0], 0.0, m, m_eff, 50.0)
    tol = 1e-9 if integrator == "rk4" else 2e-4  # Euler: first order, error ∝ dt
    assert q[0] == pytest.approx(x, abs=tol)
    assert qd[0] == pytest.approx(v, abs=tol)


def test_closed_loop_agreement_with_the_decoupling_law(mj_and_pin):
    from trocar.control.registry import make_law
    from trocar.scenario import reference_scenario

    mj, pin_plant, same = mj_and_pin
    scenario = reference_scenario(same)
    path = scenario.path("circle")
    q0 = scenario.start_configuration(same, path)
    runs = []
    for plant in (mj, pin_plant):
        law = make_law("decoupling-compensated", same)
        runs.append(simulate(law, plant, path, scenario.trocar(), q0=q0, max_steps=300))
    a, b = (r.log for r in runs)
    assert runs[0].diverged is None and runs[1].diverged is None
    assert np.max(np.abs(a.q[-1] - q0)) > 1e-3
    np.testing.assert_allclose(a.q, b.q, rtol=0, atol=TOL)
    np.testing.assert_allclose(a.tau, b.tau, rtol=0, atol=1e-6)  # N, N·m: gains up to 3000
    np.testing.assert_allclose(a.e, b.e, rtol=0, atol=TOL)


def test_fixed_point_hold_with_mujoco(mj_and_pin):
    """simulate() drives the MuJoCo plant through the same interface (smoke)."""
    from tests.sim.helpers import JointPD
    from trocar.trocar_motion import FixedTrocar

    mj, _, same = mj_and_pin
    tip = same.tip_position(Q_NOM)
    res = simulate(
        JointPD(same, Q_NOM), mj, FixedPoint(tip, 0.02), FixedTrocar(tip + [0, 0, 0.12]), q0=Q_NOM
    )
    assert res.diverged is None and res.metrics.tracking_error_max_m < 1e-9
