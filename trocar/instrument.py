"""Geometry of the instrument with respect to the trocar (paper §3.2; docs/paper.md).

The instrument is the straight line through the origin ``p_a`` of the last joint frame (frame 5 on
D2M2) and the tip, with unit direction ``u`` (from ``p_a`` towards the tip). For a trocar point
``x_Tr`` (base frame, it may move in time):

- ``p_l = p_a + ((x_Tr − p_a)·u) u`` is the projection of the trocar on the (infinite) line,
- ``D = |x_Tr − p_l|`` the trocar distance and ``φ = D²`` the paper's cost (eq. 16),
- ``∇φ = −2 J_lᵀ (x_Tr − p_l)`` its gradient in q, where ``J_l`` is the Jacobian of the point of the
  last link that coincides with ``p_l`` now (the sliding of ``p_l`` along the instrument does not
  count, because ``x_Tr − p_l ⟂ u``); and ``∂φ/∂x_Tr = 2 (x_Tr − p_l)`` for a moving trocar.

``trocar_error_2d`` gives the same error as a 2-D operational task (for the second-priority and
augmented-task laws): ``e = Bᵀ (x_Tr − p_a)`` with ``B`` (3×2) two unit vectors orthogonal to the
instrument and fixed to the last link, so that ``|e| = D``, with its exact Jacobian
``J_e = −Bᵀ J_Tr`` (``J_Tr``: Jacobian of the point of the last link that coincides with ``x_Tr``),
its rate and its bias acceleration (the ``J̇ q̇`` of that task, trocar motion included).

Units SI: positions [m], joint units [m] (prismatic) or [rad] (revolute); all vectors in the base
frame.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from trocar.errors import ConfigurationError
from trocar.robot.protocol import Robot
from trocar.validate import vector

__all__ = [
    "TrocarGeometry",
    "TrocarTask2D",
    "instrument_basis_in_last_link",
    "trocar_distance",
    "trocar_error_2d",
    "trocar_geometry",
]

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


class TrocarGeometry(NamedTuple):
    """Where the trocar is with respect to the instrument line, and the gradient of φ = D²."""

    distance: float
    """D: distance from the trocar point to the (infinite) instrument line [m]."""
    phi: float
    """φ = D² [m²] (paper eq. 16)."""
    projection_in_base: np.ndarray
    """p_l (3,): projection of the trocar point on the instrument line [m]."""
    error_in_base: np.ndarray
    """x_Tr − p_l (3,) [m]; orthogonal to the instrument, norm D."""
    depth: float
    """(p_l − p_a)·u [m]: where p_l lies along the instrument, 0 at the last joint frame's origin,
    ``instrument_length`` at the tip (negative: behind the origin; larger: beyond the tip)."""
    jacobian: np.ndarray
    """J_l (3×nq): linear Jacobian of the point of the last link that coincides with p_l
    [m/s per joint unit/s]."""
    gradient: np.ndarray
    """∇φ = −2 J_lᵀ (x_Tr − p_l) (nq,) [m² per joint unit]."""
    direction_in_base: np.ndarray
    """u (3,): unit instrument direction, from the last joint frame's origin towards the tip."""
    instrument_length: float = float("nan")
    """Length of the instrument segment, origin of the last joint frame to the tip [m]."""

    @property
    def trocar_gradient(self) -> np.ndarray:
        """∂φ/∂x_Tr = 2 (x_Tr − p_l) (3,) [m]: how φ changes when the trocar moves."""
        return 2.0 * self.error_in_base

    @property
    def beyond_tip(self) -> bool:
        """True when the trocar projects beyond the tip (the instrument does not reach it)."""
        return self.depth > self.instrument_length

    def rate(self, qd: ArrayLike, pd_tr: ArrayLike | None = None) -> float:
        """φ̇ = ∇φ·q̇ + ∂φ/∂x_Tr·ẋ_Tr [m²/s] for joint velocity ``qd`` and trocar velocity
        ``pd_tr`` [m/s] (None: fixed trocar)."""
        value = float(self.gradient @ np.asarray(qd, dtype=float))
        if pd_tr is not None:
            value += float(self.trocar_gradient @ np.asarray(pd_tr, dtype=float))
        return value


