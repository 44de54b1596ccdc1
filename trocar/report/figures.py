"""Paper-style figures of runs (matplotlib, Agg; ``Figure`` objects, no pyplot state).

Each ``plot_*`` function draws from run logs (``trocar.sim.log.Log``), writes the file and returns
a ``FigureFile`` (the path and the ``Figure``, for inspection). The format follows the suffix:
``.png`` (the default, added when the path has no suffix), ``.svg`` or ``.pdf``.

Lengths are drawn in mm, time in s, torques in N (prismatic joints) or N·m (revolute joints).
The paper's bounds are drawn as reference lines: real robot, tracking error and D < 2 cm
(Figs. 7, 9, 11); simulation, tracking error < 1 mm.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from trocar.errors import ConfigurationError
from trocar.report import log_array, log_metadata, robot_for_log
from trocar.robot.protocol import Robot

if TYPE_CHECKING:
    from mpl_toolkits.mplot3d import Axes3D

PAPER_REAL_ROBOT_BOUND_M = 0.02
"""Paper, real D2M2: tracking error < 2 cm and trocar distance D < 2 cm [m]."""
PAPER_SIMULATION_TRACKING_BOUND_M = 1e-3
"""Paper, simulation: tracking error < 1 mm [m]."""
FORMATS = {".png": "png", ".svg": "svg", ".pdf": "pdf"}
PNG_DPI = 150

_BOUND_STYLE: dict[str, Any] = {"color": "0.35", "linewidth": 1.0}
_REAL_STYLE: dict[str, Any] = {**_BOUND_STYLE, "linestyle": "--"}
_SIM_STYLE: dict[str, Any] = {**_BOUND_STYLE, "linestyle": ":"}


class FigureFile(NamedTuple):
    """A figure written to disk."""

    path: Path
    """The file written (.png, .svg or .pdf)."""
    figure: Figure
    """The matplotlib figure, for inspection (axes, labels)."""


# -- helpers ---------------------------------------------------------------------------------
def output_path(path: str | Path) -> Path:
    """``path`` with ``.png`` added when it has no suffix; refuses other suffixes than
    .png/.svg/.pdf (``ConfigurationError``)."""
    path = Path(path)
    if path.suffix == "":
        path = path.with_name(path.name + ".png")
    if path.suffix.lower() not in FORMATS:
        raise ConfigurationError(
            f"{path}: figure format {path.suffix!r} is not supported; use .png, .svg or .pdf"
        )
    return path


def save_figure(fig: Figure, path: str | Path) -> FigureFile:
    """Write ``fig`` to ``path`` (format by suffix, PNG at 150 dpi); returns a ``FigureFile``."""
    path = output_path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fmt = FORMATS[path.suffix.lower()]
    fig.savefig(path, format=fmt, dpi=PNG_DPI, metadata={"Creator": "trocar"})
    return FigureFile(path, fig)


def _as_logs(logs: Any) -> list[Any]:
    if isinstance(logs, (list, tuple)):
        if not logs:
            raise ConfigurationError("give at least one log to plot")
        return list(logs)
    return [logs]


def log_label(log: Any) -> str:
    """A short legend label for a run: its metadata ``label``, else law · path."""
    meta = log_metadata(log)
    if meta.get("label"):
        return str(meta["label"])
    parts = []
    for key in ("law", "path"):
        value = meta.get(key)
        if isinstance(value, dict):
            value = value.get("name")
        if value:
            parts.append(str(value))
    return " · ".join(parts) or "run"


def _labels(logs: list[Any], labels: Sequence[str] | None) -> list[str]:
    if labels is None:
        return [log_label(log) for log in logs]
    labels = list(labels)
    if len(labels) != len(logs):
        raise ConfigurationError(f"{len(labels)} labels for {len(logs)} logs")
    return labels


LOG_AXIS_FLOOR_MM = 1e-6
"""Lowest value drawn on a logarithmic length axis [mm] (1 nm): below it is rounding noise."""


def _positive(v_mm: np.ndarray) -> np.ndarray:
    """Values for a log axis: zeros and negatives (e.g. D = 0 at the start) become NaN."""
    v = np.array(v_mm, dtype=float)
    v[~(v > 0)] = np.nan
    return v


def _floor_log_axis(ax: Axes) -> None:
    """Keep a log length axis from spanning decades of rounding noise (see LOG_AXIS_FLOOR_MM)."""
    if ax.get_yscale() == "log":
        bottom, top = ax.get_ylim()
        if bottom < LOG_AXIS_FLOOR_MM < top:
            ax.set_ylim(bottom=LOG_AXIS_FLOOR_MM)


def _joint_units(robot: Robot | None, nq: int) -> list[str]:
    if robot is None:
        return ["N or N·m"] * nq
    return ["N" if joint.is_prismatic else "N·m" for joint in robot.description.joints]


def _robot_or_none(log: Any, robot: Robot | None) -> Robot | None:
    if robot is not None:
        return robot
    try:
        return robot_for_log(log)
    except Exception:  # no robot recorded, or the file moved: draw without limits and units
        return None


# -- panels ----------------------------------------------------------------------------------
def _plot_in_mm(ax: Axes, logs: list[Any], labels: list[str], key: str, yscale: str) -> None:
    """Each log's column ``key`` [m] against time, in mm (its positive part on a log scale)."""
    for log, label in zip(logs, labels, strict=True):
        t = log_array(log, "t")
        v_mm = log_array(log, key) * 1e3
        ax.plot(t, _positive(v_mm) if yscale == "log" else v_mm, label=label, linewidth=1.2)


