"""The laws beyond the paper: hierarchy, augmented task, damped posture, guard.

Every check uses the exact model: the torque goes through Pinocchio's ABA (an algorithm independent
of the law's CRBA/Cholesky path) and the task accelerations are compared with what the law asked
for. The 2-D trocar task itself is checked against finite differences in tests/test_instrument.py.
"""

from __future__ import annotations

import numpy as np
import pytest

import trocar
from trocar.control.augmented import AugmentedTrocarLaw
from trocar.control.damped_posture import DampedPostureLaw
from trocar.control.guard import TrocarGuard
from trocar.control.hierarchical import HierarchicalTrocarLaw
from trocar.control.law import Reference
from trocar.instrument import trocar_error_2d


@pytest.fixture(scope="module")
def robot():
    return trocar.load_robot("d2m2")


def _states(n, seed=0):
    rng = np.random.default_rng(seed)
    q_nom = np.array([0.0, np.pi / 4, -np.pi / 2, 0.0, 0.0])
    for _ in range(n):
        q = q_nom + rng.uniform(-0.3, 0.3, 5) * np.array([0.3, 1, 1, 1, 1])
        qd = rng.normal(0, 0.4, 5)
        yield q, qd


def _reference(robot, q, rng):
    line = robot.instrument_line(q)
    p_tr = line.origin_in_base + 0.28 * line.direction_in_base + rng.normal(0, 0.01, 3)
    return Reference(
        robot.tip_position(q) + rng.normal(0, 0.01, 3),
        rng.normal(0, 0.05, 3),
        rng.normal(0, 0.2, 3),
        p_tr,
        rng.normal(0, 0.01, 3),
    )


def _accelerations(robot, law, q, qd, ref):
    out = law.compute(q, qd, ref)
    qdd = robot.forward_dynamics(q, qd, out.tau, with_friction=False)
    tip_acc = robot.tip_jacobian(q) @ qdd + robot.tip_bias_acceleration(q, qd)
    task = trocar_error_2d(robot, q, ref.p_tr, qd, ref.pd_tr)
    e_acc = task.jacobian @ qdd + task.bias_acceleration
    J = robot.tip_jacobian(q)
    xdd_star = ref.xdd_d + law.kd * (ref.xd_d - J @ qd) + law.kp * (ref.x_d - robot.tip_position(q))
    e_star = -law.kp_trocar * task.error - law.kd_trocar * task.velocity
    return out, tip_acc, xdd_star, e_acc, e_star


@pytest.mark.parametrize("cls", [HierarchicalTrocarLaw, AugmentedTrocarLaw])
def test_both_tasks_get_their_commanded_accelerations(robot, cls):
    rng = np.random.default_rng(5)
    law = cls(robot)
    for q, qd in _states(6, seed=5):
        ref = _reference(robot, q, rng)
        _, tip_acc, xdd_star, e_acc, e_star = _accelerations(robot, law, q, qd, ref)
        scale = 1 + np.abs(xdd_star).max()
        assert np.abs(tip_acc - xdd_star).max() < 1e-9 * scale
        assert np.abs(e_acc - e_star).max() < 1e-9 * (1 + np.abs(e_star).max())


def test_lower_priority_torque_does_not_change_tip_acceleration(robot):
    rng = np.random.default_rng(7)
    soft = HierarchicalTrocarLaw(robot, kp_trocar=0.0, kd_trocar=0.0)
    stiff = HierarchicalTrocarLaw(robot, kp_trocar=20000.0, kd_trocar=300.0)
    for q, qd in _states(6, seed=7):
        ref = _reference(robot, q, rng)
        d_tau = stiff.compute(q, qd, ref).tau - soft.compute(q, qd, ref).tau
        assert np.abs(d_tau).max() > 1e-3  # the trocar task does act
        A = robot.mass_matrix(q)
        d_tip_acc = robot.tip_jacobian(q) @ np.linalg.solve(A, d_tau)
        assert np.abs(d_tip_acc).max() < 1e-9 * (1 + np.abs(d_tau).max())


def test_augmented_error_dynamics_are_second_order_linear(robot):
    """ë + K_d ė + K_p e = 0 for both tasks, at every state (exact model)."""
    rng = np.random.default_rng(11)
    law = AugmentedTrocarLaw(robot, kp=900.0, kd=60.0, kp_trocar=1600.0, kd_trocar=80.0)
    for q, qd in _states(5, seed=11):
        ref = _reference(robot, q, rng)
        out, tip_acc, _, e_acc, _ = _accelerations(robot, law, q, qd, ref)
        J = robot.tip_jacobian(q)
        err = ref.x_d - robot.tip_position(q)
        err_dot = ref.xd_d - J @ qd
        np.testing.assert_allclose(ref.xdd_d - tip_acc + 60.0 * err_dot + 900.0 * err, 0, atol=1e-8)
        task = trocar_error_2d(robot, q, ref.p_tr, qd, ref.pd_tr)
        residual = e_acc + 80.0 * task.velocity + 1600.0 * task.error
        np.testing.assert_allclose(residual, 0, atol=1e-8)


