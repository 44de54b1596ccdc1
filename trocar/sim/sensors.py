"""Joint sensors: what the controller sees of the true state.

``IdealSensor`` passes the true state through. ``Sensor`` models incremental encoders as in
the reference scenario: the measured position is ``quantize(q_true + n)``, n Gaussian with
standard deviation
``sigma`` [m, rad] per joint, the quantization step ``quantization`` [m, rad] per joint (rounding to
the nearest multiple); the measured velocity is the finite difference of successive measured
positions over the control period, optionally low-pass filtered (first-order or second-order
Butterworth IIR, discretised by the bilinear transform with frequency pre-warping; state kept
between calls, cleared by ``reset``). Noise comes from a seeded ``numpy.random.Generator``: the
same seed gives the same measurements.

Usage in a loop: ``sensor.reset(period, q0, qd0)`` once, then ``sensor.measure(q, qd)`` once per
control tick, in order. The first tick has no previous position: its velocity is ``qd0`` (the
known initial condition, zero by default) and the filter starts in steady state at that value.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple, Protocol

import numpy as np
from numpy.typing import ArrayLike

from trocar.errors import ConfigurationError
from trocar.robot.description import RobotDescription
from trocar.robot.protocol import Robot
from trocar.validate import number, vector

ENCODER_COUNTS = 2**16
"""Counts per revolution of the reference scenario's encoders."""
REVOLUTE_QUANTIZATION = 2.0 * math.pi / ENCODER_COUNTS
"""Quantization step of a revolute joint [rad] (2π/2¹⁶)."""
PRISMATIC_QUANTIZATION = 1e-6
"""Quantization step of a prismatic joint [m] (1 µm)."""
REVOLUTE_SIGMA = 1e-4
"""Position noise standard deviation, revolute [rad]."""
PRISMATIC_SIGMA = 1e-5
"""Position noise standard deviation, prismatic [m]."""

FILTERS = ("first-order", "butterworth2")

FilterCoefficients = tuple[tuple[float, float, float], tuple[float, float]]
"""``((b0, b1, b2), (a1, a2))`` of ``y = b0 x + b1 x₋₁ + b2 x₋₂ − a1 y₋₁ − a2 y₋₂``."""


class Measurement(NamedTuple):
    """Measured joint state."""

    q: np.ndarray
    """Measured position [m, rad] (nq,)."""
    qd: np.ndarray
    """Measured (estimated) velocity [m/s, rad/s] (nq,)."""


class JointSensor(Protocol):
    """What the closed loop asks of a sensor (``IdealSensor``, ``Sensor``)."""

    def reset(
        self, period: float, q0: np.ndarray | None = None, qd0: np.ndarray | None = None
    ) -> None:
        """Start a run at control period ``period`` [s] from the state (q0, qd0)."""
        ...

    def measure(self, q_true: np.ndarray, qd_true: np.ndarray) -> Measurement:
        """One control tick: what the controller sees of the true state."""
        ...

    def describe(self) -> dict[str, Any]:
        """JSON-serialisable description for the log's metadata."""
        ...


class IdealSensor:
    """The true state, unchanged (copies)."""

    def reset(
        self, period: float, q0: np.ndarray | None = None, qd0: np.ndarray | None = None
    ) -> None:
        """Nothing to forget."""

    def measure(self, q_true: np.ndarray, qd_true: np.ndarray) -> Measurement:
        return Measurement(np.array(q_true, dtype=float), np.array(qd_true, dtype=float))

    def describe(self) -> dict:
        return {"class": "IdealSensor", "noise": False}


def _per_joint(
    value: ArrayLike | None,
    prismatic: np.ndarray,
    revolute_default: float,
    prismatic_default: float,
    where: str,
) -> np.ndarray:
    """``value`` per joint, >= 0 (one number for all joints, or the defaults when None)."""
    if value is None:
        return np.where(prismatic, prismatic_default, revolute_default).astype(float)
    return vector(value, where, size=prismatic.size, scalar=True, nonnegative=True)


