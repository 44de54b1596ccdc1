"""The results table of a sweep: one row per run, written in parts as runs complete.

Columns (documented in ``docs/sweeps.md``): the run's index and key, every parameter of its
``RunConfig`` (per-link factors and the trocar point flattened into columns), the swept axes'
values (``axis_<name>``), the status and error, every metric of ``trocar run``'s table (per-joint
tuples flattened into ``<metric>_<j>``, j from 1), timings, and ``config_json`` (the exact
``RunConfig`` to re-run the row).

A results directory holds ``parts/*.parquet`` (one per completed chunk, each written atomically:
an interruption loses at most the chunks in flight) and, once a sweep completes,
``results.parquet`` (and ``results.csv``), the parts merged. Reading merges both, keeps the last
row of each run key and orders by run index. Parquet needs ``pyarrow``.
"""

from __future__ import annotations

import json
import math
import os
import time
import uuid
from collections.abc import Iterable, Sequence
from dataclasses import fields
from pathlib import Path
from typing import TYPE_CHECKING, Any, NamedTuple, cast

import numpy as np

from trocar.errors import ConfigurationError

if TYPE_CHECKING:
    import pyarrow as pa

    from trocar.run_config import RunConfig
    from trocar.sweep.spec import SweepRun, SweepSpec

__all__ = [
    "NONDETERMINISTIC_COLUMNS",
    "BestSettings",
    "ResultsStore",
    "best_settings",
    "format_best",
    "make_row",
    "pareto_mask",
    "table_columns",
    "table_schema",
]

NONDETERMINISTIC_COLUMNS = (
    "compute_time_median_s",
    "compute_time_p99_s",
    "simulated_time_s_per_wall_s",
    "sim_wall_time_s",
    "wall_time_s",
    "cpu_time_s",
    "worker",
)
"""Columns that measure the machine, not the run: they differ between executions of the same run.
Every other column is the same on any executor."""

SCALAR_METRICS = (
    ("n_samples", "int"),
    ("duration_s", "float"),
    ("tracking_error_max_m", "float"),
    ("tracking_error_rms_m", "float"),
    ("trocar_distance_max_m", "float"),
    ("trocar_distance_rms_m", "float"),
    ("saturation_count", "int"),
    ("saturated_ticks", "int"),
    ("compute_time_median_s", "float"),
    ("compute_time_p99_s", "float"),
)
JOINT_METRICS = ("peak_torque", "torque_increment_rms")
TORQUE_INCREMENT = "torque_increment_rms_total"
"""sqrt(Σ_j RMS Δτ_j²) [N, N·m mixed]: the one-number torque "oscillation" of the Pareto front."""
D_MAX = "trocar_distance_max_m"
TRACKING_MAX = "tracking_error_max_m"


def _pa() -> Any:
    try:
        import pyarrow as pa
    except ImportError as exc:
        raise ConfigurationError("sweep results are Parquet tables: pip install pyarrow") from exc
    return pa


def _value_type(values: Iterable[Any]) -> str:
    vals = [v for v in values if v is not None]
    if vals and all(isinstance(v, bool) for v in vals):
        return "bool"
    if vals and all(isinstance(v, int) and not isinstance(v, bool) for v in vals):
        return "int"
    if vals and all(isinstance(v, int | float) and not isinstance(v, bool) for v in vals):
        return "float"
    return "string"


