"""Trocar geometry: D, φ, p_l, ∇φ and the 2-D trocar task, against independent derivations and
finite differences."""

from __future__ import annotations

import numpy as np
import pytest

import trocar
from trocar.errors import ConfigurationError
from trocar.instrument import (
    instrument_basis_in_last_link,
    trocar_distance,
    trocar_error_2d,
    trocar_geometry,
)

Q_NOM = np.array([0.0, np.pi / 4, -np.pi / 2, 0.0, 0.0])


@pytest.fixture(scope="module")
def robot():
    return trocar.load_robot("d2m2")


def _states(n, seed=0):
    """Random joint positions around the nominal posture (inside the joint limits)."""
    rng = np.random.default_rng(seed)
    return [Q_NOM + rng.uniform(-1, 1, 5) * np.array([0.1, 0.6, 0.6, 0.6, 0.6]) for _ in range(n)]


def _trocars(robot, q, n, seed=1):
    """Trocar points near the instrument at q: on it, off it by up to 3 cm, and one off its ends."""
    rng = np.random.default_rng(seed)
    line = robot.instrument_line(q)
    points = []
    for s in [*rng.uniform(0.05, 0.40, n - 1), 0.6]:
        points.append(line.origin_in_base + s * line.direction_in_base + rng.normal(0, 0.015, 3))
    return points


# -- an independent forward kinematics, from the paper's modified-DH table (Fig. 4) ---------
def _mdh(alpha, d, theta, r):
    ca, sa, ct, st = np.cos(alpha), np.sin(alpha), np.cos(theta), np.sin(theta)
    return np.array(
        [
            [ct, -st, 0, d],
            [ca * st, ca * ct, -sa, -r * sa],
            [sa * st, sa * ct, ca, r * ca],
            [0, 0, 0, 1],
        ]
    )


def _d2m2_frames(q):
    """Frame-5 origin and tip of D2M2 (D6 = 0), by hand from the table."""
    T = _mdh(0, 0, 0, q[0])
    T = T @ _mdh(0, 0, q[1], 0)
    T = T @ _mdh(0, 0.4, q[2] + np.pi / 2, 0)
    T = T @ _mdh(np.pi / 2, 0, q[3] + np.pi / 2, 0.451)
    T = T @ _mdh(-np.pi / 2, 0, q[4] - np.pi / 2, 0)
    tip = T @ _mdh(-np.pi / 2, 0.0, 0.0, -0.405)
    return T[:3, 3], tip[:3, 3]


def test_distance_matches_an_independent_point_to_line_distance(robot):
    for q in _states(6):
        p_a, tip = _d2m2_frames(q)
        np.testing.assert_allclose(robot.tip_position(q), tip, atol=1e-12)
        for x in _trocars(robot, q, 4):
            expected = np.linalg.norm(np.cross(x - p_a, tip - p_a)) / np.linalg.norm(tip - p_a)
            g = trocar_geometry(robot, q, x)
            assert g.distance == pytest.approx(expected, abs=1e-12)
            assert trocar_distance(robot, q, x) == pytest.approx(expected, abs=1e-12)
            assert g.phi == pytest.approx(expected**2, abs=1e-14)
            # p_l on the line, error orthogonal to it, depth measured from p_a.
            u = (tip - p_a) / np.linalg.norm(tip - p_a)
            assert np.linalg.norm(np.cross(g.projection_in_base - p_a, u)) < 1e-12
            assert abs(g.error_in_base @ u) < 1e-12
            assert g.depth == pytest.approx((x - p_a) @ u, abs=1e-12)
            np.testing.assert_allclose(g.projection_in_base + g.error_in_base, x, atol=1e-14)


def test_reference_trocar_is_on_the_instrument_12_cm_above_the_tip(robot):
    p_tr = robot.tip_position(Q_NOM) + np.array([0.0, 0.0, 0.12])
    g = trocar_geometry(robot, Q_NOM, p_tr)
    assert g.distance < 1e-12
    assert g.depth == pytest.approx(0.405 - 0.12, abs=1e-12)
    assert not g.beyond_tip
    far = trocar_geometry(robot, Q_NOM, robot.tip_position(Q_NOM) - np.array([0.0, 0.0, 0.05]))
    assert far.beyond_tip


def test_gradient_matches_central_finite_differences(robot):
    h = 1e-6
    for q in _states(5, seed=3):
        for x in _trocars(robot, q, 3, seed=4):
            g = trocar_geometry(robot, q, x)
            fd = np.array(
                [
                    (
                        trocar_geometry(robot, q + h * e, x).phi
                        - trocar_geometry(robot, q - h * e, x).phi
                    )
                    / (2 * h)
                    for e in np.eye(robot.nq)
                ]
            )
            np.testing.assert_allclose(g.gradient, fd, rtol=1e-6, atol=1e-9)


def test_gradient_is_not_the_tip_jacobian_version(robot):
    """The gradient must use J_l (the point at p_l), not the tip Jacobian: they differ."""
    q = _states(1, seed=5)[0]
    x = _trocars(robot, q, 2, seed=6)[0]
    g = trocar_geometry(robot, q, x)
    wrong = -2.0 * robot.tip_jacobian(q).T @ g.error_in_base
    assert np.linalg.norm(wrong - g.gradient) > 1e-3 * np.linalg.norm(g.gradient)


