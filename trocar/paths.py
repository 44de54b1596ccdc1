"""Tool-tip paths (line, circle, helix, CSV waypoints), their timing laws, the start-configuration
solver and the reachability check.

Every path gives the desired tip position [m], velocity [m/s] and acceleration [m/s²] in the base
frame as a function of time [s]. A path starts at rest at ``t = 0``, moves for ``duration`` [s] and
then holds its last point for ``hold`` [s] (``total_duration = duration + hold``); before 0 it is
at rest at its start, after ``duration`` at rest at its end. See ``docs/paths.md``.

Before a run, ``solve_start_configuration`` finds a joint configuration with the tip on the path's
start and the instrument through the trocar (D = 0), and ``check_path_reachable`` follows the whole
path that way (warm-started) within the joint limits, or says where and why it cannot.

The reference scenario (``Scenario``, ``reference_scenario``, ``load_scenario``) lives in
``trocar.scenario`` and is re-exported here.
"""

from __future__ import annotations

import csv
import math
from abc import ABC, abstractmethod
from pathlib import Path as FilePath
from typing import NamedTuple

import numpy as np

from trocar.errors import ConfigurationError, UnreachablePathError
from trocar.instrument import trocar_distance, trocar_geometry
from trocar.trocar_motion import TrocarMotion, as_trocar_motion
from trocar.validate import finite_number as _number
from trocar.validate import vector3 as _vec3

__all__ = [
    "CirclePath",
    "DelayedPath",
    "HelixPath",
    "LinePath",
    "MinimumJerkTiming",
    "Path",
    "PathSample",
    "ReachabilityReport",
    "StartConfiguration",
    "TimingLaw",
    "TimingSample",
    "TrapezoidalTiming",
    "WaypointPath",
    "check_path_reachable",
    "circle_path",
    "helix_path",
    "line_path",
    "load_waypoints",
    "solve_start_configuration",
    "waypoint_path",
]

DEFAULT_HOLD_S = 0.5
"""Hold at the last point after the motion [s] (the reference scenario)."""


# -- small validators ------------------------------------------------------------------------
def _unit(name: str, value) -> np.ndarray:
    v = _vec3(name, value)
    n = float(np.linalg.norm(v))
    if n < 1e-12:
        raise ConfigurationError(f"{name} must be a non-zero vector, got {value!r}")
    return v / n


def _fmt(v) -> str:
    return "(" + ", ".join(f"{x:.5f}" for x in np.asarray(v, float).reshape(-1)) + ")"


# -- timing laws ------------------------------------------------------------------------------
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

    def __call__(self, t) -> TimingSample:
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

    def __init__(self, distance, v_max, a_max) -> None:
        self.distance = _number("trapezoidal distance", distance, positive=True)
        self.v_max = _number("v_max [unit/s]", v_max, positive=True)
        self.a_max = _number("a_max [unit/s²]", a_max, positive=True)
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

    def _evaluate(self, t):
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

    def __init__(self, duration, distance=1.0) -> None:
        self.duration = _number("minimum-jerk duration [s]", duration, positive=True)
        self.distance = _number("minimum-jerk distance", distance, positive=True)

    def _evaluate(self, t):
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
        self.duration = _number(f"{self.kind} duration [s]", duration, positive=True)
        self.hold = _number(f"{self.kind} hold [s]", hold, nonnegative=True)

    @property
    def total_duration(self) -> float:
        """Motion plus the final hold [s]."""
        return self.duration + self.hold

    @abstractmethod
    def _motion(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]: ...

    def sample_many(self, t) -> PathSample:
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
        t = _number("path time t [s]", t)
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


