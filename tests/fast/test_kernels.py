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


def _spd(rng, n):
    B = rng.normal(size=(n, n))
    return B @ B.T + n * np.eye(n)


@pytest.mark.parametrize("n", [2, 5, 7])
def test_fused_factor_and_solves_are_the_separate_ones_bit_for_bit(n):
    """The loop's fused kernels (factor with the forward substitution; several right-hand sides
    in one pass) do the operations of the separate factor and solves in the same order: the same
    bits, and the solution of A x = b."""
    rng = np.random.default_rng(n)
    A = _spd(rng, n)
    b = rng.normal(size=n)
    ra, rl, rv = kernels.rows(n)[0], kernels.rows(n)[1], kernels.rows(n)[6]
    X = kernels.workspace(n)
    X[ra : ra + n, :n] = A
    X[rv, :n] = b
    assert kernels._cholesky(X, ra, rl, n)
    kernels._cho_solve(X, rl, n, rv, 0, 0, 1)
    Xf = kernels.workspace(n)
    Xf[rv, :n] = b
    assert kernels._cholesky_forward(np.ascontiguousarray(A), 0, Xf, rl, n, rv)
    kernels._cho_back(Xf, rl, n, rv, 0, 0, 1)
    assert np.array_equal(Xf[rl : rl + n, :n], X[rl : rl + n, :n])
    assert np.array_equal(Xf[rv, :n], X[rv, :n])
    np.testing.assert_allclose(X[rv, :n], np.linalg.solve(A, b), rtol=1e-12, atol=1e-14)
    # several columns at once against one at a time
    m = 3
    ry = kernels.rows(n)[3]
    B = rng.normal(size=(n, m))
    X[ry : ry + n, :m] = B
    kernels._cho_solve_columns(X, rl, n, ry, 0, m)
    for c in range(m):
        X[rv + 1, :n] = B[:, c]
        kernels._cho_solve(X, rl, n, rv + 1, 0, 0, 1)
        assert np.array_equal(X[ry : ry + n, c], X[rv + 1, :n])
    np.testing.assert_allclose(X[ry : ry + n, :m], np.linalg.solve(A, B), rtol=1e-12, atol=1e-14)
    # not positive definite: refused
    A[n - 1, n - 1] = -1.0
    assert not kernels._cholesky_forward(np.ascontiguousarray(A), 0, Xf, rl, n, rv)


def test_paired_observer_solve_is_two_single_solves_bit_for_bit(d2m2):
    """The observer's two accelerations (at its estimate and where the law ran), solved in one
    interleaved pass, are the two separate solves' bits (friction on)."""
    from trocar.fast import loop_kernels as LK

    P = np.ascontiguousarray(pack_robot(d2m2).rows)
    n = d2m2.nq
    rng = np.random.default_rng(7)
    rr = kernels.rows(n)[6] + kernels.V_T3
    Xa, Xb = kernels.workspace(n), kernels.workspace(n)
    for X in (Xa, Xb):
        q, qd = random_state(d2m2, rng)
        kernels.chain_dynamics(P, q, qd, X)
        assert kernels._cholesky(X, kernels.rows(n)[0], kernels.rows(n)[1], n)
    V = np.zeros((LK.OBS_ROWS, n))
    V[LK.O_QD] = rng.normal(size=n)
    V[LK.O_QDM] = rng.normal(size=n)
    tau = rng.normal(size=n)
    LK._solve_factored_pair(P, Xa, LK.O_QD, Xb, LK.O_QDM, V, tau, True, rr, n)
    pair = Xa[rr, :n].copy(), Xb[rr, :n].copy()
    LK._solve_factored(P, Xa, V, LK.O_QD, tau, True, rr, n)
    LK._solve_factored(P, Xb, V, LK.O_QDM, tau, True, rr, n)
    assert np.array_equal(pair[0], Xa[rr, :n]) and np.array_equal(pair[1], Xb[rr, :n])
    ra, rv = kernels.rows(n)[0], kernels.rows(n)[6]
    for X, row, x in ((Xa, LK.O_QD, pair[0]), (Xb, LK.O_QDM, pair[1])):
        f = [LK._friction(P, i, V[row, i], 0.0) for i in range(n)]
        rhs = tau - np.array(f) - X[rv + kernels.V_NLE, :n]
        np.testing.assert_allclose(X[ra : ra + n, :n] @ x, rhs, rtol=1e-10, atol=1e-12)