def table_columns(spec: SweepSpec) -> list[tuple[str, str]]:
    """(name, type) of every column for ``spec``; type one of int, float, bool, string."""
    nq = spec.nq
    cols = [("run_index", "int"), ("run_key", "string"), ("replicate", "int")]
    cols += [("robot", "string"), ("path", "string"), ("law", "string")]
    for name in spec.law_option_names:
        values = [spec.fixed_law_options[name]] if name in spec.fixed_law_options else []
        for a in spec.axes:
            if a.name == name:
                values = list(a.values) if a.values is not None else [float(cast(float, a.low))]
        cols.append((f"law_{name}", _value_type(values)))
    cols += [
        ("plant", "string"),
        ("plant_dt", "float"),
        ("control_dt", "float"),
        ("noise", "string"),
        ("filter_cutoff_hz", "float"),
        ("noise_sigma_scale", "float"),
        ("seed", "int"),
    ]
    cols += [(f"mass_scale_{j}", "float") for j in range(1, nq + 1)]
    cols += [(f"inertia_scale_{j}", "float") for j in range(1, nq + 1)]
    cols += [("controller_robot", "string")]
    cols += [(f"trocar_{c}_m", "float") for c in "xyz"]
    cols += [(f"trocar_offset_{c}", "float") for c in "xyz"]
    cols += [
        ("trocar_depth", "float"),
        ("trocar_motion", "string"),
        ("tau_limit", "bool"),
        ("guard_d_limit", "float"),
        ("duration", "float"),
    ]
    for a in spec.axes:
        cols.append((f"axis_{a.name}", "float" if a.sampled else _value_type(a.values or ())))
    cols += [("status", "string"), ("error", "string")]
    cols += list(SCALAR_METRICS[:6])
    for m in JOINT_METRICS:
        cols += [(f"{m}_{j}", "float") for j in range(1, nq + 1)]
    cols += [(TORQUE_INCREMENT, "float")]
    cols += list(SCALAR_METRICS[6:])
    cols += [
        ("simulated_time_s", "float"),
        ("sim_wall_time_s", "float"),
        ("simulated_time_s_per_wall_s", "float"),
        ("wall_time_s", "float"),
        ("cpu_time_s", "float"),
        ("worker", "string"),
        ("config_json", "string"),
    ]
    return cols


def table_schema(spec: SweepSpec) -> pa.Schema:
    """The ``pyarrow.Schema`` of ``spec``'s results."""
    pa = _pa()
    types = {"int": pa.int64(), "float": pa.float64(), "bool": pa.bool_(), "string": pa.string()}
    return pa.schema([(n, types[t]) for n, t in table_columns(spec)])


def _f(v: float | None) -> float:
    return float("nan") if v is None else float(v)


def make_row(run: SweepRun, outcome: dict[str, Any], spec: SweepSpec) -> dict[str, Any]:
    """The table row of ``run`` (a ``SweepRun``) from its executor ``outcome``."""
    c = run.config
    nq = spec.nq
    row = {"run_index": run.index, "run_key": run.key, "replicate": run.params["replicate"]}
    row.update(robot=c.robot, path=c.path, law=c.law)
    for name in spec.law_option_names:
        v = c.law_options.get(name)
        row[f"law_{name}"] = v
    row.update(
        plant=c.plant,
        plant_dt=c.plant_dt,
        control_dt=c.control_dt,
        noise=c.noise,
        filter_cutoff_hz=c.filter_cutoff_hz,
        noise_sigma_scale=c.noise_sigma_scale,
        seed=int(c.seed),
    )
    for label, v in (("mass_scale", c.mass_scale), ("inertia_scale", c.inertia_scale)):
        arr = np.broadcast_to(np.asarray(v, dtype=float), (nq,))
        for j in range(nq):
            row[f"{label}_{j + 1}"] = float(arr[j])
    row["controller_robot"] = c.controller_robot or ""
    p = np.asarray(c.trocar if c.trocar is not None else spec.p_tr, dtype=float)
    p = p + np.array([0.0, 0.0, c.trocar_depth])
    for i, axis in enumerate("xyz"):
        row[f"trocar_{axis}_m"] = float(p[i])
        row[f"trocar_offset_{axis}"] = run.params[f"trocar_offset_{axis}"]
    row.update(
        trocar_depth=c.trocar_depth,
        trocar_motion=c.trocar_motion,
        tau_limit=bool(c.tau_limit),
        guard_d_limit=_f(c.guard_d_limit),
        duration=_f(c.duration),
    )
    for a in spec.axes:
        row[f"axis_{a.name}"] = run.params["axes"][a.name]
    row["status"] = outcome["status"]
    row["error"] = outcome.get("error") or ""
    m = outcome.get("metrics")
    for name, kind in SCALAR_METRICS:
        v = None if m is None else m[name]
        row[name] = (None if v is None else int(v)) if kind == "int" else _f(v)
    for name in JOINT_METRICS:
        values = [float("nan")] * nq if m is None else [float(x) for x in m[name]]
        for j, v in enumerate(values):
            row[f"{name}_{j + 1}"] = v
    inc = [row[f"torque_increment_rms_{j}"] for j in range(1, nq + 1)]
    row[TORQUE_INCREMENT] = float(math.sqrt(sum(x * x for x in inc)))
    sim = outcome.get("simulated_time_s", 0.0)
    wall = outcome.get("sim_wall_time_s", 0.0)
    row.update(
        simulated_time_s=float(sim),
        sim_wall_time_s=float(wall),
        simulated_time_s_per_wall_s=float(sim / wall) if wall > 0 else float("nan"),
        wall_time_s=float(outcome.get("wall_time_s", float("nan"))),
        cpu_time_s=float(outcome.get("cpu_time_s", float("nan"))),
        worker=outcome.get("worker", ""),
        config_json=json.dumps(c.as_dict(), sort_keys=True),
    )
    return row


