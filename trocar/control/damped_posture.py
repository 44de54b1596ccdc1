"""The paper's posture law made well-behaved: null-space compensation plus damping of the
trocar-error rate.

Eq. (15) with ``Γ_null = α∇φ`` lets gravity and Coriolis act in the null space and nothing damps
it (docs/laws.md). Compensating them (``+ b + g``) removes the drift; this law also damps the motion,
but only the motion that changes the trocar error, so that it does not fight the null-space motion
the path needs (a joint-velocity damping ``−K q̇`` would resist every posture change the tip path
requires and leave a lag-induced trocar error):

    Γ_null = α ∇φ − β J_eᵀ ė + b + g,      ė = J_e q̇ + Bᵀ ẋ_Tr
    Γ      = Jᵀ Λ (ẍ* − J̇ q̇) + Jᵀ J̄ᵀ (b + g) + (1 − Jᵀ J̄ᵀ) Γ_null

(``e``, ``J_e``: the 2-D trocar error of ``trocar.instrument.trocar_error_2d``, ``|e| = D``;
``α∇φ = 2α J_eᵀ e``: a spring of stiffness 2|α| [N/m] on the trocar error, ``β`` [N·s/m] its
damper, both acting through ``J_eᵀ``). It is a posture law, not a task: the null-space
dynamics are not decoupled (they go through ``(1 − J̄J) A⁻¹``), which is what the hierarchical and
augmented laws add.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from trocar.control.law import ControlOutput, Reference
from trocar.control.operational import OperationalTrocarLaw, task_rates
from trocar.control.opspace import DEFAULT_ALPHA, factor_mass_matrix, posture_gain, task_inertia
from trocar.errors import ConfigurationError
from trocar.robot.protocol import Robot
from trocar.validate import number

DEFAULT_BETA = 150.0
"""Default damping β of the trocar-error rate [N·s/m]."""


class DampedPostureLaw(OperationalTrocarLaw):
    """Eq. (15), compensated reading, with trocar-error-rate damping (module docstring)."""

    name = "damped-posture"

    IGNORED_OPTIONS = ("kp_trocar", "kd_trocar", "kp_posture", "q_posture")
    """Options of the trocar-task laws that this law has no use for: refused, not ignored."""

    def __init__(
        self,
        robot: Robot,
        alpha: float = DEFAULT_ALPHA,
        beta: float = DEFAULT_BETA,
        **options: Any,
    ) -> None:
        unused = sorted(set(options) & set(self.IGNORED_OPTIONS))
        if unused:
            raise ConfigurationError(
                f"damped-posture does not use {', '.join(unused)} (its posture torque is "
                "α∇φ − β Jᵀė, set by alpha and beta); drop them, or use 'hierarchical' / "
                "'augmented' for a trocar task with those gains"
            )
        options.setdefault("posture_damping", 0.0)
        super().__init__(robot, **options)
        self.alpha = posture_gain(alpha, "(it must decrease φ)")
        self.beta = number(beta, "beta [N·s/m]", nonnegative=True)

    def parameters(self) -> dict:
        p = super().parameters()
        p.update(alpha=self.alpha, beta=self.beta)
        for k in self.IGNORED_OPTIONS:
            p.pop(k, None)
        return p

    def compute(self, q: np.ndarray, qd: np.ndarray, ref: Reference) -> ControlOutput:
        q, qd, A, h, x, J1, dJ1qd, task, xdd1, _edd, _posture = self._terms(q, qd, ref)
        L = factor_mass_matrix(A, q)
        t1 = task_inertia(J1, L, self.singularity_damping)
        grad_phi = 2.0 * task.jacobian.T @ task.error
        gamma_null = self.alpha * grad_phi - self.beta * task.jacobian.T @ task_rates(task)[0]
        gamma_null = gamma_null - self.posture_damping * qd + h
        F = t1.Lambda @ (xdd1 - dJ1qd) + t1.Jbar.T @ h
        tau = J1.T @ F + t1.N.T @ gamma_null
        return self._finish(tau, qd, x, task)