def _finish_time_panel(ax: Axes, yscale: str, ylabel: str, title: str) -> None:
    """Scale, labels, title, grid and legend of a panel over time [s]."""
    ax.set_yscale(yscale)
    _floor_log_axis(ax)
    ax.set_xlabel("time t [s]")
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(True, which="major", alpha=0.3)
    ax.legend(fontsize="small")


def _draw_tracking(ax: Axes, logs: list[Any], labels: list[str], yscale: str, bounds: bool) -> None:
    _plot_in_mm(ax, logs, labels, "e", yscale)
    if bounds:
        ax.axhline(PAPER_REAL_ROBOT_BOUND_M * 1e3, label="paper, real robot: < 2 cm", **_REAL_STYLE)
        ax.axhline(
            PAPER_SIMULATION_TRACKING_BOUND_M * 1e3, label="paper, simulation: < 1 mm", **_SIM_STYLE
        )
    _finish_time_panel(ax, yscale, "tracking error ‖x − x_d‖ [mm]", "tracking error")


def _draw_distance(ax: Axes, logs: list[Any], labels: list[str], yscale: str, bounds: bool) -> None:
    _plot_in_mm(ax, logs, labels, "D", yscale)
    if bounds:
        ax.axhline(PAPER_REAL_ROBOT_BOUND_M * 1e3, label="paper, real robot: < 2 cm", **_REAL_STYLE)
    _finish_time_panel(ax, yscale, "trocar distance D [mm]", "distance trocar – instrument")


def _draw_torque(
    ax: Axes, t: np.ndarray, tau_j: np.ndarray, name: str, unit: str, limit: float | None
) -> None:
    """One joint's force/torque; the limit as ± lines (kept off scale, and said so, when it is
    more than twice the peak, so the signal stays readable)."""
    ax.plot(t, tau_j, linewidth=1.0, label=f"τ of {name}")
    if limit is not None and np.isfinite(limit):
        finite = np.abs(tau_j[np.isfinite(tau_j)])
        peak = float(finite.max()) if finite.size else 0.0
        off_scale = peak > 0 and limit > 2 * peak
        label = f"limit ±{limit:g} {unit}" + (" (off scale)" if off_scale else "")
        ax.axhline(limit, label=label, color="tab:red", linestyle="--", lw=1)
        ax.axhline(-limit, color="tab:red", linestyle="--", lw=1)
        if off_scale:
            ax.set_ylim(-1.15 * peak, 1.15 * peak)
    ax.set_ylabel(f"{name} [{unit}]")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize="x-small", loc="upper right")


def _equal_3d(ax: Axes3D, points_mm: np.ndarray) -> None:
    pts = points_mm[np.all(np.isfinite(points_mm), axis=1)]
    if pts.size == 0:
        return
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    half = max(float(np.max(hi - lo)) / 2, 1.0)
    mid = (lo + hi) / 2
    ax.set_xlim(mid[0] - half, mid[0] + half)
    ax.set_ylim(mid[1] - half, mid[1] + half)
    ax.set_zlim(mid[2] - half, mid[2] + half)
    ax.set_box_aspect((1, 1, 1))


