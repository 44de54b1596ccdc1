"""Dynamics of the robot model against independent derivations.

- ``tests/robot/newton_euler.py``: Khalil's recursive Newton–Euler in NumPy, from the DH rows and
  the SYMORO parameters (no Pinocchio): A, b, g, τ at random configurations.
- A sympy Euler–Lagrange model (A from the kinetic energy written with the link Jacobians, g from
  the potential energy), b from the Christoffel symbols of that A.
- b against the Christoffel symbols of Robot.mass_matrix; A symmetric positive definite within the
  joint limits; energy conserved in frictionless free motion and dissipated by FV otherwise;
  forward ∘ inverse dynamics = identity; friction.
- Hand-derived entries of A and g.

All of it on the PUBLISHED (physically inconsistent) D2M2 parameters: none of these methods needs
consistency.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import trocar
from tests.robot.newton_euler import NewtonEuler
from trocar.robot import dh
from trocar.robot.inertia import check_description

G0 = 9.81
TOTAL_MASS = 17.122 + 7.726 + 1.654 + 6.123 + 0.3  # 32.925 kg


@pytest.fixture(scope="module")
def robot():
    return trocar.load_robot("d2m2")


@pytest.fixture(scope="module")
def ne(robot):
    return NewtonEuler(robot.description)


def random_states(robot, n, seed, speed=2.0):
    rng = np.random.default_rng(seed)
    q = rng.uniform(robot.q_min, robot.q_max, size=(n, robot.nq))
    qd = rng.uniform(-speed, speed, size=(n, robot.nq))
    qdd = rng.uniform(-5.0, 5.0, size=(n, robot.nq))
    return q, qd, qdd


def test_published_parameters_are_inconsistent(robot):
    """The premise of the file: what follows runs on parameters a physics engine would refuse."""
    bad = [c.link for c in check_description(robot.description) if not c.consistent]
    assert {2, 4, 5} <= set(bad)
    assert not robot.is_repaired


# -- Newton–Euler ----------------------------------------------------------------------------


def test_newton_euler_matches_robot(robot, ne):
    q, qd, qdd = random_states(robot, 30, seed=0)
    err = {"A": 0.0, "b": 0.0, "g": 0.0, "tau": 0.0}
    for x, v, a in zip(q, qd, qdd, strict=True):
        A = ne.mass_matrix(x)
        err["A"] = max(err["A"], np.abs(A - robot.mass_matrix(x)).max())
        err["b"] = max(err["b"], np.abs(ne.coriolis(x, v) - robot.coriolis_centrifugal(x, v)).max())
        err["g"] = max(err["g"], np.abs(ne.gravity_torque(x) - robot.gravity(x)).max())
        # armature counted once: NE adds IA q̈ exactly once
        err["tau"] = max(
            err["tau"], np.abs(ne.tau(x, v, a) - robot.inverse_dynamics(x, v, a)).max()
        )
        np.testing.assert_allclose(
            robot.nonlinear_effects(x, v), ne.tau(x, v, np.zeros(5)), rtol=0, atol=1e-10
        )
    # |A| ~ 37 kg, |g| ~ 323 N, |b| ~ 10 N: 1e-10 is round-off
    assert max(err.values()) < 1e-10, err


def test_newton_euler_mass_matrix_is_symmetric(robot, ne):
    """NE builds A column by column with no symmetry assumed: its symmetry is a check of NE."""
    for x in random_states(robot, 10, seed=1)[0]:
        A = ne.mass_matrix(x)
        np.testing.assert_allclose(A, A.T, atol=1e-12)


def test_newton_euler_sees_the_armature(robot, ne):
    """Independent of Pinocchio's armature handling: A − A(without IA) = diag(IA)."""
    no_rotor = [dataclasses.replace(j.inertia, IA=0.0) for j in robot.description.joints]
    bare = NewtonEuler(robot.description.with_inertias(no_rotor, "test: IA = 0"))
    x = random_states(robot, 1, seed=2)[0][0]
    np.testing.assert_allclose(
        ne.mass_matrix(x) - bare.mass_matrix(x), np.diag(robot.description.armature), atol=1e-14
    )


