"""The ``Path`` interface: a desired tip motion over time, at rest before 0 and after its motion.

Every path gives the desired tip position [m], velocity [m/s] and acceleration [m/s²] in the base
frame as a function of time [s]. A path starts at rest at ``t = 0``, moves for ``duration`` [s] and
then holds its last point for ``hold`` [s] (``total_duration = duration + hold``); before 0 it is
at rest at its start, after ``duration`` at rest at its end. See ``docs/paths.md``.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from trocar.errors import ConfigurationError
from trocar.validate import number, vector

DEFAULT_HOLD_S = 0.5
"""Hold at the last point after the motion [s] (the reference scenario)."""


# -- small validators ------------------------------------------------------------------------
def _unit(name: str, value: ArrayLike) -> np.ndarray:
    v = vector(value, name)
    n = float(np.linalg.norm(v))
    if n < 1e-12:
        raise ConfigurationError(f"{name} must be a non-zero vector, got {value!r}")
    return v / n


def _fmt(v: ArrayLike) -> str:
    return "(" + ", ".join(f"{x:.5f}" for x in np.asarray(v, float).reshape(-1)) + ")"


# -- paths ------------------------------------------------------------------------------------
class PathSample(NamedTuple):
    """The desired tip motion at one instant ((3,) each) or several ((n, 3) each), base frame."""

    position: np.ndarray
    """Tip position [m]."""
    velocity: np.ndarray
    """Tip velocity [m/s]."""
    acceleration: np.ndarray
    """Tip acceleration [m/s²]."""


class Path(ABC):
    """A tip path: ``name``, ``duration`` of the motion [s], ``hold`` at the end [s].

    Subclasses implement ``_motion(t)`` for an array ``t`` in ``[0, duration]`` and return (n, 3)
    arrays; the base class handles the rest before 0 and the hold after ``duration``.
    """

    kind: str = "path"

    def __init__(self, name: str, duration: float, hold: float = DEFAULT_HOLD_S) -> None:
        self.name = str(name)
        self.duration = number(duration, f"{self.kind} duration [s]", positive=True)
        self.hold = number(hold, f"{self.kind} hold [s]", nonnegative=True)

    @property
    def total_duration(self) -> float:
        """Motion plus the final hold [s]."""
        return self.duration + self.hold

    @abstractmethod
    def _motion(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]: ...

    def sample_many(self, t: ArrayLike) -> PathSample:
        """Position [m], velocity [m/s], acceleration [m/s²] at the times ``t`` [s], (n, 3) each."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        if t.ndim != 1:
            raise ConfigurationError(f"sample_many takes a 1-D array of times, got shape {t.shape}")
        if not np.all(np.isfinite(t)):
            raise ConfigurationError("sample_many: every time must be finite")
        p, v, a = self._motion(np.clip(t, 0.0, self.duration))
        outside = ((t < 0.0) | (t > self.duration))[:, None]
        return PathSample(p, np.where(outside, 0.0, v), np.where(outside, 0.0, a))

    def sample(self, t: float) -> PathSample:
        """Position [m], velocity [m/s], acceleration [m/s²] at time ``t`` [s], (3,) each."""
        t = number(t, "path time t [s]")
        p, v, a = self.sample_many(np.array([t]))
        return PathSample(p[0], v[0], a[0])

    @property
    def start(self) -> np.ndarray:
        """First point [m]."""
        return self.sample(0.0).position

    @property
    def end(self) -> np.ndarray:
        """Last point (held) [m]."""
        return self.sample(self.duration).position

    def _base_description(self) -> dict:
        return {
            "name": self.name,
            "kind": self.kind,
            "duration_s": self.duration,
            "hold_s": self.hold,
            "total_duration_s": self.total_duration,
            "start_m": self.start.tolist(),
            "end_m": self.end.tolist(),
        }

    def describe(self) -> dict:
        """JSON-able description: kind, timing and geometry (SI units)."""
        return self._base_description()

    def __repr__(self) -> str:
        return f"<{type(self).__name__} {self.name!r} {self.duration:.3f} s + hold {self.hold} s>"
