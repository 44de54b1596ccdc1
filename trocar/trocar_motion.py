"""The trocar point ``x_Tr(t)`` as a function of time: fixed, breathing, relocated, or a sum.

The paper's control scheme takes the trocar point as an input; a patient breathes and a surgeon may
move the port. Every motion gives the position [m] and velocity [m/s] in the base frame
(``sample(t)``), its acceleration [m/s²] (``acceleration(t)``) and a JSON-able ``describe()``.

Composition: each motion has a rest point ``p0`` and a displacement ``position(t) − p0``;
``compose(a, b, ...)`` (or ``a + b``) moves like ``a`` plus the displacements of the others, e.g.
``StepTrocar(p, offset, 2.0) + BreathingTrocar(p)`` breathes around the relocated point.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from trocar.errors import ConfigurationError
from trocar.validate import number, vector

__all__ = [
    "BreathingTrocar",
    "ComposedTrocar",
    "DelayedTrocar",
    "FixedTrocar",
    "StepTrocar",
    "TrocarMotion",
    "TrocarState",
    "as_trocar_motion",
    "compose",
]


class TrocarState(NamedTuple):
    """The trocar point at one instant, base frame."""

    position: np.ndarray
    """``x_Tr`` [m] (3,)."""
    velocity: np.ndarray
    """``ẋ_Tr`` [m/s] (3,)."""


class TrocarMotion(ABC):
    """Base of every trocar motion. ``p0``: the rest point [m] (3,), base frame."""

    p0: np.ndarray

    @abstractmethod
    def _evaluate(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Position [m], velocity [m/s], acceleration [m/s²] at time ``t`` [s]."""

    def sample(self, t: float) -> TrocarState:
        """Position [m] and velocity [m/s] of the trocar point at time ``t`` [s]."""
        p, v, _ = self._evaluate(float(t))
        return TrocarState(p, v)

    def position(self, t: float) -> np.ndarray:
        """``x_Tr(t)`` [m] (3,)."""
        return self._evaluate(float(t))[0]

    def velocity(self, t: float) -> np.ndarray:
        """``ẋ_Tr(t)`` [m/s] (3,)."""
        return self._evaluate(float(t))[1]

    def acceleration(self, t: float) -> np.ndarray:
        """``ẍ_Tr(t)`` [m/s²] (3,)."""
        return self._evaluate(float(t))[2]

    def displacement(self, t: float) -> np.ndarray:
        """``x_Tr(t) − p0`` [m] (3,): what this motion adds when composed onto another."""
        return self.position(t) - self.p0

    @property
    def is_fixed(self) -> bool:
        """True when the point never moves."""
        return False

    @abstractmethod
    def describe(self) -> dict:
        """JSON-able description (kind and parameters, SI units)."""

    def __add__(self, other: TrocarMotion) -> ComposedTrocar:
        return compose(self, other)