# -- hand-derived entries --------------------------------------------------------------------


def test_hand_derived_entries(robot):
    """The vertical axis carries the whole robot: A11 = ΣM + IA1 and g1 = ΣM g0 everywhere; the
    vertical axes 2 and 3 feel no gravity and are not coupled to the vertical translation;
    A55 = ZZ5 + IA5 (inertia of link 5 about its own axis); A44 = ZZ4 + IA4 + XX5 cos² q5
    (z4 is (cos q5, −sin q5, 0) in frame 5 and YY5 = XY5 = 0). At q = 0, x4 = z0, y4 = −y0,
    z4 = x0: MS4 = (−2.109, 0.075, 0) in the base and its gravity moment about x0 gives
    g4 = 0.075 g0; y5 = z0, so link 5's first moment (0, −0.075, 0) is vertical and g5 = 0."""
    for x in random_states(robot, 20, seed=3)[0]:
        A = robot.mass_matrix(x)
        g = robot.gravity(x)
        assert A[0, 0] == pytest.approx(TOTAL_MASS + 4.0, abs=1e-10)
        assert g[0] == pytest.approx(TOTAL_MASS * G0, abs=1e-9)
        assert abs(A[0, 1]) < 1e-12 and abs(A[0, 2]) < 1e-12
        assert abs(g[1]) < 1e-12 and abs(g[2]) < 1e-12
        assert A[4, 4] == pytest.approx(0.0187 + 0.0025, abs=1e-14)
        assert A[3, 3] == pytest.approx(0.0117 + 0.0025 + 0.018 * math.cos(x[4]) ** 2, abs=1e-14)
    g0 = robot.gravity(np.zeros(5))
    assert g0[3] == pytest.approx(0.075 * G0, abs=1e-12)
    assert abs(g0[4]) < 1e-12


# -- sympy Euler–Lagrange --------------------------------------------------------------------


@pytest.fixture(scope="module")
def lagrange(robot):
    """A(q) and g(q) of the full chain by Euler–Lagrange in sympy, lambdified.

    T_j = ½ M v·v + v·(ω × MS) + ½ ωᵀ J ω (all in the base frame, about the frame origin),
    v = J_v q̇ with J_v = ∂p/∂q, ω = J_ω q̇ with the columns of J_ω read from (∂R/∂q_k) Rᵀ;
    U = −Σ gᵀ (M p + R MS); A = ∂²T/∂q̇², g = ∂U/∂q."""
    sp = pytest.importorskip("sympy")
    d = robot.description
    n = d.nq
    q = sp.symbols(f"q1:{n + 1}")

    def rx(a):
        return sp.Matrix([[1, 0, 0], [0, sp.cos(a), -sp.sin(a)], [0, sp.sin(a), sp.cos(a)]])

    def rz(a):
        return sp.Matrix([[sp.cos(a), -sp.sin(a), 0], [sp.sin(a), sp.cos(a), 0], [0, 0, 1]])

    def exact(angle):  # the DH angles of D2M2 are multiples of pi/2: keep them exact
        return sp.nsimplify(angle / math.pi) * sp.pi

    R, p = sp.eye(3), sp.zeros(3, 1)
    A, U = sp.zeros(n, n), sp.Integer(0)
    g_vec = sp.Matrix(d.gravity)
    for k, j in enumerate(d.joints):
        theta = exact(j.theta) + (0 if j.is_prismatic else q[k])
        r = j.r + (q[k] if j.is_prismatic else 0)
        Rj = rx(exact(j.alpha)) * rz(theta)
        p = p + R * (rx(exact(j.alpha)) * sp.Matrix([j.d, 0, 0]) + Rj * sp.Matrix([0, 0, r]))
        R = R * Rj
        Jv = p.jacobian(q)
        Jw = sp.Matrix.hstack(
            *[(lambda W: sp.Matrix([W[2, 1], W[0, 2], W[1, 0]]))(R.diff(qk) * R.T) for qk in q]
        )
        inertia = j.inertia
        MS = R * sp.Matrix(inertia.first_moment.tolist())
        S = sp.Matrix([[0, -MS[2], MS[1]], [MS[2], 0, -MS[0]], [-MS[1], MS[0], 0]])
        J0 = R * sp.Matrix(inertia.inertia_origin.tolist()) * R.T
        # v·(ω × MS) = −vᵀ Ŝ(MS) ω
        A += inertia.M * Jv.T * Jv - Jv.T * S * Jw + Jw.T * S * Jv + Jw.T * J0 * Jw
        U += -(g_vec.T * (inertia.M * p + MS))[0]
    A += sp.diag(*d.armature.tolist())
    G = sp.Matrix([U]).jacobian(q).T
    f_A = sp.lambdify([q], A, "numpy", cse=True)
    f_g = sp.lambdify([q], G, "numpy", cse=True)
    f_U = sp.lambdify([q], U, "numpy", cse=True)
    return (
        lambda x: np.array(f_A(x), dtype=float),
        lambda x: np.array(f_g(x), dtype=float).ravel(),
        lambda x: float(f_U(x)),
    )