class Sensor:
    """Encoder model: Gaussian noise, quantization, finite-difference velocity, optional filter.

    ``prismatic``: one bool per joint (or a ``Robot`` / ``RobotDescription``, whose joint types are
    used). ``quantization`` [m, rad] per joint or scalar; None gives 2π/2¹⁶ rad on revolute joints
    and 1e-6 m on prismatic ones; 0 disables it. ``sigma`` [m, rad]: None gives 1e-4 rad / 1e-5 m;
    0 disables the noise. ``seed``: of the noise generator. ``velocity``: ``"finite-difference"``
    (measured) or ``"true"`` (the true velocity, noise-free, for ablations).
    ``filter_cutoff_hz`` [Hz]: cut-off of the low-pass filter on the velocity, None for no filter;
    ``filter``: ``"butterworth2"`` (default) or ``"first-order"``.
    """

    def __init__(
        self,
        prismatic: Robot | RobotDescription | ArrayLike,
        *,
        quantization: ArrayLike | None = None,
        sigma: ArrayLike | None = None,
        seed: int | None = 0,
        velocity: str = "finite-difference",
        filter_cutoff_hz: float | None = None,
        filter: str = "butterworth2",
    ) -> None:
        if isinstance(prismatic, Robot):
            prismatic = prismatic.description
        if isinstance(prismatic, RobotDescription):
            prismatic = [j.is_prismatic for j in prismatic.joints]
        self.prismatic = np.asarray(prismatic, dtype=bool).reshape(-1)
        self.nq = self.prismatic.size
        self.quantization = _per_joint(
            quantization,
            self.prismatic,
            REVOLUTE_QUANTIZATION,
            PRISMATIC_QUANTIZATION,
            "encoder quantization [m, rad]",
        )
        self.sigma = _per_joint(
            sigma, self.prismatic, REVOLUTE_SIGMA, PRISMATIC_SIGMA, "sensor sigma [m, rad]"
        )
        if velocity not in ("finite-difference", "true"):
            raise ConfigurationError(
                f"velocity must be 'finite-difference' or 'true', got {velocity!r}"
            )
        if filter not in FILTERS:
            raise ConfigurationError(f"filter must be one of {FILTERS}, got {filter!r}")
        self.seed = seed
        self.velocity = velocity
        self.filter_cutoff_hz = (
            None
            if filter_cutoff_hz is None
            else number(filter_cutoff_hz, "filter_cutoff_hz [Hz]", positive=True)
        )
        self.filter = filter
        self._quantized = self.quantization > 0
        self._step = np.where(self._quantized, self.quantization, 1.0)
        self._noisy = bool(np.any(self.sigma > 0))
        self._rng = np.random.default_rng(seed)
        self._noise = np.zeros(self.nq)
        self._period: float | None = None
        self._q_prev = np.zeros(self.nq)
        self._first = True
        self._qd0 = np.zeros(self.nq)
        self._coefficients: FilterCoefficients | None = None
        self._z1 = np.zeros(self.nq)
        self._z2 = np.zeros(self.nq)

    @classmethod
    def paper(
        cls,
        robot: Robot | RobotDescription,
        *,
        seed: int | None = 0,
        filter_cutoff_hz: float | None = None,
        **kw: Any,
    ) -> Sensor:
        """The reference scenario's encoders for ``robot``'s joint types."""
        return cls(robot, seed=seed, filter_cutoff_hz=filter_cutoff_hz, **kw)

    @property
    def filter_coefficients(self) -> FilterCoefficients | None:
        """The velocity filter's coefficients at the period of the last ``reset`` (None: no
        filter, or not reset yet)."""
        return self._coefficients

    @property
    def _b(self) -> tuple[float, float, float] | None:
        """Numerator of ``filter_coefficients`` (read by ``trocar.fast.loop``)."""
        return None if self._coefficients is None else self._coefficients[0]

    @property
    def _a(self) -> tuple[float, float] | None:
        """Denominator ``(a1, a2)`` of ``filter_coefficients`` (read by ``trocar.fast.loop``)."""
        return None if self._coefficients is None else self._coefficients[1]

    # -- filter design ------------------------------------------------------------------------
    def _design(self, period: float) -> FilterCoefficients | None:
        """(b, a) coefficients of the velocity filter at ``period`` [s], or None (no filter)."""
        if self.filter_cutoff_hz is None:
            return None
        nyquist = 0.5 / period
        if self.filter_cutoff_hz >= nyquist:
            raise ConfigurationError(
                f"filter cut-off {self.filter_cutoff_hz:g} Hz must be below the Nyquist frequency "
                f"{nyquist:g} Hz of the control period {period:g} s"
            )
        k = math.tan(math.pi * self.filter_cutoff_hz * period)  # pre-warped ω_c·T/2
        if self.filter == "first-order":
            # H(s) = 1/(1 + s/ω_c), bilinear: y = b0 x + b1 x1 − a1 y1
            norm = 1.0 + k
            return (k / norm, k / norm, 0.0), ((k - 1.0) / norm, 0.0)
        # H(s) = 1/(1 + √2 s/ω_c + s²/ω_c²), bilinear
        r2 = math.sqrt(2.0)
        norm = 1.0 + r2 * k + k * k
        b0 = k * k / norm
        return (b0, 2.0 * b0, b0), (2.0 * (k * k - 1.0) / norm, (1.0 - r2 * k + k * k) / norm)

    def _filter_init(self, value: np.ndarray, coefficients: FilterCoefficients) -> None:
        """Direct form II transposed state for a steady input/output ``value``."""
        (b0, b1, b2), (a1, a2) = coefficients
        # steady state: y = x = value; z1 = y − b0 x; z2 = b2 x − a2 y
        self._z2[:] = (b2 - a2) * value
        self._z1[:] = (b1 - a1) * value + self._z2

    def _filter(self, x: np.ndarray, coefficients: FilterCoefficients) -> np.ndarray:
        (b0, b1, b2), (a1, a2) = coefficients
        y = b0 * x + self._z1
        self._z1[:] = b1 * x - a1 * y + self._z2
        self._z2[:] = b2 * x - a2 * y
        return y

    # -- use ----------------------------------------------------------------------------------
    def reset(
        self, period: float, q0: np.ndarray | None = None, qd0: np.ndarray | None = None
    ) -> None:
        """Start a run at control period ``period`` [s]: re-seed, clear the filter.

        ``qd0`` [m/s, rad/s] is the velocity reported at the first tick (default 0); ``q0`` is
        unused (the first measured position starts the finite difference).
        """
        period = number(period, "sensor period [s]", positive=True)
        self._period = period
        self._coefficients = self._design(period)
        self._rng = np.random.default_rng(self.seed)
        self._first = True
        self._qd0[:] = 0.0 if qd0 is None else np.asarray(qd0, dtype=float)
        if self._coefficients is not None:
            self._filter_init(self._qd0, self._coefficients)

    def measure_position(self, q_true: np.ndarray) -> np.ndarray:
        """``quantize(q_true + noise)`` [m, rad]; draws one noise sample per joint."""
        q = np.array(q_true, dtype=float)
        if q.shape != (self.nq,):
            raise ConfigurationError(f"q must have shape ({self.nq},), got {q.shape}")
        if self._noisy:
            self._rng.standard_normal(out=self._noise)
            q += self.sigma * self._noise
        if np.any(self._quantized):
            q = np.where(self._quantized, np.round(q / self._step) * self._step, q)
        return q

    def measure(self, q_true: np.ndarray, qd_true: np.ndarray) -> Measurement:
        """One control tick: measured position and velocity (call once per period, in order)."""
        if self._period is None:
            raise ConfigurationError("call sensor.reset(period) before measure()")
        q_m = self.measure_position(q_true)
        if self.velocity == "true":
            qd_m = np.array(qd_true, dtype=float)
        elif self._first:
            qd_m = self._qd0.copy()
        else:
            qd_m = (q_m - self._q_prev) / self._period
        self._first = False
        self._q_prev[:] = q_m
        if self._coefficients is not None and self.velocity != "true":
            qd_m = self._filter(qd_m, self._coefficients)
        return Measurement(q_m, qd_m)

    def frequency_response(self, f_hz: ArrayLike, period: float) -> np.ndarray:
        """Complex gain of the velocity filter at ``f_hz`` [Hz] for ``period`` [s] (1 when none)."""
        coefficients = self._design(period)
        f = np.asarray(f_hz, dtype=float)
        if coefficients is None:
            return np.ones_like(f, dtype=complex)
        z = np.exp(-2j * np.pi * f * period)
        (b0, b1, b2), (a1, a2) = coefficients
        return (b0 + b1 * z + b2 * z * z) / (1.0 + a1 * z + a2 * z * z)

    def describe(self) -> dict:
        return {
            "class": "Sensor",
            "noise": self._noisy,
            "quantization": self.quantization.tolist(),
            "sigma": self.sigma.tolist(),
            "seed": self.seed,
            "velocity": self.velocity,
            "filter": None if self.filter_cutoff_hz is None else self.filter,
            "filter_cutoff_hz": self.filter_cutoff_hz,
        }
