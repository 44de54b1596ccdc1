"""The sweep-throughput benchmark: runs per minute of the reference line through
``run_experiment``, one process and a process pool (``trocar.bench``)."""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any

from trocar.bench.control import _cpu_count

__all__ = ["bench_sweep", "format_sweep"]

_WORKER_ROBOTS: dict = {}


def _sweep_run(config_dict: dict[str, Any]) -> float:
    """One run of ``config_dict`` (a ``RunConfig``) in this process; its tracking error max [m]."""
    from trocar.experiment import RunConfig, run_experiment

    result = run_experiment(RunConfig(**config_dict), robots=_WORKER_ROBOTS)
    if result.metrics is None:  # no tick reached the path
        raise RuntimeError(f"the benchmark run {config_dict} has no metrics")
    return float(result.metrics.tracking_error_max_m)


def _runs_per_minute(configs: Sequence[dict[str, Any]], workers: int) -> tuple[float, float]:
    """(runs per minute, wall [s]) of ``configs``; ``workers`` > 1: a process pool (its start and
    the workers' first kernel load included)."""
    t0 = time.perf_counter()
    if workers <= 1:
        for c in configs:
            _sweep_run(c)
    else:
        import multiprocessing as mp
        from concurrent.futures import ProcessPoolExecutor

        ctx = mp.get_context("fork" if "fork" in mp.get_all_start_methods() else "spawn")
        with ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as pool:
            list(pool.map(_sweep_run, configs, chunksize=1))
    wall = time.perf_counter() - t0
    return 60.0 * len(configs) / wall, wall


def bench_sweep(runs: int = 24, workers: int | None = None, baseline_runs: int = 2,
                duration: float | None = None) -> dict[str, Any]:  # fmt: skip
    """Runs per minute of the reference line (D2M2, eq. (15) compensated, ideal sensor, the
    published model at 0.1 ms RK4, 1 kHz, 2.391 s simulated) through ``run_experiment``: with
    ``RunConfig(fast=True)`` (``simulate_fast`` on ``FastChainPlant``) in one process and on a
    process pool of ``workers`` (default: every core), and the default straightforward path in
    one process (``baseline_runs`` runs). Everything a run costs is counted (scenario, start
    configuration, law and plant construction, metadata, metrics). ``duration``: cap [s]."""
    from trocar.experiment import RunConfig

    workers = _cpu_count() if workers is None else int(workers)
    base = RunConfig(path="line", duration=duration)
    fast_cfg = {**base.as_dict(), "fast": True}
    _sweep_run(fast_cfg)  # load the kernels and the robot in this process
    single, wall_single = _runs_per_minute([fast_cfg] * runs, 1)
    pool, wall_pool = _runs_per_minute([fast_cfg] * (runs * max(workers, 1)), workers)
    slow, wall_slow = _runs_per_minute([base.as_dict()] * baseline_runs, 1)
    return {
        "benchmark": "sweep throughput, reference line (D2M2), run_experiment",
        "workers": workers,
        "rows": [
            {
                "path": "fast (RunConfig.fast=True)",
                "processes": 1,
                "runs": runs,
                "wall_s": wall_single,
                "runs_per_minute": single,
            },
            {
                "path": "fast (RunConfig.fast=True)",
                "processes": workers,
                "runs": runs * max(workers, 1),
                "wall_s": wall_pool,
                "runs_per_minute": pool,
            },
            {
                "path": "straightforward (default RunConfig)",
                "processes": 1,
                "runs": baseline_runs,
                "wall_s": wall_slow,
                "runs_per_minute": slow,
            },
        ],  # fmt: skip
        "pool_efficiency": pool / (workers * single) if workers > 0 else float("nan"),
        "ratio_fast_over_straightforward_single": single / slow,
    }


def format_sweep(report: dict[str, Any]) -> str:
    lines = [f"{report['benchmark']}, {report['workers']} workers"]
    for r in report["rows"]:
        lines.append(
            f"  {r['path']:<38} {r['processes']:>2} process(es) {r['runs']:>4} runs "
            f"{r['wall_s']:>7.2f} s  {r['runs_per_minute']:>8.1f} runs/min"
        )
    lines.append(
        f"  pool efficiency (all cores / (workers x one process)) = {report['pool_efficiency']:.2f}"
        f"; fast / straightforward (one process) = "
        f"{report['ratio_fast_over_straightforward_single']:.1f}x"
    )
    return "\n".join(lines)