def christoffel_b(mass_matrix, q, qd, eps=1e-6):
    """b_i = Σ_jk (∂A_ij/∂q_k − ½ ∂A_jk/∂q_i) q̇_j q̇_k, ∂A/∂q by central differences."""
    n = len(q)
    dA = [(mass_matrix(q + eps * e) - mass_matrix(q - eps * e)) / (2 * eps) for e in np.eye(n)]
    return np.array(
        [sum(dA[k][i] @ qd * qd[k] for k in range(n)) - 0.5 * qd @ dA[i] @ qd for i in range(n)]
    )


def test_lagrange_matches_robot(robot, lagrange):
    f_A, f_g, f_U = lagrange
    q, qd, _ = random_states(robot, 10, seed=4)
    err_A = err_g = err_U = err_b = 0.0
    U_offset = None
    for x, v in zip(q, qd, strict=True):
        err_A = max(err_A, np.abs(f_A(x) - robot.mass_matrix(x)).max())
        err_g = max(err_g, np.abs(f_g(x) - robot.gravity(x)).max())
        offset = robot.potential_energy(x) - f_U(x)
        U_offset = offset if U_offset is None else U_offset
        err_U = max(err_U, abs(offset - U_offset))
        err_b = max(
            err_b, np.abs(christoffel_b(f_A, x, v) - robot.coriolis_centrifugal(x, v)).max()
        )
    assert err_A < 1e-10, err_A
    assert err_g < 1e-10, err_g
    assert err_U < 1e-10 and abs(U_offset) < 1e-10, (err_U, U_offset)  # same zero: base origin
    assert err_b < 1e-7, err_b  # finite differences of A


# -- b against the Christoffel symbols of A --------------------------------------------------


def test_coriolis_is_christoffel_of_mass_matrix(robot):
    q, qd, _ = random_states(robot, 20, seed=5)
    worst = 0.0
    for x, v in zip(q, qd, strict=True):
        b = robot.coriolis_centrifugal(x, v)
        worst = max(worst, np.abs(christoffel_b(robot.mass_matrix, x, v) - b).max())
        # b is quadratic in q̇
        np.testing.assert_allclose(robot.coriolis_centrifugal(x, 3 * v), 9 * b, atol=1e-11)
    assert worst < 1e-7, worst


def test_skew_symmetry_of_adot_minus_2c(robot):
    """q̇ᵀ (Ȧ − 2C) q̇ = 0 with C q̇ = b, i.e. q̇ᵀ b = ½ q̇ᵀ Ȧ q̇ (the power of b is zero)."""
    q, qd, _ = random_states(robot, 20, seed=6)
    for x, v in zip(q, qd, strict=True):
        h = 1e-6
        Adot = (robot.mass_matrix(x + h * v) - robot.mass_matrix(x - h * v)) / (2 * h)
        assert v @ robot.coriolis_centrifugal(x, v) == pytest.approx(0.5 * v @ Adot @ v, abs=1e-8)


