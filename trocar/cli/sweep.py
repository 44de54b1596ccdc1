"""``trocar sweep SPEC.toml``: run a sweep file (grids or samples over gains, noise, mismatch,
trocar placement) on all local cores or a Dask cluster; one results table, a figure, the best."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING

from trocar.cli.options import add_straightforward_flag

if TYPE_CHECKING:
    from trocar.sweep import SweepOutcome, SweepSpec


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "sweep",
        help="run a sweep file: many runs over gains, noise, mismatch, trocar (docs/sweeps.md)",
    )
    p.add_argument("spec", metavar="SPEC.toml", help="the sweep file")
    p.add_argument("--out", metavar="DIR", help="results directory (default: from the file)")
    p.add_argument("--dry-run", action="store_true", help="validate, count, estimate; run nothing")
    p.add_argument("--workers", type=int, help="local processes (default: all cores; 1: serial)")
    p.add_argument("--dask", metavar="ADDRESS", help="run on the Dask scheduler at ADDRESS")
    p.add_argument("--retry-failed", action="store_true", help="re-run rows with status 'error'")
    p.add_argument("--limit", type=int, metavar="N", help="run at most N pending runs, then stop")
    p.add_argument("--no-csv", action="store_true", help="do not export results.csv")
    p.add_argument("--no-figure", action="store_true", help="do not draw summary.png")
    add_straightforward_flag(p)
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--x", metavar="AXIS", help="horizontal axis of the summary heat maps")
    p.add_argument("--y", metavar="AXIS", help="vertical axis of the summary heat maps")
    p.set_defaults(func=_sweep)


def _minutes(seconds: float) -> str:
    if seconds < 120:
        return f"{seconds:.0f} s"
    if seconds < 7200:
        return f"{seconds / 60:.1f} min"
    return f"{seconds / 3600:.1f} h"


def _sweep(args: argparse.Namespace) -> int:
    from trocar.sweep import default_out_dir

    spec = _load(args)
    out = Path(args.out) if args.out else default_out_dir(spec)
    print(f"sweep {spec.name} ({args.spec}): {spec.describe()}")
    if args.dry_run:
        return _dry_run(args, spec, out)
    outcome = _run(args, spec, out)
    _print_outcome(args, spec, outcome, out)
    return 0


def _load(args: argparse.Namespace) -> SweepSpec:
    """The sweep file, checked against the options (--workers/--dask, --x/--y axes)."""
    from dataclasses import replace

    from trocar.errors import ConfigurationError
    from trocar.sweep import load_sweep

    if args.workers is not None and args.workers < 1:
        raise ConfigurationError(f"--workers must be >= 1, got {args.workers}")
    if args.workers is not None and args.dask:
        raise ConfigurationError("give --workers or --dask, not both")
    spec = load_sweep(args.spec)
    names = {a.name for a in spec.axes} | {"law", "path"}
    for opt in ("x", "y"):
        v = getattr(args, opt)
        if v is not None and v not in names:
            raise ConfigurationError(f"--{opt} {v}: not an axis of {args.spec} ({sorted(names)})")
    if args.x or args.y:
        report = spec.report._replace(x=args.x or spec.report.x, y=args.y or spec.report.y)
        spec = replace(spec, report=report)
    return spec


def _dry_run(args: argparse.Namespace, spec: SweepSpec, out: Path) -> int:
    """Count what is stored and what is pending, and estimate the time; run nothing."""
    import os

    from trocar.sweep import ResultsStore, calibrate, estimate_time
    from trocar.sweep.results import table_schema

    runs = spec.runs()
    existing = ResultsStore(out, table_schema(spec)).read()
    done = set() if existing is None else set(existing.column("run_key").to_pylist())
    pending = [r for r in runs if r.key not in done]
    workers = args.workers or (os.cpu_count() or 1)
    cal = calibrate(pending or runs, prefer_compiled=not args.straightforward)
    est = estimate_time(pending, workers, cal)
    print(
        f"{len(runs) - len(pending)} already in {out}, {len(pending)} to run; "
        f"estimated {_minutes(est)} on {workers} local worker(s) "
        f"(calibration in this process: set-up {cal.overhead_s * 1e3:.0f} ms per run, "
        f"{cal.wall_per_sim:.3g} s of wall time per simulated s; assumes perfect scaling)"
    )
    return 0


def _run(args: argparse.Namespace, spec: SweepSpec, out: Path) -> SweepOutcome:
    """Run what ``out`` does not hold yet, on local processes or Dask."""
    from trocar.sweep import make_executor, run_sweep

    robots = sorted({spec.robot, spec.fixed.get("controller_robot") or spec.robot})
    executor = make_executor(args.workers, args.dask, robot_names=robots)
    where = f"Dask at {args.dask}" if args.dask else f"{executor.workers} local worker(s)"
    print(f"results: {out}; running on {where}")
    try:
        with executor:
            return run_sweep(
                spec,
                out,
                executor,
                progress=not args.no_progress,
                retry_failed=args.retry_failed,
                limit=args.limit,
                csv=not args.no_csv,
                figure=not args.no_figure,
                prefer_compiled=not args.straightforward,
            )
    except KeyboardInterrupt:
        print(
            f"interrupted: the completed runs are stored in {out}; run the same command to resume"
        )
        raise


def _print_outcome(
    args: argparse.Namespace, spec: SweepSpec, outcome: SweepOutcome, out: Path
) -> None:
    from trocar.sweep import format_best

    print(
        f"{outcome.n_ran} run(s) in {_minutes(outcome.wall_time_s)}, {outcome.n_skipped} already "
        f"done, {outcome.n_failed} failed row(s) in the table"
    )
    if outcome.table_path is None:
        print(f"partial: {outcome.n_skipped + outcome.n_ran}/{outcome.n_runs} runs stored in {out}")
    else:
        print(f"table: {outcome.table_path}" + ("" if args.no_csv else " (and results.csv)"))
    if outcome.figure_path:
        print(f"figure: {outcome.figure_path}")
    if outcome.table is not None and outcome.best is not None:
        print(format_best(outcome.table, outcome.best, spec))
