"""The paper's controller: dynamic task / posture decoupling, eq. (15), in two readings
(corrected as in docs/paper.md).

With the tip task ``X`` (3), ``J`` its Jacobian, ``A`` the joint-space inertia, ``b`` Coriolis and
centrifugal forces, ``g`` gravity, ``Λ = (J A⁻¹ Jᵀ)⁻¹`` and ``J̄ = A⁻¹ Jᵀ Λ``:

    Ẍ* = Ẍ_d + K_d (Ẋ_d − Ẋ) + K_p (X_d − X)                        (Fig. 1)
    Γ  = Jᵀ Λ (Ẍ* − J̇ q̇ − J A⁻¹ (Γ_null − b − g)) + Γ_null            (11, 15)
       = Jᵀ F + (I − Jᵀ J̄ᵀ) Γ_null,   F = Λ (Ẍ* − J̇ q̇) + J̄ᵀ (b + g)   (13)

On an exact model this gives ``J q̈ + J̇ q̇ = Ẍ*`` whatever ``Γ_null`` is. The two readings differ
only in ``Γ_null``:

- ``"literal"`` (eq. 15 as printed): ``Γ_null = α ∇φ``; then
  ``q̈ = J̄ (Ẍ* − J̇ q̇) + (I − J̄ J) A⁻¹ (α ∇φ − b − g)``: gravity and Coriolis are not compensated
  in the null space.
- ``"compensated"``: ``Γ_null = α ∇φ + b + g``; then the null-space acceleration is
  ``(I − J̄ J) A⁻¹ α ∇φ``.

``φ = D²`` is the squared trocar distance (``trocar.instrument``) and ``α < 0`` so that φ decreases.
Friction (FV, FS) is not in the model of eq. (1): compensating it (adding ``friction(q̇)``) is an
option, off by default. Near a singularity of the tip task the mobility ``J A⁻¹ Jᵀ`` is
regularised (see ``damped_task_inertia``) so the torque stays finite.

``DecouplingLaw.terms`` returns every intermediate quantity (for tests, logs and as the reference
that a fast implementation must match); ``compute`` is ``terms`` plus saturation.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from trocar.control.law import ControlLaw, ControlOutput, Reference
from trocar.control.opspace import (
    DEFAULT_ALPHA,
    DEFAULT_KD,
    DEFAULT_KP,
    damped_task_inertia,
    factor_mass_matrix,
    gain,
    posture_gain,
    singularity_floor,
    task_inertia,
)
from trocar.errors import ConfigurationError, TrocarError
from trocar.instrument import TrocarGeometry, trocar_geometry
from trocar.robot.protocol import Robot

__all__ = [
    "DEFAULT_ALPHA",
    "DEFAULT_KD",
    "DEFAULT_KP",
    "DEFAULT_SINGULARITY_DAMPING",
    "READINGS",
    "DecouplingLaw",
    "DecouplingTerms",
    "damped_task_inertia",
    "pd_acceleration",
]

DEFAULT_SINGULARITY_DAMPING = 1e-3
"""Floor of the eigenvalues of the mobility J A⁻¹ Jᵀ [1/kg]: the task inertia Λ never exceeds
1000 kg. At D2M2's nominal posture the smallest eigenvalue is 0.027 1/kg (37 kg, the vertical
axis), so the floor acts only close to a singularity."""

READINGS = ("literal", "compensated")
"""The two readings of eq. (15): ``Γ_null = α∇φ`` and ``Γ_null = α∇φ + b + g``."""


class DecouplingTerms(NamedTuple):
    """Every quantity of one evaluation of eq. (15), all in the base frame, SI units."""

    tip_in_base: np.ndarray
    """X (3,): tip position from the measured q [m]."""
    tip_velocity: np.ndarray
    """Ẋ = J q̇ (3,) [m/s]."""
    jacobian: np.ndarray
    """J (3×nq): tip linear Jacobian."""
    bias_acceleration: np.ndarray
    """J̇ q̇ (3,) [m/s²]."""
    mass_matrix: np.ndarray
    """A (nq×nq), rotor inertias included [kg, kg·m²]."""
    nonlinear_effects: np.ndarray
    """b + g (nq,) [N, N·m]."""
    task_inertia: np.ndarray
    """Λ (3×3) [kg], regularised when ``mobility_damping > 0``."""
    jbar: np.ndarray
    """J̄ = A⁻¹ Jᵀ Λ (nq×3): dynamically consistent generalised inverse of J."""
    mobility_damping: float
    """λ² added to the eigenvalues of J A⁻¹ Jᵀ at this state [1/kg]; 0 away from singularities."""
    xdd_star: np.ndarray
    """Ẍ* (3,): the commanded tip acceleration (PD + feedforward) [m/s²]."""
    geometry: TrocarGeometry
    """The trocar geometry: D, φ, ∇φ, ... (``trocar.instrument``)."""
    gamma_null: np.ndarray
    """Γ_null (nq,) [N, N·m]: α∇φ (literal) or α∇φ + b + g (compensated)."""
    force: np.ndarray
    """F = Λ (Ẍ* − J̇ q̇) + J̄ᵀ (b + g) (3,) [N] of eq. (13)."""
    tau_task: np.ndarray
    """Jᵀ F (nq,) [N, N·m]."""
    tau_posture: np.ndarray
    """(I − Jᵀ J̄ᵀ) Γ_null (nq,) [N, N·m]: the posture torque, which does not act on the tip."""
    tau_friction: np.ndarray
    """Friction compensation friction(q̇) (nq,) [N, N·m]; zeros when the option is off."""
    tau: np.ndarray
    """Γ = Jᵀ F + (I − Jᵀ J̄ᵀ) Γ_null + friction compensation (nq,) [N, N·m], before saturation."""


def _gain_for_log(K: np.ndarray) -> float | list[float] | list[list[float]]:
    """A gain matrix as JSON: a scalar if isotropic, the diagonal if diagonal, else nested lists."""
    d = np.diag(K)
    if np.array_equal(K, np.diag(d)):
        return float(d[0]) if np.all(d == d[0]) else d.tolist()
    return K.tolist()


def pd_acceleration(
    x: np.ndarray, xd: np.ndarray, ref: Reference, kp: np.ndarray, kd: np.ndarray
) -> np.ndarray:
    """Ẍ* = Ẍ_d + K_d (Ẋ_d − Ẋ) + K_p (X_d − X) [m/s²] for tip position ``x`` [m] and velocity
    ``xd`` [m/s]; ``kp`` [1/s²], ``kd`` [1/s] are 3×3 matrices."""
    return ref.xdd_d + kd @ (ref.xd_d - xd) + kp @ (ref.x_d - x)


class DecouplingLaw(ControlLaw):
    """Eq. (15): operational-space tip control with the trocar cost in the null space.

    ``reading``: ``"literal"`` (Γ_null = α∇φ, eq. 15 as printed) or ``"compensated"``
    (Γ_null = α∇φ + b + g). ``kp`` [1/s²], ``kd`` [1/s]: scalars, 3-vectors (diagonal) or 3×3
    matrices. ``alpha`` ≤ 0 [N/m]: the posture gain of eq. (12).
    ``friction_compensation``: add ``robot.friction(q̇)`` (the controller model's FV, FS).
    ``tau_limit``: per-joint saturation [N, N·m], a scalar or an nq-vector, ``"robot"`` for the
    robot file's ``tau_max``, or None (no saturation). ``singularity_damping`` > 0: eigenvalue floor
    of J A⁻¹ Jᵀ [1/kg] (``damped_task_inertia``). ``pd_tr`` of the reference is not used: eq. (15)
    needs only the trocar's current position.
    """

    def __init__(
        self,
        robot: Robot,
        reading: str = "compensated",
        *,
        kp: ArrayLike = DEFAULT_KP,
        kd: ArrayLike = DEFAULT_KD,
        alpha: float = DEFAULT_ALPHA,
        friction_compensation: bool = False,
        tau_limit: ArrayLike | None = None,
        singularity_damping: float = DEFAULT_SINGULARITY_DAMPING,
    ) -> None:
        if reading not in READINGS:
            raise ConfigurationError(
                f"unknown reading {reading!r} of eq. (15); choose one of {', '.join(READINGS)}"
            )
        super().__init__(robot, tau_limit=tau_limit)
        self.reading = reading
        self.name = f"decoupling-{reading}"
        self.kp = gain(kp, 3, "kp", matrix=True)
        self.kd = gain(kd, 3, "kd", matrix=True)
        self.alpha = posture_gain(alpha, "so that the trocar distance decreases (eq. 12)")
        self.friction_compensation = bool(friction_compensation)
        self.singularity_damping = singularity_floor(singularity_damping)

    @property
    def compensates_null_space(self) -> bool:
        """True for the reading with b + g added to Γ_null."""
        return self.reading == "compensated"

    def parameters(self) -> dict:
        return {
            "name": self.name,
            "equation": "eq. (15), Michelin et al. 2004",
            "reading": self.reading,
            "gamma_null": "alpha*grad_phi + b + g"
            if self.compensates_null_space
            else "alpha*grad_phi",
            "kp": _gain_for_log(self.kp),
            "kd": _gain_for_log(self.kd),
            "alpha": self.alpha,
            "friction_compensation": self.friction_compensation,
            "tau_limit": None if self.tau_limit is None else self.tau_limit.tolist(),
            "singularity_damping": self.singularity_damping,
        }

    def terms(self, q: np.ndarray, qd: np.ndarray, ref: Reference) -> DecouplingTerms:
        """Evaluate eq. (15) at measured ``q`` [m, rad], ``qd`` [m/s, rad/s], returning every term."""
        q, qd, ref = self.check_inputs(q, qd, ref)
        robot = self.robot
        x = robot.tip_position(q)
        J = robot.tip_jacobian(q)
        xd = J @ qd
        Jdqd = robot.tip_bias_acceleration(q, qd)
        A = robot.mass_matrix(q)
        h = robot.nonlinear_effects(q, qd)
        inertia = task_inertia(J, factor_mass_matrix(A, q), self.singularity_damping)
        Lambda, Jbar = inertia.Lambda, inertia.Jbar

        geometry = trocar_geometry(robot, q, ref.p_tr)
        xdd_star = pd_acceleration(x, xd, ref, self.kp, self.kd)
        gamma_null = self.alpha * geometry.gradient
        if self.compensates_null_space:
            gamma_null = gamma_null + h

        # Eq. (15) as written: Γ = Jᵀ Λ (Ẍ* − J̇q̇ − J A⁻¹ (Γ_null − b − g)) + Γ_null, split as (13).
        force = Lambda @ (xdd_star - Jdqd) + Jbar.T @ h
        tau_task = J.T @ force
        tau_posture = gamma_null - J.T @ (Jbar.T @ gamma_null)
        tau_friction = robot.friction(qd) if self.friction_compensation else np.zeros(self.nq)
        tau = tau_task + tau_posture + tau_friction
        if not np.all(np.isfinite(tau)):
            raise TrocarError(
                f"{self.name}: non-finite torque {tau.tolist()} at q = {q.tolist()}, "
                f"qd = {qd.tolist()} (this is a bug: please report it with this state)"
            )
        return DecouplingTerms(
            tip_in_base=x,
            tip_velocity=xd,
            jacobian=J,
            bias_acceleration=Jdqd,
            mass_matrix=A,
            nonlinear_effects=h,
            task_inertia=Lambda,
            jbar=Jbar,
            mobility_damping=inertia.mobility_damping,
            xdd_star=xdd_star,
            geometry=geometry,
            gamma_null=gamma_null,
            force=force,
            tau_task=tau_task,
            tau_posture=tau_posture,
            tau_friction=tau_friction,
            tau=tau,
        )

    def compute(self, q: np.ndarray, qd: np.ndarray, ref: Reference) -> ControlOutput:
        """Joint torque [N, N·m] of eq. (15) for the measured state and the reference."""
        t = self.terms(q, qd, ref)
        tau, n_saturated = self.saturate(t.tau)
        return ControlOutput(
            tau=tau if n_saturated else t.tau.copy(),
            tau_unsaturated=t.tau,
            n_saturated=n_saturated,
            tip_in_base=t.tip_in_base,
            trocar_distance=t.geometry.distance,
        )