class TrocarTask2D(NamedTuple):
    """The trocar error as a 2-D operational task: ``e = Bᵀ (x_Tr − p_a)``, ``|e| = D``.

    ``ė = J q̇ + Bᵀ ẋ_Tr`` and ``ë = J q̈ + bias_acceleration``.
    """

    error: np.ndarray
    """e (2,) [m]: the trocar's offset from the instrument line in the basis ``basis_in_base``."""
    jacobian: np.ndarray
    """J_e = −Bᵀ J_Tr (2×nq) [m/s per joint unit/s], J_Tr: point of the last link at x_Tr."""
    basis_in_base: np.ndarray
    """B (3×2): two orthonormal directions orthogonal to the instrument, fixed to the last link."""
    velocity: np.ndarray | None = None
    """ė (2,) [m/s] when ``qd`` was given, trocar velocity included."""
    bias_acceleration: np.ndarray | None = None
    """ë at q̈ = 0 (2,) [m/s²] when ``qd`` was given: the task's ``J̇ q̇``, plus the terms of the
    trocar's velocity and acceleration when they were given."""

    @property
    def distance(self) -> float:
        """D = |e| [m]."""
        return float(np.linalg.norm(self.error))


def _joint_vector(robot: Robot, value: ArrayLike, what: str) -> np.ndarray:
    return vector(value, what, f"one value per joint of robot {robot.name!r}", size=robot.nq)


def trocar_geometry(robot: Robot, q: ArrayLike, p_tr: ArrayLike) -> TrocarGeometry:
    """D, φ, the projection p_l, J_l and ∇φ for joint position ``q`` and trocar point ``p_tr`` [m]."""
    q = _joint_vector(robot, q, "q")
    p_tr = vector(p_tr, "trocar point p_tr [m]")
    line = robot.instrument_line(q)
    u = line.direction_in_base
    depth = float((p_tr - line.origin_in_base) @ u)
    p_l = line.origin_in_base + depth * u
    error = p_tr - p_l
    distance = float(np.linalg.norm(error))
    J_l = robot.point_jacobian(q, p_l)
    gradient = -2.0 * (J_l.T @ error)
    return TrocarGeometry(
        distance=distance,
        phi=distance * distance,
        projection_in_base=p_l,
        error_in_base=error,
        depth=depth,
        jacobian=J_l,
        gradient=gradient,
        direction_in_base=u,
        instrument_length=line.length,
    )


def trocar_distance(robot: Robot, q: ArrayLike, p_tr: ArrayLike) -> float:
    """D [m]: distance from the trocar point ``p_tr`` [m] to the instrument line at ``q``."""
    q = _joint_vector(robot, q, "q")
    p_tr = vector(p_tr, "trocar point p_tr [m]")
    line = robot.instrument_line(q)
    r = p_tr - line.origin_in_base
    return float(np.linalg.norm(r - (r @ line.direction_in_base) * line.direction_in_base))


def instrument_basis_in_last_link(robot: Robot) -> np.ndarray:
    """(3×3) orthonormal, right-handed ``[a, b, u]`` in the last joint frame: ``u`` along the
    instrument, ``a`` the frame axis most orthogonal to it (made orthogonal), ``b = u × a``."""
    vec = np.asarray(robot.tip_in_last_link, dtype=float)
    length = float(np.linalg.norm(vec))
    if not length > 0.0:
        raise ConfigurationError(
            f"robot {robot.name!r}: the tip coincides with the last joint frame's origin, "
            "so the instrument has no direction; give the tool a non-zero offset"
        )
    u = vec / length
    axis = np.eye(3)[int(np.argmin(np.abs(u)))]
    a = axis - (axis @ u) * u
    a /= np.linalg.norm(a)
    b = _cross(u, a)
    return np.column_stack([a, b, u])


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``np.cross(a, b)`` for a (3,) or (k, 3) ``a`` and a (3,) or (k, 3) ``b``, the same
    products and differences in the same order (so bit for bit the same result), without
    ``np.cross``'s axis handling, which costs about 20 µs per call on 3-vectors."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    out[..., 0] = a1 * b2 - a2 * b1
    out[..., 1] = a2 * b0 - a0 * b2
    out[..., 2] = a0 * b1 - a1 * b0
    return out


