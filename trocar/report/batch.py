"""Run many ``RunConfig`` in parallel processes and collect one row per run.

A run that fails (diverges, unreachable path, bad option) becomes a row with its error: it never
ends the batch. Rows are plain dicts (JSON-able): the configuration, the metrics, the log path,
the divergence or error.
"""

from __future__ import annotations

import os
import traceback
from collections.abc import Iterable
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import TYPE_CHECKING, Any

from trocar.report.progress import Progress

if TYPE_CHECKING:
    from trocar.experiment import RunConfig

Row = dict[str, Any]
"""One run's row: ``label``, ``config``, ``log``, ``status``, ``metrics``, ``error``, ..."""

_ROBOTS: dict = {}


def run_one(config: RunConfig, log_path: str | None, prefer_compiled: bool = False) -> Row:
    """Run one configuration; returns its row (never raises for a failing run).
    ``prefer_compiled``: on the compiled loop when the configuration has one; the row's
    ``loop`` says which ran (``"compiled"`` or ``"python"``)."""
    import warnings

    from trocar.errors import TrocarError
    from trocar.experiment import run_experiment

    row: Row = {"label": config.label, "config": config.as_dict(), "log": log_path}
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            result = run_experiment(
                config, log_path=log_path, robots=_ROBOTS, prefer_compiled=prefer_compiled
            )
    except TrocarError as exc:
        row.update(status="error", error=f"{type(exc).__name__}: {exc}", metrics=None)
        return row
    except Exception as exc:  # a bug must still not kill a sweep: record it loudly
        row.update(
            status="error",
            error=f"{type(exc).__name__}: {exc}",
            traceback=traceback.format_exc(limit=8),
            metrics=None,
        )
        return row
    row["loop"] = "compiled" if result.log.metadata.get("config", {}).get("fast") else "python"
    row["metrics"] = None if result.metrics is None else result.metrics.as_dict()
    row["wall_time_s"] = result.wall_time_s
    row["real_time_factor"] = result.real_time_factor
    if result.diverged is not None:
        row.update(status="diverged", error=result.diverged.reason)
    else:
        row["status"] = "ok"
    return row


def default_workers() -> int:
    return max(1, os.cpu_count() or 1)


def run_batch(
    configs: Iterable[RunConfig],
    log_dir: str | Path | None = None,
    workers: int | None = None,
    progress: bool = True,
    log_paths: Iterable[str | Path | None] | None = None,
    prefer_compiled: bool = True,
) -> list[Row]:
    """Run ``configs`` (list of ``RunConfig``) on ``workers`` processes; rows in input order.
    Logs go to ``log_paths[i]`` when given, else ``log_dir/<label>.npz`` when ``log_dir`` is.
    ``prefer_compiled`` (default): each run on the compiled loop when its configuration has one
    (``trocar.experiment.compiled_config``; the same results to round-off), else the
    straightforward loop; False forces the straightforward loop everywhere."""
    configs = list(configs)
    workers = default_workers() if workers is None else max(1, int(workers))
    if log_paths is not None:
        paths: list[str | None] = [None if p is None else str(p) for p in log_paths]
        if len(paths) != len(configs):
            raise ValueError("log_paths must have one entry per configuration")
    else:
        paths = []
        for c in configs:
            if log_dir is None:
                paths.append(None)
            else:
                Path(log_dir).mkdir(parents=True, exist_ok=True)
                paths.append(str(Path(log_dir) / f"{c.label}.npz"))
    rows: dict[int, Row] = {}
    with Progress(len(configs), "runs", enabled=progress) as bar:
        if workers == 1:
            for i, (c, p) in enumerate(zip(configs, paths, strict=True)):
                rows[i] = run_one(c, p, prefer_compiled)
                bar.advance(c.label)
        else:
            with ProcessPoolExecutor(max_workers=workers) as pool:
                futures = {
                    pool.submit(run_one, c, p, prefer_compiled): i
                    for i, (c, p) in enumerate(zip(configs, paths, strict=True))
                }
                for fut in as_completed(futures):
                    i = futures[fut]
                    rows[i] = fut.result()
                    bar.advance(configs[i].label)
    return [rows[i] for i in range(len(configs))]
