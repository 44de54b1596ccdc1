"""What the teleoperation loop drives: a robot behind five calls, simulated or real.

``Backend`` is the contract (as upkie's backends): ``reset() -> Observation``, ``observe() ->
Observation``, ``step(tau, periods=1)``, ``close()``, ``describe()``, plus ``period_s`` and
``kinematics`` (a ``trocar.Robot`` with the robot's geometry: the true tip and D for the log, and
the model of the safe-hold torque). ``SimulatedBackend`` wraps a ``trocar.sim`` plant and sensor.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from trocar.robot.protocol import Robot

if TYPE_CHECKING:
    from trocar.sim.plant import Plant
    from trocar.sim.sensors import JointSensor


class Observation(NamedTuple):
    """The robot's state at one tick."""

    q_measured: np.ndarray
    """Joint positions as the controller sees them [m, rad] (nq,)."""
    qd_measured: np.ndarray
    """Joint velocities as the controller sees them [m/s, rad/s] (nq,)."""
    q: np.ndarray
    """True joint positions (a real robot: = measured) [m, rad] (nq,)."""
    qd: np.ndarray
    """True joint velocities [m/s, rad/s] (nq,)."""


class Backend(ABC):
    """What the loop needs from a robot, simulated or real. ``period_s``: the control period [s];
    ``kinematics``: a ``trocar.Robot`` with the robot's geometry (true tip and D for the log)."""

    period_s: float
    kinematics: Any

    @abstractmethod
    def reset(self) -> Observation:
        """Bring the robot to its start state (simulation) or read it (real robot)."""

    @abstractmethod
    def observe(self) -> Observation:
        """The state now."""

    @abstractmethod
    def step(self, tau: np.ndarray, periods: int = 1) -> None:
        """Apply the joint torque ``tau`` [N, N·m] (simulation: integrate it over ``periods``
        control periods; real robot: send it and return). The loop passes ``periods > 1`` when it
        skipped late ticks, so that a simulated robot keeps pace with the clock, holding the torque
        as a real one would."""

    def close(self) -> None:
        """Release the robot (real robot: zero torque / brakes). Nothing to do in simulation."""
        return None

    def describe(self) -> dict:
        return {"backend": type(self).__name__}


class SimulatedBackend(Backend):
    """A ``trocar.sim`` plant with a sensor: ``step`` integrates one control period."""

    def __init__(
        self,
        plant: Plant,
        q0: ArrayLike,
        *,
        period_s: float = 1e-3,
        sensor: JointSensor | None = None,
    ) -> None:
        from trocar.sim.plant import substep_count
        from trocar.sim.sensors import IdealSensor

        substep_count(period_s, plant.dt)  # the plant step must divide the period
        self.plant = plant
        self.kinematics = plant.kinematics
        self.period_s = float(period_s)
        self.sensor = IdealSensor() if sensor is None else sensor
        self.q0 = np.array(q0, dtype=float)
        self._q = np.zeros(plant.nq)
        self._qd = np.zeros(plant.nq)

    def reset(self) -> Observation:
        self.plant.reset(self.q0, np.zeros_like(self.q0))
        self.sensor.reset(self.period_s, self.q0, np.zeros_like(self.q0))
        return self.observe()

    def observe(self) -> Observation:
        self.plant.read_state(self._q, self._qd)
        m = self.sensor.measure(self._q, self._qd)
        return Observation(m.q, m.qd, self._q.copy(), self._qd.copy())

    def step(self, tau: np.ndarray, periods: int = 1) -> None:
        self.plant.step(tau, self.period_s * int(periods))

    def describe(self) -> dict:
        d = {"backend": "simulated", "plant": self.plant.describe()}
        if hasattr(self.sensor, "describe"):
            d["sensor"] = self.sensor.describe()
        return d


HOLD_DAMPING_PER_S = 20.0
"""Joint-space damping rate of the safe hold [1/s]: the joint velocities decay with a time
constant of 1 / 20 s = 50 ms."""


def hold_torque(
    robot: Robot, q: ArrayLike, qd: ArrayLike, tau_max: np.ndarray | None = None
) -> np.ndarray:
    """The safe-hold torque when the control law failed: gravity compensation and joint damping,
    ``τ = g(q) − c · A(q) · q̇`` with ``c = HOLD_DAMPING_PER_S``, clipped to ``tau_max`` [N, N·m].
    Independent of the law. Zero when the model gives a non-finite value (the state itself is then
    non-finite, and the loop stops)."""
    q = np.asarray(q, float)
    qd = np.asarray(qd, float)
    try:
        tau = robot.gravity(q) - HOLD_DAMPING_PER_S * (robot.mass_matrix(q) @ qd)
    except Exception:  # noqa: BLE001 — a model failure must not take the hold down with it
        tau = np.zeros_like(q)
    tau = np.asarray(tau, float)
    if not np.all(np.isfinite(tau)):
        tau = np.zeros_like(q)
    if tau_max is not None:
        tau = np.clip(tau, -tau_max, tau_max)
    return tau
