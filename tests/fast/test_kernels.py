"""The compiled model terms against Pinocchio (trocar.Robot) and against finite differences."""

from __future__ import annotations

import numpy as np
import pytest

import trocar.fast.kernels as kernels
from tests.fast.conftest import random_state
from trocar.fast.chain import pack_robot
from trocar.fast.workspace import Workspace
from trocar.instrument import trocar_geometry

TOL = 1e-10


def _close(a, b, tol=TOL):
    a = np.asarray(a)
    b = np.asarray(b)
    scale = max(1.0, float(np.max(np.abs(b))))
    err = float(np.max(np.abs(a - b))) / scale
    assert err <= tol, f"max error {err:.3e} (scaled) > {tol}:\n{a}\nvs\n{b}"


def _terms(robot, q, qd, p_tr):
    ws = Workspace(robot.nq)
    kernels.chain_terms(pack_robot(robot).rows, q, qd, p_tr, ws.array)
    return ws


def test_terms_match_pinocchio(robot):
    rng = np.random.default_rng(1)
    for _ in range(20):
        q, qd = random_state(robot, rng, speed=2.0)
        p_tr = robot.tip_position(q) + rng.normal(scale=0.1, size=3)
        ws = _terms(robot, q, qd, p_tr)
        _close(ws.A, robot.mass_matrix(q))
        _close(ws.nle, robot.nonlinear_effects(q, qd))
        _close(ws.gravity, robot.gravity(q))
        _close(ws.coriolis_centrifugal, robot.coriolis_centrifugal(q, qd))
        _close(ws.tip, robot.tip_position(q))
        _close(ws.tip_jacobian, robot.tip_jacobian(q))
        _close(ws.tip_velocity, robot.tip_velocity(q, qd))
        _close(ws.tip_bias_acceleration, robot.tip_bias_acceleration(q, qd))
        line = robot.instrument_line(q)
        _close(ws.instrument_origin, line.origin_in_base)
        _close(ws.instrument_direction, line.direction_in_base)
        geo = trocar_geometry(robot, q, p_tr)
        _close(ws.projection, geo.projection_in_base)
        _close(ws.trocar_error, geo.error_in_base)
        _close(ws.gradient, geo.gradient)
        assert abs(ws.distance - geo.distance) <= TOL
        assert abs(ws.depth - geo.depth) <= TOL


def test_link_frames_match_pinocchio(robot):
    import pinocchio as pin

    rng = np.random.default_rng(2)
    q, qd = random_state(robot, rng)
    ws = _terms(robot, q, qd, np.zeros(3))
    data = robot.new_data()
    pin.forwardKinematics(robot.model, data, q)
    for j in range(robot.nq):
        _close(ws.joint_rotation(j), data.oMi[j + 1].rotation)
        _close(ws.joint_position(j), data.oMi[j + 1].translation)


def test_gradient_matches_finite_differences(robot):
    """∇φ of the kernel against central differences of φ = D² computed by the kernel itself."""
    rng = np.random.default_rng(4)
    q, qd = random_state(robot, rng)
    p_tr = robot.tip_position(q) + rng.normal(scale=0.05, size=3)
    grad = _terms(robot, q, qd, p_tr).gradient.copy()
    h = 1e-6
    fd = np.empty(robot.nq)
    for j in range(robot.nq):
        e = np.zeros(robot.nq)
        e[j] = h
        fp = _terms(robot, q + e, qd, p_tr).distance ** 2
        fm = _terms(robot, q - e, qd, p_tr).distance ** 2
        fd[j] = (fp - fm) / (2 * h)
    np.testing.assert_allclose(grad, fd, rtol=1e-6, atol=1e-9)


def test_bias_acceleration_matches_finite_differences(robot):
    """J̇ q̇ = d/dt (J q̇) along q(t) = q + t q̇ (q̇ constant): a second, Pinocchio-free check."""
    rng = np.random.default_rng(5)
    q, qd = random_state(robot, rng)
    jdqd = _terms(robot, q, qd, np.zeros(3)).tip_bias_acceleration.copy()
    h = 1e-6
    vp = _terms(robot, q + h * qd, qd, np.zeros(3)).tip_velocity.copy()
    vm = _terms(robot, q - h * qd, qd, np.zeros(3)).tip_velocity.copy()
    np.testing.assert_allclose(jdqd, (vp - vm) / (2 * h), rtol=1e-6, atol=1e-7)


@pytest.mark.parametrize("m", [1, 2, 3, 5, 6])
def test_min_eigenvalue_matches_lapack(m):
    rng = np.random.default_rng(m)
    for scale in (1.0, 1e-8):
        B = rng.normal(size=(m, m))
        S = B @ B.T + scale * np.diag(rng.uniform(0, 1, m))
        X = np.zeros((2 * m, 8))
        X[:m, :m] = S
        got = kernels.min_eigenvalue(X, 0, m, m)
        want = np.linalg.eigvalsh(S)[0]
        assert abs(got - want) <= 1e-12 * np.linalg.norm(S, 2), (got, want)


def test_pack_chain_rejects_bad_input():
    from trocar.errors import ConfigurationError
    from trocar.fast.chain import pack_chain

    good = dict(
        placements=np.eye(4)[None],
        sigma=[0],
        mass=[1.0],
        first_moment=[[0, 0, 0]],
        inertia_origin=[np.eye(3)],
        armature=[0.0],
        fv=[0.0],
        fs=[0.0],
        tool_placement=np.eye(4),
        gravity=[0, 0, -9.81],
    )
    tool = np.eye(4)
    tool[2, 3] = 0.3
    pack_chain(**{**good, "tool_placement": tool})
    with pytest.raises(ConfigurationError, match="sigma"):
        pack_chain(**{**good, "sigma": [2], "tool_placement": tool})
    with pytest.raises(ConfigurationError, match="no direction"):
        pack_chain(**good)
    bad = np.eye(4)[None].copy()
    bad[0, 0, 0] = 2.0
    with pytest.raises(ConfigurationError, match="not a rotation"):
        pack_chain(**{**good, "placements": bad, "tool_placement": tool})