# -- A symmetric positive definite -----------------------------------------------------------


def test_mass_matrix_spd_within_limits(robot):
    rng = np.random.default_rng(7)
    qs = rng.uniform(robot.q_min, robot.q_max, size=(2000, robot.nq))
    # corners of the box too (q1 and q2 do not enter A, q3..q5 at their limits)
    limits = zip(robot.q_min, robot.q_max, strict=True)
    corners = np.array(np.meshgrid(*[[lo, hi] for lo, hi in limits]))
    qs = np.vstack([qs, corners.reshape(robot.nq, -1).T])
    lam_min = np.inf
    for x in qs:
        A = robot.mass_matrix(x)
        assert np.array_equal(A, A.T)
        lam_min = min(lam_min, np.linalg.eigvalsh(A)[0])
    # A depends on q3, q4, q5 only: polish the worst sample by a bounded local minimisation
    from scipy.optimize import minimize

    worst = qs[np.argmin([np.linalg.eigvalsh(robot.mass_matrix(x))[0] for x in qs])]
    res = minimize(
        lambda y: np.linalg.eigvalsh(robot.mass_matrix(np.r_[worst[:2], y]))[0],
        worst[2:],
        bounds=list(zip(robot.q_min[2:], robot.q_max[2:], strict=True)),
    )
    print(
        f"\nmin eigenvalue of A(q): {lam_min:.4g} over {len(qs)} configurations, {res.fun:.4g} "
        f"at q3..q5 = {np.round(res.x, 3)} (local minimisation within the limits)"
    )
    # positive definite, thanks to the rotor inertias; about 1.8e-3 kg·m² at the worst
    assert res.fun <= lam_min + 1e-12
    assert res.fun > 1e-3


# -- energy ----------------------------------------------------------------------------------


def rk4(f, y, dt, steps):
    out = [y]
    for _ in range(steps):
        k1 = f(y)
        k2 = f(y + 0.5 * dt * k1)
        k3 = f(y + 0.5 * dt * k2)
        k4 = f(y + dt * k3)
        y = y + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        out.append(y)
    return np.array(out)


def independent_potential(robot, q):
    """U = −Σ gᵀ (M p_j + R_j MS_j) from the NumPy DH frames [J]."""
    g = np.array(robot.description.gravity)
    frames = dh.forward_kinematics(robot.description, q)
    return -sum(
        g @ (j.inertia.M * T[:3, 3] + T[:3, :3] @ j.inertia.first_moment)
        for j, T in zip(robot.description.joints, frames[:-1], strict=True)
    )


def test_energies_match_independent_formulas(robot, ne):
    q, qd, _ = random_states(robot, 10, seed=8)
    for x, v in zip(q, qd, strict=True):
        assert robot.potential_energy(x) == pytest.approx(
            independent_potential(robot, x), abs=1e-10
        )
        assert robot.kinetic_energy(x, v) == pytest.approx(
            0.5 * v @ ne.mass_matrix(x) @ v, abs=1e-10
        )


def free_motion(robot, with_friction, duration=1.0, dt=5e-4):
    n = robot.nq
    zero = np.zeros(n)

    def f(y):
        q, qd = y[:n], y[n:]
        return np.concatenate([qd, robot.forward_dynamics(q, qd, zero, with_friction)])

    q0 = np.array([0.0, 0.3, -1.2, 0.4, -0.5])
    qd0 = np.array([0.2, 1.0, -1.5, 2.0, 2.5])
    traj = rk4(f, np.concatenate([q0, qd0]), dt, round(duration / dt))
    kinetic = np.array([robot.kinetic_energy(y[:n], y[n:]) for y in traj])
    potential = np.array([robot.potential_energy(y[:n]) for y in traj])
    return traj, kinetic, potential, dt