def _draw_path_3d(ax: Axes3D, log: Any) -> None:
    x = log_array(log, "x") * 1e3
    x_d = log_array(log, "x_d") * 1e3
    p_tr = log_array(log, "p_tr") * 1e3
    ax.plot(*x_d.T, color="tab:green", linestyle="--", linewidth=1.5, label="desired tip path")
    ax.plot(*x.T, color="tab:blue", linewidth=1.0, label="real tip path")
    ax.scatter(*x_d[0], color="tab:green", marker="o", s=20, label="start")
    finite = p_tr[np.all(np.isfinite(p_tr), axis=1)]
    if finite.size and np.ptp(finite, axis=0).max() < 1e-3:  # fixed trocar: one marker
        ax.scatter(*finite[0], color="tab:red", marker="X", s=50, label="trocar point")
    else:
        ax.plot(*p_tr.T, color="tab:red", linewidth=1.5, label="trocar point (moving)")
    ax.set_xlabel("x [mm]")
    ax.set_ylabel("y [mm]")
    ax.set_zlabel("z [mm]")
    ax.set_title("desired and real tip path")
    _equal_3d(ax, np.vstack([x, x_d, finite]) if finite.size else np.vstack([x, x_d]))
    ax.legend(fontsize="small", loc="upper left")


# -- figures ---------------------------------------------------------------------------------
def tracking_and_distance_figure(
    logs: Any, labels: Sequence[str] | None = None, *, yscale: str = "log", bounds: bool = True
) -> Figure:
    """Figs. 7/9/11: tracking error (left) and trocar distance D (right) over time, in mm.

    ``logs``: one log or several (overlaid). ``yscale``: "log" (default: sub-µm simulation errors
    and the paper's cm bounds on one axis) or "linear". ``bounds``: draw the paper's bounds.
    """
    if yscale not in ("log", "linear"):
        raise ConfigurationError(f"yscale must be 'log' or 'linear', got {yscale!r}")
    logs = _as_logs(logs)
    labels = _labels(logs, labels)
    fig = Figure(figsize=(11, 4.2), layout="constrained")
    ax_e, ax_d = fig.subplots(1, 2)
    _draw_tracking(ax_e, logs, labels, yscale, bounds)
    _draw_distance(ax_d, logs, labels, yscale, bounds)
    return fig


def plot_tracking_and_distance(
    logs: Any,
    path: str | Path,
    labels: Sequence[str] | None = None,
    *,
    yscale: str = "log",
    bounds: bool = True,
) -> FigureFile:
    """Write ``tracking_and_distance_figure`` (Figs. 7/9/11) to ``path``."""
    fig = tracking_and_distance_figure(logs, labels, yscale=yscale, bounds=bounds)
    return save_figure(fig, path)


def torques_figure(log: Any, *, robot: Robot | None = None, title: str | None = None) -> Figure:
    """Figs. 8/10: one panel per joint, force [N] / torque [N·m] over time, ± the torque limit.

    ``robot``: gives joint names, units and limits; by default the robot recorded in the log's
    metadata (when it cannot be loaded: generic names and units, no limits).
    """
    t = log_array(log, "t")
    tau = log_array(log, "tau")
    if tau.ndim != 2 or tau.shape[0] != t.shape[0]:
        raise ConfigurationError(f"the log's tau must be (n, nq), got {tau.shape}")
    nq = tau.shape[1]
    robot = _robot_or_none(log, robot)
    if robot is not None and robot.nq != nq:
        raise ConfigurationError(f"the log has {nq} joints, robot {robot.name!r} has {robot.nq}")
    units = _joint_units(robot, nq)
    names = (
        [j.name for j in robot.description.joints] if robot else [f"q{j + 1}" for j in range(nq)]
    )
    limits: list[float | None] = (
        [float(x) for x in robot.tau_max] if robot is not None else [None] * nq
    )
    fig = Figure(figsize=(8, 1.6 * nq + 0.8), layout="constrained")
    axes = fig.subplots(nq, 1, sharex=True, squeeze=False)[:, 0]
    for j, ax in enumerate(axes):
        _draw_torque(ax, t, tau[:, j], names[j], units[j], limits[j])
    axes[-1].set_xlabel("time t [s]")
    fig.suptitle(title or f"joint forces and torques: {log_label(log)}")
    return fig