def test_trocar_gradient_and_rate_for_a_moving_trocar(robot):
    h = 1e-6
    rng = np.random.default_rng(7)
    for q in _states(4, seed=8):
        x = _trocars(robot, q, 2, seed=9)[0]
        g = trocar_geometry(robot, q, x)
        fd = np.array(
            [
                (
                    trocar_geometry(robot, q, x + h * e).phi
                    - trocar_geometry(robot, q, x - h * e).phi
                )
                / (2 * h)
                for e in np.eye(3)
            ]
        )
        np.testing.assert_allclose(g.trocar_gradient, fd, rtol=1e-6, atol=1e-10)
        # φ(q(t), x_Tr(t)) along a joint motion and a trocar motion together.
        qd, pd = rng.normal(0, 0.5, 5), rng.normal(0, 0.05, 3)
        phi_dot = (
            trocar_geometry(robot, q + h * qd, x + h * pd).phi
            - trocar_geometry(robot, q - h * qd, x - h * pd).phi
        ) / (2 * h)
        assert g.rate(qd, pd) == pytest.approx(phi_dot, rel=1e-6, abs=1e-10)
        assert g.rate(qd) != pytest.approx(phi_dot, rel=1e-3, abs=1e-8)


def test_jacobian_is_that_of_the_link_point_at_the_projection(robot):
    """J_l q̇ against the finite-difference velocity of the point rigidly attached to link 5."""
    h = 1e-6
    q = _states(1, seed=10)[0]
    x = _trocars(robot, q, 2, seed=11)[0]
    g = trocar_geometry(robot, q, x)
    qd = np.random.default_rng(12).normal(0, 1, 5)
    p_a, tip = _d2m2_frames(q)
    s = g.depth / np.linalg.norm(tip - p_a)  # fraction along the instrument, fixed to the link

    def point(qq):
        a, t = _d2m2_frames(qq)
        return a + s * (t - a)

    v = (point(q + h * qd) - point(q - h * qd)) / (2 * h)
    np.testing.assert_allclose(g.jacobian @ qd, v, rtol=1e-6, atol=1e-9)


def test_basis_is_orthonormal_and_orthogonal_to_the_instrument(robot):
    Bfull = instrument_basis_in_last_link(robot)
    np.testing.assert_allclose(Bfull.T @ Bfull, np.eye(3), atol=1e-14)
    assert np.linalg.det(Bfull) == pytest.approx(1.0)
    for q in _states(3, seed=13):
        task = trocar_error_2d(robot, q, _trocars(robot, q, 2)[0])
        u = robot.instrument_line(q).direction_in_base
        np.testing.assert_allclose(task.basis_in_base.T @ task.basis_in_base, np.eye(2), atol=1e-13)
        np.testing.assert_allclose(task.basis_in_base.T @ u, 0.0, atol=1e-13)


def test_error_2d_norm_is_the_distance_and_its_jacobian_matches_finite_differences(robot):
    h = 1e-6
    for q in _states(4, seed=14):
        for x in _trocars(robot, q, 3, seed=15):
            task = trocar_error_2d(robot, q, x)
            assert task.distance == pytest.approx(trocar_distance(robot, q, x), abs=1e-12)
            fd = np.column_stack(
                [
                    (
                        trocar_error_2d(robot, q + h * e, x).error
                        - trocar_error_2d(robot, q - h * e, x).error
                    )
                    / (2 * h)
                    for e in np.eye(robot.nq)
                ]
            )
            np.testing.assert_allclose(task.jacobian, fd, rtol=1e-6, atol=1e-9)
            # 2 eᵀ J_e = ∇φ: the two descriptions agree.
            np.testing.assert_allclose(
                2 * task.error @ task.jacobian, trocar_geometry(robot, q, x).gradient, atol=1e-12
            )


def test_error_2d_rate_and_bias_acceleration_match_finite_differences_in_time(robot):
    """Along q(t) = q0 + q̇ t + ½ q̈ t² and x_Tr(t) = x0 + ẋ t + ½ ẍ t²: ė(0) and ë(0) by FD."""
    h = 1e-4
    rng = np.random.default_rng(16)
    for q0 in _states(4, seed=17):
        x0 = _trocars(robot, q0, 2, seed=18)[0]
        qd, qdd = rng.normal(0, 1.0, 5), rng.normal(0, 3.0, 5)
        pd, pdd = rng.normal(0, 0.05, 3), rng.normal(0, 0.5, 3)

        def e(t, q0=q0, x0=x0, qd=qd, qdd=qdd, pd=pd, pdd=pdd):
            q = q0 + qd * t + 0.5 * qdd * t * t
            x = x0 + pd * t + 0.5 * pdd * t * t
            return trocar_error_2d(robot, q, x).error

        task = trocar_error_2d(robot, q0, x0, qd=qd, pd_tr=pd, pdd_tr=pdd)
        e_dot = (e(h) - e(-h)) / (2 * h)
        e_ddot = (e(h) - 2 * e(0) + e(-h)) / (h * h)
        np.testing.assert_allclose(task.velocity, e_dot, rtol=1e-6, atol=1e-9)
        np.testing.assert_allclose(task.jacobian @ qdd + task.bias_acceleration, e_ddot, atol=2e-6)
        # Without the trocar's motion the bias differs: the moving-trocar terms matter.
        still = trocar_error_2d(robot, q0, x0, qd=qd)
        assert np.linalg.norm(still.bias_acceleration - task.bias_acceleration) > 1e-3


@pytest.mark.parametrize(
    "p_tr, match",
    [
        ([np.nan, 0.0, 0.0], "not finite"),
        ([0.1, 0.2], "3-vector"),
    ],
)
def test_bad_trocar_point_raises(robot, p_tr, match):
    with pytest.raises(ConfigurationError, match=match):
        trocar_geometry(robot, Q_NOM, p_tr)
    with pytest.raises(ConfigurationError, match=match):
        trocar_error_2d(robot, Q_NOM, p_tr)


def test_nan_joint_position_raises(robot):
    with pytest.raises(ConfigurationError, match="q is not finite"):
        trocar_geometry(robot, [0, np.nan, 0, 0, 0], [0.6, 0.0, -0.3])