class FixedTrocar(TrocarMotion):
    """A trocar point that does not move: ``p`` [m] (3,)."""

    def __init__(self, p: ArrayLike) -> None:
        self.p0 = vector(p, "trocar position [m]")

    def _evaluate(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        z = np.zeros(3)
        return self.p0.copy(), z, z.copy()

    @property
    def is_fixed(self) -> bool:
        return True

    def describe(self) -> dict:
        return {"kind": "fixed", "position_m": self.p0.tolist()}


class BreathingTrocar(TrocarMotion):
    """``x_Tr(t) = p0 + amplitude · sin(2π f t + phase) · direction`` (patient breathing).

    ``amplitude`` [m] (peak, default 5 mm), ``frequency`` [Hz] (default 0.25 Hz, 15 breaths per
    minute), ``direction`` (normalised, default vertical), ``phase`` [rad]. With phase 0 the point
    starts at ``p0`` moving at its peak speed ``2π f · amplitude`` (7.9 mm/s by default).
    """

    def __init__(
        self,
        p0: ArrayLike,
        amplitude: float = 0.005,
        frequency: float = 0.25,
        direction: ArrayLike = (0.0, 0.0, 1.0),
        phase: float = 0.0,
    ) -> None:
        self.p0 = vector(p0, "trocar position p0 [m]")
        self.amplitude = number(amplitude, "breathing amplitude [m]", nonnegative=True)
        self.frequency = number(frequency, "breathing frequency [Hz]", positive=True)
        self.phase = number(phase, "breathing phase [rad]")
        d = vector(direction, "breathing direction")
        n = float(np.linalg.norm(d))
        if n < 1e-12:
            raise ConfigurationError("breathing direction must be a non-zero vector")
        self.direction = d / n

    def _evaluate(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        w = 2.0 * math.pi * self.frequency
        arg = w * t + self.phase
        a = self.amplitude * self.direction
        return (
            self.p0 + a * math.sin(arg),
            a * (w * math.cos(arg)),
            a * (-w * w * math.sin(arg)),
        )

    @property
    def is_fixed(self) -> bool:
        return self.amplitude == 0.0

    def describe(self) -> dict:
        return {
            "kind": "breathing",
            "p0_m": self.p0.tolist(),
            "amplitude_m": self.amplitude,
            "frequency_hz": self.frequency,
            "direction": self.direction.tolist(),
            "phase_rad": self.phase,
        }


class StepTrocar(TrocarMotion):
    """A relocation: ``p0`` until ``t_step`` [s], then ``p0 + offset`` [m].

    ``ramp`` [s] > 0: the move is a minimum-jerk transition over ``[t_step, t_step + ramp]``
    (velocity and acceleration continuous, peak speed 1.875·|offset|/ramp). ``ramp = 0``: a pure
    step, right-continuous (at ``t == t_step`` the point is already at ``p0 + offset``); its
    velocity is a Dirac impulse, which cannot be sampled: it is **reported as zero** at every
    instant (and ``impulse`` holds the jump ``offset`` [m]), so a law that uses ``ẋ_Tr`` sees no
    spike and only the position jumps.
    """

    def __init__(self, p0: ArrayLike, offset: ArrayLike, t_step: float, ramp: float = 0.0) -> None:
        self.p0 = vector(p0, "trocar position p0 [m]")
        self.offset = vector(offset, "trocar step offset [m]")
        self.t_step = number(t_step, "trocar step time t_step [s]", nonnegative=True)
        self.ramp = number(ramp, "trocar step ramp [s]", nonnegative=True)

    @property
    def impulse(self) -> np.ndarray:
        """The jump [m] of a pure step (zero vector when ``ramp > 0``)."""
        return self.offset.copy() if self.ramp == 0.0 else np.zeros(3)

    def _evaluate(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        z = np.zeros(3)
        if t < self.t_step:
            return self.p0.copy(), z, z.copy()
        if self.ramp == 0.0 or t >= self.t_step + self.ramp:
            return self.p0 + self.offset, z, z.copy()
        tau = (t - self.t_step) / self.ramp
        s = tau**3 * (10.0 - 15.0 * tau + 6.0 * tau * tau)
        sd = tau**2 * (30.0 - 60.0 * tau + 30.0 * tau * tau) / self.ramp
        sdd = tau * (60.0 - 180.0 * tau + 120.0 * tau * tau) / self.ramp**2
        return self.p0 + s * self.offset, sd * self.offset, sdd * self.offset

    @property
    def is_fixed(self) -> bool:
        return not np.any(self.offset)

    def describe(self) -> dict:
        return {
            "kind": "step",
            "p0_m": self.p0.tolist(),
            "offset_m": self.offset.tolist(),
            "t_step_s": self.t_step,
            "ramp_s": self.ramp,
            "velocity_of_pure_step": "reported as zero (Dirac impulse not sampled)",
        }


class ComposedTrocar(TrocarMotion):
    """``base(t) + Σ other.displacement(t)``: the motions' displacements add up."""

    def __init__(self, base: TrocarMotion, *others: TrocarMotion) -> None:
        for m in (base, *others):
            if not isinstance(m, TrocarMotion):
                raise ConfigurationError(f"can only compose TrocarMotion objects, got {m!r}")
        self.base = base
        self.others = tuple(others)
        self.p0 = base.p0.copy()

    def _evaluate(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        p, v, a = (x.copy() for x in self.base._evaluate(t))
        for m in self.others:
            pm, vm, am = m._evaluate(t)
            p += pm - m.p0
            v += vm
            a += am
        return p, v, a

    @property
    def is_fixed(self) -> bool:
        return all(m.is_fixed for m in (self.base, *self.others))

    def describe(self) -> dict:
        return {
            "kind": "composed",
            "base": self.base.describe(),
            "displacements_of": [m.describe() for m in self.others],
        }


def compose(base: TrocarMotion, *others: TrocarMotion) -> ComposedTrocar:
    """Move like ``base`` plus the displacements (``position − p0``) of ``others``."""
    if isinstance(base, ComposedTrocar):
        return ComposedTrocar(base.base, *base.others, *others)
    return ComposedTrocar(base, *others)


def as_trocar_motion(trocar: TrocarMotion | ArrayLike) -> TrocarMotion:
    """A ``TrocarMotion`` as is, or a fixed point from 3 numbers [m]."""
    if isinstance(trocar, TrocarMotion):
        return trocar
    return FixedTrocar(trocar)


class DelayedTrocar(TrocarMotion):
    """``inner`` run ``delay`` [s] late (``inner`` at ``t − delay``): the trocar motion keeps its
    timing relative to a ``trocar.paths.DelayedPath``."""

    def __init__(self, inner: TrocarMotion, delay: float) -> None:
        if not isinstance(inner, TrocarMotion):
            raise ConfigurationError(f"DelayedTrocar takes a TrocarMotion, got {inner!r}")
        self.inner = inner
        self.delay = number(delay, "settle delay [s]", nonnegative=True)
        self.p0 = inner.p0.copy()

    def _evaluate(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return self.inner._evaluate(t - self.delay)

    @property
    def is_fixed(self) -> bool:
        return self.inner.is_fixed

    def describe(self) -> dict:
        return {"kind": "delayed", "delay_s": self.delay, "inner": self.inner.describe()}
