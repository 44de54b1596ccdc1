"""Operational-space building blocks shared by the laws beyond the paper.

Everything uses a Cholesky factor of A (never an explicit inverse) and a damped inverse of the
task-space mobility ``J A⁻¹ Jᵀ`` so that no law produces NaN near a singularity: when the smallest
eigenvalue of the mobility falls below ``eps``, ``λ² = eps − λ_min`` is added to its diagonal
(the inverse then stays bounded; away from singularities nothing changes).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike
from scipy.linalg import cho_factor, cho_solve

from trocar.errors import ConfigurationError, NotPositiveDefiniteError, TrocarError

MassFactor = tuple[np.ndarray, bool]
"""A Cholesky factor of A as ``scipy.linalg.cho_factor`` returns it: (factor, lower)."""


class TaskInertia(NamedTuple):
    """Λ, the dynamically consistent inverse J̄ and the null-space projector of one task."""

    Lambda: np.ndarray
    """Λ = (J A⁻¹ Jᵀ)⁻¹ (m×m) [kg] (damped near singularities)."""
    Jbar: np.ndarray
    """J̄ = A⁻¹ Jᵀ Λ (nq×m)."""
    N: np.ndarray
    """N = 1 − J̄ J (nq×nq); the torque projector is Nᵀ = 1 − Jᵀ J̄ᵀ."""
    damped: bool
    """True when the mobility was regularised at this state."""


def check_finite(name: str, value: ArrayLike) -> np.ndarray:
    """``value`` as a float array, or a TrocarError naming ``name`` when it holds NaN/inf."""
    arr = np.asarray(value, dtype=float)
    if not np.all(np.isfinite(arr)):
        raise TrocarError(
            f"{name} contains NaN or inf ({arr.tolist()}); check the sensor or the reference "
            "that produced it"
        )
    return arr


def gain(value: ArrayLike, size: int, name: str) -> np.ndarray:
    """A gain given as a scalar or a vector, as a (size,) array; must be finite and ≥ 0."""
    g = np.broadcast_to(np.asarray(value, dtype=float), (size,)).copy()
    if not np.all(np.isfinite(g)) or np.any(g < 0):
        raise ConfigurationError(f"gain {name} must be finite and >= 0, got {value!r}")
    return g


def factor_mass_matrix(A: np.ndarray, q: np.ndarray | None = None) -> MassFactor:
    """Cholesky factor of A; ``NotPositiveDefiniteError`` (naming ``q`` when given) when A is
    not positive definite."""
    try:
        return cho_factor(A, lower=True, check_finite=False)
    except np.linalg.LinAlgError as exc:
        raise NotPositiveDefiniteError.at(q) from exc


def task_inertia(J: np.ndarray, A_chol: MassFactor, eps: float = 1e-6) -> TaskInertia:
    """Λ, J̄ and N for task Jacobian ``J`` (m×nq), with damping below mobility eigenvalue ``eps``."""
    AinvJt = cho_solve(A_chol, J.T, check_finite=False)
    mob = J @ AinvJt
    mob = 0.5 * (mob + mob.T)
    w_min = float(np.linalg.eigvalsh(mob)[0]) if mob.shape[0] > 1 else float(mob[0, 0])
    damped = w_min < eps
    if damped:
        mob = mob + (eps - w_min) * np.eye(mob.shape[0])
    Lambda = np.linalg.solve(mob, np.eye(mob.shape[0]))
    Lambda = 0.5 * (Lambda + Lambda.T)
    Jbar = AinvJt @ Lambda
    N = np.eye(J.shape[1]) - Jbar @ J
    return TaskInertia(Lambda, Jbar, N, damped)
