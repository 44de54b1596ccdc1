"""An independent recursive Newton–Euler for modified-DH chains (test helper, NumPy only).

Khalil & Dombre, "Modeling, Identification and Control of Robots", §9.5 (the SYMORO algorithm),
written from the DH rows and the standard inertial parameters directly: per link j, in frame j,
``J_j`` = inertia about the ORIGIN of frame j, ``MS_j`` = first moments, ``M_j`` = mass. Nothing
here uses Pinocchio or ``trocar.robot.dh``, so comparing it with ``trocar.robot.Robot`` checks the
DH placements, the conversion of the SYMORO parameters, the armature and the gravity at once.

Forward recursion (frame j, ``z = (0, 0, 1)``, ``σ̄ = 1 − σ``, R = ʲ⁻¹Rⱼ, P = ʲ⁻¹Pⱼ):

    ω_j  = Rᵀ ω_{j-1} + σ̄_j q̇_j z
    ω̇_j  = Rᵀ ω̇_{j-1} + σ̄_j (q̈_j z + (Rᵀ ω_{j-1}) × q̇_j z)
    U_j  = Ŝ(ω̇_j) + Ŝ(ω_j) Ŝ(ω_j)
    V̇_j  = Rᵀ (V̇_{j-1} + U_{j-1} P) + σ_j (q̈_j z + 2 (Rᵀ ω_{j-1}) × q̇_j z)
    F_j  = M_j V̇_j + U_j MS_j
    M̄_j  = J_j ω̇_j + ω_j × (J_j ω_j) + MS_j × V̇_j

with ``V̇_0 = −g`` (gravity as a base acceleration). Backward recursion:

    f_j = F_j + R_{j+1} f_{j+1}
    m_j = M̄_j + R_{j+1} m_{j+1} + P_{j+1} × (R_{j+1} f_{j+1})
    τ_j = (σ_j f_j + σ̄_j m_j) · z + IA_j q̈_j
"""

from __future__ import annotations

import math

import numpy as np


def _mdh(alpha: float, d: float, theta: float, r: float) -> tuple[np.ndarray, np.ndarray]:
    """Rotation and translation of ``RotX(alpha) TransX(d) RotZ(theta) TransZ(r)``, composed from
    the elementary transforms (deliberately not the closed form of ``trocar.robot.dh``)."""

    def rot_x(a):
        c, s = math.cos(a), math.sin(a)
        return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])

    def rot_z(a):
        c, s = math.cos(a), math.sin(a)
        return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])

    R = rot_x(alpha) @ rot_z(theta)
    P = rot_x(alpha) @ np.array([d, 0.0, 0.0]) + R @ np.array([0.0, 0.0, r])
    return R, P


def _skew(v: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


class NewtonEuler:
    """τ(q, q̇, q̈) of a serial modified-DH chain from a ``RobotDescription``'s rows and SYMORO
    parameters [N, N·m]; gravity ``description.gravity`` [m/s²] in frame 0; no friction."""

    def __init__(self, description):
        self.rows = [(j.alpha, j.d, j.theta, j.r, j.type == "P") for j in description.joints]
        self.J = []
        self.MS = []
        self.M = []
        self.IA = []
        for j in description.joints:
            p = j.inertia
            self.J.append(
                np.array([[p.XX, p.XY, p.XZ], [p.XY, p.YY, p.YZ], [p.XZ, p.YZ, p.ZZ]], dtype=float)
            )
            self.MS.append(np.array([p.MX, p.MY, p.MZ], dtype=float))
            self.M.append(float(p.M))
            self.IA.append(float(p.IA))
        self.gravity = np.array(description.gravity, dtype=float)
        self.n = len(self.rows)

    def transforms(self, q) -> list[tuple[np.ndarray, np.ndarray]]:
        """ʲ⁻¹Rⱼ, ʲ⁻¹Pⱼ for j = 1..n at configuration q."""
        out = []
        for (alpha, d, theta, r, prismatic), qj in zip(self.rows, q, strict=True):
            out.append(
                _mdh(alpha, d, theta + (0.0 if prismatic else qj), r + (qj if prismatic else 0.0))
            )
        return out

    def tau(self, q, qd, qdd, gravity: bool = True) -> np.ndarray:
        """Joint forces [N, N·m] for q [m, rad], q̇, q̈; ``gravity=False`` drops g."""
        q, qd, qdd = (np.asarray(x, dtype=float) for x in (q, qd, qdd))
        z = np.array([0.0, 0.0, 1.0])
        TR = self.transforms(q)
        w = np.zeros(3)
        wd = np.zeros(3)
        vd = -self.gravity if gravity else np.zeros(3)
        U_prev = np.zeros((3, 3))
        F, Mm = [], []
        for j in range(self.n):
            R, P = TR[j]
            prismatic = self.rows[j][4]
            w_in = R.T @ w
            if prismatic:
                w_new = w_in
                wd_new = R.T @ wd
                vd_new = R.T @ (vd + U_prev @ P) + qdd[j] * z + 2.0 * np.cross(w_in, qd[j] * z)
            else:
                w_new = w_in + qd[j] * z
                wd_new = R.T @ wd + qdd[j] * z + np.cross(w_in, qd[j] * z)
                vd_new = R.T @ (vd + U_prev @ P)
            U = _skew(wd_new) + _skew(w_new) @ _skew(w_new)
            F.append(self.M[j] * vd_new + U @ self.MS[j])
            Mm.append(
                self.J[j] @ wd_new
                + np.cross(w_new, self.J[j] @ w_new)
                + np.cross(self.MS[j], vd_new)
            )
            w, wd, vd, U_prev = w_new, wd_new, vd_new, U
        tau = np.zeros(self.n)
        f_next = np.zeros(3)
        m_next = np.zeros(3)
        for j in reversed(range(self.n)):
            if j + 1 < self.n:
                R1, P1 = TR[j + 1]
                f = F[j] + R1 @ f_next
                m = Mm[j] + R1 @ m_next + np.cross(P1, R1 @ f_next)
            else:
                f, m = F[j], Mm[j]
            tau[j] = (f if self.rows[j][4] else m) @ z + self.IA[j] * qdd[j]
            f_next, m_next = f, m
        return tau

    def gravity_torque(self, q) -> np.ndarray:
        """g(q) [N, N·m]."""
        zero = np.zeros(self.n)
        return self.tau(q, zero, zero)

    def mass_matrix(self, q) -> np.ndarray:
        """A(q): column i is τ(q, 0, e_i) without gravity [kg, kg·m, kg·m²]."""
        zero = np.zeros(self.n)
        return np.column_stack([self.tau(q, zero, e, gravity=False) for e in np.eye(self.n)])

    def coriolis(self, q, qd) -> np.ndarray:
        """b(q, q̇) = τ(q, q̇, 0) without gravity [N, N·m]."""
        return self.tau(q, qd, np.zeros(self.n), gravity=False)
