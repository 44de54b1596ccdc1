"""Benchmarks of the control step: the fast laws against straightforward implementations.

``bench_control(...)`` times, for D2M2 (or any robot) and each law that has a fast implementation,
the fast path and a straightforward baseline on the same states, in the same run, interleaved in
blocks so that both see the same machine load; it reports median and 99th percentile per call
[µs], the ratio of medians, and the largest torque difference between the two (a benchmark whose
two sides disagree measures nothing).

Baselines:

- eq. (15) (``decoupling-*``): ``StraightforwardDecoupling`` below, FROZEN on purpose (separate
  Pinocchio calls, NumPy, ``np.linalg.inv``): it is the fixed yardstick of the benchmarks and must not
  get faster when the library does;
- the other laws: the library's own straightforward implementation
  (``trocar.control.registry.make_law``), reported as such.

Timing: ``time.perf_counter_ns`` around each call, many calls, a cycle of distinct states near
the reference posture. The numbers depend on the machine and its load; compare ratios measured in
the same run.

``bench_closed_loop``: real-time factor of the reference helix through
``trocar.fast.loop.simulate_fast`` per plant (MuJoCo per integrator and step, the compiled RK4
``FastChainPlant``), each step checked against a ten times finer one (``TOLERANCE`` = 1 %), the
cheapest qualifying step marked as chosen; the per-tick Python loop ``trocar.sim.simulate`` for
reference. ``bench_sweep``: runs per minute of the reference line through ``run_experiment``, one
process and a process pool on every core.

The parts: ``trocar.bench.control`` (the control step, ``StraightforwardDecoupling``),
``trocar.bench.closed_loop``, ``trocar.bench.sweep`` and ``trocar.bench.symbolic`` (the generated
model beside the fast kernels, ``trocar bench --symbolic``).
"""

from __future__ import annotations

from trocar.bench.closed_loop import (
    CLOSED_LOOP_CASES,
    METRIC_KEYS,
    TOLERANCE,
    bench_closed_loop,
    format_closed_loop,
)
from trocar.bench.control import StepTiming, StraightforwardDecoupling, bench_control, format_table
from trocar.bench.sweep import bench_sweep, format_sweep

__all__ = [
    "CLOSED_LOOP_CASES",
    "METRIC_KEYS",
    "TOLERANCE",
    "StepTiming",
    "StraightforwardDecoupling",
    "bench_closed_loop",
    "bench_control",
    "bench_sweep",
    "format_closed_loop",
    "format_sweep",
    "format_table",
]
