"""The compiled model terms against Pinocchio (trocar.Robot) and against finite differences."""

from __future__ import annotations

import math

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


def _reference_cholesky_solve(A, b):
    """Cholesky factor and solve in plain Python floats (IEEE double), in the order of operations
    the kernels are written to keep: the independent reference of the tests below."""
    n = len(b)
    L = [[0.0] * n for _ in range(n)]
    for j in range(n):
        s = float(A[j][j])
        for k in range(j):
            s -= L[j][k] * L[j][k]
        d = math.sqrt(s)
        L[j][j] = d
        inv = 1.0 / d
        for i in range(j + 1, n):
            s = float(A[i][j])
            for k in range(j):
                s -= L[i][k] * L[j][k]
            L[i][j] = s * inv
    x = [float(v) for v in b]
    for i in range(n):
        s = x[i]
        for k in range(i):
            s -= L[i][k] * x[k]
        x[i] = s * (1.0 / L[i][i])
    for i in range(n - 1, -1, -1):
        s = x[i]
        for k in range(i + 1, n):
            s -= L[k][i] * x[k]
        x[i] = s * (1.0 / L[i][i])
    return np.array(L), np.array(x)


@pytest.mark.parametrize("n", [2, 5, 7])
def test_factor_and_solves_are_the_reference_bit_for_bit(n):
    """Every way the kernels factor and solve (alone, the factor with the forward substitution
    fused, several right-hand sides in one pass) gives the bits of the plain-Python reference:
    the fused and interleaved forms change no number; and the solution is A⁻¹ b."""
    rng = np.random.default_rng(n)
    A = _spd(rng, n)
    B = rng.normal(size=(n, 3))
    L_ref, x_ref = _reference_cholesky_solve(A, B[:, 0])
    np.testing.assert_allclose(x_ref, np.linalg.solve(A, B[:, 0]), rtol=1e-12, atol=1e-14)
    ra, rl, ry, rv = (kernels.rows(n)[i] for i in (0, 1, 3, 6))
    X = kernels.workspace(n)
    X[ra : ra + n, :n] = A
    X[rv, :n] = B[:, 0]
    assert kernels._cholesky(X, ra, rl, n)
    assert np.array_equal(X[rl : rl + n, :n], L_ref)
    kernels._cho_solve(X, rl, n, rv, 0, 0, 1)
    assert np.array_equal(X[rv, :n], x_ref)
    Xf = kernels.workspace(n)
    Xf[rv, :n] = B[:, 0]
    assert kernels._cholesky_forward(np.ascontiguousarray(A), 0, Xf, rl, n, rv)
    kernels._cho_back(Xf, rl, n, rv, 0, 0, 1)
    assert np.array_equal(Xf[rl : rl + n, :n], L_ref)
    assert np.array_equal(Xf[rv, :n], x_ref)
    X[ry : ry + n, :3] = B
    kernels._cho_solve_columns(X, rl, n, ry, 0, 3)
    for c in range(3):
        assert np.array_equal(X[ry : ry + n, c], _reference_cholesky_solve(A, B[:, c])[1])
    A[n - 1, n - 1] = -1.0  # not positive definite: refused
    assert not kernels._cholesky_forward(np.ascontiguousarray(A), 0, Xf, rl, n, rv)


def test_paired_observer_solve_is_two_single_solves_bit_for_bit(d2m2):
    """The observer's two accelerations (at its estimate and where the law ran), solved in one
    interleaved pass, are the two separate solves' bits (friction on)."""
    from trocar.fast import chain
    from trocar.fast import loop_kernels as LK

    P = np.ascontiguousarray(pack_robot(d2m2).rows)
    P[:-1, chain.FS] = 0.5  # Coulomb friction too (D2M2's is viscous only)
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
