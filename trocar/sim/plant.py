"""The plant interface: the simulated (or real) robot that a control loop drives.

A plant holds the true joint state and advances it under a joint torque held constant
(zero-order hold) for a given duration, sub-stepped internally at its own step ``dt``. Like
dm_control's ``rl/control.py``, the step must divide the duration exactly: a plant refuses
``step(tau, duration)`` when ``duration / dt`` is not an integer to 1e-9 relative, instead of
silently stretching or shrinking the control period.

Units SI: q in [m] (prismatic) or [rad] (revolute), q̇ in [m/s] or [rad/s], τ in [N] or [N·m],
time in [s].
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from trocar.errors import ConfigurationError
from trocar.robot.protocol import Robot
from trocar.validate import number, vector

DIVISOR_RTOL = 1e-9
"""Relative tolerance on ``duration / dt`` being an integer."""


class PlantState(NamedTuple):
    """The true joint state of a plant (copies, safe to keep)."""

    q: np.ndarray
    """Joint position [m, rad] (nq,)."""
    qd: np.ndarray
    """Joint velocity [m/s, rad/s] (nq,)."""


def _clean_divisor(duration: float, dt: float) -> float:
    """The largest 'round' step (1, 2, 2.5 or 5 × 10^k s) ≤ dt that divides ``duration``."""
    for exponent in range(0, -9, -1):
        for mantissa in (5.0, 2.5, 2.0, 1.0):
            step = mantissa * 10.0**exponent
            if step <= dt * (1 + 1e-12):
                n = round(duration / step)
                if n >= 1 and abs(n * step - duration) <= DIVISOR_RTOL * duration:
                    return step
    return duration / max(1, round(duration / dt))


def robot_provenance(robot: Robot) -> dict[str, Any]:
    """The entries of a plant's ``describe`` that say which robot it simulates: its name, source
    file, the modifications made to it and whether its inertia was repaired."""
    d = robot.description
    return {
        "robot": d.name,
        "robot_source": d.source,
        "robot_modifications": list(d.modifications),
        "repaired": bool(robot.is_repaired),
    }


def substep_count(duration: float, dt: float) -> int:
    """Number of plant steps of ``dt`` [s] in ``duration`` [s]; refuses a non-divisor.

    Raises ``ConfigurationError`` when ``duration`` is not a positive integer multiple of ``dt``
    to ``DIVISOR_RTOL`` relative (for example a 0.3 ms plant step under a 1 ms control period).
    """
    duration = number(duration, "step duration [s]", positive=True)
    dt = number(dt, "plant step dt [s]", positive=True)
    ratio = duration / dt
    n = round(ratio)
    if n < 1 or abs(n * dt - duration) > DIVISOR_RTOL * duration:
        raise ConfigurationError(
            f"the plant step dt = {dt:g} s does not divide the duration {duration:g} s "
            f"(ratio {ratio:.12g}); choose a plant step that divides the control period, "
            f"e.g. {_clean_divisor(duration, dt):g} s"
        )
    return n


class Plant(ABC):
    """A robot whose true state advances under a zero-order-hold joint torque.

    Subclasses: ``PinocchioPlant`` (ABA + explicit integrator, published parameters) and
    ``MujocoPlant`` (MuJoCo, from a consistent description). The same interface can wrap a real
    robot: a control loop written against it does not know which it drives.

    Attributes every plant provides: ``nq``; ``dt`` plant step [s]; ``time`` simulated time [s];
    ``kinematics``, a ``Robot`` (``trocar.robot.protocol``) with the plant's geometry, used by the loop to compute true
    task quantities (tip position, trocar distance) from the true state.
    """

    nq: int
    kinematics: Robot

    @property
    @abstractmethod
    def dt(self) -> float:
        """Plant (integration) step [s]."""

    @property
    @abstractmethod
    def time(self) -> float:
        """Simulated time since the last ``reset`` [s]."""

    @abstractmethod
    def reset(self, q: ArrayLike, qd: ArrayLike | None = None) -> None:
        """Set the true state (q̇ = 0 when ``qd`` is None) and the time to 0."""

    @abstractmethod
    def step(self, tau: ArrayLike, duration: float) -> None:
        """Apply ``tau`` [N, N·m] (nq,) held constant for ``duration`` [s] (a multiple of ``dt``)."""

    @abstractmethod
    def state(self) -> PlantState:
        """The true state ``(q, qd)``, as copies."""

    def read_state(self, q_out: np.ndarray, qd_out: np.ndarray) -> None:
        """Write the true state into preallocated arrays (no allocation in a fast loop)."""
        q, qd = self.state()
        q_out[:] = q
        qd_out[:] = qd

    @abstractmethod
    def describe(self) -> dict[str, Any]:
        """JSON-serialisable description for the log's metadata (engine, dt, integrator, ...)."""

    # -- helpers for subclasses ---------------------------------------------------------------
    def _substeps(self, duration: float) -> int:
        """``substep_count(duration, self.dt)``, remembered for the last duration (a loop asks
        for the same control period every tick)."""
        cache: tuple[float, float, int] | None = getattr(self, "_substep_cache", None)
        if cache is not None and cache[0] == duration and cache[1] == self.dt:
            return cache[2]
        n = substep_count(duration, self.dt)
        self._substep_cache = (duration, self.dt, n)
        return n

    def _check_tau(self, tau: ArrayLike) -> np.ndarray:
        tau = np.asarray(tau, dtype=float)
        if tau.shape != (self.nq,):
            raise ConfigurationError(f"tau must have shape ({self.nq},), got {tau.shape}")
        return tau

    def _check_state(self, q: ArrayLike, qd: ArrayLike | None) -> tuple[np.ndarray, np.ndarray]:
        q = vector(q, "initial joint position q", size=self.nq)
        qd = (
            np.zeros(self.nq)
            if qd is None
            else vector(qd, "initial joint velocity qd", size=self.nq)
        )
        return q, qd