class ResultsStore:
    """The results directory of one sweep (see the module docstring)."""

    def __init__(self, directory: str | Path, schema: pa.Schema) -> None:
        self.directory = Path(directory)
        self.parts = self.directory / "parts"
        self.final = self.directory / "results.parquet"
        self.csv = self.directory / "results.csv"
        self.schema = schema

    def _part_files(self) -> list[Path]:
        return sorted(self.parts.glob("part-*.parquet")) if self.parts.is_dir() else []

    def read(self) -> pa.Table | None:
        """Every stored row (the last of each run key), ordered by run index; None if none."""
        pa = _pa()
        import pyarrow.parquet as pq

        files = ([self.final] if self.final.is_file() else []) + self._part_files()
        if not files:
            return None
        tables = []
        for f in files:
            t = pq.read_table(f)
            if t.schema.equals(self.schema):
                tables.append(t)
            else:  # written by an earlier version of the sweep file: keep what still fits
                cols = {
                    n: (t.column(n) if n in t.column_names else pa.nulls(t.num_rows, typ))
                    for n, typ in zip(self.schema.names, self.schema.types, strict=True)
                }
                tables.append(pa.table(cols).cast(self.schema, safe=False))
        table = pa.concat_tables(tables)
        keys = table.column("run_key").to_pylist()
        last: dict[str, int] = {}
        for i, k in enumerate(keys):
            last[k] = i
        table = table.take(sorted(last.values()))
        return table.sort_by("run_index")

    def append(self, rows: list[dict[str, Any]]) -> Path:
        """Write ``rows`` as a new part, atomically (temporary file, then rename)."""
        pa = _pa()
        import pyarrow.parquet as pq

        self.parts.mkdir(parents=True, exist_ok=True)
        name = f"part-{time.time_ns():020d}-{uuid.uuid4().hex[:8]}.parquet"
        tmp = self.parts / f".{name}.tmp"
        pq.write_table(pa.Table.from_pylist(rows, schema=self.schema), tmp)
        os.replace(tmp, self.parts / name)
        return self.parts / name

    def consolidate(self, table: pa.Table, csv: bool = True) -> Path:
        """Write ``table`` as ``results.parquet`` (and ``results.csv``), then drop the parts."""
        import pyarrow.parquet as pq

        self.directory.mkdir(parents=True, exist_ok=True)
        tmp = self.directory / ".results.parquet.tmp"
        pq.write_table(table, tmp)
        os.replace(tmp, self.final)
        if csv:
            write_csv(table, self.csv)
        for f in self._part_files():
            f.unlink()
        if self.parts.is_dir() and not any(self.parts.iterdir()):
            self.parts.rmdir()
        return self.final


def write_csv(table: pa.Table, path: str | Path) -> Path:
    """``table`` as CSV (header row; empty cells for missing values)."""
    import pyarrow.csv as pcsv

    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp")
    pcsv.write_csv(table, tmp)
    os.replace(tmp, path)
    return path


def columns_as_numpy(table: pa.Table, names: Iterable[str]) -> dict[str, np.ndarray]:
    """Some columns of ``table`` as numpy arrays (nulls as NaN for numbers)."""
    out = {}
    for n in names:
        col = table.column(n)
        try:
            out[n] = col.to_numpy(zero_copy_only=False)
        except Exception:  # pragma: no cover - exotic types
            out[n] = np.array(col.to_pylist(), dtype=object)
    return out


# -- the best settings ------------------------------------------------------------------------


