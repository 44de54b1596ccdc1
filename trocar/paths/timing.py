"""Scalar timing laws s(t): trapezoidal speed and minimum jerk, at rest at both ends."""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from trocar.validate import number


class TimingSample(NamedTuple):
    """A scalar timing law at one or several instants (arrays of the shape of ``t``)."""

    s: np.ndarray
    """Progress, from 0 to ``distance`` [path unit: m for a line, 1 for a normalised law]."""
    sd: np.ndarray
    """ṡ [unit/s]."""
    sdd: np.ndarray
    """s̈ [unit/s²]."""


class TimingLaw(ABC):
    """A scalar law s(t) from 0 (at rest, t ≤ 0) to ``distance`` (at rest, t ≥ ``duration``)."""

    distance: float
    duration: float

    def __call__(self, t: ArrayLike) -> TimingSample:
        """Evaluate at ``t`` [s] (scalar or array); clamped to rest outside [0, duration]."""
        t = np.asarray(t, dtype=float)
        tc = np.clip(t, 0.0, self.duration)
        s, sd, sdd = self._evaluate(tc)
        outside = (t < 0.0) | (t > self.duration)
        sd = np.where(outside, 0.0, sd)
        sdd = np.where(outside, 0.0, sdd)
        return TimingSample(s, sd, sdd)

    @abstractmethod
    def _evaluate(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]: ...

    @property
    @abstractmethod
    def peak_speed(self) -> float:
        """max |ṡ| [unit/s]."""

    @property
    @abstractmethod
    def peak_acceleration(self) -> float:
        """max |s̈| [unit/s²]."""

    @abstractmethod
    def describe(self) -> dict: ...


class TrapezoidalTiming(TimingLaw):
    """Trapezoidal speed profile: accelerate at ``a_max`` to ``v_max``, cruise, decelerate.

    ``distance`` [m] (or any unit), ``v_max`` [unit/s], ``a_max`` [unit/s²]. When the distance is
    shorter than ``v_max²/a_max`` the cruise vanishes: a triangular profile that peaks at
    ``sqrt(distance·a_max) < v_max``. The acceleration is discontinuous (bang-coast-bang) and
    reported right-continuous: ``a_max`` at ``t = 0`` (the first tick already accelerates), 0 at
    ``t = duration`` and after.
    """

    def __init__(self, distance: float, v_max: float, a_max: float) -> None:
        self.distance = number(distance, "trapezoidal distance", positive=True)
        self.v_max = number(v_max, "v_max [unit/s]", positive=True)
        self.a_max = number(a_max, "a_max [unit/s²]", positive=True)
        if self.distance < self.v_max**2 / self.a_max:
            self.triangular = True
            self.t_acc = math.sqrt(self.distance / self.a_max)
            self.v_peak = self.a_max * self.t_acc
            self.duration = 2.0 * self.t_acc
        else:
            self.triangular = False
            self.t_acc = self.v_max / self.a_max
            self.v_peak = self.v_max
            self.duration = self.distance / self.v_max + self.t_acc

    def _evaluate(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        a, ta, vp, T, L = self.a_max, self.t_acc, self.v_peak, self.duration, self.distance
        td = T - ta  # start of the deceleration
        acc_phase = t < ta
        dec_phase = t > td
        s = np.where(
            acc_phase,
            0.5 * a * t**2,
            np.where(dec_phase, L - 0.5 * a * (T - t) ** 2, 0.5 * a * ta**2 + vp * (t - ta)),
        )
        sd = np.where(acc_phase, a * t, np.where(dec_phase, a * (T - t), vp))
        sdd = np.where(acc_phase, a, np.where(dec_phase, -a, 0.0))
        sdd = np.where(t >= T, 0.0, sdd)  # right-continuous: a_max at t = 0, 0 from t = T on
        return s, sd, sdd

    @property
    def peak_speed(self) -> float:
        return self.v_peak

    @property
    def peak_acceleration(self) -> float:
        return self.a_max

    def describe(self) -> dict:
        return {
            "law": "trapezoidal",
            "distance": self.distance,
            "v_max": self.v_max,
            "a_max": self.a_max,
            "duration_s": self.duration,
            "triangular": self.triangular,
            "peak_speed": self.v_peak,
        }


class MinimumJerkTiming(TimingLaw):
    """Minimum-jerk (quintic) law ``s = L (10τ³ − 15τ⁴ + 6τ⁵)``, ``τ = t / duration``.

    Zero speed and acceleration at both ends; peak speed ``1.875 L/T``, peak acceleration
    ``(10/√3) L/T² ≈ 5.774 L/T²``. ``duration`` [s], ``distance`` [unit] (default 1).
    """

    def __init__(self, duration: float, distance: float = 1.0) -> None:
        self.duration = number(duration, "minimum-jerk duration [s]", positive=True)
        self.distance = number(distance, "minimum-jerk distance", positive=True)

    def _evaluate(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        T, L = self.duration, self.distance
        tau = t / T
        s = L * tau**3 * (10.0 - 15.0 * tau + 6.0 * tau**2)
        sd = (L / T) * tau**2 * (30.0 - 60.0 * tau + 30.0 * tau**2)
        sdd = (L / T**2) * tau * (60.0 - 180.0 * tau + 120.0 * tau**2)
        return s, sd, sdd

    @property
    def peak_speed(self) -> float:
        return 1.875 * self.distance / self.duration

    @property
    def peak_acceleration(self) -> float:
        return 10.0 / math.sqrt(3.0) * self.distance / self.duration**2

    def describe(self) -> dict:
        return {"law": "minimum-jerk", "distance": self.distance, "duration_s": self.duration}