def test_damped_posture_keeps_tip_decoupled_and_damps_only_the_trocar_rate(robot):
    rng = np.random.default_rng(13)
    law0 = DampedPostureLaw(robot, beta=0.0)
    law1 = DampedPostureLaw(robot, beta=500.0)
    for q, qd in _states(4, seed=13):
        ref = _reference(robot, q, rng)
        for law in (law0, law1):
            out = law.compute(q, qd, ref)
            qdd = robot.forward_dynamics(q, qd, out.tau, with_friction=False)
            J = robot.tip_jacobian(q)
            xdd_star = (
                ref.xdd_d
                + law.kd * (ref.xd_d - J @ qd)
                + law.kp * (ref.x_d - robot.tip_position(q))
            )
            np.testing.assert_allclose(
                J @ qdd + robot.tip_bias_acceleration(q, qd), xdd_star, atol=1e-8
            )
        # the damper acts exactly through J_rᵀ ṙ
        task = trocar_error_2d(robot, q, ref.p_tr, qd, ref.pd_tr)
        d_tau = law1.compute(q, qd, ref).tau - law0.compute(q, qd, ref).tau
        A = robot.mass_matrix(q)
        Ainv_Jt = np.linalg.solve(A, J.T)
        Lam = np.linalg.inv(J @ Ainv_Jt)
        projector_t = np.eye(5) - J.T @ (Ainv_Jt @ Lam).T
        expected = projector_t @ (-500.0 * task.jacobian.T @ task.velocity)
        np.testing.assert_allclose(d_tau, expected, atol=1e-8)


def test_nan_in_reference_is_a_clear_error(robot):
    q = np.array([0.0, np.pi / 4, -np.pi / 2, 0.0, 0.0])
    law = HierarchicalTrocarLaw(robot)
    ref = Reference.fixed(robot.tip_position(q), [0.6, -0.03, np.nan])
    with pytest.raises(trocar.TrocarError, match="p_tr"):
        law.compute(q, np.zeros(5), ref)


def test_guard_trips_holds_and_latches(robot):
    q = np.array([0.0, np.pi / 4, -np.pi / 2, 0.0, 0.0])
    line = robot.instrument_line(q)
    on = line.origin_in_base + 0.285 * line.direction_in_base
    guard = TrocarGuard(HierarchicalTrocarLaw(robot), d_limit=0.002)
    out = guard.compute(q, np.zeros(5), Reference.fixed(robot.tip_position(q), on))
    assert not out.holding and not guard.holding
    off = on + np.array([0.005, 0.0, 0.0])
    out = guard.compute(q, np.zeros(5), Reference.fixed(robot.tip_position(q), off))
    assert out.holding and guard.holding
    assert "exceeded" in guard.trip_reason
    # at the hold configuration, at rest, the hold torque is exactly gravity compensation
    np.testing.assert_allclose(out.tau, robot.gravity(q), atol=1e-9)
    # latched: back on the trocar, still holding until reset
    out = guard.compute(q, np.zeros(5), Reference.fixed(robot.tip_position(q), on))
    assert out.holding
    guard.reset()
    assert not guard.compute(q, np.zeros(5), Reference.fixed(robot.tip_position(q), on)).holding


def test_guard_stops_a_drifting_robot_in_closed_loop():
    """The literal reading drifts off the trocar; the guard trips at 5 mm and the hold stops the
    arm: joints at rest, D back at its trip value, no runaway, the run says so."""
    from trocar.experiment import RunConfig, run_experiment

    r = run_experiment(
        RunConfig(path="line", law="decoupling-literal", guard_d_limit=0.005, duration=0.6)
    )
    assert r.diverged is None
    guard = r.log.metadata["guard"]
    assert guard is not None and "exceeded" in guard["reason"]
    k = guard["tripped_at_tick"]
    assert 0.005 < r.log.D[k] < 0.006
    assert r.log.D.max() < 0.01
    assert np.abs(r.log.qd[-1]).max() < 1e-3
    assert abs(r.log.D[-1] - r.log.D[k]) < 2e-4
    assert np.all(r.log.holding[k:]) and not np.any(r.log.holding[:k])


def test_law_options_are_validated_with_configuration_errors(robot):
    from trocar.control.registry import make_law

    with pytest.raises(trocar.ConfigurationError, match="singularity_damping"):
        make_law("hierarchical", robot, singularity_damping=float("nan"))
    with pytest.raises(trocar.ConfigurationError, match="alpha"):
        make_law("damped-posture", robot, alpha=5.0)
    with pytest.raises(trocar.ConfigurationError, match="tau_limit"):
        make_law("augmented", robot, tau_limit="max")
    law = make_law("hierarchical", robot, tau_limit="robot")
    np.testing.assert_array_equal(law.tau_limit, robot.tau_max)


@pytest.mark.parametrize("option", ["kp_trocar", "kd_trocar", "kp_posture", "q_posture"])
def test_damped_posture_refuses_the_options_it_would_ignore(robot, option):
    """It used to accept the trocar-task gains, ignore them and leave them out of
    parameters(): a user tuning them saw no effect and no error."""
    from trocar.control.registry import make_law
    from trocar.errors import ConfigurationError

    value = [0.0] * robot.nq if option == "q_posture" else 1.0
    with pytest.raises(ConfigurationError, match=option):
        make_law("damped-posture", robot, **{option: value})
