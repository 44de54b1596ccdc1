"""Eq. (15), both readings: the decoupling identity and the closed-form joint acceleration on an
exact model, checked with ABA (a different algorithm from the law's CRBA + Cholesky) and with
finite differences of the tip position; options, bad inputs and singular configurations."""

from __future__ import annotations

import json

import numpy as np
import pytest

import trocar
from trocar.control import LAWS, DecouplingLaw, Reference, law_names, make_law
from trocar.control.decoupling import damped_task_inertia
from trocar.errors import ConfigurationError, TrocarError

Q_NOM = np.array([0.0, np.pi / 4, -np.pi / 2, 0.0, 0.0])
READINGS = ["decoupling-literal", "decoupling-compensated"]
# Found by minimising the smallest singular value of the tip Jacobian: rank 2 here.
Q_SINGULAR = np.array([-0.0324504356, -0.674363204, 0.0, 0.193145779, np.pi / 2])


@pytest.fixture(scope="module")
def robot():
    return trocar.load_robot("d2m2")


def _cases(robot, n, seed=0):
    """Random (q, q̇, reference) around the nominal posture, the trocar up to 2 cm off the line."""
    rng = np.random.default_rng(seed)
    cases = []
    for _ in range(n):
        q = Q_NOM + rng.uniform(-1, 1, 5) * np.array([0.1, 0.5, 0.5, 0.5, 0.5])
        qd = rng.normal(0, 0.5, 5)
        line = robot.instrument_line(q)
        p_tr = line.origin_in_base + 0.28 * line.direction_in_base + rng.normal(0, 0.01, 3)
        ref = Reference(
            line.tip_in_base + rng.normal(0, 0.005, 3),
            rng.normal(0, 0.1, 3),
            rng.normal(0, 0.3, 3),
            p_tr,
            rng.normal(0, 0.01, 3),
        )
        cases.append((q, qd, ref))
    return cases


def _xdd_star(robot, q, qd, ref, kp=3000.0, kd=25.0):
    x = robot.tip_position(q)
    xd = robot.tip_jacobian(q) @ qd
    return ref.xdd_d + kd * (ref.xd_d - xd) + kp * (ref.x_d - x)


def _opspace(robot, q):
    """Λ and J̄ by explicit inverses (a different path from the law's Cholesky and eigh)."""
    J = robot.tip_jacobian(q)
    Ainv = np.linalg.inv(robot.mass_matrix(q))
    Lambda = np.linalg.inv(J @ Ainv @ J.T)
    return J, Ainv, Lambda, Ainv @ J.T @ Lambda


@pytest.mark.parametrize("name", READINGS)
def test_decoupling_identity_on_an_exact_model(robot, name):
    """J q̈ + J̇ q̇ = Ẍ* with q̈ from ABA, to 1e-9, whatever the null-space torque."""
    law = make_law(name, robot)
    for q, qd, ref in _cases(robot, 8):
        tau = law.compute(q, qd, ref).tau
        qdd = robot.forward_dynamics(q, qd, tau, with_friction=False)
        tip_acc = robot.tip_jacobian(q) @ qdd + robot.tip_bias_acceleration(q, qd)
        target = _xdd_star(robot, q, qd, ref)
        np.testing.assert_allclose(
            tip_acc, target, rtol=0, atol=1e-9 * max(1, np.abs(target).max())
        )


@pytest.mark.parametrize("name", READINGS)
def test_tip_acceleration_by_finite_differences_of_the_tip_position(robot, name):
    """The same identity without Pinocchio's J̇q̇: ẍ(0) of x(q0 + q̇ t + ½ q̈ t²) by central FD."""
    law = make_law(name, robot)
    h = 1e-4
    for q, qd, ref in _cases(robot, 3, seed=1):
        qdd = robot.forward_dynamics(q, qd, law.compute(q, qd, ref).tau, with_friction=False)

        def x(t, q=q, qd=qd, qdd=qdd):
            return robot.tip_position(q + qd * t + 0.5 * qdd * t * t)

        acc = (x(h) - 2 * x(0) + x(-h)) / (h * h)
        target = _xdd_star(robot, q, qd, ref)
        np.testing.assert_allclose(acc, target, rtol=0, atol=1e-5 * max(1, np.abs(target).max()))