def pareto_mask(a: Sequence[float] | np.ndarray, b: Sequence[float] | np.ndarray) -> np.ndarray:
    """Rows not dominated when minimising both ``a`` and ``b`` (a row is dominated when another
    is ≤ in both and < in one). Non-finite rows are never on the front."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    ok = np.isfinite(a) & np.isfinite(b)
    mask = np.zeros(a.shape, dtype=bool)
    idx = np.flatnonzero(ok)
    order = idx[np.lexsort((b[idx], a[idx]))]
    best_b = math.inf
    prev = None
    for i in order:
        if b[i] < best_b:
            mask[i] = True
            best_b = b[i]
            prev = i
        elif prev is not None and a[i] == a[prev] and b[i] == b[prev]:
            mask[i] = True  # an exact tie with a front point is not dominated
    return mask


class BestSettings(NamedTuple):
    """The rows the sweep recommends (indices into the results table)."""

    pareto: tuple[int, ...]
    """Rows on the Pareto front of D max against the torque increment (status 'ok'), by D max."""
    best: int | None
    """The 'ok' row of least D max among those with tracking error max ≤ the bound (ties: less
    torque increment, then lower run index); None when no row meets the bound."""
    tracking_bound_m: float
    """The bound [m]."""
    n_ok: int
    """Rows with status 'ok'."""


def best_settings(table: pa.Table, tracking_bound_m: float) -> BestSettings:
    """``BestSettings`` of ``table``: the criterion is in the field docs."""
    cols = columns_as_numpy(table, ["status", D_MAX, TORQUE_INCREMENT, TRACKING_MAX, "run_index"])
    ok = cols["status"] == "ok"
    d = np.where(ok, cols[D_MAX].astype(float), np.nan)
    t = np.where(ok, cols[TORQUE_INCREMENT].astype(float), np.nan)
    e = np.where(ok, cols[TRACKING_MAX].astype(float), np.nan)
    front = np.flatnonzero(pareto_mask(d, t))
    front = front[np.argsort(d[front], kind="stable")]
    feasible = np.flatnonzero(np.isfinite(d) & (e <= tracking_bound_m))
    best = None
    if feasible.size:
        order = np.lexsort((cols["run_index"][feasible], t[feasible], d[feasible]))
        best = int(feasible[order[0]])
    return BestSettings(tuple(int(i) for i in front), best, tracking_bound_m, int(np.sum(ok)))


def _describe_row(row: dict[str, Any], spec: SweepSpec) -> str:
    parts = []
    if len(spec.laws) > 1:
        parts.append(f"law={row['law']}")
    if len(spec.paths) > 1:
        parts.append(f"path={Path(row['path']).stem}")
    for a in spec.axes:
        v = row[f"axis_{a.name}"]
        parts.append(f"{a.name}={v:.6g}" if isinstance(v, float) else f"{a.name}={v}")
    if spec.replicates > 1:
        parts.append(f"replicate={row['replicate']}")
    return ", ".join(parts) or row["law"]


def format_best(
    table: pa.Table | None, best: BestSettings, spec: SweepSpec, max_pareto: int = 10
) -> str:
    """The best settings as text for the terminal (mm for lengths)."""
    rows = table.to_pylist() if table is not None else []
    n = len(rows)
    lines = [
        f"{n} runs: {best.n_ok} ok, "
        f"{sum(r['status'] == 'diverged' for r in rows)} diverged, "
        f"{sum(r['status'] == 'error' for r in rows)} errors"
    ]

    def metrics(r: dict[str, Any]) -> str:
        return (
            f"D max {r[D_MAX] * 1e3:.4f} mm, tracking max {r[TRACKING_MAX] * 1e3:.4f} mm, "
            f"torque increment {r[TORQUE_INCREMENT]:.4g}"
        )

    bound_mm = best.tracking_bound_m * 1e3
    if best.best is None:
        lines.append(f"best: no 'ok' run has tracking error max <= {bound_mm:g} mm")
    else:
        r = rows[best.best]
        lines.append(
            f"best (least D max with tracking error max <= {bound_mm:g} mm): run "
            f"{r['run_index']} [{r['run_key']}]: {_describe_row(r, spec)}"
        )
        lines.append(f"    {metrics(r)}")
    lines.append(
        f"Pareto front of D max vs torque increment ({len(best.pareto)} runs"
        + (f", first {max_pareto}" if len(best.pareto) > max_pareto else "")
        + "):"
    )
    for i in best.pareto[:max_pareto]:
        r = rows[i]
        lines.append(f"  run {r['run_index']:>5}: {_describe_row(r, spec)}")
        lines.append(f"    {metrics(r)}")
    return "\n".join(lines)


def config_from_row(row: dict[str, Any]) -> RunConfig:
    """The ``RunConfig`` of a results row (from ``config_json``), to re-run it alone."""
    from trocar.experiment import RunConfig

    d = json.loads(row["config_json"])
    names = {f.name for f in fields(RunConfig)}
    for k in ("trocar", "mass_scale", "inertia_scale"):
        if isinstance(d.get(k), list):
            d[k] = tuple(d[k])
    return RunConfig(**{k: v for k, v in d.items() if k in names})