class LinePath(Path):
    """A straight segment ``start + s(t)·direction``, ``s`` from a ``TimingLaw`` in [m]."""

    kind = "line"

    def __init__(self, start, direction, timing: TimingLaw, name="line", hold=DEFAULT_HOLD_S):
        self.start_point = _vec3("line start [m]", start)
        self.direction = _unit("line direction", direction)
        if not isinstance(timing, TimingLaw):
            raise ConfigurationError(f"line timing must be a TimingLaw, got {timing!r}")
        self.timing = timing
        self.length = timing.distance
        super().__init__(name, timing.duration, hold)

    def _motion(self, t):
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
    start, direction, length, v_max, a_max, *, name="line", hold=DEFAULT_HOLD_S
) -> LinePath:
    """A straight line from ``start`` [m] along ``direction`` (normalised) for ``length`` [m],
    trapezoidal speed profile with ``v_max`` [m/s] and ``a_max`` [m/s²] (triangular if too short).

    the reference scenario: 0.20 m at 0.16 m/s and 0.25 m/s² lasts 0.2/0.16 + 0.16/0.25 = 1.89 s.
    """
    timing = TrapezoidalTiming(
        _number("line length [m]", length, positive=True),
        _number("line v_max [m/s]", v_max, positive=True),
        _number("line a_max [m/s²]", a_max, positive=True),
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
    """

    kind = "helix"

    def __init__(
        self,
        center,
        radius,
        pitch,
        turns,
        duration,
        *,
        normal=(0.0, 0.0, 1.0),
        start_angle=0.0,
        name="helix",
        hold=DEFAULT_HOLD_S,
    ):
        self.center = _vec3(f"{self.kind} center [m]", center)
        self.radius = _number(f"{self.kind} radius [m]", radius, positive=True)
        self.pitch = _number(f"{self.kind} pitch [m/turn]", pitch, nonnegative=True)
        self.turns = _number(f"{self.kind} turns", turns, positive=True)
        self.normal = _unit(f"{self.kind} normal", normal)
        self.start_angle = _number(f"{self.kind} start_angle [rad]", start_angle)
        self.e1, self.e2 = _plane_basis(self.normal)
        self.timing = MinimumJerkTiming(
            _number(f"{self.kind} duration [s]", duration, positive=True), 1.0
        )
        super().__init__(name, duration, hold)

    def _motion(self, t):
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


def circle_path(
    center,
    radius,
    period,
    *,
    normal=(0.0, 0.0, 1.0),
    start_angle=0.0,
    name="circle",
    hold=DEFAULT_HOLD_S,
) -> CirclePath:
    """One turn of a circle of ``radius`` [m] about ``center`` [m] in the plane ⟂ ``normal``, in
    ``period`` [s] with minimum-jerk timing of the angle; starts (and ends) at
    ``center + radius (cos a e1 + sin a e2)``, ``a = start_angle`` [rad] (0: along base x for a
    horizontal circle)."""
    return CirclePath(
        center,
        radius,
        0.0,
        1.0,
        period,
        normal=normal,
        start_angle=start_angle,
        name=name,
        hold=hold,
    )


def helix_path(
    center,
    radius,
    pitch,
    turns,
    duration,
    *,
    normal=(0.0, 0.0, 1.0),
    start_angle=0.0,
    name="helix",
    hold=DEFAULT_HOLD_S,
) -> HelixPath:
    """A helix of ``radius`` [m] about ``center`` [m] (its top), descending ``pitch`` [m] per turn
    along ``−normal`` for ``turns`` turns in ``duration`` [s], minimum-jerk timing of the angle."""
    return HelixPath(
        center,
        radius,
        pitch,
        turns,
        duration,
        normal=normal,
        start_angle=start_angle,
        name=name,
        hold=hold,
    )


# -- CSV waypoints ----------------------------------------------------------------------------
class Waypoints(NamedTuple):
    """Waypoints read from a CSV file."""

    points: np.ndarray
    """(n, 3) tip positions [m], base frame (before any offset)."""
    times: np.ndarray | None
    """(n,) times [s] from the ``t`` column, or None when the file has none."""
    source: str
    """The file."""


_CSV_HELP = "the header must be 'x,y,z' (with a speed) or 't,x,y,z' (times in s, positions in m)"


def load_waypoints(csv_file) -> Waypoints:
    """Read and validate a waypoint CSV. Blank lines and lines starting with ``#`` are skipped;
    the first other line is the header. Every error names the file, the line and the column."""
    path = FilePath(csv_file)
    where = str(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigurationError(f"{where}: waypoint file not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigurationError(f"{where}: cannot read the waypoint file ({exc})") from None
    rows = [
        (n, cells)
        for n, cells in enumerate(csv.reader(text.splitlines()), start=1)
        if cells and any(c.strip() for c in cells) and not cells[0].lstrip().startswith("#")
    ]
    if not rows:
        raise ConfigurationError(f"{where}: empty waypoint file; {_CSV_HELP}")
    header_line, header = rows[0]
    columns = [c.strip().lower() for c in header]
    known = {"t", "x", "y", "z"}
    unknown = [c for c in columns if c not in known]
    if unknown:
        raise ConfigurationError(
            f"{where}:{header_line}: unknown column(s) {', '.join(map(repr, unknown))}; {_CSV_HELP}"
        )
    dupes = sorted({c for c in columns if columns.count(c) > 1})
    if dupes:
        raise ConfigurationError(
            f"{where}:{header_line}: column(s) {', '.join(map(repr, dupes))} appear twice"
        )
    missing = [c for c in ("x", "y", "z") if c not in columns]
    if missing:
        raise ConfigurationError(
            f"{where}:{header_line}: missing column(s) {', '.join(map(repr, missing))}; {_CSV_HELP}"
        )
    has_t = "t" in columns
    values = []
    for line, cells in rows[1:]:
        if len(cells) != len(columns):
            raise ConfigurationError(
                f"{where}:{line}: expected {len(columns)} cells ({','.join(columns)}), "
                f"got {len(cells)}"
            )
        row = {}
        for col, cell in zip(columns, cells, strict=True):
            try:
                value = float(cell.strip())
            except ValueError:
                raise ConfigurationError(
                    f"{where}:{line}: column '{col}': cannot read {cell.strip()!r} as a number"
                ) from None
            if not math.isfinite(value):
                raise ConfigurationError(
                    f"{where}:{line}: column '{col}': value {cell.strip()!r} is not finite"
                )
            row[col] = value
        if has_t and values and row["t"] <= values[-1][1]["t"]:
            raise ConfigurationError(
                f"{where}:{line}: column 't': time {row['t']:g} s is not after the previous "
                f"waypoint's {values[-1][1]['t']:g} s (line {values[-1][0]}); times must increase"
            )
        values.append((line, row))
    if len(values) < 2:
        raise ConfigurationError(
            f"{where}: needs at least 2 waypoints, found {len(values)} (after the header on line "
            f"{header_line})"
        )
    points = np.array([[r["x"], r["y"], r["z"]] for _, r in values])
    times = np.array([r["t"] for _, r in values]) if has_t else None
    if times is not None and times[0] < 0:
        raise ConfigurationError(
            f"{where}:{values[0][0]}: column 't': the first time must be >= 0 s, got {times[0]:g}"
        )
    if times is None:
        for k in range(1, len(values)):
            if np.allclose(points[k], points[k - 1], rtol=0.0, atol=1e-12):
                raise ConfigurationError(
                    f"{where}:{values[k][0]}: columns 'x,y,z': the waypoint repeats the previous "
                    "one; without a 't' column the segment would last 0 s (remove it, or add "
                    "times to hold there)"
                )
    return Waypoints(points, times, where)


class WaypointPath(Path):
    """Through user waypoints at knot times ``times`` [s] (``times[0] = 0``), ``points`` [m].

    ``timing="rest"``: a minimum-jerk segment between consecutive waypoints, at rest at each
    (C² in time, never overshoots a segment). ``timing="spline"``: one quintic spline through all
    waypoints with zero velocity and acceleration at both ends (C⁴; does not stop at intermediate
    waypoints; may overshoot between them).
    """

    kind = "waypoints"

    def __init__(
        self, times, points, *, timing="rest", name="waypoints", source=None, hold=DEFAULT_HOLD_S
    ):
        times = np.asarray(times, dtype=float)
        points = np.asarray(points, dtype=float)
        if points.ndim != 2 or points.shape[1] != 3 or points.shape[0] < 2:
            raise ConfigurationError(f"waypoints must be an (n >= 2, 3) array, got {points.shape}")
        if times.shape != (points.shape[0],) or not np.all(np.isfinite(times)):
            raise ConfigurationError("waypoint times must be one finite time per waypoint")
        if not np.all(np.isfinite(points)):
            raise ConfigurationError("waypoints must be finite")
        if np.any(np.diff(times) <= 0):
            raise ConfigurationError("waypoint times must increase strictly")
        if timing not in ("rest", "spline"):
            raise ConfigurationError(f"waypoint timing must be 'rest' or 'spline', got {timing!r}")
        self.times = times - times[0]
        self.points = points
        self.timing = timing
        self.source = source
        if timing == "spline":
            from scipy.interpolate import make_interp_spline

            zero = np.zeros(3)
            ends = [(1, zero), (2, zero)]
            self._spline = make_interp_spline(self.times, points, k=5, bc_type=(ends, ends))
            self._d1 = self._spline.derivative(1)
            self._d2 = self._spline.derivative(2)
        super().__init__(name, float(self.times[-1]), hold)

    def _motion(self, t):
        if self.timing == "spline":
            return self._spline(t), self._d1(t), self._d2(t)
        k = np.clip(np.searchsorted(self.times, t, side="right") - 1, 0, len(self.times) - 2)
        t0, t1 = self.times[k], self.times[k + 1]
        T = t1 - t0
        tau = np.clip((t - t0) / T, 0.0, 1.0)
        s = tau**3 * (10.0 - 15.0 * tau + 6.0 * tau**2)
        sd = tau**2 * (30.0 - 60.0 * tau + 30.0 * tau**2) / T
        sdd = tau * (60.0 - 180.0 * tau + 120.0 * tau**2) / T**2
        delta = self.points[k + 1] - self.points[k]
        return (
            self.points[k] + s[:, None] * delta,
            sd[:, None] * delta,
            sdd[:, None] * delta,
        )

    def describe(self) -> dict:
        out = self._base_description()
        out.update(
            source=self.source,
            timing=self.timing,
            n_waypoints=len(self.times),
            times_s=self.times.tolist(),
            points_m=self.points.tolist(),
        )
        return out


def waypoint_path(
    csv_file,
    *,
    speed=None,
    a_max=None,
    timing="rest",
    offset=(0.0, 0.0, 0.0),
    name=None,
    hold=DEFAULT_HOLD_S,
) -> WaypointPath:
    """A path through the waypoints of a CSV file (see ``load_waypoints`` and ``docs/paths.md``).

    With a ``t`` column the waypoints are reached at those times [s] (shifted so the first is 0).
    Without one, ``speed`` [m/s] is required: each segment of length L lasts ``1.875 L / speed``
    (minimum-jerk peak speed = ``speed``), lengthened to ``sqrt(5.774 L / a_max)`` when ``a_max``
    [m/s²] is given and would be exceeded. ``offset`` [m] is added to every point (to place the
    waypoints relative to a trocar, say). ``timing``: ``"rest"`` or ``"spline"`` (WaypointPath).
    """
    wp = load_waypoints(csv_file)
    points = wp.points + _vec3("waypoint offset [m]", offset)
    if wp.times is not None:
        if speed is not None or a_max is not None:
            raise ConfigurationError(
                f"{wp.source}: the file has a 't' column, so speed/a_max would be ignored; "
                "give one or the other"
            )
        times = wp.times
    else:
        if speed is None:
            raise ConfigurationError(
                f"{wp.source}: the file has no 't' column: add a 't' column (times in s, one per "
                "waypoint), or, from Python, give waypoint_path(..., speed=0.05) [m/s]"
            )
        v = _number("waypoint speed [m/s]", speed, positive=True)
        lengths = np.linalg.norm(np.diff(points, axis=0), axis=1)
        durations = 1.875 * lengths / v
        if a_max is not None:
            a = _number("waypoint a_max [m/s²]", a_max, positive=True)
            durations = np.maximum(durations, np.sqrt(10.0 / math.sqrt(3.0) * lengths / a))
        times = np.concatenate([[0.0], np.cumsum(durations)])
    return WaypointPath(
        times,
        points,
        timing=timing,
        name=name if name is not None else FilePath(wp.source).stem,
        source=wp.source,
        hold=hold,
    )


# -- the start configuration and the reachability check --------------------------------------
def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """3-vector cross product (np.cross is slow on single vectors)."""
    return np.array(
        [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
    )


def _perp_basis(u: np.ndarray) -> np.ndarray:
    """(3, 2) orthonormal basis of the plane ⟂ u."""
    ref = np.zeros(3)
    ref[int(np.argmin(np.abs(u)))] = 1.0
    b1 = _cross(u, ref)
    b1 /= math.sqrt(b1 @ b1)
    return np.column_stack([b1, _cross(u, b1)])


def _residual(robot, q, tip_target, p_tr):
    """The 5-D residual [tip − target (3); Bᵀ(x_Tr − p_l) (2)] [m] and its 5×nq Jacobian."""
    tip = robot.tip_position(q)
    g = trocar_geometry(robot, q, p_tr)
    B = _perp_basis(g.direction_in_base)
    r = np.concatenate([tip - tip_target, B.T @ g.error_in_base])
    # With B frozen: d(Bᵀe) = −Bᵀ(dp_a + depth·du) = −Bᵀ J_l dq exactly (J_l: the link point at p_l).
    J = np.vstack([robot.tip_jacobian(q), -B.T @ g.jacobian])
    return r, J, g


class StartConfiguration(NamedTuple):
    """Diagnostics of ``solve_start_configuration`` (``solve_start_configuration(...,
    full_output=True)``)."""

    q: np.ndarray
    """Joint configuration [m, rad] (nq,)."""
    tip_error: float
    """|tip(q) − target| [m]."""
    trocar_distance: float
    """D at q [m]."""
    depth: float
    """Position of the trocar along the instrument from the frame-5 origin [m]."""
    iterations: int
    """Gauss–Newton iterations used."""


def _joint_names(robot) -> list[str]:
    try:
        return [j.name for j in robot.description.joints]
    except AttributeError:
        return [f"q{k + 1}" for k in range(robot.nq)]


def _revolute(robot) -> np.ndarray:
    try:
        return np.array([not j.is_prismatic for j in robot.description.joints], dtype=bool)
    except AttributeError:
        return np.zeros(robot.nq, dtype=bool)


def _unit_of(robot, k: int) -> str:
    return "rad" if _revolute(robot)[k] else "m"


def _wrap_into_limits(robot, q: np.ndarray, q_ref: np.ndarray) -> np.ndarray:
    """Revolute joints shifted by multiples of 2π (same pose) into their limits if possible,
    otherwise nearest to ``q_ref``."""
    q = q.copy()
    rev = _revolute(robot)
    for k in np.flatnonzero(rev):
        candidates = q[k] + 2.0 * math.pi * np.arange(-3, 4)
        inside = candidates[(candidates >= robot.q_min[k]) & (candidates <= robot.q_max[k])]
        pool = inside if inside.size else candidates
        q[k] = pool[np.argmin(np.abs(pool - q_ref[k]))]
    return q


def _limit_violation(robot, q: np.ndarray) -> tuple[int, float, str] | None:
    """The worst joint out of its limits: (index, amount, 'lower'|'upper'), or None."""
    below = robot.q_min - q
    above = q - robot.q_max
    worst = np.maximum(below, above)
    k = int(np.argmax(worst))
    if worst[k] <= 0.0:
        return None
    return k, float(worst[k]), "lower" if below[k] > above[k] else "upper"


def _describe_violation(robot, q, k: int, amount: float, side: str) -> str:
    unit = _unit_of(robot, k)
    limit = robot.q_min[k] if side == "lower" else robot.q_max[k]
    return (
        f"joint {_joint_names(robot)[k]} = {q[k]:.4f} {unit} is beyond its {side} limit "
        f"{limit:.4f} {unit} by {amount:.4f} {unit}"
    )


def _unreachable(message: str, **info) -> UnreachablePathError:
    err = UnreachablePathError(message)
    for key, value in info.items():
        setattr(err, key, value)
    return err


def _lm(robot, tip_target, p_tr, q0, *, tol, max_iter):
    """Levenberg–Marquardt on the 5-D residual with the minimum-norm damped step
    ``−Jᵀ(JJᵀ + λI)⁻¹ r``. Returns (q, |r| [m], iterations, geometry)."""
    q = q0.copy()
    r, J, g = _residual(robot, q, tip_target, p_tr)
    cost = float(r @ r)
    lam = 1e-6
    it = 0
    while it < max_iter and math.sqrt(cost) >= tol:
        it += 1
        step = -J.T @ np.linalg.solve(J @ J.T + lam * np.eye(len(r)), r)
        r_new, J_new, g_new = _residual(robot, q + step, tip_target, p_tr)
        cost_new = float(r_new @ r_new)
        if np.isfinite(cost_new) and cost_new < cost:
            q, r, J, g, cost = q + step, r_new, J_new, g_new, cost_new
            lam = max(lam / 3.0, 1e-12)
        else:
            lam *= 8.0
            if lam > 1e6:
                break
    return q, math.sqrt(cost), it, g


def _solve(robot, tip_target, p_tr, q0, q_guess, *, tol, max_iter, null_gain, null_iters):
    """``_lm`` from ``q0``; then, for nq > 5, up to ``null_iters`` null-space steps
    ``(I − J⁺J)·null_gain·(q_guess − q)`` each followed by ``_lm`` again, so the answer moves
    toward ``q_guess`` on the solution set (minimum-norm solution for ``null_gain = 1``)."""
    q, res, it, g = _lm(robot, tip_target, p_tr, q0, tol=tol, max_iter=max_iter)
    if robot.nq <= 5 or null_gain <= 0.0 or res >= tol:
        return q, res, it, g
    for _ in range(null_iters):
        _, J, _ = _residual(robot, q, tip_target, p_tr)
        N = np.eye(robot.nq) - np.linalg.pinv(J, rcond=1e-10) @ J
        dq = N @ (null_gain * (q_guess - q))
        if float(np.linalg.norm(dq)) < 1e-10:
            break
        q_try, res_try, it_try, g_try = _lm(
            robot, tip_target, p_tr, q + dq, tol=tol, max_iter=max_iter
        )
        it += it_try
        if res_try >= tol:
            break
        q, res, g = q_try, res_try, g_try
    return q, res, it, g


def solve_start_configuration(
    robot,
    tip_target,
    p_tr,
    q_guess,
    *,
    tol=1e-12,
    max_iter=100,
    null_gain=0.5,
    full_output=False,
):
    """A configuration with the tip at ``tip_target`` [m] and the instrument through ``p_tr`` [m]
    (D = 0), within the joint limits, found from ``q_guess`` [m, rad].

    Damped Gauss–Newton (Levenberg–Marquardt) on the 5-D residual ``[tip − target;
    Bᵀ(x_Tr − p_l)]`` with the analytic Jacobians (``tip_jacobian``; the point Jacobian of the
    projection ``p_l``, projected on the plane ⟂ the instrument spanned by ``B``). With nq > 5 the
    step is the minimum-norm one plus a pull toward ``q_guess`` in the null space. Revolute joints
    are shifted by 2π into their limits when that helps.

    Raises ``UnreachablePathError`` (attributes ``reason``, ``residual``, ``q``) when the solver
    does not converge to ``tol`` [m], when a joint is out of its limits, or when the trocar is not
    between the frame-5 origin and the tip along the instrument ("trocar beyond the tip": the tip
    target is on the wrong side of the trocar). Returns q, or a ``StartConfiguration`` with
    ``full_output=True``.
    """
    tip_target = _vec3("tip target [m]", tip_target)
    p_tr = _vec3("trocar point [m]", p_tr)
    q_guess = np.asarray(q_guess, dtype=float)
    if q_guess.shape != (robot.nq,) or not np.all(np.isfinite(q_guess)):
        raise ConfigurationError(f"q_guess must be {robot.nq} finite numbers, got {q_guess!r}")
    where = f"tip target {_fmt(tip_target)} m, trocar {_fmt(p_tr)} m"
    L = robot.instrument_length
    dist = float(np.linalg.norm(tip_target - p_tr))
    if dist >= L:
        raise _unreachable(
            f"{where}: the tip target is {dist:.4f} m from the trocar, not less than the "
            f"instrument length {L:.4f} m: the trocar would be behind the frame-5 origin",
            reason="too far from the trocar",
            residual=float("nan"),
            q=None,
        )
    q, res, it, g = _solve(
        robot,
        tip_target,
        p_tr,
        q_guess,
        q_guess,
        tol=tol,
        max_iter=max_iter,
        null_gain=null_gain,
        null_iters=200,
    )
    q = _validate_solution(robot, q, q_guess, res, it, g, tol, where)
    if full_output:
        tip_err = float(np.linalg.norm(robot.tip_position(q) - tip_target))
        return StartConfiguration(q, tip_err, trocar_distance(robot, q, p_tr), g.depth, it)
    return q


def _validate_solution(robot, q, q_ref, res, it, g, tol, where):
    if not np.all(np.isfinite(q)) or res > max(tol, 1e-12) * 10.0:
        raise _unreachable(
            f"{where}: the solver failed: residual {res:.3e} m after {it} iterations (the target "
            "is out of the workspace with the instrument through the trocar, or the guess is too "
            "far)",
            reason="solver failed",
            residual=res,
            q=q,
        )
    if g.depth > g.instrument_length:
        raise _unreachable(
            f"{where}: trocar beyond the tip: it lies {g.depth - g.instrument_length:.4f} m past the tip "
            "along the instrument (the tip target is above/behind the trocar; the tip must be "
            "inside, past the trocar)",
            reason="trocar beyond the tip",
            residual=res,
            q=q,
        )
    if g.depth < 0.0:
        raise _unreachable(
            f"{where}: the trocar lies {-g.depth:.4f} m behind the frame-5 origin (on the wrong "
            "side of the instrument)",
            reason="trocar behind the instrument origin",
            residual=res,
            q=q,
        )
    q = _wrap_into_limits(robot, q, q_ref)
    bad = _limit_violation(robot, q)
    if bad is not None:
        raise _unreachable(
            f"{where}: {_describe_violation(robot, q, *bad)}",
            reason="joint limit",
            residual=res,
            q=q,
            joint=bad[0],
            excess=bad[1],
        )
    return q


class ReachabilityReport(NamedTuple):
    """What ``check_path_reachable`` measured along a path (all at the sampled times)."""

    path: str
    """Path name."""
    times: np.ndarray
    """(n,) sampled times [s] (motion and hold)."""
    q: np.ndarray
    """(n, nq) configurations [m, rad]: tip on the path, instrument through the trocar."""
    q_min_used: np.ndarray
    """(nq,) smallest value of each joint along the path [m, rad]."""
    q_max_used: np.ndarray
    """(nq,) largest value of each joint along the path [m, rad]."""
    max_excursion: np.ndarray
    """(nq,) max |q(t) − q_start| per joint [m, rad]."""
    min_margin: np.ndarray
    """(nq,) smallest distance to either joint limit per joint [m, rad]."""
    max_residual: float
    """Largest solver residual (tip error and trocar distance) [m]."""
    depth_range: tuple[float, float]
    """Smallest and largest trocar depth along the instrument from the frame-5 origin [m]."""
    max_joint_speed: np.ndarray
    """(nq,) max |Δq/Δt| between samples [m/s, rad/s] (an estimate of the needed joint speed)."""

    @property
    def worst_margin(self) -> tuple[int, float]:
        """(joint index, margin) of the joint that comes closest to a limit."""
        k = int(np.argmin(self.min_margin))
        return k, float(self.min_margin[k])

    def describe(self) -> dict:
        """JSON-able summary (no per-sample arrays)."""
        return {
            "path": self.path,
            "n_samples": len(self.times),
            "q_min_used": self.q_min_used.tolist(),
            "q_max_used": self.q_max_used.tolist(),
            "max_excursion": self.max_excursion.tolist(),
            "min_margin": self.min_margin.tolist(),
            "max_residual_m": self.max_residual,
            "depth_range_m": list(self.depth_range),
            "max_joint_speed": self.max_joint_speed.tolist(),
        }


def check_path_reachable(
    robot,
    path: Path,
    trocar,
    q_start,
    n_samples: int | None = None,
    *,
    max_jump=0.5,
    tol=1e-10,
    null_gain=0.2,
) -> ReachabilityReport:
    """Follow ``path`` (motion and hold) with the instrument through ``trocar`` (a
    ``TrocarMotion`` or a fixed point [m]) by solving at ``n_samples`` evenly spaced times
    (default: one every 10 ms, at least 50), each warm-started from the previous solution, from
    ``q_start`` [m, rad] (typically ``solve_start_configuration``'s answer).

    Raises ``UnreachablePathError`` that says at which time, for which tip position and why: a
    joint out of its limits (and by how much), the solver failed (residual), the trocar beyond the
    tip, or a jump of the solution larger than ``max_jump`` [rad or m] between two samples (a
    branch change or a singularity). The error carries ``time``, ``tip_target``, ``reason``.
    With nq > 5 each step also pulls toward ``q_start`` in the null space (gain ``null_gain``).
    """
    if not isinstance(path, Path):
        raise ConfigurationError(f"path must be a trocar.paths.Path, got {path!r}")
    motion: TrocarMotion = as_trocar_motion(trocar)
    q = np.asarray(q_start, dtype=float)
    if q.shape != (robot.nq,) or not np.all(np.isfinite(q)):
        raise ConfigurationError(f"q_start must be {robot.nq} finite numbers, got {q_start!r}")
    T = path.total_duration
    if n_samples is None:
        n_samples = max(50, int(math.ceil(T / 0.01)) + 1)
    if int(n_samples) != n_samples or n_samples < 2:
        raise ConfigurationError(f"n_samples must be an integer >= 2, got {n_samples!r}")
    times = np.linspace(0.0, T, int(n_samples))
    targets = path.sample_many(times).position
    qs = np.empty((len(times), robot.nq))
    residuals = np.empty(len(times))
    depths = np.empty(len(times))
    q_prev = q.copy()
    q_home = q.copy()  # redundant robots (nq > 5): the null-space motion pulls back toward q_start
    for i, (t, x) in enumerate(zip(times, targets, strict=True)):
        p_tr = motion.position(t)
        where = (
            f"path {path.name!r} at t = {t:.3f} s (tip target {_fmt(x)} m, trocar {_fmt(p_tr)} m)"
        )
        info = dict(time=float(t), tip_target=x.copy())
        try:
            q_i, res, it, g = _solve(
                robot,
                x,
                p_tr,
                q_prev,
                q_home,
                tol=tol,
                max_iter=60,
                null_gain=null_gain,
                null_iters=1,
            )
            q_i = _validate_solution(robot, q_i, q_prev, res, it, g, tol, where)
        except UnreachablePathError as exc:
            for key, value in info.items():
                setattr(exc, key, value)
            raise
        jump = np.abs(q_i - q_prev)
        if i > 0 and jump.max() > max_jump:
            k = int(np.argmax(jump))
            raise _unreachable(
                f"{where}: joint {_joint_names(robot)[k]} jumps by {jump[k]:.3f} "
                f"{_unit_of(robot, k)} since t = {times[i - 1]:.3f} s (branch change or "
                "singularity); sample the path more finely or change the start configuration",
                reason="jump",
                residual=res,
                q=q_i,
                **info,
            )
        qs[i] = q_i
        residuals[i] = res
        depths[i] = g.depth
        q_prev = q_i
    margin = np.minimum(qs - robot.q_min, robot.q_max - qs).min(axis=0)
    dt = np.diff(times)
    speed = (np.abs(np.diff(qs, axis=0)) / dt[:, None]).max(axis=0)
    return ReachabilityReport(
        path=path.name,
        times=times,
        q=qs,
        q_min_used=qs.min(axis=0),
        q_max_used=qs.max(axis=0),
        max_excursion=np.abs(qs - qs[0]).max(axis=0),
        min_margin=margin,
        max_residual=float(residuals.max()),
        depth_range=(float(depths.min()), float(depths.max())),
        max_joint_speed=speed,
    )


class DelayedPath(Path):
    """``inner`` started ``delay`` [s] late: the tip is held at rest at ``inner``'s start for
    ``delay`` seconds, then follows ``inner`` (time ``t − delay``). ``RunConfig.settle_s`` uses it
    to engage the controller before the motion starts."""

    kind = "delayed"

    def __init__(self, inner: Path, delay: float) -> None:
        if not isinstance(inner, Path):
            raise ConfigurationError(f"DelayedPath takes a Path, got {inner!r}")
        d = _number("settle delay [s]", delay, nonnegative=True)
        super().__init__(inner.name, inner.duration + d, inner.hold)
        self.inner = inner
        self.delay = d

    def _motion(self, t):
        s = self.inner.sample_many(np.asarray(t, dtype=float) - self.delay)
        return s.position, s.velocity, s.acceleration

    def describe(self) -> dict:
        return {**self._base_description(), "delay_s": self.delay, "inner": self.inner.describe()}