@pytest.mark.parametrize("name", READINGS)
def test_closed_form_joint_acceleration(robot, name):
    """q̈ = J̄ (Ẍ* − J̇q̇) + (I − J̄J) A⁻¹ (α∇φ − b − g) literal; (I − J̄J) A⁻¹ α∇φ compensated."""
    alpha = -4600.0
    law = make_law(name, robot, alpha=alpha)
    for q, qd, ref in _cases(robot, 6, seed=2):
        qdd = robot.forward_dynamics(q, qd, law.compute(q, qd, ref).tau, with_friction=False)
        J, Ainv, _, Jbar = _opspace(robot, q)
        grad = trocar.instrument.trocar_geometry(robot, q, ref.p_tr).gradient
        null = alpha * grad
        if name == "decoupling-literal":
            null = null - robot.coriolis_centrifugal(q, qd) - robot.gravity(q)
        xdd = _xdd_star(robot, q, qd, ref) - robot.tip_bias_acceleration(q, qd)
        expected = Jbar @ xdd + (np.eye(5) - Jbar @ J) @ Ainv @ null
        np.testing.assert_allclose(qdd, expected, rtol=1e-9, atol=1e-9 * np.abs(expected).max())


def test_the_two_readings_differ_by_the_projected_nonlinear_effects(robot):
    literal, compensated = (make_law(n, robot) for n in READINGS)
    for q, qd, ref in _cases(robot, 3, seed=3):
        J, Ainv, Lambda, Jbar = _opspace(robot, q)
        h = robot.nonlinear_effects(q, qd)
        diff = compensated.compute(q, qd, ref).tau - literal.compute(q, qd, ref).tau
        np.testing.assert_allclose(
            diff, (np.eye(5) - J.T @ Jbar.T) @ h, atol=1e-9 * np.abs(h).max()
        )
        assert np.linalg.norm(diff) > 1.0  # the null-space gravity is large on D2M2


@pytest.mark.parametrize("name", READINGS)
def test_tip_acceleration_does_not_depend_on_alpha(robot, name):
    a, b = make_law(name, robot, alpha=-500.0), make_law(name, robot, alpha=-20000.0)
    for q, qd, ref in _cases(robot, 4, seed=4):
        qdd_a = robot.forward_dynamics(q, qd, a.compute(q, qd, ref).tau, with_friction=False)
        qdd_b = robot.forward_dynamics(q, qd, b.compute(q, qd, ref).tau, with_friction=False)
        J = robot.tip_jacobian(q)
        np.testing.assert_allclose(
            J @ qdd_a, J @ qdd_b, rtol=0, atol=1e-9 * np.abs(J @ qdd_a).max()
        )
        assert np.linalg.norm(qdd_a - qdd_b) > 1e-3  # ... while the joint motion does


