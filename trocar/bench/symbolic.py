"""Timings of the generated numba model beside the fast kernels (``trocar bench --symbolic``).

Each entry point is called ``calls`` times from inside a compiled loop (no Python call overhead
on either side; the joint positions move a little every call so that nothing is hoisted out of
the loop), ``repeats`` times; the medians per call [ns] and their ratios come from the same run.
The fast kernel ``chain_dynamics`` computes A (CRBA), b + g (RNEA) and g in one pass: it is set
against the generated inverse dynamics alone, against the generated A, b and g together, and
against ``dynamics_terms`` (A and b + g in one program: what the compiled loop's forward dynamics
calls).
"""

from __future__ import annotations

import statistics
import tempfile
import time
from collections.abc import Callable
from typing import Any

import numpy as np
from numba import njit

__all__ = ["bench_symbolic", "format_symbolic"]


@njit
def _loop_q(fn: Callable[..., None], q: np.ndarray, out: np.ndarray, calls: int) -> None:
    n = q.shape[0]
    for i in range(calls):
        q[i % n] += 1e-12
        fn(q, out)


@njit
def _loop_qqd(
    fn: Callable[..., None], q: np.ndarray, qd: np.ndarray, out: np.ndarray, calls: int
) -> None:
    n = q.shape[0]
    for i in range(calls):
        q[i % n] += 1e-12
        fn(q, qd, out)


@njit
def _loop_qqdqdd(
    fn: Callable[..., None],
    q: np.ndarray,
    qd: np.ndarray,
    qdd: np.ndarray,
    out: np.ndarray,
    calls: int,
) -> None:
    n = q.shape[0]
    for i in range(calls):
        q[i % n] += 1e-12
        fn(q, qd, qdd, out)


@njit
def _loop_abg(
    fa: Callable[..., None],
    fb: Callable[..., None],
    fg: Callable[..., None],
    q: np.ndarray,
    qd: np.ndarray,
    A: np.ndarray,
    b: np.ndarray,
    g: np.ndarray,
    calls: int,
) -> None:
    n = q.shape[0]
    for i in range(calls):
        q[i % n] += 1e-12
        fa(q, A)
        fb(q, qd, b)
        fg(q, g)


@njit
def _loop_chain(
    fn: Callable[..., None], P: Any, q: np.ndarray, qd: np.ndarray, ws: Any, calls: int
) -> None:
    n = q.shape[0]
    for i in range(calls):
        q[i % n] += 1e-12
        fn(P, q, qd, ws)


def _median_ns(run: Callable[[int], object], calls: int, repeats: int) -> float:
    run(10)  # compile
    samples = []
    for _ in range(repeats):
        t = time.perf_counter_ns()
        run(calls)
        samples.append((time.perf_counter_ns() - t) / calls)
    return statistics.median(samples)


def bench_symbolic(
    robot_name: str = "d2m2", calls: int = 200_000, repeats: int = 7
) -> dict[str, Any]:
    """Generation time and per-call medians [ns]: generated numba model vs the fast kernels."""
    from trocar import load_robot
    from trocar.fast import kernels
    from trocar.fast.chain import pack_robot
    from trocar.symbolic.check import load_module
    from trocar.symbolic.generate import generate

    robot = load_robot(robot_name)
    with tempfile.TemporaryDirectory() as folder:
        t = time.perf_counter()
        model, files = generate(robot, folder)
        generation_s = time.perf_counter() - t
        mod = load_module(files["numba"])
        n = robot.nq
        rng = np.random.default_rng(0)
        q = rng.uniform(robot.q_min, robot.q_max) * 0.5
        qd, qdd = rng.normal(size=n), rng.normal(size=n)
        out_n, A = np.zeros(n), np.zeros((n, n))
        b, g = np.zeros(n), np.zeros(n)
        P = np.ascontiguousarray(pack_robot(robot).rows)
        ws = kernels.workspace(n)
        t = time.perf_counter()
        mod.inverse_dynamics_into(q, qd, qdd, out_n)
        mod.inertia_matrix_into(q, A)
        mod.coriolis_into(q, qd, b)
        mod.gravity_into(q, g)
        mod.regressor_into(q, qd, qdd, np.zeros((n, len(model.base.parameters))))
        compile_s = time.perf_counter() - t
        Y = np.zeros((n, len(model.base.parameters)))
        AH = np.zeros((n + 1, n))
        mod.dynamics_terms_into(q, qd, AH)
        timings = {
            "generated inverse_dynamics": _median_ns(
                lambda c: _loop_qqdqdd(mod.inverse_dynamics_into, q, qd, qdd, out_n, c),
                calls,
                repeats,
            ),
            "generated inertia_matrix": _median_ns(
                lambda c: _loop_q(mod.inertia_matrix_into, q, A, c), calls, repeats
            ),
            "generated A + b + g": _median_ns(
                lambda c: _loop_abg(
                    mod.inertia_matrix_into, mod.coriolis_into, mod.gravity_into, q, qd, A, b, g, c
                ),
                calls,
                repeats,
            ),
            "generated dynamics_terms (A, b+g)": _median_ns(
                lambda c: _loop_qqd(mod.dynamics_terms_into, q, qd, AH, c), calls, repeats
            ),
            "generated regressor": _median_ns(
                lambda c: _loop_qqdqdd(mod.regressor_into, q, qd, qdd, Y, c), calls, repeats
            ),
            "fast chain_dynamics (A, b+g, g)": _median_ns(
                lambda c: _loop_chain(kernels.chain_dynamics, P, q, qd, ws, c), calls, repeats
            ),
        }
    base = timings["fast chain_dynamics (A, b+g, g)"]
    return {
        "robot": robot.name,
        "nq": n,
        "generation_s": generation_s,
        "numba_compile_s": compile_s,
        "operations": {fn.name: fn.operations.as_dict() for fn in model.functions},
        "per_call_ns": timings,
        "ratio_to_fast_chain_dynamics": {k: v / base for k, v in timings.items()},
        "calls": calls,
        "repeats": repeats,
    }


def format_symbolic(report: dict[str, Any]) -> str:
    ops = report["operations"]["inverse_dynamics"]
    lines = [
        f"symbolic model of {report['robot']} ({report['nq']} joints): generated in "
        f"{report['generation_s']:.1f} s, numba compile {report['numba_compile_s']:.1f} s; "
        f"inverse dynamics {ops['multiplications']} mult, {ops['additions']} add",
        f"{'entry point':36s} {'ns/call':>9s} {'ratio to fast chain_dynamics':>30s}",
    ]
    for name, ns in report["per_call_ns"].items():
        ratio = report["ratio_to_fast_chain_dynamics"][name]
        lines.append(f"{name:36s} {ns:9.0f} {ratio:30.2f}")
    lines.append(
        f"(median of {report['repeats']} × {report['calls']} calls inside a compiled loop)"
    )
    return "\n".join(lines)
