"""The trocar as an operational task: the 2-D error of the trocar w.r.t. the instrument line.

With ``p_a`` the origin of the last joint frame, ``u`` the unit instrument direction and
``w = x_Tr − p_a``, the error vector ``r = (1 − u uᵀ) w = x_Tr − p_l`` is orthogonal to ``u``
(``|r| = D``). Its rate is ``ṙ = J_r q̇ + (1 − u uᵀ) ẋ_Tr`` with

    J_r = −(1 − u uᵀ) J_a − (u wᵀ + s 1) U,   U = −[u]× J_ω,   s = u·w,

(``J_a``, ``J_ω``: linear and angular Jacobians of the last joint frame, ``u̇ = U q̇``). The task
coordinates are the two components of ``r`` on an orthonormal basis ``B`` (3×2) of the plane
orthogonal to ``u`` at this instant: ``e = Bᵀ r``, ``J_e = Bᵀ J_r`` and the drift
``J̇_e q̇ := Bᵀ r̈|_{q̈=0}``, computed exactly from the classical accelerations of the last frame:

    r̈ = ẅ − s̈ u − 2 ṡ u̇ − s ü,   ü = α × u + ω × (ω × u),
    ṡ = u̇·w + u·ẇ,   s̈ = ü·w + 2 u̇·ẇ + u·ẅ,   ẇ = ẋ_Tr − v_a,   ẅ = ẍ_Tr − a_a.

Imposing ``Bᵀ r̈ = Bᵀ r̈*`` fixes the two controllable components of ``r̈`` (its component along
``u`` is set by ``u·r ≡ 0``). ``J_rᵀ r = J_lᵀ ... `` : ``∇φ = 2 J_rᵀ r = −2 J_lᵀ (x_Tr − p_l)``
(SPEC §5), which the tests check.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import pinocchio as pin

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


class TrocarTask(NamedTuple):
    """Kinematics of the trocar task at one state (base frame, SI units)."""

    r: np.ndarray
    """x_Tr − p_l (3,) [m], orthogonal to the instrument; |r| = D."""
    r_dot: np.ndarray
    """ṙ (3,) [m/s], trocar velocity included."""
    jacobian_r: np.ndarray
    """J_r (3×nq): ṙ = J_r q̇ + (1 − u uᵀ) ẋ_Tr."""
    drift_r: np.ndarray
    """r̈ at q̈ = 0 (3,) [m/s²], trocar acceleration included."""
    basis: np.ndarray
    """B (3×2): orthonormal basis of the plane orthogonal to the instrument."""
    e: np.ndarray
    """Bᵀ r (2,) [m]."""
    e_dot: np.ndarray
    """Bᵀ ṙ (2,) [m/s]."""
    jacobian: np.ndarray
    """J_e = Bᵀ J_r (2×nq)."""
    drift: np.ndarray
    """Bᵀ r̈|_{q̈=0} (2,) [m/s²]."""
    direction: np.ndarray
    """u (3,), unit instrument direction."""
    depth: float
    """s = (x_Tr − p_a)·u [m]: where the trocar projects along the instrument."""

    @property
    def distance(self) -> float:
        """D [m]."""
        return float(np.linalg.norm(self.r))


def orthonormal_basis(u: np.ndarray) -> np.ndarray:
    """A 3×2 orthonormal basis of the plane orthogonal to unit vector ``u`` (continuous in u
    away from u ≈ ±x, which is far from the instrument's working directions)."""
    ref = np.array([1.0, 0.0, 0.0]) if abs(u[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    b1 = ref - (ref @ u) * u
    b1 /= np.linalg.norm(b1)
    b2 = np.cross(u, b1)
    return np.column_stack((b1, b2))


def _skew(v: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def trocar_task(robot, q, qd, p_tr, pd_tr=None, pdd_tr=None, data=None) -> TrocarTask:
    """The trocar task kinematics (module docstring). ``pd_tr``/``pdd_tr``: trocar velocity [m/s]
    and acceleration [m/s²] (zero when None). ``data``: a pin.Data to use (robot's own if None)."""
    model = robot.model
    data = robot._data if data is None else data
    q = np.asarray(q, dtype=float)
    qd = np.asarray(qd, dtype=float)
    x_tr = np.asarray(p_tr, dtype=float)
    v_tr = np.zeros(3) if pd_tr is None else np.asarray(pd_tr, dtype=float)
    a_tr = np.zeros(3) if pdd_tr is None else np.asarray(pdd_tr, dtype=float)
    jid = robot.last_joint_id
    pin.forwardKinematics(model, data, q, qd, np.zeros(model.nv))
    pin.computeJointJacobians(model, data, q)
    J6 = pin.getJointJacobian(model, data, jid, _LWA)
    oMi = data.oMi[jid]
    p_a = oMi.translation
    u_local = robot.tip_in_last_link / robot.instrument_length
    u = oMi.rotation @ u_local
    vel = pin.getVelocity(model, data, jid, _LWA)
    v_a, omega = vel.linear, vel.angular
    acc = pin.getClassicalAcceleration(model, data, jid, _LWA)
    a_a, alpha = acc.linear, acc.angular
    J_a, J_w = J6[:3], J6[3:]

    w = x_tr - p_a
    s = float(u @ w)
    r = w - s * u
    U = -_skew(u) @ J_w
    P = np.eye(3) - np.outer(u, u)
    J_r = -P @ J_a - (np.outer(u, w) + s * np.eye(3)) @ U

    u_dot = np.cross(omega, u)
    u_ddot = np.cross(alpha, u) + np.cross(omega, u_dot)
    w_dot = v_tr - v_a
    w_ddot = a_tr - a_a
    s_dot = float(u_dot @ w + u @ w_dot)
    s_ddot = float(u_ddot @ w + 2.0 * u_dot @ w_dot + u @ w_ddot)
    r_dot = w_dot - s_dot * u - s * u_dot
    r_ddot0 = w_ddot - s_ddot * u - 2.0 * s_dot * u_dot - s * u_ddot

    B = orthonormal_basis(u)
    return TrocarTask(
        r=r,
        r_dot=r_dot,
        jacobian_r=J_r,
        drift_r=r_ddot0,
        basis=B,
        e=B.T @ r,
        e_dot=B.T @ r_dot,
        jacobian=B.T @ J_r,
        drift=B.T @ r_ddot0,
        direction=u,
        depth=s,
    )
