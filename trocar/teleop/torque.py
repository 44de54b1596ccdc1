"""Between the control law and the robot: what torque may reach the backend.

``TorqueGuard`` checks the law's output (it raised, a non-finite or misshapen torque, a torque
beyond ``tau_max``: a control fault, and the safe hold of ``hold_torque`` takes over until the
operator re-enables), clips to ±``tau_max``, limits the change per tick (the slew limit), and
remembers the torque applied. Whatever it returns is finite, within ±``tau_max`` and the slew
limit.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from trocar.control.law import ControlLaw, ControlOutput, Reference
from trocar.errors import ConfigurationError
from trocar.robot.protocol import Robot
from trocar.teleop.backend import Observation, hold_torque
from trocar.teleop.protocol import FaultCode
from trocar.teleop.safety import TeleopSafety

MAX_CONTROL_FAULT_EVENTS = 20
"""Control faults kept with their tick, time and reason (``SessionStats.control_fault_events``)."""
TORQUE_LIMIT_TOLERANCE = 1e-9
"""Relative slack on ``tau_max`` before a law output counts as beyond the limits."""


def per_joint(value: ArrayLike | None, nq: int, name: str) -> np.ndarray | None:
    """``value`` (a scalar or (nq,)) as a (nq,) array of positive limits, or None."""
    if value is None:
        return None
    a = np.broadcast_to(np.asarray(value, float), (nq,)).copy()
    if not np.all(np.isfinite(a)) or not np.all(a > 0):
        raise ConfigurationError(f"{name} must be > 0 per joint, got {a}")
    return a


class TorqueGuard:
    """The law's torque, checked, or the safe hold; then clipped and slew-limited.

    ``tau_max``: joint torque limits [N, N·m] (nq,) or None. ``step_limit``: largest change of
    each joint torque per tick [N, N·m] (nq,) or None. Never raises on a failing law.
    """

    def __init__(
        self,
        law: ControlLaw,
        safety: TeleopSafety,
        kinematics: Robot,
        tau_max: np.ndarray | None,
        step_limit: np.ndarray | None,
    ) -> None:
        self.law, self.safety, self.kin = law, safety, kinematics
        self.tau_max = tau_max
        self.step_limit = step_limit
        self.tau_prev: np.ndarray | None = None
        """The torque applied last tick [N, N·m] (None before the first)."""
        self.dtau_max = np.zeros(kinematics.nq)
        """Largest |τ[k] − τ[k−1]| per joint so far [N, N·m]."""
        self.torque_limited_ticks = 0
        self.fault_events: list[dict] = []
        self.in_control_hold = False

    def law_torque(self, obs: Observation, reference: Reference):
        """(output or None, why it failed or None). Never raises."""
        try:
            out = self.law.compute(obs.q_measured, obs.qd_measured, reference)
            tau = np.asarray(out.tau, dtype=float)
        except Exception as exc:  # noqa: BLE001 — a failing law is a control fault, not an exit
            return None, f"the law raised {type(exc).__name__}: {exc}"
        if tau.shape != obs.q_measured.shape or not np.all(np.isfinite(tau)):
            return None, f"the law returned a non-finite or misshapen torque {tau.tolist()}"
        tmax = self.tau_max
        if tmax is not None and np.any(np.abs(tau) > tmax * (1 + TORQUE_LIMIT_TOLERANCE)):
            j = int(np.argmax(np.abs(tau) / tmax))
            return None, f"the law's torque {tau[j]:.4g} on joint {j + 1} exceeds ±{tmax[j]:.4g}"
        return out, None

    def control(self, k: int, t_robot: float, obs: Observation, reference: Reference):
        """(the law's output, None) or (None, why) when the safe hold acts this tick: the law just
        failed, or failed earlier and the operator has not re-enabled yet."""
        safety = self.safety
        if safety.fault is FaultCode.CONTROL:
            safety.measured_tip_in_base = self.kin.tip_position(obs.q_measured)
            self.in_control_hold = True
            return None, "holding after a control fault"
        if self.in_control_hold:  # re-enabled after a control fault: the law starts afresh
            self.in_control_hold = False
            self.law.reset()
        out, why = self.law_torque(obs, reference)
        if why is None:
            return out, None
        safety.control_fault()
        safety.measured_tip_in_base = self.kin.tip_position(obs.q_measured)
        self.in_control_hold = True
        if len(self.fault_events) < MAX_CONTROL_FAULT_EVENTS:
            self.fault_events.append({"tick": k, "t_s": t_robot, "why": why})
        return None, why

    def torque(self, obs: Observation, out: ControlOutput | None) -> np.ndarray:
        """What reaches the backend: the law's torque, or (``out`` None) the safe hold — gravity
        compensation and joint damping — both clipped and slew-limited."""
        if out is None:
            tau = hold_torque(self.kin, obs.q_measured, obs.qd_measured, self.tau_max)
        else:
            tau = np.asarray(out.tau, dtype=float)
        return self.limit(tau)

    def limit(self, tau: np.ndarray) -> np.ndarray:
        """Clip to ±tau_max and to the slew limit: what reaches the backend."""
        if self.tau_max is not None:
            tau = np.clip(tau, -self.tau_max, self.tau_max)
        prev = self.tau_prev
        if self.step_limit is not None and prev is not None:
            dtau = tau - prev
            limited = np.clip(dtau, -self.step_limit, self.step_limit)
            if np.any(limited != dtau):
                self.torque_limited_ticks += 1
                tau = prev + limited
        if not np.all(np.isfinite(tau)):  # cannot happen: both inputs are finite; belt and braces
            tau = np.zeros_like(tau) if prev is None else prev.copy()
        return tau

    def applied(self, tau: np.ndarray) -> None:
        """Record that ``tau`` reached the backend (the next slew limit starts from it)."""
        if self.tau_prev is not None:
            np.maximum(self.dtau_max, np.abs(tau - self.tau_prev), out=self.dtau_max)
        self.tau_prev = tau
