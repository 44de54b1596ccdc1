"""Operational-space building blocks shared by every law: the paper's default gains, the gain
helper, the Cholesky factor of A and the damped task inertia.

Everything uses a Cholesky factor of A (never an explicit inverse) and a damped inverse of the
task-space mobility ``J A⁻¹ Jᵀ`` so that no law produces NaN near a singularity: when the smallest
eigenvalue ``w_min`` of the mobility falls below a floor ``ε``, ``λ² = ε − w_min`` is added to its
eigenvalues (the inverse then stays bounded by ``1/ε``; away from singularities nothing changes).
Each law chooses its floor (``singularity_damping``).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike
from scipy.linalg import cho_factor, cho_solve

from trocar.errors import ConfigurationError, NotPositiveDefiniteError
from trocar.validate import number

__all__ = [
    "DEFAULT_ALPHA",
    "DEFAULT_KD",
    "DEFAULT_KP",
    "MassFactor",
    "TaskInertia",
    "damped_task_inertia",
    "factor_mass_matrix",
    "gain",
    "posture_gain",
    "singularity_floor",
    "task_inertia",
]

DEFAULT_KP = 3000.0
"""Paper's position gain K_p [1/s²] (the tip task of every law, and the trocar task's default)."""
DEFAULT_KD = 25.0
"""Paper's velocity gain K_d [1/s]."""
DEFAULT_ALPHA = -4600.0
"""Paper's posture gain α [N/m] (Γ = α∇φ with ∇φ in m per m and m² per rad: N and N·m)."""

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
    mobility_damping: float = 0.0
    """λ² added to the eigenvalues of J A⁻¹ Jᵀ at this state [1/kg]; 0 away from singularities."""


def gain(value: ArrayLike, size: int, name: str, *, matrix: bool = False) -> np.ndarray:
    """A gain given as a scalar or per axis, finite and ≥ 0, as a (size,) array; with ``matrix``,
    as a (size×size) matrix (a scalar or a vector on its diagonal), which may also be given as a
    symmetric positive semi-definite matrix. ``ConfigurationError`` naming ``name`` otherwise."""
    g = np.asarray(value, dtype=float)
    if matrix and g.shape == (size, size):
        if not np.all(np.isfinite(g)) or not np.allclose(g, g.T):
            raise ConfigurationError(
                f"gain {name} must be a finite symmetric matrix, got {g.tolist()}"
            )
        if np.linalg.eigvalsh(g)[0] < 0:
            raise ConfigurationError(
                f"gain {name} must be positive semi-definite, got {g.tolist()}"
            )
        return g.copy()
    shapes = f"a scalar, a {size}-vector" + (f" or a {size}×{size} matrix" if matrix else "")
    if matrix and not (g.ndim == 0 or g.shape == (size,)):
        raise ConfigurationError(f"gain {name} must be {shapes}, got shape {g.shape}")
    try:
        diag = np.broadcast_to(g, (size,))
    except ValueError as exc:
        raise ConfigurationError(f"gain {name} must be {shapes}, got shape {g.shape}") from exc
    if not np.all(np.isfinite(diag)) or np.any(diag < 0):
        raise ConfigurationError(f"gain {name} must be finite and >= 0, got {value!r}")
    return np.diag(diag) if matrix else diag.copy()


def posture_gain(alpha: float, why: str) -> float:
    """The posture gain α [N/m] of the trocar cost α∇φ: finite and ≤ 0 (``why`` says what for);
    ``ConfigurationError`` otherwise."""
    value = number(alpha, "alpha [N/m]", f"it must be <= 0 {why}")
    if value > 0:
        raise ConfigurationError(f"alpha [N/m] must be <= 0 {why}, got {value!r}")
    return value


def singularity_floor(value: float) -> float:
    """A law's ``singularity_damping``: the floor of the mobility's eigenvalues [1/kg], > 0."""
    return number(
        value, "singularity_damping [1/kg]", "it keeps Λ bounded near singularities", positive=True
    )


def factor_mass_matrix(A: np.ndarray, q: np.ndarray | None = None) -> MassFactor:
    """Cholesky factor of A; ``NotPositiveDefiniteError`` (naming ``q`` when given) when A is
    not positive definite."""
    try:
        return cho_factor(A, lower=True, check_finite=False)
    except np.linalg.LinAlgError as exc:
        raise NotPositiveDefiniteError.at(q) from exc


def damped_task_inertia(mobility: np.ndarray, floor: float) -> tuple[np.ndarray, float]:
    """Λ from the mobility ``J A⁻¹ Jᵀ`` [1/kg], never singular: ``(mobility + λ² I)⁻¹`` with
    ``λ² = max(0, floor − w_min)`` and ``w_min`` its smallest eigenvalue, so that no eigenvalue is
    below ``floor`` [1/kg]. Away from singularities (``w_min ≥ floor``) λ² = 0 and Λ is exact.
    Returns (Λ [kg], λ² [1/kg])."""
    M = 0.5 * (mobility + mobility.T)
    w, V = np.linalg.eigh(M)
    lambda2 = max(0.0, floor - float(w[0]))
    Lambda = (V / (w + lambda2)) @ V.T
    return 0.5 * (Lambda + Lambda.T), lambda2


def task_inertia(J: np.ndarray, A_chol: MassFactor, floor: float) -> TaskInertia:
    """Λ, J̄ and N for the task Jacobian ``J`` (m×nq) and the Cholesky factor of A, the mobility's
    eigenvalues floored at ``floor`` [1/kg] (``damped_task_inertia``)."""
    AinvJt = cho_solve(A_chol, J.T, check_finite=False)
    Lambda, lambda2 = damped_task_inertia(J @ AinvJt, floor)
    Jbar = AinvJt @ Lambda
    N = np.eye(J.shape[1]) - Jbar @ J
    return TaskInertia(Lambda, Jbar, N, lambda2 > 0.0, lambda2)
