"""Analytic tip paths: a straight line, a circle, a helix, and any path started late
(``DelayedPath``)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from trocar.errors import ConfigurationError
from trocar.paths.base import DEFAULT_HOLD_S, Path, _unit
from trocar.paths.timing import MinimumJerkTiming, TimingLaw, TrapezoidalTiming
from trocar.validate import number, vector


class LinePath(Path):
    """A straight segment ``start + s(t)·direction``, ``s`` from a ``TimingLaw`` in [m]."""

    kind = "line"

    def __init__(
        self,
        start: ArrayLike,
        direction: ArrayLike,
        timing: TimingLaw,
        name: str = "line",
        hold: float = DEFAULT_HOLD_S,
    ) -> None:
        self.start_point = vector(start, "line start [m]")
        self.direction = _unit("line direction", direction)
        if not isinstance(timing, TimingLaw):
            raise ConfigurationError(f"line timing must be a TimingLaw, got {timing!r}")
        self.timing = timing
        self.length = timing.distance
        super().__init__(name, timing.duration, hold)

    def _motion(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        s, sd, sdd = self.timing(t)
        d = self.direction
        return (
            self.start_point + s[:, None] * d,
            sd[:, None] * d,
            sdd[:, None] * d,
        )

    def describe(self) -> dict:
        out = self._base_description()
        out.update(
            direction=self.direction.tolist(), length_m=self.length, timing=self.timing.describe()
        )
        return out


def line_path(
    start: ArrayLike,
    direction: ArrayLike,
    length: float,
    v_max: float,
    a_max: float,
    *,
    name: str = "line",
    hold: float = DEFAULT_HOLD_S,
) -> LinePath:
    """A straight line from ``start`` [m] along ``direction`` (normalised) for ``length`` [m],
    trapezoidal speed profile with ``v_max`` [m/s] and ``a_max`` [m/s²] (triangular if too short).

    the reference scenario: 0.20 m at 0.16 m/s and 0.25 m/s² lasts 0.2/0.16 + 0.16/0.25 = 1.89 s.
    """
    timing = TrapezoidalTiming(
        number(length, "line length [m]", positive=True),
        number(v_max, "line v_max [m/s]", positive=True),
        number(a_max, "line a_max [m/s²]", positive=True),
    )
    return LinePath(start, direction, timing, name=name, hold=hold)


def _plane_basis(normal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Orthonormal ``e1, e2`` with ``e1 × e2 = normal``; ``e1`` is base x projected on the plane
    (base y when the normal is along x), so a horizontal circle has ``e1 = x``, ``e2 = y``."""
    ref = np.array([1.0, 0.0, 0.0])
    if abs(normal @ ref) > 0.9:
        ref = np.array([0.0, 1.0, 0.0])
    e1 = ref - (ref @ normal) * normal
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(normal, e1)
    return e1, e2


