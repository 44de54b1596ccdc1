"""Named NumPy views of a kernel workspace, to read what a kernel computed (tests, diagnostics).

Reading through these views costs nothing in the loop: they are built once and share the memory
of the workspace array that the kernels write into.
"""

from __future__ import annotations

import numpy as np

from trocar.fast import kernels as K


class Workspace:
    """A preallocated kernel workspace for an ``nq``-joint chain, with named views.

    After a kernel call on ``ws.array``: ``A`` (nq×nq) [kg, kg·m, kg·m²], ``nle`` = b + g and
    ``gravity`` = g (nq,) [N, N·m], ``tip_jacobian`` (3×nq), ``tip`` [m], ``tip_velocity`` [m/s],
    ``tip_bias_acceleration`` (J̇ q̇) [m/s²], ``gradient`` (∇φ) [m²/joint unit], ``projection``
    (p_l) [m], ``trocar_error`` (x_Tr − p_l) [m]; ``distance`` D [m], ``mobility_damping``,
    ``n_saturated``, ``status``; ``tau_unsaturated`` (nq,) when a law ran.
    """

    def __init__(self, nq: int, array: np.ndarray | None = None) -> None:
        self.nq = nq
        if array is None:
            array = K.workspace(nq)
        elif array.shape != K.workspace_shape(nq) or not array.flags.c_contiguous:
            raise ValueError(f"workspace array must be C-contiguous {K.workspace_shape(nq)}")
        self.array = array
        ra, rl, rj, ry, rm, rmc, rv, rs, rt, total = K.rows(nq)
        a = self.array
        self.link = a[:nq, : K.LK]
        self.A = a[ra : ra + nq, :nq]
        self.chol = a[rl : rl + nq, :nq]
        self.task_jacobian = a[rj : rj + K.MT, :nq]
        self.tip_jacobian = self.task_jacobian[:3]
        self.mobility = a[rm : rm + K.MT, : K.MT]
        self.vectors = a[rv : rv + K.NV, :nq]
        self.nle = self.vectors[K.V_NLE]
        self.gravity = self.vectors[K.V_GRAV]
        self.gradient = self.vectors[K.V_GRAD]
        self.tau_unsaturated = self.vectors[K.V_TAU_RAW]
        self.scalars = a[rs]
        sc = self.scalars
        self.tip = sc[K.S_TIP : K.S_TIP + 3]
        self.tip_velocity = sc[K.S_XDOT : K.S_XDOT + 3]
        self.tip_bias_acceleration = sc[K.S_JDQD : K.S_JDQD + 3]
        self.instrument_origin = sc[K.S_PA : K.S_PA + 3]
        self.instrument_direction = sc[K.S_U : K.S_U + 3]
        self.projection = sc[K.S_PL : K.S_PL + 3]
        self.trocar_error = sc[K.S_E : K.S_E + 3]
        self.last_link_angular_velocity = sc[K.S_W : K.S_W + 3]

    @property
    def coriolis_centrifugal(self) -> np.ndarray:
        """b = (b + g) − g (nq,) [N, N·m] (a new array)."""
        return self.nle - self.gravity

    @property
    def distance(self) -> float:
        return float(self.scalars[K.S_D])

    @property
    def depth(self) -> float:
        return float(self.scalars[K.S_DEPTH])

    @property
    def mobility_damping(self) -> float:
        """λ² added to the task mobility's eigenvalues at the last law step [1/kg] (0: none)."""
        return float(self.scalars[K.S_DAMPED])

    @property
    def status(self) -> int:
        """Status of the last law step (``trocar.fast.kernels.OK`` = 0)."""
        return int(self.scalars[K.S_STATUS])

    @property
    def n_saturated(self) -> int:
        return int(self.scalars[K.S_NSAT])

    def joint_position(self, j: int) -> np.ndarray:
        """Origin of joint frame j in the base frame [m]."""
        return self.link[j, K.L_P : K.L_P + 3]

    def joint_rotation(self, j: int) -> np.ndarray:
        """Rotation of joint frame j in the base frame (3×3 view)."""
        return self.link[j, K.L_R : K.L_R + 9].reshape(3, 3)
