"""A trocar-error guard: when D exceeds a limit, stop pushing and hold safely.

``TrocarGuard(law, d_limit)`` wraps any law. While ``D ≤ d_limit`` it passes the inner law's
torque through. The first time ``D > d_limit`` (measured, from the inner law's output) it latches
into a safe hold: a joint-space PD to the configuration measured at the trip, with gravity
compensation (``τ = g(q) + K_q (q_trip − q) − D_q q̇``), so the arm stops where it is instead of
dragging the instrument sideways through the abdominal wall. ``ControlOutput.holding`` is True from
then on, ``tripped_at_s`` / ``trip_reason`` say when and why. Only ``reset()`` releases it.
"""

from __future__ import annotations

import numpy as np

from trocar.control.law import ControlLaw, ControlOutput, Reference
from trocar.control.opspace import gain
from trocar.errors import ConfigurationError


class TrocarGuard(ControlLaw):
    """Safe hold when the trocar distance exceeds ``d_limit`` [m] (module docstring)."""

    def __init__(
        self,
        law: ControlLaw,
        d_limit: float = 0.005,
        hold_stiffness=None,
        hold_damping=None,
        clock=None,
    ) -> None:
        super().__init__(law.robot, law.tau_limit)
        if not np.isfinite(d_limit) or d_limit <= 0:
            raise ConfigurationError(f"guard d_limit must be > 0 [m], got {d_limit}")
        self.law = law
        self.name = f"{law.name}+guard"
        self.d_limit = float(d_limit)
        nq = law.robot.nq
        # Default hold gains: stiff enough to stop the arm, soft enough for noisy velocities.
        self.hold_stiffness = gain(400.0 if hold_stiffness is None else hold_stiffness, nq, "kq")
        self.hold_damping = gain(40.0 if hold_damping is None else hold_damping, nq, "dq")
        self.clock = clock
        self.reset()

    def reset(self) -> None:
        self.law.reset()
        self.q_hold: np.ndarray | None = None
        self.tripped_at_step: int | None = None
        self.trip_reason: str | None = None
        self._step = 0

    @property
    def holding(self) -> bool:
        return self.q_hold is not None

    def parameters(self) -> dict:
        return {
            "name": self.name,
            "inner": self.law.parameters(),
            "d_limit": self.d_limit,
            "hold_stiffness": self.hold_stiffness.tolist(),
            "hold_damping": self.hold_damping.tolist(),
        }

    def compute(self, q, qd, ref: Reference) -> ControlOutput:
        self._step += 1
        if self.q_hold is None:
            out = self.law.compute(q, qd, ref)
            if out.trocar_distance <= self.d_limit:
                return out
            self.q_hold = np.array(q, dtype=float)
            self.tripped_at_step = self._step - 1
            self.trip_reason = (
                f"trocar distance D = {out.trocar_distance * 1e3:.3f} mm exceeded the guard limit "
                f"{self.d_limit * 1e3:.3f} mm: safe hold engaged"
            )
        q = np.asarray(q, dtype=float)
        qd = np.asarray(qd, dtype=float)
        tau = (
            self.robot.gravity(q) + self.hold_stiffness * (self.q_hold - q) - self.hold_damping * qd
        )
        tau_sat, n = self.saturate(tau)
        from trocar.instrument import trocar_distance

        return ControlOutput(
            tau_sat,
            tau,
            n,
            self.robot.tip_position(q),
            trocar_distance(self.robot, q, ref.p_tr),
            True,
        )
