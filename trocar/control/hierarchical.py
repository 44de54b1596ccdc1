"""The trocar as a second-priority operational task (strict, dynamically consistent hierarchy).

Priority 1, the tip (x ∈ R³, Jacobian J₁); priority 2, the trocar error ``e = Bᵀ(x_Tr − p_a)``
(R², ``|e| = D``, B fixed to the last link; Jacobian J₂ and bias ``J̇₂q̇`` from
``trocar.instrument.trocar_error_2d``). Following Khatib's operational-space
formulation with dynamically consistent null-space projection (Khatib 1987; Sentis & Khatib 2005,
"Synthesis of whole-body behaviors through hierarchical control of behavioral primitives"):

    ẍ₁* = ẍ_d + K_d (ẋ_d − ẋ) + K_p (x_d − x)
    ë*  = −K_p,tr e − K_d,tr ė                        (drive the instrument onto the trocar)
    q̈₁  = J̄₁ (ẍ₁* − J̇₁ q̇)
    J₂|₁ = J₂ N₁,  Λ₂|₁ = (J₂|₁ A⁻¹ J₂|₁ᵀ)⁻¹,  J̄₂|₁ = A⁻¹ J₂|₁ᵀ Λ₂|₁
    q̈   = q̈₁ + J̄₂|₁ (ë* − J̇₂ q̇ − J₂ q̈₁) + N₂|₁ A⁻¹ Γ_posture      (N₂|₁ = N₁ − J̄₂|₁ J₂|₁)
    Γ   = A q̈ + b + g  (+ friction compensation)

The second task acts through ``N₁ᵀ``, so it cannot change the tip acceleration (``J₁ A⁻¹ N₁ᵀ = 0``);
the posture torque (a joint damping, plus an optional preferred posture) acts in what is left of
the null space — nothing on D2M2, where 3 + 2 = 5 joints, two degrees of freedom on a 7-dof arm.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import cho_solve

from trocar.control.law import ControlOutput, Reference
from trocar.control.operational import OperationalTrocarLaw, TrocarLawTerms, task_rates
from trocar.control.opspace import factor_mass_matrix, task_inertia

__all__ = ["HierarchicalTrocarLaw", "OperationalTrocarLaw", "TrocarLawTerms", "task_rates"]


class HierarchicalTrocarLaw(OperationalTrocarLaw):
    """Tip first, trocar second, posture third (module docstring)."""

    name = "hierarchical"

    def compute(self, q: np.ndarray, qd: np.ndarray, ref: Reference) -> ControlOutput:
        q, qd, A, h, x, J1, dJ1qd, task, xdd1, edd, posture = self._terms(q, qd, ref)
        L = factor_mass_matrix(A, q)
        t1 = task_inertia(J1, L, self.singularity_damping)
        qdd1 = t1.Jbar @ (xdd1 - dJ1qd)
        J21 = task.jacobian @ t1.N
        t2 = task_inertia(J21, L, self.singularity_damping)
        qdd = qdd1 + t2.Jbar @ (edd - task_rates(task)[1] - task.jacobian @ qdd1)
        N21 = t1.N - t2.Jbar @ J21
        qdd = qdd + N21 @ cho_solve(L, posture, check_finite=False)
        tau = A @ qdd + h
        return self._finish(tau, qd, x, task)