def plot_torques(
    log: Any, path: str | Path, *, robot: Robot | None = None, title: str | None = None
) -> FigureFile:
    """Write ``torques_figure`` (Figs. 8/10) to ``path``."""
    return save_figure(torques_figure(log, robot=robot, title=title), path)


def path_3d_figure(log: Any, *, title: str | None = None) -> Figure:
    """Fig. 12: desired and real tip paths in 3-D [mm], with the trocar point."""
    fig = Figure(figsize=(7, 6.5), layout="constrained")
    ax = fig.add_subplot(projection="3d")
    _draw_path_3d(ax, log)
    if title:
        fig.suptitle(title)
    return fig


def plot_path_3d(log: Any, path: str | Path, *, title: str | None = None) -> FigureFile:
    """Write ``path_3d_figure`` (Fig. 12) to ``path``."""
    return save_figure(path_3d_figure(log, title=title), path)


class SweepRow(NamedTuple):
    """One run of the α sweep, as ``plot_alpha_sweep`` reads it (dicts with these keys work too,
    and so does an object with ``alpha``, ``reading`` and a ``metrics`` attribute holding a
    ``trocar.sim.metrics.Metrics``)."""

    alpha: float
    """The null-space gain α (negative) [N·m/m² per joint unit]."""
    reading: str
    """Which reading of eq. (15): the law's name, e.g. "decoupling-literal"."""
    trocar_distance_max_m: float
    """max D of the run [m]."""
    tracking_error_max_m: float
    """max tracking error of the run [m]."""
    torque_increment_rms: tuple[float, ...]
    """RMS of τ_j[k] − τ_j[k−1] per joint [N, N·m]."""


def _row_value(row: Any, name: str) -> Any:
    for source in (row, getattr(row, "metrics", None)):
        if source is None:
            continue
        if isinstance(source, dict):
            if name in source:
                return source[name]
        elif hasattr(source, name):
            return getattr(source, name)
    if isinstance(row, dict) and isinstance(row.get("metrics"), dict) and name in row["metrics"]:
        return row["metrics"][name]
    if name == "reading":
        for alt in ("law", "law_name"):
            try:
                return _row_value(row, alt)
            except ConfigurationError:
                pass
    raise ConfigurationError(f"an α-sweep row has no {name!r} (see trocar.report.figures.SweepRow)")


def alpha_sweep_figure(rows: Iterable[Any], *, robot: Robot | None = None) -> Figure:
    """The α sweep of §3.4: D max, tracking error max and RMS torque increment vs |α|, log axes,
    one line per reading of eq. (15) (torque increments: one line per joint, style per reading).
    """
    table: dict[str, list[tuple[float, float, float, np.ndarray]]] = {}
    for row in rows:
        reading = str(_row_value(row, "reading"))
        alpha = abs(float(_row_value(row, "alpha")))
        d_max = float(_row_value(row, "trocar_distance_max_m"))
        e_max = float(_row_value(row, "tracking_error_max_m"))
        inc = np.atleast_1d(np.asarray(_row_value(row, "torque_increment_rms"), dtype=float))
        table.setdefault(reading, []).append((alpha, d_max, e_max, inc))
    if not table:
        raise ConfigurationError("the α sweep has no rows to plot")
    nq = max(len(r[3]) for entries in table.values() for r in entries)
    units = _joint_units(robot, nq) if robot is not None and robot.nq == nq else None
    fig = Figure(figsize=(14, 4.4), layout="constrained")
    ax_d, ax_e, ax_t = fig.subplots(1, 3)
    styles = ("-", "--", ":", "-.")
    markers = ("o", "s", "^", "D")
    for i, (reading, entries) in enumerate(sorted(table.items())):
        entries.sort(key=lambda r: r[0])
        a = np.array([r[0] for r in entries])
        ls, mk = styles[i % len(styles)], markers[i % len(markers)]
        ax_d.plot(
            a, _positive(np.array([r[1] for r in entries]) * 1e3), ls, marker=mk, label=reading
        )
        ax_e.plot(
            a, _positive(np.array([r[2] for r in entries]) * 1e3), ls, marker=mk, label=reading
        )
        for j in range(nq):
            inc = np.array([r[3][j] if len(r[3]) > j else np.nan for r in entries])
            unit = f" [{units[j]}]" if units else ""
            ax_t.plot(
                a,
                _positive(inc),
                ls,
                marker=mk,
                markersize=3,
                color=f"C{j}",
                label=f"{reading}, joint {j + 1}{unit}",
            )
    for ax in (ax_d, ax_e, ax_t):
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("|α| (null-space gain, log scale)")
        ax.grid(True, which="both", alpha=0.3)
    ax_d.set_ylabel("max trocar distance D [mm]")
    ax_d.set_title("D max vs |α|")
    ax_e.set_ylabel("max tracking error [mm]")
    ax_e.set_title("tracking error max vs |α|")
    ax_t.set_ylabel("RMS torque increment Δτ [N or N·m]")
    ax_t.set_title("torque oscillation vs |α|")
    ax_d.legend(fontsize="small")
    ax_e.legend(fontsize="small")
    ax_t.legend(fontsize="x-small", ncol=2)
    return fig


