"""Tip and trocar controlled together as one augmented operational-space task.

The task ``z = (x, e)`` stacks the tip position (3) and the 2-D trocar error
(``trocar.instrument.trocar_error_2d``): ``J_z = [J₁; J₂]``, ``J̇_z q̇ = [J̇₁ q̇; J̇₂ q̇]``. With
``Λ_z = (J_z A⁻¹ J_zᵀ)⁻¹`` (Khatib 1987, eqs. for a single task; the augmented-task form of
Sciavicco & Siciliano's "augmented Jacobian", Egeland 1987):

    z̈* = (ẍ₁*, ë*)   (the same PD laws as the hierarchical law)
    Γ  = J_zᵀ Λ_z (z̈* − J̇_z q̇) + b + g + N_zᵀ Γ_posture,   N_z = 1 − J̄_z J_z

so that ``J_z q̈ + J̇_z q̇ = z̈*`` exactly on an exact model: both errors obey their own linear
second-order dynamics. On D2M2 J_z is square (5×5): Γ = A J_z⁻¹ (z̈* − J̇_z q̇) + b + g; on a 7-dof
arm two degrees of freedom remain for the posture torque. Unlike the hierarchy, neither task has
priority: near a configuration where the two conflict (J_z singular) both degrade together, through
the damped inverse.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import cho_solve

from trocar.control.law import ControlOutput, Reference
from trocar.control.operational import OperationalTrocarLaw, task_rates
from trocar.control.opspace import factor_mass_matrix, task_inertia


class AugmentedTrocarLaw(OperationalTrocarLaw):
    """Tip (3) + trocar error (2) as one operational task (module docstring)."""

    name = "augmented"

    def compute(self, q: np.ndarray, qd: np.ndarray, ref: Reference) -> ControlOutput:
        q, qd, A, h, x, J1, dJ1qd, task, xdd1, edd, posture = self._terms(q, qd, ref)
        L = factor_mass_matrix(A, q)
        Jz = np.vstack((J1, task.jacobian))
        drift = np.concatenate((dJ1qd, task_rates(task)[1]))
        zdd = np.concatenate((xdd1, edd))
        tz = task_inertia(Jz, L, self.singularity_damping)
        qdd = tz.Jbar @ (zdd - drift) + tz.N @ cho_solve(L, posture, check_finite=False)
        tau = A @ qdd + h
        return self._finish(tau, qd, x, task)