class HelixPath(Path):
    """``center + r (cos θ e1 + sin θ e2) − pitch·(θ − θ0)/(2π)·normal``, ``θ = θ0 + 2π·turns·s(t)``.

    ``s`` is a minimum-jerk law from 0 to 1 over ``duration``. A circle is a helix of pitch 0 and
    one turn. ``e1, e2``: the plane basis (base x projected on the plane, then ``normal × e1``);
    the angle turns counter-clockwise about ``normal``; the helix descends along ``−normal``.
    ``name`` defaults to the kind (``"helix"``, ``"circle"``).
    """

    kind = "helix"

    def __init__(
        self,
        center: ArrayLike,
        radius: float,
        pitch: float,
        turns: float,
        duration: float,
        *,
        normal: ArrayLike = (0.0, 0.0, 1.0),
        start_angle: float = 0.0,
        name: str | None = None,
        hold: float = DEFAULT_HOLD_S,
    ) -> None:
        self.center = vector(center, f"{self.kind} center [m]")
        self.radius = number(radius, f"{self.kind} radius [m]", positive=True)
        self.pitch = number(pitch, f"{self.kind} pitch [m/turn]", nonnegative=True)
        self.turns = number(turns, f"{self.kind} turns", positive=True)
        self.normal = _unit(f"{self.kind} normal", normal)
        self.start_angle = number(start_angle, f"{self.kind} start_angle [rad]")
        self.e1, self.e2 = _plane_basis(self.normal)
        self.timing = MinimumJerkTiming(
            number(duration, f"{self.kind} duration [s]", positive=True), 1.0
        )
        super().__init__(self.kind if name is None else name, duration, hold)

    def _motion(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        s, sd, sdd = self.timing(t)
        k = 2.0 * math.pi * self.turns
        th = self.start_angle + k * s
        thd = k * sd
        thdd = k * sdd
        c, sn = np.cos(th)[:, None], np.sin(th)[:, None]
        radial = c * self.e1 + sn * self.e2
        tangent = -sn * self.e1 + c * self.e2
        drop = self.pitch / (2.0 * math.pi)  # [m/rad]
        r = self.radius
        p = self.center + r * radial - drop * (k * s)[:, None] * self.normal
        v = r * thd[:, None] * tangent - drop * thd[:, None] * self.normal
        a = (
            r * thdd[:, None] * tangent
            - r * (thd**2)[:, None] * radial
            - drop * thdd[:, None] * self.normal
        )
        return p, v, a

    @property
    def drop(self) -> float:
        """Total descent along ``−normal`` [m]."""
        return self.pitch * self.turns

    def describe(self) -> dict:
        out = self._base_description()
        out.update(
            center_m=self.center.tolist(),
            radius_m=self.radius,
            normal=self.normal.tolist(),
            start_angle_rad=self.start_angle,
            turns=self.turns,
            pitch_m_per_turn=self.pitch,
            timing=self.timing.describe() | {"of": "angle, normalised"},
        )
        return out


class CirclePath(HelixPath):
    """One turn of a circle (a helix of pitch 0), minimum-jerk timing of the angle."""

    kind = "circle"


def circle_path(center: ArrayLike, radius: float, period: float, **options: Any) -> CirclePath:
    """One turn of a circle of ``radius`` [m] about ``center`` [m] in the plane ⟂ ``normal``, in
    ``period`` [s] with minimum-jerk timing of the angle; starts (and ends) at
    ``center + radius (cos a e1 + sin a e2)``, ``a = start_angle`` [rad] (0: along base x for a
    horizontal circle). ``options``: ``normal`` (default base z), ``start_angle``, ``name``
    (default ``"circle"``), ``hold`` [s], as for ``HelixPath``."""
    return CirclePath(center, radius, 0.0, 1.0, period, **options)


def helix_path(
    center: ArrayLike, radius: float, pitch: float, turns: float, duration: float, **options: Any
) -> HelixPath:
    """A helix of ``radius`` [m] about ``center`` [m] (its top), descending ``pitch`` [m] per turn
    along ``−normal`` for ``turns`` turns in ``duration`` [s], minimum-jerk timing of the angle.
    ``options``: ``normal`` (default base z), ``start_angle``, ``name`` (default ``"helix"``),
    ``hold`` [s], as for ``HelixPath``."""
    return HelixPath(center, radius, pitch, turns, duration, **options)


class DelayedPath(Path):
    """``inner`` started ``delay`` [s] late: the tip is held at rest at ``inner``'s start for
    ``delay`` seconds, then follows ``inner`` (time ``t − delay``). ``RunConfig.settle_s`` uses it
    to engage the controller before the motion starts."""

    kind = "delayed"

    def __init__(self, inner: Path, delay: float) -> None:
        if not isinstance(inner, Path):
            raise ConfigurationError(f"DelayedPath takes a Path, got {inner!r}")
        d = number(delay, "settle delay [s]", nonnegative=True)
        super().__init__(inner.name, inner.duration + d, inner.hold)
        self.inner = inner
        self.delay = d

    def _motion(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        s = self.inner.sample_many(np.asarray(t, dtype=float) - self.delay)
        return s.position, s.velocity, s.acceleration

    def describe(self) -> dict:
        return {**self._base_description(), "delay_s": self.delay, "inner": self.inner.describe()}
