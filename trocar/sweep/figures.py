"""The summary figure of a sweep: D max and torque increment over two axes, and the Pareto front.

Three panels, from the 'ok' rows of the results table:

1. D max [mm] over the two chosen axes: a heat map when both are grid axes (each cell the mean
   over the other axes, seeds and paths; empty cells grey), else a scatter coloured by D max; a
   line (mean per value) when there is a single axis;
2. the torque increment (``torque_increment_rms_total``) the same way;
3. D max against the torque increment for every run, the Pareto front joined, the best row
   (``trocar.sweep.results.best_settings``) circled.

Colour scales are logarithmic when the values span more than a factor 20.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from matplotlib import colormaps
from matplotlib.axes import Axes
from matplotlib.cm import ScalarMappable
from matplotlib.colors import LogNorm, Normalize
from matplotlib.figure import Figure

from trocar.sweep.results import (
    D_MAX,
    TORQUE_INCREMENT,
    best_settings,
    columns_as_numpy,
    pareto_mask,
)

if TYPE_CHECKING:
    import pyarrow as pa

    from trocar.report.figures import FigureFile
    from trocar.sweep.spec import SweepSpec

__all__ = ["choose_axes", "plot_summary"]

_MAX_HEATMAP_CELLS = 60


def _column_for(name: str) -> str:
    return name if name in ("law", "path") else f"axis_{name}"


def choose_axes(table: pa.Table, spec: SweepSpec) -> tuple[str | None, str | None]:
    """The report's x and y axes: ``[report] x/y``, else the first axes whose values vary."""
    varying = []
    for a in spec.axes:
        if len(set(table.column(f"axis_{a.name}").to_pylist())) > 1:
            varying.append(a.name)
    for name in ("law", "path"):
        if len(set(table.column(name).to_pylist())) > 1:
            varying.append(name)
    x = spec.report.x or next((v for v in varying if v != spec.report.y), None)
    y = spec.report.y or next((v for v in varying if v != x), None)
    return x, y


def _norm(values: Sequence[float] | np.ndarray) -> Normalize:
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    if v.size and np.all(v > 0) and v.max() > 20 * v.min():
        return LogNorm(vmin=v.min(), vmax=v.max())
    if v.size:
        return Normalize(vmin=v.min(), vmax=v.max() if v.max() > v.min() else v.min() + 1e-12)
    return Normalize(0, 1)


def _label(value: object) -> str:
    if isinstance(value, float):
        return f"{value:.4g}"
    return Path(str(value)).stem if "/" in str(value) else str(value)


def _categories(values: Iterable[Any]) -> list:
    uniq = list(dict.fromkeys(values))
    try:
        return sorted(uniq)
    except TypeError:
        return uniq


def _is_grid(spec: SweepSpec, name: str) -> bool:
    if name in ("law", "path"):
        return True
    return any(a.name == name and not a.sampled for a in spec.axes)


