"""Run a sweep: skip what the results already hold, run the rest on an executor, store each chunk
as it completes, then merge the table, draw the summary and pick the best settings."""

from __future__ import annotations

import shutil
import time
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING, Any, NamedTuple

from trocar.report.progress import Progress
from trocar.sweep.executors import LocalExecutor, SerialExecutor, Task, run_task
from trocar.sweep.results import (
    BestSettings,
    ResultsStore,
    best_settings,
    make_row,
    table_schema,
)
from trocar.sweep.spec import SweepRun, SweepSpec

if TYPE_CHECKING:
    import pyarrow as pa

    from trocar.run_config import RunConfig

__all__ = [
    "Calibration",
    "SweepOutcome",
    "calibrate",
    "chunk_size",
    "default_out_dir",
    "estimate_time",
    "expected_simulated_time",
    "run_sweep",
]

CHUNK_TARGET_S = 2.0
"""Aim for chunks of about this much wall time [s]: long enough that the per-task overhead
(pickling, scheduling, a Parquet part) is negligible, short enough to balance the load."""
ASSUMED_WALL_PER_SIM = 1.0
"""Wall seconds per simulated second assumed for chunk sizes when not calibrated [s/s]."""


class SweepOutcome(NamedTuple):
    """What ``run_sweep`` did."""

    out_dir: Path
    """The results directory."""
    table_path: Path | None
    """``results.parquet`` (None when the sweep was only partly run: ``limit``)."""
    table: object
    """The results table (``pyarrow.Table``), every stored row, ordered by run index."""
    n_runs: int
    """Runs in the sweep."""
    n_skipped: int
    """Runs found in the results and not re-run."""
    n_ran: int
    """Runs executed by this call."""
    n_failed: int
    """Rows with status 'diverged' or 'error' in the table."""
    wall_time_s: float
    """Wall time of this call [s]."""
    best: BestSettings | None
    """The recommended rows (``trocar.sweep.results.best_settings``)."""
    figure_path: Path | None
    """The summary figure (None when not drawn)."""


class Calibration(NamedTuple):
    """Measured cost of a run, in this process."""

    overhead_s: float
    """Set-up of one run (law, plant, start configuration, reachability) [s]."""
    wall_per_sim: float
    """Wall time per simulated second of the closed loop [s/s]."""


def default_out_dir(spec: SweepSpec) -> Path:
    """``[sweep] out`` (relative to the sweep file) or ``<file stem>-results`` beside the file."""
    src = Path(spec.source)
    return src.parent / (spec.out or f"{src.stem}-results")


_DURATIONS: dict[tuple[str, str], float] = {}


def expected_simulated_time(config: RunConfig) -> float:
    """Simulated time of a run that goes to the end [s]: the path and its hold, capped by
    ``config.duration``."""
    from trocar.robot import load_robot
    from trocar.scenario import reference_scenario

    key = (config.controller_robot or config.robot, config.path)
    if key not in _DURATIONS:
        try:
            scenario = reference_scenario(load_robot(key[0]))
            _DURATIONS[key] = float(scenario.path(config.path).total_duration)
        except Exception:  # an unusable path fails in its run; count it as short
            _DURATIONS[key] = 0.0
    t = _DURATIONS[key]
    return min(t, config.duration) if config.duration is not None else t


def calibrate(
    runs: list[SweepRun], probe_s: float = 0.3, prefer_compiled: bool = True
) -> Calibration:
    """Time two short runs of the first run that works, in this process: one tick (the set-up)
    and ``probe_s`` of simulated time (the loop rate), on the loop the sweep will use."""
    for run in runs[:5]:
        c = run.config
        t1 = min(probe_s, expected_simulated_time(c) or probe_s)
        short = run_task(Task(-1, "", replace(c, duration=c.control_dt), prefer_compiled))
        if short["status"] == "error":
            continue
        # warm: imports done, kernels compiled
        short = run_task(Task(-1, "", replace(c, duration=c.control_dt), prefer_compiled))
        probe = run_task(Task(-1, "", replace(c, duration=t1), prefer_compiled))
        overhead = max(short["wall_time_s"] - short["sim_wall_time_s"], 0.0)
        sim = probe["simulated_time_s"]
        rate = probe["sim_wall_time_s"] / sim if sim > 0 else ASSUMED_WALL_PER_SIM
        return Calibration(overhead, rate)
    return Calibration(0.0, ASSUMED_WALL_PER_SIM)


def estimate_time(runs: list[SweepRun], workers: int, calibration: Calibration) -> float:
    """Estimated wall time [s] of ``runs`` on ``workers`` perfectly balanced workers."""
    total = sum(
        calibration.overhead_s + expected_simulated_time(r.config) * calibration.wall_per_sim
        for r in runs
    )
    return total / max(workers, 1)


