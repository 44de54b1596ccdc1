"""Zero-order-hold compensation: evaluate any law at the middle of the period it will act over.

A digital controller computes τ from the state sampled at t_k and holds it until t_k + T. On an
exact model the operational-space laws give ``Ẍ = Ẍ*`` at t_k only; during the period the state
moves and the tip acceleration drifts from what was asked, an error first order in T (on D2M2 at
1 kHz, 14 µm on the reference circle with the paper's law, 2.5 µm at 5 kHz).

``ZohCompensated(law, period)`` predicts, with the controller's model and the torque being applied
now, the state at the middle of the coming period,

    q̈ = A⁻¹ (τ_prev − b − g − friction),  q_m = q + (T/2) q̇ + (T²/8) q̈,  q̇_m = q̇ + (T/2) q̈,

advances the reference by T/2 the same way (``x_d + (T/2) ẋ_d + (T²/8) ẍ_d``, ``ẋ_d + (T/2) ẍ_d``,
the trocar by ``(T/2) ẋ_Tr``) and asks the inner law for the torque there: the held torque is then
right on average over the period, and the first-order error cancels. It is an implementation
option of a sampled controller, not a new law; logs and tables say when it is on
(``+zoh`` in the law's name).

``last_mid_state`` keeps the state the inner law last ran at, ``(q_m, q̇_m)``. Under a model
observer (``trocar.control.observer.ObservedLaw``) it is, to O(T²·(Δq̈ + d)) in position and
O(T·(Δq̈ + d)) in velocity, the midpoint of the observer's next prediction (Δq̈ the change of the
model acceleration from τ_prev to the torque applied, d the observer's disturbance estimate): the
observer takes its midpoint acceleration there, so that the compiled loop solves with the
factor of A the law already computed instead of running one more forward dynamics.
"""

from __future__ import annotations

import numpy as np

from trocar.control.law import ControlLaw, ControlOutput, Reference
from trocar.validate import number


class ZohCompensated(ControlLaw):
    """Run ``law`` on the state and reference predicted at mid-period (module docstring)."""

    def __init__(self, law: ControlLaw, period: float, friction: bool = True) -> None:
        super().__init__(law.robot, law.tau_limit)
        self.law = law
        self.period = number(period, "ZOH compensation period [s]", positive=True)
        self.friction = bool(friction)
        self.name = f"{law.name}+zoh"
        self._tau_prev: np.ndarray | None = None
        self.last_mid_state: tuple[np.ndarray, np.ndarray] | None = None
        """``(q_m, q̇_m)`` [m, rad; m/s, rad/s] of the last ``compute``: the state the inner law
        ran at (None before the first)."""

    def reset(self) -> None:
        self.law.reset()
        self._tau_prev = None
        self.last_mid_state = None

    def parameters(self) -> dict:
        return {
            "name": self.name,
            "inner": self.law.parameters(),
            "zoh_compensation": {"period_s": self.period, "friction": self.friction},
        }

    def compute(self, q: np.ndarray, qd: np.ndarray, ref: Reference) -> ControlOutput:
        q = np.asarray(q, dtype=float)
        qd = np.asarray(qd, dtype=float)
        h = 0.5 * self.period
        if self._tau_prev is None:
            qdd = np.zeros_like(q)
        else:
            qdd = self.robot.forward_dynamics(q, qd, self._tau_prev, with_friction=self.friction)
        q_mid = q + h * qd + 0.5 * h * h * qdd
        qd_mid = qd + h * qdd
        ref_mid = Reference(
            np.asarray(ref.x_d) + h * np.asarray(ref.xd_d) + 0.5 * h * h * np.asarray(ref.xdd_d),
            np.asarray(ref.xd_d) + h * np.asarray(ref.xdd_d),
            ref.xdd_d,
            ref.p_tr if ref.pd_tr is None else np.asarray(ref.p_tr) + h * np.asarray(ref.pd_tr),
            ref.pd_tr,
        )
        self.last_mid_state = (q_mid, qd_mid)
        out = self.law.compute(q_mid, qd_mid, ref_mid)
        self._tau_prev = np.array(out.tau, dtype=float)
        return out
