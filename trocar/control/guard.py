"""A trocar-error guard: when D exceeds a limit, stop pushing and hold safely.

``TrocarGuard(law, d_limit)`` wraps any law. While ``D ≤ d_limit`` it passes the inner law's
torque through. The first time ``D > d_limit`` (measured, from the inner law's output) it latches
into a safe hold: a computed-torque joint hold on the configuration measured at the trip,

    τ = b(q, q̇) + g(q) + A(q) (ω² (q_trip − q) − 2 ζ ω q̇)

so that every joint, whatever its inertia, behaves as a critically damped second-order system of
bandwidth ω (40 rad/s by default, well below the 1 kHz sampling: a fixed joint PD with the same
gains on the heavy carriage and on the 0.02 kg·m² wrist oscillates at the sampling rate). The arm
stops where it is instead of dragging the instrument sideways through the abdominal wall.
``ControlOutput.holding`` is True from then on; ``tripped_at_step`` / ``trip_reason`` say when and
why. Only ``reset()`` releases it.
"""

from __future__ import annotations

import numpy as np

from trocar.control.law import ControlLaw, ControlOutput, Reference
from trocar.instrument import trocar_distance
from trocar.validate import number


class TrocarGuard(ControlLaw):
    """Safe hold when the trocar distance exceeds ``d_limit`` [m] (module docstring)."""

    def __init__(
        self,
        law: ControlLaw,
        d_limit: float = 0.005,
        hold_bandwidth: float = 40.0,
        hold_damping_ratio: float = 1.0,
    ) -> None:
        super().__init__(law.robot, law.tau_limit)
        self.law = law
        self.name = f"{law.name}+guard"
        self.d_limit = number(d_limit, "guard d_limit [m]", positive=True)
        self.hold_bandwidth = number(hold_bandwidth, "guard hold_bandwidth [rad/s]", positive=True)
        self.hold_damping_ratio = number(
            hold_damping_ratio, "guard hold_damping_ratio", positive=True
        )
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
            "hold_bandwidth": self.hold_bandwidth,
            "hold_damping_ratio": self.hold_damping_ratio,
        }

    def compute(self, q: np.ndarray, qd: np.ndarray, ref: Reference) -> ControlOutput:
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
        w = self.hold_bandwidth
        qdd = w * w * (self.q_hold - q) - 2.0 * self.hold_damping_ratio * w * qd
        tau = self.robot.nonlinear_effects(q, qd) + self.robot.mass_matrix(q) @ qdd
        tau_sat, n = self.saturate(tau)
        return ControlOutput(
            tau_sat,
            tau,
            n,
            self.robot.tip_position(q),
            trocar_distance(self.robot, q, ref.p_tr),
            True,
        )
