"""Paths through user waypoints read from a CSV file (``x,y,z`` or ``t,x,y,z``)."""

from __future__ import annotations

import csv
import math
from pathlib import Path as FilePath
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from trocar.errors import ConfigurationError
from trocar.paths.base import DEFAULT_HOLD_S, Path
from trocar.validate import number, vector


class Waypoints(NamedTuple):
    """Waypoints read from a CSV file."""

    points: np.ndarray
    """(n, 3) tip positions [m], base frame (before any offset)."""
    times: np.ndarray | None
    """(n,) times [s] from the ``t`` column, or None when the file has none."""
    source: str
    """The file."""


_CSV_HELP = "the header must be 'x,y,z' (with a speed) or 't,x,y,z' (times in s, positions in m)"


def load_waypoints(csv_file: str | FilePath) -> Waypoints:
    """Read and validate a waypoint CSV. Blank lines and lines starting with ``#`` are skipped;
    the first other line is the header. Every error names the file, the line and the column."""
    where = str(FilePath(csv_file))
    rows = _data_rows(_read_text(FilePath(csv_file)), where)
    header_line, header = rows[0]
    columns = _columns(where, header_line, header)
    values: list[tuple[int, dict[str, float]]] = []
    for line, cells in rows[1:]:
        row = _parse_row(where, line, cells, columns)
        if "t" in columns and values:
            _check_time_increases(where, line, row["t"], *values[-1])
        values.append((line, row))
    if len(values) < 2:
        raise ConfigurationError(
            f"{where}: needs at least 2 waypoints, found {len(values)} (after the header on line "
            f"{header_line})"
        )
    points = np.array([[r["x"], r["y"], r["z"]] for _, r in values])
    lines = [line for line, _ in values]
    if "t" in columns:
        times = np.array([r["t"] for _, r in values])
        if times[0] < 0:
            raise ConfigurationError(
                f"{where}:{lines[0]}: column 't': the first time must be >= 0 s, got {times[0]:g}"
            )
        return Waypoints(points, times, where)
    _check_no_repeated_point(where, lines, points)
    return Waypoints(points, None, where)


def _read_text(path: FilePath) -> str:
    """The file's text; a missing or unreadable file is a ``ConfigurationError`` naming it."""
    try:
        return path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigurationError(f"{path}: waypoint file not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigurationError(f"{path}: cannot read the waypoint file ({exc})") from None


def _data_rows(text: str, where: str) -> list[tuple[int, list[str]]]:
    """(line number, cells) of every line that is neither blank nor a ``#`` comment."""
    rows = [
        (n, cells)
        for n, cells in enumerate(csv.reader(text.splitlines()), start=1)
        if cells and any(c.strip() for c in cells) and not cells[0].lstrip().startswith("#")
    ]
    if not rows:
        raise ConfigurationError(f"{where}: empty waypoint file; {_CSV_HELP}")
    return rows


def _columns(where: str, header_line: int, header: list[str]) -> list[str]:
    """The header's column names (lower case), each one of t, x, y, z, once; x, y, z required."""
    columns = [c.strip().lower() for c in header]
    unknown = [c for c in columns if c not in ("t", "x", "y", "z")]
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
    return columns


def _parse_row(where: str, line: int, cells: list[str], columns: list[str]) -> dict[str, float]:
    """One data row as {column: finite value}."""
    if len(cells) != len(columns):
        raise ConfigurationError(
            f"{where}:{line}: expected {len(columns)} cells ({','.join(columns)}), got {len(cells)}"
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
    return row


def _check_time_increases(where: str, line: int, t: float, prev_line: int, prev: dict) -> None:
    """Refuse a time [s] that is not after the previous waypoint's."""
    if t <= prev["t"]:
        raise ConfigurationError(
            f"{where}:{line}: column 't': time {t:g} s is not after the previous "
            f"waypoint's {prev['t']:g} s (line {prev_line}); times must increase"
        )


def _check_no_repeated_point(where: str, lines: list[int], points: np.ndarray) -> None:
    """Without times, a waypoint equal to the previous one would make a 0 s segment."""
    for k in range(1, len(points)):
        if np.allclose(points[k], points[k - 1], rtol=0.0, atol=1e-12):
            raise ConfigurationError(
                f"{where}:{lines[k]}: columns 'x,y,z': the waypoint repeats the previous "
                "one; without a 't' column the segment would last 0 s (remove it, or add "
                "times to hold there)"
            )


class WaypointPath(Path):
    """Through user waypoints at knot times ``times`` [s] (``times[0] = 0``), ``points`` [m].

    ``timing="rest"``: a minimum-jerk segment between consecutive waypoints, at rest at each
    (C² in time, never overshoots a segment). ``timing="spline"``: one quintic spline through all
    waypoints with zero velocity and acceleration at both ends (C⁴; does not stop at intermediate
    waypoints; may overshoot between them).
    """

    kind = "waypoints"

    def __init__(
        self,
        times: ArrayLike,
        points: ArrayLike,
        *,
        timing: str = "rest",
        name: str = "waypoints",
        source: str | None = None,
        hold: float = DEFAULT_HOLD_S,
    ) -> None:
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

    def _motion(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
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
    csv_file: str | FilePath,
    *,
    speed: float | None = None,
    a_max: float | None = None,
    timing: str = "rest",
    offset: ArrayLike = (0.0, 0.0, 0.0),
    name: str | None = None,
    hold: float = DEFAULT_HOLD_S,
) -> WaypointPath:
    """A path through the waypoints of a CSV file (see ``load_waypoints`` and ``docs/paths.md``).

    With a ``t`` column the waypoints are reached at those times [s] (shifted so the first is 0).
    Without one, ``speed`` [m/s] is required: each segment of length L lasts ``1.875 L / speed``
    (minimum-jerk peak speed = ``speed``), lengthened to ``sqrt(5.774 L / a_max)`` when ``a_max``
    [m/s²] is given and would be exceeded. ``offset`` [m] is added to every point (to place the
    waypoints relative to a trocar, say). ``timing``: ``"rest"`` or ``"spline"`` (WaypointPath).
    """
    wp = load_waypoints(csv_file)
    points = wp.points + vector(offset, "waypoint offset [m]")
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
        v = number(speed, "waypoint speed [m/s]", positive=True)
        lengths = np.linalg.norm(np.diff(points, axis=0), axis=1)
        durations = 1.875 * lengths / v
        if a_max is not None:
            a = number(a_max, "waypoint a_max [m/s²]", positive=True)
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