def plot_alpha_sweep(
    rows: Iterable[Any], path: str | Path, *, robot: Robot | None = None
) -> FigureFile:
    """Write ``alpha_sweep_figure`` to ``path``."""
    return save_figure(alpha_sweep_figure(rows, robot=robot), path)


def run_figure(log: Any, *, robot: Robot | None = None, title: str | None = None) -> Figure:
    """One page summarising one run: tracking error and D over time (with the paper's bounds),
    joint forces/torques (N and N·m on separate axes) and the 3-D tip path."""
    robot = _robot_or_none(log, robot)
    t = log_array(log, "t")
    tau = log_array(log, "tau")
    e = log_array(log, "e")
    D = log_array(log, "D")
    nq = tau.shape[1]
    if robot is not None and robot.nq != nq:
        raise ConfigurationError(f"the log has {nq} joints, robot {robot.name!r} has {robot.nq}")
    units = _joint_units(robot, nq)
    names = (
        [j.name for j in robot.description.joints] if robot else [f"q{j + 1}" for j in range(nq)]
    )

    fig = Figure(figsize=(11, 12), layout="constrained")
    grid = fig.add_gridspec(3, 2, height_ratios=(1, 1, 1.6))
    ax_e = fig.add_subplot(grid[0, 0])
    ax_d = fig.add_subplot(grid[0, 1])
    _draw_tracking(ax_e, [log], ["this run"], "log", True)
    _draw_distance(ax_d, [log], ["this run"], "log", True)
    groups: dict[str, list[int]] = {}
    for j, unit in enumerate(units):
        groups.setdefault(unit, []).append(j)
    if len(groups) == 1:
        tau_axes = [fig.add_subplot(grid[1, :])]
    else:  # N and N·m side by side
        tau_axes = [fig.add_subplot(grid[1, k]) for k in range(2)]
    for ax, (unit, joints) in zip(tau_axes, groups.items(), strict=False):
        for j in joints:
            ax.plot(t, tau[:, j], linewidth=1.0, label=names[j], color=f"C{j}")
        ax.set_xlabel("time t [s]")
        ax.set_ylabel(f"joint force/torque [{unit}]")
        ax.set_title(
            {"N": "prismatic joint forces", "N·m": "revolute joint torques"}.get(
                unit, "joint forces and torques"
            )
        )
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize="small", ncol=2)
    ax_p = fig.add_subplot(grid[2, :], projection="3d")
    _draw_path_3d(ax_p, log)
    settle = float(log.metadata.get("metrics_from_s", 0.0) or 0.0)
    on_path = t >= settle - 1e-9
    if settle > 0:
        for ax in fig.axes:
            if ax is not ax_p:
                ax.axvspan(t[0], settle, color="0.85", alpha=0.5, lw=0)
    e_p, d_p = e[on_path], D[on_path]
    finite_e, finite_d = e_p[np.isfinite(e_p)], d_p[np.isfinite(d_p)]
    where = f"path only, after a {settle:g} s settle phase (shaded)" if settle > 0 else ""
    summary = (
        f"max tracking error {finite_e.max() * 1e3:.4g} mm, max D {finite_d.max() * 1e3:.4g} mm, "
        f"{t[-1] - t[0]:.3f} s" + (f"; {where}" if where else "")
        if finite_e.size and finite_d.size
        else "no finite samples"
    )
    fig.suptitle(f"{title or log_label(log)}\n{summary}")
    return fig


def plot_run(
    log: Any, path: str | Path, *, robot: Robot | None = None, title: str | None = None
) -> FigureFile:
    """Write ``run_figure`` (the page of ``trocar plot``) to ``path``."""
    return save_figure(run_figure(log, robot=robot, title=title), path)