def _panel(
    fig: Figure,
    ax: Axes,
    data: dict[str, np.ndarray],
    metric: str,
    x: str | None,
    y: str | None,
    spec: SweepSpec,
    title: str,
    scale: float,
) -> None:
    values = data[metric] * scale
    ax.set_title(title, fontsize=9)
    if x is None:
        ax.plot(np.arange(values.size), values, "o", ms=3)
        ax.set_xlabel("run")
        ax.set_yscale("log" if np.all(values[np.isfinite(values)] > 0) else "linear")
        return
    xs = list(data[_column_for(x)])
    if y is None:
        cats = _categories(xs)
        numeric = all(isinstance(c, int | float) and not isinstance(c, bool) for c in cats)
        pos = [float(c) for c in cats] if numeric else list(range(len(cats)))
        means = [np.nanmean(values[[v == c for v in xs]]) for c in cats]
        if not _is_grid(spec, x):
            ax.plot([float(v) for v in xs], values, "o", ms=3)
        else:
            ax.plot(pos, means, "o-", ms=4)
            if not numeric:
                ax.set_xticks(pos, [_label(c) for c in cats], rotation=30, fontsize=7)
        ax.set_xlabel(x)
        finite = values[np.isfinite(values)]
        if finite.size and np.all(finite > 0) and finite.max() > 20 * finite.min():
            ax.set_yscale("log")
        return
    ys = list(data[_column_for(y)])
    cx, cy = _categories(xs), _categories(ys)
    im: ScalarMappable  # a heat map or a scatter
    if _is_grid(spec, x) and _is_grid(spec, y) and len(cx) * len(cy) <= _MAX_HEATMAP_CELLS**2:
        grid = np.full((len(cy), len(cx)), np.nan)
        for i, vy in enumerate(cy):
            for j, vx in enumerate(cx):
                sel = np.array([a == vx and b == vy for a, b in zip(xs, ys, strict=True)])
                cell = values[sel] if sel.any() else np.array([])
                cell = cell[np.isfinite(cell)]
                if cell.size:
                    grid[i, j] = cell.mean()
        cmap = colormaps["viridis"].with_extremes(bad="0.8")
        im = ax.imshow(
            np.ma.masked_invalid(grid),
            origin="lower",
            aspect="auto",
            cmap=cmap,
            norm=_norm(grid),
        )
        ax.set_xticks(range(len(cx)), [_label(c) for c in cx], rotation=30, fontsize=7)
        ax.set_yticks(range(len(cy)), [_label(c) for c in cy], fontsize=7)
    else:
        im = ax.scatter(
            [float(v) for v in xs], [float(v) for v in ys], c=values, s=12, norm=_norm(values)
        )
    ax.set_xlabel(x)
    ax.set_ylabel(y)
    fig.colorbar(im, ax=ax, shrink=0.85)


def plot_summary(
    table: pa.Table,
    spec: SweepSpec,
    path: str | Path,
    x: str | None = None,
    y: str | None = None,
) -> FigureFile:
    """Write the summary figure of ``table`` (the sweep's results) to ``path`` (.png/.svg/.pdf);
    returns ``trocar.report.figures.FigureFile``."""
    from trocar.report.figures import save_figure

    if x is None and y is None:
        x, y = choose_axes(table, spec)
    names = ["status", D_MAX, TORQUE_INCREMENT, "law", "path"]
    names += [f"axis_{a.name}" for a in spec.axes]
    data = columns_as_numpy(table, names)
    ok = data["status"] == "ok"
    data = {k: v[ok] for k, v in data.items()}
    for k in (D_MAX, TORQUE_INCREMENT):
        data[k] = data[k].astype(float)
    fig = Figure(figsize=(15, 4.6), layout="constrained")
    axes = fig.subplots(1, 3)
    n_fail = int(np.sum(~ok))
    fig.suptitle(
        f"sweep {spec.name}: {int(ok.sum())} ok runs"
        + (f" ({n_fail} failed, not drawn)" if n_fail else ""),
        fontsize=10,
    )
    _panel(fig, axes[0], data, D_MAX, x, y, spec, "D max [mm]", 1e3)
    _panel(fig, axes[1], data, TORQUE_INCREMENT, x, y, spec, "torque increment RMS (total)", 1.0)
    ax = axes[2]
    d = data[D_MAX] * 1e3
    t = data[TORQUE_INCREMENT]
    ax.scatter(t, d, s=8, color="0.6", label="runs")
    front = pareto_mask(d, t)
    order = np.argsort(t[front])
    ax.plot(t[front][order], d[front][order], "o-", color="C3", ms=4, label="Pareto front")
    best = best_settings(table, spec.report.tracking_bound_m)
    if best.best is not None:
        row = table.slice(best.best, 1).to_pylist()[0]
        ax.plot(
            row[TORQUE_INCREMENT],
            row[D_MAX] * 1e3,
            "o",
            ms=12,
            mfc="none",
            mec="k",
            label=f"best (tracking ≤ {spec.report.tracking_bound_m * 1e3:g} mm)",
        )
    finite = np.isfinite(d) & np.isfinite(t)
    if finite.any() and np.all(d[finite] > 0) and np.all(t[finite] > 0):
        ax.set_xscale("log")
        ax.set_yscale("log")
    ax.set_xlabel("torque increment RMS, total [N, N·m]")
    ax.set_ylabel("D max [mm]")
    ax.set_title("D max vs torque increment", fontsize=9)
    ax.legend(fontsize=7)
    return save_figure(fig, path)
