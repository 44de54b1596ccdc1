"""``trocar_error_2d`` without a fresh ``pin.Data`` per call and without ``np.cross``: the same
numbers, bit for bit, as the implementation it replaced (kept frozen below)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from tests.fast.conftest import random_state
from trocar.instrument import instrument_basis_in_last_link, trocar_error_2d

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


def _frozen_basis(robot):
    vec = np.asarray(robot.tip_in_last_link, dtype=float)
    u = vec / float(np.linalg.norm(vec))
    axis = np.eye(3)[int(np.argmin(np.abs(u)))]
    a = axis - (axis @ u) * u
    a /= np.linalg.norm(a)
    return np.column_stack([a, np.cross(u, a), u])


def _frozen_error_2d(robot, q, p_tr, qd, pd, pdd):
    """The implementation before the fix (new data per call, ``np.cross``), unchanged."""
    model = robot.model
    data = robot.new_data()
    joint = robot.last_joint_id
    basis5 = _frozen_basis(robot)[:, :2]
    pin.computeJointJacobians(model, data, q)
    J6 = pin.getJointJacobian(model, data, joint, _LWA)
    oMi = data.oMi[joint]
    R = oMi.rotation
    p_a = oMi.translation.copy()
    B = R @ basis5
    r = p_tr - p_a
    error = B.T @ r
    J_tr = J6[:3] + np.cross(J6[3:].T, r).T
    jacobian = -B.T @ J_tr
    pin.forwardKinematics(model, data, q, qd, np.zeros(robot.nq))
    vel = pin.getVelocity(model, data, joint, _LWA)
    acc = pin.getClassicalAcceleration(model, data, joint, _LWA)
    v_a = np.array(vel.linear)
    w = np.array(vel.angular)
    a0 = np.array(acc.linear)
    wd0 = np.array(acc.angular)
    wxB = np.cross(w, B.T).T
    velocity = wxB.T @ r + B.T @ (pd - v_a)
    wdxB = np.cross(wd0, B.T).T
    wwxB = np.cross(w, wxB.T).T
    bias = (wdxB + wwxB).T @ r + 2.0 * wxB.T @ (pd - v_a) + B.T @ (pdd - a0)
    return error, jacobian, B, velocity, bias


@pytest.mark.parametrize("name", ["d2m2", "chain7"])
def test_trocar_error_2d_bitwise_unchanged(name, request):
    robot = request.getfixturevalue(name)
    rng = np.random.default_rng(11)
    np.testing.assert_array_equal(instrument_basis_in_last_link(robot), _frozen_basis(robot))
    for _ in range(40):
        q, qd = random_state(robot, rng)
        line = robot.instrument_line(q)
        p_tr = line.origin_in_base + 0.6 * line.length * line.direction_in_base
        p_tr = p_tr + rng.normal(scale=0.01, size=3)
        pd, pdd = rng.normal(size=3), rng.normal(size=3)
        want = _frozen_error_2d(robot, q, p_tr, qd, pd, pdd)
        # the shared data holds another state in between: the result must not depend on it
        robot.mass_matrix(rng.uniform(robot.q_min, robot.q_max))
        got = trocar_error_2d(robot, q, p_tr, qd, pd, pdd)
        for g, w in zip(
            (got.error, got.jacobian, got.basis_in_base, got.velocity, got.bias_acceleration),
            want,
            strict=True,
        ):
            np.testing.assert_array_equal(g, w)
        own = trocar_error_2d(robot, q, p_tr, qd, pd, pdd, data=robot.new_data())
        np.testing.assert_array_equal(own.bias_acceleration, want[4])
        no_rate = trocar_error_2d(robot, q, p_tr)
        np.testing.assert_array_equal(no_rate.jacobian, want[1])
        assert no_rate.velocity is None
