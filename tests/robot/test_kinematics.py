"""Kinematics of the robot model: hand-derived poses, Pinocchio against the pure-NumPy DH chain,
Jacobians and J̇q̇ against finite differences, the instrument line, immutability.

Hand geometry of D2M2 (the paper's Fig. 4), derived from the DH rows:
- frame 3's origin is ``o3 = (0.4 cos q2, 0.4 sin q2, q1)``;
- joint 4's axis is horizontal, ``z4 = (cos φ, sin φ, 0)`` with ``φ = q2 + q3``, and
  ``o4 = o5 = o3 + 0.451 z4``;
- the tip frame sits at ``(D6, −R6, 0) = (0, −0.405, 0)`` in frame 5: the instrument is the −y5
  axis, which is −z0 when q4 = q5 = 0;
- at q = 0, ``z4 = x0`` and ``z5 = −y0``.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import trocar
from trocar.errors import ConfigurationError
from trocar.robot import dh
from trocar.robot.pinocchio_model import build_pinocchio_model
from trocar.robot.robot import Robot

R6 = 0.405
D3 = 0.4
R4 = 0.451
Q_NOM = np.array([0.0, math.pi / 4, -math.pi / 2, 0.0, 0.0])


@pytest.fixture(scope="module")
def robot():
    return trocar.load_robot("d2m2")


def random_q(robot, n, seed):
    rng = np.random.default_rng(seed)
    return rng.uniform(robot.q_min, robot.q_max, size=(n, robot.nq))


def rot_z(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


# -- hand-checked poses ----------------------------------------------------------------------


def test_tip_at_zero(robot):
    np.testing.assert_allclose(robot.tip_position(np.zeros(5)), [0.851, 0.0, -0.405], atol=1e-12)
    line = robot.instrument_line(np.zeros(5))
    np.testing.assert_allclose(line.direction_in_base, [0.0, 0.0, -1.0], atol=1e-12)
    np.testing.assert_allclose(line.origin_in_base, [0.851, 0.0, 0.0], atol=1e-12)


def test_tip_at_nominal_posture(robot):
    # phi = q2 + q3 = -pi/4: o3 = 0.4 (cos pi/4, sin pi/4, 0), z4 = (cos -pi/4, sin -pi/4, 0)
    c = math.sqrt(0.5)
    o4 = np.array([D3 * c + R4 * c, D3 * c - R4 * c, 0.0])
    expected = o4 + [0.0, 0.0, -R6]
    np.testing.assert_allclose(
        expected, [0.60175, -0.03606, -0.405], atol=1e-5
    )  # the reference scenario
    np.testing.assert_allclose(robot.tip_position(Q_NOM), expected, atol=1e-12)
    line = robot.instrument_line(Q_NOM)
    np.testing.assert_allclose(line.direction_in_base, [0.0, 0.0, -1.0], atol=1e-12)  # vertical
    np.testing.assert_allclose(line.origin_in_base, o4, atol=1e-12)


@pytest.mark.parametrize("q1", [-0.2, 0.1, 0.25])
def test_prismatic_joint_shifts_z(robot, q1):
    q = np.array([q1, 0.0, 0.0, 0.0, 0.0])
    np.testing.assert_allclose(robot.tip_position(q), [0.851, 0.0, -0.405 + q1], atol=1e-12)


@pytest.mark.parametrize("q2", [-2.0, 0.3, 1.2])
def test_q2_rotates_everything_about_z0(robot, q2):
    q = np.array([0.05, q2, 0.0, 0.0, 0.0])
    expected = rot_z(q2) @ np.array([0.851, 0.0, -0.405]) + [0.0, 0.0, 0.05]
    np.testing.assert_allclose(robot.tip_position(q), expected, atol=1e-12)


@pytest.mark.parametrize("q3", [-1.0, 0.7])
def test_q3_rotates_the_forearm_about_the_elbow(robot, q3):
    q = np.array([0.0, 0.0, q3, 0.0, 0.0])
    expected = np.array([D3, 0.0, 0.0]) + rot_z(q3) @ np.array([R4, 0.0, -R6])
    np.testing.assert_allclose(robot.tip_position(q), expected, atol=1e-12)


@pytest.mark.parametrize("q4", [-0.8, 0.5])
def test_q4_tilts_the_instrument_about_x0(robot, q4):
    # z4 = x0 at q = 0: the instrument (-z0) turns about x0 through o4 = (0.851, 0, 0)
    q = np.array([0.0, 0.0, 0.0, q4, 0.0])
    u = np.array([0.0, math.sin(q4), -math.cos(q4)])
    np.testing.assert_allclose(robot.tip_position(q), [0.851, 0.0, 0.0] + R6 * u, atol=1e-12)
    np.testing.assert_allclose(robot.instrument_line(q).direction_in_base, u, atol=1e-12)


@pytest.mark.parametrize("q5", [-0.6, 0.9])
def test_q5_tilts_the_instrument_about_minus_y0(robot, q5):
    # z5 = -y0 at q = 0: a turn q5 about -y0 takes -z0 to (sin q5, 0, -cos q5)
    q = np.array([0.0, 0.0, 0.0, 0.0, q5])
    u = np.array([math.sin(q5), 0.0, -math.cos(q5)])
    np.testing.assert_allclose(robot.tip_position(q), [0.851, 0.0, 0.0] + R6 * u, atol=1e-12)


def test_wrist_centre_follows_the_scara_formula(robot):
    """o5 = o3 + 0.451 z4 for any q, and the instrument makes the angle q5 with the wrist plane."""
    for q in random_q(robot, 20, seed=3):
        phi = q[1] + q[2]
        o3 = np.array([D3 * math.cos(q[1]), D3 * math.sin(q[1]), q[0]])
        o5 = o3 + R4 * np.array([math.cos(phi), math.sin(phi), 0.0])
        line = robot.instrument_line(q)
        np.testing.assert_allclose(line.origin_in_base, o5, atol=1e-12)
        # q4 turns the instrument about z4, which keeps its component along z4; at q4 = 0 that
        # component is sin q5 (test_q5_tilts_the_instrument_about_minus_y0): u · z4 = sin q5
        z4 = np.array([math.cos(phi), math.sin(phi), 0.0])
        assert line.direction_in_base @ z4 == pytest.approx(math.sin(q[4]), abs=1e-12)


# -- Pinocchio against the NumPy DH chain ----------------------------------------------------


def test_pinocchio_fk_matches_numpy_dh(robot):
    import pinocchio as pin

    data = robot.new_data()
    worst = 0.0
    for q in random_q(robot, 50, seed=1):
        frames = dh.forward_kinematics(robot.description, q)
        pin.framesForwardKinematics(robot.model, data, q)
        for j in range(robot.nq):
            T = data.oMi[j + 1]
            worst = max(worst, np.abs(T.rotation - frames[j][:3, :3]).max())
            worst = max(worst, np.abs(T.translation - frames[j][:3, 3]).max())
        tip = robot.tip_pose(q)
        worst = max(worst, np.abs(tip.homogeneous - frames[-1]).max())
        np.testing.assert_allclose(robot.tip_position(q), frames[-1][:3, 3], atol=1e-12)
    assert worst < 1e-12


def test_mdh_transform_is_the_product_of_elementary_transforms():
    """The closed form of dh.mdh_transform against RotX · TransX · RotZ · TransZ."""

    def rx(a):
        T = np.eye(4)
        T[1:3, 1:3] = [[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]]
        return T

    def rz(a):
        T = np.eye(4)
        T[:2, :2] = [[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]]
        return T

    def tx(d):
        T = np.eye(4)
        T[0, 3] = d
        return T

    def tz(r):
        T = np.eye(4)
        T[2, 3] = r
        return T

    rng = np.random.default_rng(0)
    for alpha, d, theta, r in rng.uniform(-3, 3, size=(20, 4)):
        expected = rx(alpha) @ tx(d) @ rz(theta) @ tz(r)
        np.testing.assert_allclose(dh.mdh_transform(alpha, d, theta, r), expected, atol=1e-14)


# -- Jacobians against finite differences ----------------------------------------------------


def fk_tip(robot, q):
    return dh.forward_kinematics(robot.description, q)[-1][:3, 3]


def fd_jacobian(f, q, eps=1e-6):
    return np.column_stack([(f(q + eps * e) - f(q - eps * e)) / (2 * eps) for e in np.eye(len(q))])


def test_tip_jacobian_vs_finite_differences(robot):
    worst = 0.0
    for q in random_q(robot, 20, seed=2):
        J_fd = fd_jacobian(lambda x: fk_tip(robot, x), q)
        worst = max(worst, np.abs(robot.tip_jacobian(q) - J_fd).max())
    assert worst < 1e-8, worst


def test_tip_jacobian_geometric_columns(robot):
    """Column j of a revolute joint is z_j × (p − o_j); of the prismatic joint, z_1 = z0."""
    for q in random_q(robot, 10, seed=5):
        frames = dh.forward_kinematics(robot.description, q)
        p = frames[-1][:3, 3]
        J = robot.tip_jacobian(q)
        np.testing.assert_allclose(J[:, 0], [0.0, 0.0, 1.0], atol=1e-14)
        for j in range(1, 5):
            z, o = frames[j][:3, 2], frames[j][:3, 3]
            np.testing.assert_allclose(J[:, j], np.cross(z, p - o), atol=1e-12)


def test_tip_velocity_is_jacobian_times_qd(robot):
    q, qd = random_q(robot, 2, seed=6)
    np.testing.assert_allclose(robot.tip_velocity(q, qd), robot.tip_jacobian(q) @ qd, atol=1e-14)


def point_of_last_link(robot, q, point_in_base):
    """The motion of a point FIXED on link 5, through the NumPy DH chain: its coordinates in
    frame 5 are frozen at q, then mapped to the base at other configurations."""
    T5 = dh.forward_kinematics(robot.description, q)[4]
    local = np.linalg.solve(T5, np.append(point_in_base, 1.0))
    return lambda x: (dh.forward_kinematics(robot.description, x)[4] @ local)[:3]


def test_point_jacobian_vs_finite_differences(robot):
    rng = np.random.default_rng(7)
    worst = 0.0
    for q in random_q(robot, 15, seed=8):
        for p in [robot.tip_position(q), rng.uniform(-0.8, 0.8, 3)]:
            J_fd = fd_jacobian(point_of_last_link(robot, q, p), q)
            robot.tip_position(rng.uniform(robot.q_min, robot.q_max))  # stale state elsewhere
            worst = max(worst, np.abs(robot.point_jacobian(q, p) - J_fd).max())
    assert worst < 1e-8, worst


def test_point_jacobian_on_a_fresh_robot_is_the_tip_jacobian():
    """Regression: point_jacobian read data.oMi without computing it (computeJointJacobian does
    not), so on a fresh robot it used the identity placement."""
    q = np.array([0.1, 0.7, -1.1, 0.4, -0.3])
    ref = trocar.load_robot("d2m2")
    tip, J_tip = ref.tip_position(q), ref.tip_jacobian(q)
    fresh = trocar.load_robot("d2m2")
    np.testing.assert_allclose(fresh.point_jacobian(q, tip), J_tip, atol=1e-13)


def test_bias_acceleration_vs_finite_differences_of_J(robot):
    rng = np.random.default_rng(9)
    worst_j = worst_x = 0.0
    for q in random_q(robot, 15, seed=10):
        qd = rng.uniform(-2.0, 2.0, robot.nq)
        h = 1e-6
        Jdot = (robot.tip_jacobian(q + h * qd) - robot.tip_jacobian(q - h * qd)) / (2 * h)
        bias = robot.tip_bias_acceleration(q, qd)
        worst_j = max(worst_j, np.abs(bias - Jdot @ qd).max())
        # and, from the DH chain alone: d²x/dt² along q(t) = q + t q̇ (q̈ = 0)
        h = 1e-4
        x2 = (fk_tip(robot, q + h * qd) - 2 * fk_tip(robot, q) + fk_tip(robot, q - h * qd)) / h**2
        worst_x = max(worst_x, np.abs(bias - x2).max())
    assert worst_j < 1e-7, worst_j
    assert worst_x < 1e-5, worst_x


def test_bias_acceleration_is_centripetal_for_q2(robot):
    """Only q2 moving: the tip turns about z0 on a circle of radius ρ, J̇q̇ = −ρ ω² (towards z0)."""
    q = np.array([0.0, 0.4, 0.0, 0.0, 0.0])
    w = 1.5
    tip = robot.tip_position(q)
    expected = -(w**2) * np.array([tip[0], tip[1], 0.0])
    np.testing.assert_allclose(
        robot.tip_bias_acceleration(q, [0.0, w, 0.0, 0.0, 0.0]), expected, atol=1e-12
    )
    np.testing.assert_allclose(robot.tip_bias_acceleration(q, np.zeros(5)), 0.0, atol=1e-15)


# -- the instrument line ---------------------------------------------------------------------


def test_instrument_line(robot):
    assert robot.instrument_length == pytest.approx(R6, abs=1e-15)
    np.testing.assert_allclose(robot.tip_in_last_link, [0.0, -R6, 0.0], atol=1e-15)
    for q in random_q(robot, 20, seed=11):
        line = robot.instrument_line(q)
        frames = dh.forward_kinematics(robot.description, q)
        assert np.linalg.norm(line.direction_in_base) == pytest.approx(1.0, abs=1e-14)
        assert line.length == pytest.approx(R6, abs=1e-12)
        np.testing.assert_allclose(line.origin_in_base, frames[4][:3, 3], atol=1e-12)
        np.testing.assert_allclose(line.tip_in_base, frames[-1][:3, 3], atol=1e-12)
        np.testing.assert_allclose(line.direction_in_base, -frames[4][:3, 1], atol=1e-12)  # -y5
        np.testing.assert_allclose(
            line.origin_in_base + line.length * line.direction_in_base, line.tip_in_base, atol=1e-12
        )


# -- the Robot object ------------------------------------------------------------------------


def test_shape_errors(robot):
    with pytest.raises(ConfigurationError, match=r"q must have shape \(5,\)"):
        robot.tip_position(np.zeros(4))
    with pytest.raises(ConfigurationError, match="qd"):
        robot.tip_bias_acceleration(np.zeros(5), np.zeros(6))
    with pytest.raises(ConfigurationError, match="point_in_base"):
        robot.point_jacobian(np.zeros(5), np.zeros(2))
    with pytest.raises(ConfigurationError, match="qd"):
        robot.friction(1.0)


def test_robot_is_immutable(robot):
    with pytest.raises(dataclasses.FrozenInstanceError):
        robot.description = robot.description.scaled(2.0)
    with pytest.raises(dataclasses.FrozenInstanceError):
        robot.model = None
    with pytest.raises(dataclasses.FrozenInstanceError):
        robot._data = robot.new_data()
    with pytest.raises(dataclasses.FrozenInstanceError):
        robot.repair = None
    with pytest.raises(AttributeError):
        robot.nq = 3
    robot.q_min[0] = 10.0  # copies
    robot.tip_in_last_link[1] = 0.0
    assert robot.q_min[0] == -0.25 and robot.tip_in_last_link[1] == -R6


def test_robot_refuses_a_model_of_another_description(robot):
    other = dataclasses.replace(robot.description, joints=robot.description.joints[:3])
    with pytest.raises(ConfigurationError, match="3 joints"):
        Robot(robot.description, build_pinocchio_model(other))
    with pytest.raises(TypeError):  # the scratch space is not an argument
        Robot(robot.description, robot.model, None, robot.new_data())


def test_methods_do_not_depend_on_previous_calls():
    """One pin.Data is shared by every method: interleave them at different configurations on
    one robot and compare with a fresh robot per call."""
    rng = np.random.default_rng(12)
    shared = trocar.load_robot("d2m2")
    calls = [
        ("tip_position", 1),
        ("tip_jacobian", 1),
        ("tip_bias_acceleration", 2),
        ("instrument_line", 1),
        ("point_jacobian", "p"),
        ("mass_matrix", 1),
        ("coriolis_centrifugal", 2),
        ("gravity", 1),
        ("nonlinear_effects", 2),
        ("forward_dynamics", 3),
        ("inverse_dynamics", 3),
        ("kinetic_energy", 2),
        ("potential_energy", 1),
    ]

    def flat(x):
        return np.hstack([np.ravel(v) for v in x]) if isinstance(x, tuple) else np.ravel(x)

    order = [c for _ in range(3) for c in calls]
    rng.shuffle(order)
    for name, nargs in order:
        q = rng.uniform(shared.q_min, shared.q_max)
        if nargs == "p":
            args = [q, rng.uniform(-0.5, 0.5, 3)]
        else:
            args = [q] + [rng.uniform(-1.0, 1.0, 5) for _ in range(nargs - 1)]
        got = flat(getattr(shared, name)(*args))
        ref = flat(getattr(trocar.load_robot("d2m2"), name)(*args))
        np.testing.assert_allclose(got, ref, rtol=1e-12, atol=1e-12, err_msg=name)
