"""Eq. (15), both readings, as one compiled kernel: the fast twin of
``trocar.control.decoupling.DecouplingLaw``.

Same options, same validation (the straightforward law is built alongside and checks them), same
torque to round-off (tests/fast check 1e-9 relative), same ``ControlLaw`` interface, plus the
zero-allocation entry points of ``trocar.fast.base.FastLaw``. Per step the kernel
(``trocar.fast.kernels.decoupling_step``) does forward kinematics, the tip Jacobian and J̇ q̇,
A (CRBA), b + g (RNEA), ∇φ, a Cholesky of A and of the (damped) mobility J A⁻¹ Jᵀ, and writes the
torque into a preallocated array: no Pinocchio call, no NumPy temporaries.
"""

from __future__ import annotations

import numpy as np

from trocar.control.decoupling import (
    DEFAULT_ALPHA,
    DEFAULT_KD,
    DEFAULT_KP,
    DEFAULT_SINGULARITY_DAMPING,
    DecouplingLaw,
)
from trocar.fast.base import FastLaw

__all__ = ["FastDecouplingLaw"]


class FastDecouplingLaw(FastLaw):
    """Eq. (15) (``reading`` ``"literal"`` or ``"compensated"``) in one compiled kernel.

    Options as ``DecouplingLaw``: ``kp`` [1/s²], ``kd`` [1/s] (scalar, 3-vector or 3×3),
    ``alpha`` ≤ 0, ``friction_compensation``, ``tau_limit`` [N, N·m] (None, scalar, nq-vector or
    ``"robot"``), ``singularity_damping`` [1/kg]. The first construction in a fresh environment
    compiles the kernel (tens of seconds) and caches it on disk; later ones load it (≪ 1 s).
    """

    def __init__(
        self,
        robot,
        reading: str = "compensated",
        *,
        kp=DEFAULT_KP,
        kd=DEFAULT_KD,
        alpha: float = DEFAULT_ALPHA,
        friction_compensation: bool = False,
        tau_limit=None,
        singularity_damping: float = DEFAULT_SINGULARITY_DAMPING,
    ) -> None:
        reference = DecouplingLaw(
            robot,
            reading,
            kp=kp,
            kd=kd,
            alpha=alpha,
            friction_compensation=friction_compensation,
            tau_limit=tau_limit,
            singularity_damping=singularity_damping,
        )
        super().__init__(robot, tau_limit=reference.tau_limit)
        self.reading = reference.reading

        from trocar.fast import kernels as k

        nq = robot.nq
        K = np.zeros(k.K_LIM + nq)
        K[k.K_KP : k.K_KP + 9] = reference.kp.ravel()
        K[k.K_KD : k.K_KD + 9] = reference.kd.ravel()
        K[k.K_ALPHA] = reference.alpha
        K[k.K_EPS] = reference.singularity_damping
        K[k.K_COMP] = 1.0 if reference.compensates_null_space else 0.0
        K[k.K_FRIC] = 1.0 if reference.friction_compensation else 0.0
        if reference.tau_limit is not None:
            K[k.K_HASLIM] = 1.0
            K[k.K_LIM : k.K_LIM + nq] = reference.tau_limit
        self._setup(reference, K, k.decoupling_step, k.decoupling_step_at)
