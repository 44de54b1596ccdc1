"""Sweeps: thousands of runs over gains, noise, model mismatch and trocar placement.

``load_sweep(file)`` reads and validates a sweep file (``docs/sweeps.md``); ``run_sweep(spec)``
runs what its results directory does not hold yet, on local processes by default or on a Dask
cluster (``DaskExecutor(address)``), and writes one Parquet table with a summary figure.
``trocar sweep FILE.toml`` is the command line.
"""

from __future__ import annotations

from trocar.sweep.executors import DaskExecutor, LocalExecutor, SerialExecutor, make_executor
from trocar.sweep.results import (
    NONDETERMINISTIC_COLUMNS,
    BestSettings,
    ResultsStore,
    best_settings,
    format_best,
    pareto_mask,
)
from trocar.sweep.runner import (
    Calibration,
    SweepOutcome,
    calibrate,
    default_out_dir,
    estimate_time,
    run_sweep,
)
from trocar.sweep.spec import SweepRun, SweepSpec, SweepSpecError, load_sweep, parse_sweep

__all__ = [
    "NONDETERMINISTIC_COLUMNS",
    "BestSettings",
    "Calibration",
    "DaskExecutor",
    "LocalExecutor",
    "ResultsStore",
    "SerialExecutor",
    "SweepOutcome",
    "SweepRun",
    "SweepSpec",
    "SweepSpecError",
    "best_settings",
    "calibrate",
    "default_out_dir",
    "estimate_time",
    "format_best",
    "load_sweep",
    "make_executor",
    "pareto_mask",
    "parse_sweep",
    "run_sweep",
]