def test_posture_projector_annihilates_tip_accelerations(robot):
    """J A⁻¹ (I − Jᵀ J̄ᵀ) = 0, with J̄ from the law and A⁻¹ by explicit inverse."""
    law = make_law("decoupling-literal", robot)
    for q, qd, ref in _cases(robot, 4, seed=5):
        t = law.terms(q, qd, ref)
        J, Ainv, Lambda, Jbar = _opspace(robot, q)
        np.testing.assert_allclose(t.jbar, Jbar, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(t.task_inertia, Lambda, rtol=1e-9)
        P = np.eye(5) - J.T @ t.jbar.T
        assert np.abs(J @ Ainv @ P).max() < 1e-12
        assert np.abs(J @ Ainv @ t.tau_posture).max() < 1e-10 * max(1, np.abs(t.tau_posture).max())
        assert t.mobility_damping == 0.0
        # The two forms of eq. (13)/(15) agree.
        np.testing.assert_allclose(t.tau_task + t.tau_posture, t.tau, atol=1e-12)


def test_friction_compensation_restores_the_identity_with_friction_in_the_plant(robot):
    plain = make_law("decoupling-compensated", robot)
    comp = make_law("decoupling-compensated", robot, friction_compensation=True)
    assert comp.parameters()["friction_compensation"] is True
    assert plain.parameters()["friction_compensation"] is False
    for q, qd, ref in _cases(robot, 4, seed=6):
        target = _xdd_star(robot, q, qd, ref)
        J, bias = robot.tip_jacobian(q), robot.tip_bias_acceleration(q, qd)
        acc_comp = J @ robot.forward_dynamics(q, qd, comp.compute(q, qd, ref).tau) + bias
        acc_plain = J @ robot.forward_dynamics(q, qd, plain.compute(q, qd, ref).tau) + bias
        np.testing.assert_allclose(acc_comp, target, rtol=0, atol=1e-9 * np.abs(target).max())
        assert np.linalg.norm(acc_plain - target) > 1e-3


def test_saturation_is_counted(robot):
    q, qd, ref = _cases(robot, 1, seed=7)[0]
    free = make_law("decoupling-literal", robot).compute(q, qd, ref)
    assert free.n_saturated == 0
    np.testing.assert_array_equal(free.tau, free.tau_unsaturated)
    limit = 0.5 * np.abs(free.tau_unsaturated)
    limit[0] = 2 * abs(free.tau_unsaturated[0])  # one joint inside its limit
    out = make_law("decoupling-literal", robot, tau_limit=limit).compute(q, qd, ref)
    np.testing.assert_allclose(out.tau_unsaturated, free.tau_unsaturated)
    assert out.n_saturated == 4
    np.testing.assert_allclose(np.abs(out.tau[1:]), limit[1:])
    assert out.tau[0] == free.tau[0]
    assert np.all(np.sign(out.tau) == np.sign(free.tau))
    robot_limited = make_law("decoupling-literal", robot, tau_limit="robot")
    np.testing.assert_array_equal(robot_limited.tau_limit, robot.tau_max)
    assert robot_limited.parameters()["tau_limit"] == robot.tau_max.tolist()


@pytest.mark.parametrize(
    "field, what",
    [
        ("q", "joint position q"),
        ("qd", "joint velocity qd"),
        ("x_d", "tip position x_d"),
        ("xd_d", "tip velocity xd_d"),
        ("xdd_d", "tip acceleration xdd_d"),
        ("p_tr", "trocar point p_tr"),
        ("pd_tr", "trocar velocity pd_tr"),
    ],
)
def test_nan_input_raises_a_clear_error(robot, field, what):
    law = make_law("decoupling-compensated", robot)
    q, qd, ref = _cases(robot, 1, seed=8)[0]
    q, qd = q.copy(), qd.copy()
    if field == "q":
        q[2] = np.nan
    elif field == "qd":
        qd[0] = np.inf
    else:
        bad = np.array(getattr(ref, field), dtype=float)
        bad[1] = np.nan
        ref = ref._replace(**{field: bad})
    with pytest.raises(ConfigurationError, match=what):
        law.compute(q, qd, ref)


def test_wrong_shapes_raise(robot):
    law = make_law("decoupling-compensated", robot)
    q, qd, ref = _cases(robot, 1)[0]
    with pytest.raises(ConfigurationError, match="shape"):
        law.compute(q[:4], qd, ref)
    with pytest.raises(ConfigurationError, match="x_d"):
        law.compute(q, qd, ref._replace(x_d=np.zeros(2)))


def test_singular_configuration_gives_a_finite_torque(robot):
    J = robot.tip_jacobian(Q_SINGULAR)
    assert np.linalg.svd(J, compute_uv=False)[-1] < 1e-6  # the pose is singular indeed
    line = robot.instrument_line(Q_SINGULAR)
    p_tr = line.origin_in_base + 0.3 * line.direction_in_base + 0.01
    rng = np.random.default_rng(9)
    for name in READINGS:
        law = make_law(name, robot)
        for eps in [0.0, 1e-9, 1e-6, 1e-3]:
            q = Q_SINGULAR + eps * rng.normal(size=5)
            qd = rng.normal(0, 0.5, 5)
            ref = Reference.fixed(line.tip_in_base + [0.01, -0.02, 0.01], p_tr)
            t = law.terms(q, qd, ref)
            assert np.all(np.isfinite(t.tau))
            assert t.mobility_damping > 0
            assert np.linalg.eigvalsh(t.task_inertia)[-1] <= 1.0 / law.singularity_damping + 1e-6
            out = law.compute(q, qd, ref)
            assert np.all(np.isfinite(out.tau))


def test_damped_task_inertia():
    rng = np.random.default_rng(10)
    V = np.linalg.qr(rng.normal(size=(3, 3)))[0]
    # Well conditioned: exact inverse, no damping.
    M = V @ np.diag([0.03, 5.0, 8.0]) @ V.T
    Lambda, lambda2 = damped_task_inertia(M, 1e-3)
    assert lambda2 == 0.0
    np.testing.assert_allclose(Lambda @ M, np.eye(3), atol=1e-12)
    # Singular: smallest eigenvalue raised to the floor, the others barely moved.
    M = V @ np.diag([0.0, 5.0, 8.0]) @ V.T
    Lambda, lambda2 = damped_task_inertia(M, 1e-3)
    assert lambda2 == pytest.approx(1e-3, rel=1e-9)
    np.testing.assert_allclose(np.linalg.eigvalsh(Lambda), [1 / 8.001, 1 / 5.001, 1e3], rtol=1e-9)


def test_parameters_are_json_and_say_which_reading(robot):
    for name in READINGS:
        law = make_law(name, robot, kp=[3000, 3000, 2000], kd=25, alpha=-1000)
        p = json.loads(json.dumps(law.parameters()))
        assert p["name"] == name == law.name
        assert p["kp"] == [3000, 3000, 2000] and p["kd"] == 25.0 and p["alpha"] == -1000.0
    assert make_law("decoupling-literal", robot).parameters()["gamma_null"] == "alpha*grad_phi"
    assert "b + g" in make_law("decoupling-compensated", robot).parameters()["gamma_null"]


def test_per_axis_gains_act_per_axis(robot):
    """K_p as a 3-vector: the commanded acceleration for an x-only error uses K_p[0] only."""
    law = make_law("decoupling-compensated", robot, kp=[100.0, 200.0, 300.0], kd=0.0)
    x = robot.tip_position(Q_NOM)
    ref = Reference.fixed(x + [0.01, 0.0, 0.0], x + [0, 0, 0.12])
    np.testing.assert_allclose(law.terms(Q_NOM, np.zeros(5), ref).xdd_star, [1.0, 0, 0], atol=1e-12)


@pytest.mark.parametrize(
    "options, match",
    [
        ({"alpha": 10.0}, "alpha"),
        ({"alpha": np.nan}, "alpha"),
        ({"kp": -1.0}, "kp"),
        ({"kd": [1.0, 2.0]}, "kd"),
        ({"kp": [[1, 2, 0], [0, 1, 0], [0, 0, 1]]}, "symmetric"),
        ({"tau_limit": "motors"}, "tau_limit"),
        ({"tau_limit": -1.0}, "tau_limit"),
        ({"singularity_damping": 0.0}, "singularity_damping"),
        ({"gain": 3.0}, "bad options"),
    ],
)
def test_bad_options_raise(robot, options, match):
    with pytest.raises(ConfigurationError, match=match):
        make_law("decoupling-literal", robot, **options)


def test_registry(robot):
    assert law_names()[:2] == tuple(READINGS)
    assert set(READINGS) <= set(LAWS)
    law = make_law("decoupling-literal", robot)
    assert isinstance(law, DecouplingLaw) and law.reading == "literal"
    with pytest.raises(ConfigurationError, match="decoupling-compensated"):
        make_law("decoupling", robot)
    with pytest.raises(ConfigurationError, match="reading"):
        DecouplingLaw(robot, reading="other")


def test_non_positive_definite_mass_matrix_raises(robot):
    class Broken:
        def __getattr__(self, name):
            return getattr(robot, name)

        def mass_matrix(self, q):
            return -np.eye(5)

    law = DecouplingLaw(Broken(), reading="literal")
    q, qd, ref = _cases(robot, 1)[0]
    with pytest.raises(TrocarError, match="positive definite"):
        law.compute(q, qd, ref)