def chunk_size(n_pending: int, workers: int, run_s: float) -> int:
    """Runs per task: about ``CHUNK_TARGET_S`` of work, at least 4 tasks per worker, ≤ 64."""
    by_time = max(1, int(CHUNK_TARGET_S / max(run_s, 1e-3)))
    by_count = max(1, n_pending // (4 * max(workers, 1)))
    return max(1, min(by_time, by_count, 64))


def run_sweep(
    spec: SweepSpec,
    out_dir: str | Path | None = None,
    executor: SerialExecutor | None = None,
    *,
    progress: bool = True,
    retry_failed: bool = False,
    limit: int | None = None,
    on_rows: Callable[[list[dict[str, Any]]], None] | None = None,
    csv: bool = True,
    figure: bool = True,
    chunk: int | None = None,
    prefer_compiled: bool = True,
) -> SweepOutcome:
    """Run ``spec``'s runs that ``out_dir`` does not hold yet on ``executor`` (default: local
    processes on all cores); returns a ``SweepOutcome``.

    ``retry_failed``: also re-run the stored rows whose status is 'error'. ``limit``: run at most
    this many (the table is then not merged: run again to finish). ``on_rows``: called with each
    chunk's rows once they are stored. ``chunk``: runs per task (default ``chunk_size``).
    ``prefer_compiled`` (default): each run on the compiled loop when its configuration has one
    (``trocar.experiment.compiled_config``); False forces the straightforward loop.
    Interrupting (KeyboardInterrupt) keeps every chunk already stored; calling again resumes.
    """
    t0 = time.perf_counter()
    out = Path(out_dir) if out_dir is not None else default_out_dir(spec)
    out.mkdir(parents=True, exist_ok=True)
    src = Path(spec.source)
    if src.is_file() and src.resolve() != (out / "sweep.toml").resolve():
        shutil.copyfile(src, out / "sweep.toml")
    runs = spec.runs()
    store = ResultsStore(out, table_schema(spec))
    pending = [r for r in runs if r.key not in _stored_keys(store, retry_failed)]
    n_skipped = len(runs) - len(pending)
    if limit is not None:
        pending = pending[: max(int(limit), 0)]
    own = executor is None
    if executor is None:
        robots = {spec.robot} | {spec.fixed.get("controller_robot") or spec.robot}
        executor = LocalExecutor(robot_names=sorted(robots))
    try:
        if pending:
            _run_pending(spec, pending, executor, store, chunk, prefer_compiled, progress, on_rows)
    finally:
        if own:
            executor.close()
    table = store.read()
    complete = limit is None or len(pending) + n_skipped >= len(runs)
    table_path = figure_path = best = None
    n_failed = 0
    if table is not None:
        table = _reindex(table, runs)
        best = best_settings(table, spec.report.tracking_bound_m)
        if complete:
            table_path = store.consolidate(table, csv=csv)
            if figure:
                from trocar.sweep.figures import plot_summary

                figure_path = plot_summary(table, spec, out / "summary.png").path
        n_failed = sum(s != "ok" for s in table.column("status").to_pylist())
    return SweepOutcome(
        out_dir=out,
        table_path=table_path,
        table=table,
        n_runs=len(runs),
        n_skipped=n_skipped,
        n_ran=len(pending),
        n_failed=n_failed,
        wall_time_s=time.perf_counter() - t0,
        best=best,
        figure_path=figure_path,
    )


def _stored_keys(store: ResultsStore, retry_failed: bool) -> set[str]:
    """The run keys the results already hold (those that failed left out with
    ``retry_failed``)."""
    existing = store.read()
    if existing is None:
        return set()
    keys = existing.column("run_key").to_pylist()
    status = existing.column("status").to_pylist()
    return {k for k, s in zip(keys, status, strict=True) if not (retry_failed and s == "error")}


def _run_pending(
    spec: SweepSpec,
    pending: list[SweepRun],
    executor: SerialExecutor,
    store: ResultsStore,
    chunk: int | None,
    prefer_compiled: bool,
    progress: bool,
    on_rows: Callable[[list[dict[str, Any]]], None] | None,
) -> None:
    """Run ``pending`` on ``executor`` in chunks, storing each chunk's rows as it completes."""
    by_index = {r.index: r for r in pending}
    est = (
        sum(expected_simulated_time(r.config) for r in pending) / len(pending)
    ) * ASSUMED_WALL_PER_SIM
    size = chunk or chunk_size(len(pending), executor.workers, est)
    chunks = [
        [Task(r.index, r.key, r.config, prefer_compiled) for r in pending[i : i + size]]
        for i in range(0, len(pending), size)
    ]
    with Progress(len(pending), "runs", enabled=progress) as bar:
        for outcomes in executor.map_chunks(chunks):
            rows = [make_row(by_index[o["run_index"]], o, spec) for o in outcomes]
            store.append(rows)
            for row in rows:
                bar.advance(f"{row['law']} {Path(row['path']).stem} #{row['run_index']}")
            if on_rows is not None:
                on_rows(rows)


def _reindex(table: pa.Table, runs: list[SweepRun]) -> pa.Table:
    """Run indices from the current sweep file for the stored rows it still contains."""
    import pyarrow as pa

    index = {r.key: r.index for r in runs}
    keys = table.column("run_key").to_pylist()
    old = table.column("run_index").to_pylist()
    new = [index.get(k, i) for k, i in zip(keys, old, strict=True)]
    if new == old:
        return table
    pos = table.column_names.index("run_index")
    table = table.set_column(pos, "run_index", pa.array(new, pa.int64()))
    return table.sort_by("run_index")