def test_energy_conserved_without_friction(robot):
    traj, kinetic, potential, _ = free_motion(robot, with_friction=False)
    energy = kinetic + potential
    drift = np.abs(energy - energy[0]).max()
    # relative to the kinetic energy at the start (the potential's zero is arbitrary)
    rel = drift / kinetic[0]
    print(f"\nfrictionless free motion, 1 s RK4 dt=0.5 ms: relative energy drift {rel:.3g}")
    assert rel < 1e-6, rel
    # and the motion is not trivial: energy is exchanged between T and U
    assert np.ptp(kinetic) > 0.5 * kinetic[0]
    assert np.ptp(traj[:, 4]) > 0.5


def test_energy_dissipated_by_viscous_friction(robot):
    traj, kinetic, potential, dt = free_motion(robot, with_friction=True)
    energy = kinetic + potential
    assert np.all(np.diff(energy) <= 1e-9 * kinetic[0]), np.diff(energy).max()
    # dE/dt = −q̇ᵀ FV q̇: the loss is the integral of the friction power (trapezoid)
    power = np.array([y[5:] @ (robot.description.fv * y[5:]) for y in traj])
    dissipated = np.sum(0.5 * (power[1:] + power[:-1])) * dt
    assert energy[0] - energy[-1] == pytest.approx(dissipated, rel=1e-5)
    assert energy[0] - energy[-1] > 0.05 * kinetic[0]


# -- forward / inverse dynamics and friction -------------------------------------------------


def test_forward_inverse_dynamics_identity(robot):
    q, qd, qdd = random_states(robot, 20, seed=9)
    rng = np.random.default_rng(10)
    for x, v, a in zip(q, qd, qdd, strict=True):
        for with_friction in (False, True):
            tau = robot.inverse_dynamics(x, v, a, with_friction=with_friction)
            np.testing.assert_allclose(
                robot.forward_dynamics(x, v, tau, with_friction=with_friction), a, atol=1e-9
            )
        tau = rng.uniform(-50, 50, robot.nq)
        a2 = robot.forward_dynamics(x, v, tau, with_friction=True)
        np.testing.assert_allclose(
            robot.inverse_dynamics(x, v, a2, with_friction=True), tau, atol=1e-9
        )
        # and both are A q̈ + b + g (+ friction), armature counted once
        A, nle = robot.mass_matrix(x), robot.nonlinear_effects(x, v)
        np.testing.assert_allclose(robot.inverse_dynamics(x, v, a), A @ a + nle, atol=1e-10)
        np.testing.assert_allclose(
            robot.forward_dynamics(x, v, tau, with_friction=False),
            np.linalg.solve(A, tau - nle),
            atol=1e-9,
        )


def test_friction(robot):
    fv = np.array([1.0, 0.9, 0.5, 0.05, 0.05])
    qd = np.array([0.3, -2.0, 0.0, 1.0, -0.1])
    np.testing.assert_allclose(robot.friction(qd), fv * qd, atol=1e-15)  # FS = 0 on D2M2
    # a robot with Coulomb friction
    fs = np.array([5.0, 1.0, 0.5, 0.2, 0.1])
    links = [
        dataclasses.replace(j.inertia, FS=s)
        for j, s in zip(robot.description.joints, fs, strict=True)
    ]
    coulomb = trocar.load_robot(robot.description.with_inertias(links, "test: FS set"))
    np.testing.assert_allclose(
        coulomb.friction(qd), fv * qd + fs * np.array([1, -1, 0, 1, -1]), atol=1e-15
    )
    # the plant subtracts it: forward dynamics with friction = without, with τ − friction
    x = np.array([0.0, 0.3, -1.0, 0.2, 0.4])
    tau = np.array([300.0, 1.0, -2.0, 0.5, 0.1])
    np.testing.assert_allclose(
        coulomb.forward_dynamics(x, qd, tau),
        coulomb.forward_dynamics(x, qd, tau - coulomb.friction(qd), with_friction=False),
        atol=1e-12,
    )
    assert np.array_equal(robot.friction(np.zeros(5)), np.zeros(5))