def trocar_error_2d(
    robot: Robot,
    q: ArrayLike,
    p_tr: ArrayLike,
    qd: ArrayLike | None = None,
    pd_tr: ArrayLike | None = None,
    pdd_tr: ArrayLike | None = None,
    *,
    data: pin.Data | None = None,
) -> TrocarTask2D:
    """The trocar error as a 2-D task: error, Jacobian, basis; rate and bias acceleration if ``qd``.

    ``q`` [m, rad], ``qd`` [m/s, rad/s], trocar point ``p_tr`` [m], its velocity ``pd_tr`` [m/s] and
    acceleration ``pdd_tr`` [m/s²] (None: zero). With ``b_i`` the basis vectors (fixed to the last
    link, angular velocity ω), ``r = x_Tr − p_a``, and ``ω̇₀``, ``a₀`` the angular and classical
    linear acceleration of the last joint frame at q̈ = 0:
    ``ë_i − (J q̈)_i = (ω̇₀ × b_i + ω × (ω × b_i))·r + 2 (ω × b_i)·(ẋ_Tr − v_a) + b_i·(ẍ_Tr − a₀)``.

    ``data``: the ``pin.Data`` of ``robot.model`` to work in; None uses the robot's shared scratch
    data, as ``Robot``'s own methods do (not thread-safe: a second thread passes its own
    ``robot.new_data()``). Every quantity is recomputed here, so the result does not depend on
    what the data held before.
    """
    q = _joint_vector(robot, q, "q")
    p_tr = vector(p_tr, "trocar point p_tr [m]")
    model = robot.model
    if data is None:
        data = getattr(robot, "_data", None)
        if data is None:  # a robot-like object without the shared scratch data
            data = robot.new_data()
    joint = robot.last_joint_id
    basis5 = instrument_basis_in_last_link(robot)[:, :2]
    # computeJointJacobian alone does not update data.oMi: computeJointJacobians does both.
    pin.computeJointJacobians(model, data, q)
    J6 = pin.getJointJacobian(model, data, joint, _LWA)
    oMi = data.oMi[joint]
    R = oMi.rotation
    p_a = oMi.translation.copy()
    B = R @ basis5
    r = p_tr - p_a
    error = B.T @ r
    # Jacobian of the point of the last link at x_Tr: v_a + ω × r.
    J_tr = J6[:3] + _cross(J6[3:].T, r).T
    jacobian = -B.T @ J_tr
    if qd is None:
        return TrocarTask2D(error, jacobian, B)

    qd = _joint_vector(robot, qd, "qd")
    pd = np.zeros(3) if pd_tr is None else vector(pd_tr, "trocar velocity pd_tr [m/s]")
    pdd = np.zeros(3) if pdd_tr is None else vector(pdd_tr, "trocar acceleration pdd_tr [m/s²]")
    pin.forwardKinematics(model, data, q, qd, np.zeros(robot.nq))
    vel = pin.getVelocity(model, data, joint, _LWA)
    acc = pin.getClassicalAcceleration(model, data, joint, _LWA)
    v_a = np.array(vel.linear)
    w = np.array(vel.angular)
    a0 = np.array(acc.linear)
    wd0 = np.array(acc.angular)
    wxB = _cross(w, B.T).T  # (3×2): ω × b_i
    velocity = wxB.T @ r + B.T @ (pd - v_a)
    wdxB = _cross(wd0, B.T).T
    wwxB = _cross(w, wxB.T).T
    bias = (wdxB + wwxB).T @ r + 2.0 * wxB.T @ (pd - v_a) + B.T @ (pdd - a0)
    return TrocarTask2D(error, jacobian, B, velocity, bias)
