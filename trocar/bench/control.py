"""The control-step benchmark: each fast law against a straightforward baseline on the same
states, interleaved in blocks (``trocar.bench``)."""

from __future__ import annotations

import platform
import time
from collections.abc import Callable, Iterable, Sequence
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np

from trocar.control.decoupling import DEFAULT_SINGULARITY_DAMPING
from trocar.control.opspace import DEFAULT_ALPHA, DEFAULT_KD, DEFAULT_KP
from trocar.robot.protocol import Robot

if TYPE_CHECKING:
    from trocar.control.law import ControlLaw, Reference
    from trocar.fast.base import FastLaw

__all__ = ["StepTiming", "StraightforwardDecoupling", "bench_control", "format_table"]


class StraightforwardDecoupling:
    """Eq. (15) the straightforward way (the frozen baseline of the benchmarks; do not optimise).

    Pinocchio: ``framesForwardKinematics``, ``computeFrameJacobian``, ``forwardKinematics`` with
    q̈ = 0 and ``getFrameClassicalAcceleration``, ``crba``, ``nonLinearEffects``,
    ``computeJointJacobian``; NumPy for the rest, with explicit inverses ``np.linalg.inv`` of A and
    of J A⁻¹ Jᵀ (the damping floor of ``DecouplingLaw`` applied through ``eigh``).
    """

    def __init__(
        self,
        robot: Robot,
        reading: str = "compensated",
        kp: float | np.ndarray = DEFAULT_KP,
        kd: float | np.ndarray = DEFAULT_KD,
        alpha: float = DEFAULT_ALPHA,
        floor: float = DEFAULT_SINGULARITY_DAMPING,
    ) -> None:
        import pinocchio as pin

        self.pin = pin
        self.robot = robot
        self.model = robot.model
        self.data = robot.model.createData()
        self.tip = robot.tip_frame_id
        self.last = robot.last_joint_id
        self.compensated = reading == "compensated"
        self.kp = np.eye(3) * kp if np.ndim(kp) == 0 else np.asarray(kp)
        self.kd = np.eye(3) * kd if np.ndim(kd) == 0 else np.asarray(kd)
        self.alpha = alpha
        self.floor = floor
        self.lwa = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED

    def torque(
        self,
        q: np.ndarray,
        qd: np.ndarray,
        x_d: np.ndarray,
        xd_d: np.ndarray,
        xdd_d: np.ndarray,
        p_tr: np.ndarray,
    ) -> np.ndarray:
        pin, m, d = self.pin, self.model, self.data
        pin.framesForwardKinematics(m, d, q)
        x = d.oMf[self.tip].translation.copy()
        J = pin.computeFrameJacobian(m, d, q, self.tip, self.lwa)[:3]
        pin.forwardKinematics(m, d, q, qd, np.zeros(m.nv))
        Jdqd = pin.getFrameClassicalAcceleration(m, d, self.tip, self.lwa).linear.copy()
        A = pin.crba(m, d, q)
        A = np.triu(A) + np.triu(A, 1).T
        h = pin.nonLinearEffects(m, d, q, qd).copy()
        Ainv = np.linalg.inv(A)
        mob = J @ Ainv @ J.T
        w, V = np.linalg.eigh(0.5 * (mob + mob.T))
        lam2 = max(0.0, self.floor - w[0])
        Lam = np.linalg.inv(mob + lam2 * np.eye(3))
        # trocar: projection on the instrument line, point Jacobian of the last link there
        oMi = d.oMi[self.last]
        pa = oMi.translation.copy()
        u = x - pa
        u = u / np.linalg.norm(u)
        pl = pa + np.dot(p_tr - pa, u) * u
        err = p_tr - pl
        J6 = pin.computeJointJacobian(m, d, q, self.last)
        R = d.oMi[self.last].rotation
        Jl = R @ J6[:3] + np.cross(R @ J6[3:], pl - d.oMi[self.last].translation, axis=0)
        grad = -2.0 * Jl.T @ err
        xdd_star = xdd_d + self.kd @ (xd_d - J @ qd) + self.kp @ (x_d - x)
        gamma_null = self.alpha * grad + (h if self.compensated else 0.0)
        return J.T @ Lam @ (xdd_star - Jdqd - J @ Ainv @ (gamma_null - h)) + gamma_null


class StepTiming(NamedTuple):
    """Timing of one implementation of one law's control step."""

    law: str
    implementation: str
    median_us: float
    """Median time per call [µs]."""
    p99_us: float
    """99th percentile [µs]."""
    calls: int


BenchState = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]
"""(q, q̇, x_d, ẋ_d, ẍ_d, p_tr) of one timed call."""


def _states(robot: Robot, n: int, seed: int) -> list[BenchState]:
    """``n`` states near the reference posture: q, q̇, and a reference (x_d, ẋ_d, ẍ_d, p_tr)."""
    from trocar.scenario import reference_scenario

    rng = np.random.default_rng(seed)
    scenario = reference_scenario(robot)
    q_nom = np.asarray(scenario.q_nom, float)
    p_tr = np.asarray(scenario.p_tr, float)
    out: list[BenchState] = []
    for _ in range(n):
        q = q_nom + rng.normal(scale=0.05, size=robot.nq)
        qd = rng.normal(scale=0.2, size=robot.nq)
        x = robot.tip_position(q)
        out.append(
            (
                q,
                qd,
                x + rng.normal(scale=1e-3, size=3),
                rng.normal(scale=0.1, size=3),
                rng.normal(scale=0.25, size=3),
                p_tr + rng.normal(scale=1e-3, size=3),
            )
        )
    return out


def _time(fn: Callable[..., object], args_cycle: Sequence[tuple], calls: int) -> np.ndarray:
    """Per-call times [ns] of ``fn(*args)`` over ``calls`` calls cycling through ``args_cycle``."""
    pc = time.perf_counter_ns
    out = np.empty(calls, dtype=np.int64)
    k = len(args_cycle)
    for i in range(calls):
        a = args_cycle[i % k]
        t0 = pc()
        fn(*a)
        out[i] = pc() - t0
    return out


def _interleaved(
    fns: dict[str, Callable[..., object]],
    args: dict[str, Sequence[tuple]],
    calls: int,
    blocks: int = 10,
) -> dict[str, np.ndarray]:
    """Run each implementation in ``blocks`` alternating blocks; per-call times [ns]."""
    per = max(1, calls // blocks)
    times: dict[str, list] = {k: [] for k in fns}
    for _ in range(blocks):
        for k, fn in fns.items():
            times[k].append(_time(fn, args[k], per))
    return {k: np.concatenate(v) for k, v in times.items()}


def bench_control(
    robot_name: str = "d2m2",
    laws: Iterable[str] | None = None,
    calls: int = 20000,
    baseline_calls: int = 2000,
    states: int = 64,
    seed: int = 0,
) -> dict[str, Any]:
    """Time the control step of every law with a fast implementation (or ``laws``).

    Returns a JSON-serialisable dict: machine, robot, and per law the rows of ``StepTiming`` for
    ``fast step()`` (the zero-allocation entry point the closed loop uses), ``fast compute()``
    (the ``ControlLaw`` interface), the baseline, the ratio baseline / fast step, and the largest
    relative torque difference between fast and baseline over the states.
    """
    import trocar
    from trocar.control.law import Reference
    from trocar.fast.registry import fast_law_names

    robot = trocar.load_robot(robot_name)
    names = list(fast_law_names() if laws is None else laws)
    cycle = _states(robot, states, seed)
    refs = [(q, qd, Reference(xd, xdd, xddd, p)) for q, qd, xd, xdd, xddd, p in cycle]
    results = [_bench_law(name, robot, cycle, refs, calls, baseline_calls) for name in names]
    eq15 = [r for r in results if r["law"].startswith("decoupling-")]
    eq15_step = max((r["rows"][0]["median_us"] for r in eq15), default=float("nan"))
    for r in results:
        r["step_over_eq15_step"] = r["rows"][0]["median_us"] / eq15_step
    return {
        "benchmark": "control step",
        "robot": robot.name,
        "machine": {
            "python": platform.python_version(),
            "processor": platform.processor() or platform.machine(),
            "cpus": _cpu_count(),
        },
        "calls_fast": calls,
        "calls_baseline": baseline_calls,
        "states": states,
        "laws": results,
    }


RefState = tuple[np.ndarray, np.ndarray, "Reference"]
"""(q, q̇, Reference) of one timed call through the ``ControlLaw`` interface."""


class _Baseline(NamedTuple):
    """What a fast law is timed against: a callable, the arguments it cycles through, a label."""

    fn: Callable[..., np.ndarray]
    args: Sequence[tuple]
    label: str


def _bench_law(
    name: str,
    robot: Robot,
    cycle: list[BenchState],
    refs: list[RefState],
    calls: int,
    baseline_calls: int,
) -> dict[str, Any]:
    """The timings of one law: its fast step, compute_into and compute, and its baseline."""
    from trocar.control.registry import make_law
    from trocar.errors import TrocarError
    from trocar.fast.base import FastLaw
    from trocar.fast.registry import make_fast_law

    fast = make_fast_law(name, robot)
    if not isinstance(fast, FastLaw):
        raise TrocarError(f"the fast law {name!r} has no step() to time")
    library = make_law(name, robot)
    base = _baseline(name, robot, library, cycle, refs)
    # correctness of the comparison: fast torque vs baseline and vs the library law
    diff_base, diff_lib = _torque_differences(fast, library, base, cycle, refs)
    t_fast_calls = _time_fast_calls(fast, cycle, refs, calls, robot.nq)
    t_cycle = _time_step(fast, cycle, calls)
    _time(base.fn, base.args, 50)
    t_base = _interleaved({"base": base.fn}, {"base": base.args}, baseline_calls)["base"]

    def row(impl: str, ts: np.ndarray) -> dict[str, Any]:
        return StepTiming(
            name, impl, float(np.median(ts)) / 1e3, float(np.percentile(ts, 99)) / 1e3, len(ts)
        )._asdict()

    r_step = row("fast step() [zero allocation]", t_cycle)
    r_into = row("fast compute_into()", t_fast_calls["into"])
    r_comp = row("fast compute() [ControlOutput]", t_fast_calls["compute"])
    r_base = row(base.label, t_base)
    return {
        "law": name,
        "rows": [r_step, r_into, r_comp, r_base],
        "ratio_baseline_over_step": r_base["median_us"] / r_step["median_us"],
        "ratio_baseline_over_compute": r_base["median_us"] / r_comp["median_us"],
        "max_rel_torque_diff_vs_baseline": diff_base,
        "max_rel_torque_diff_vs_library": diff_lib,
    }


def _baseline(
    name: str, robot: Robot, library: ControlLaw, cycle: list[BenchState], refs: list[RefState]
) -> _Baseline:
    """Eq. (15): the frozen ``StraightforwardDecoupling``; the other laws: the library's own."""
    if name.startswith("decoupling-"):
        base = StraightforwardDecoupling(robot, reading=name.split("-", 1)[1])
        label = "straightforward (frozen: Pinocchio calls + NumPy + inv)"
        return _Baseline(base.torque, cycle, label)

    def library_fn(
        q: np.ndarray, qd: np.ndarray, ref: Reference, _l: ControlLaw = library
    ) -> np.ndarray:
        return _l.compute(q, qd, ref).tau

    return _Baseline(library_fn, refs, "library law (trocar.control, straightforward)")


def _torque_differences(
    fast: FastLaw,
    library: ControlLaw,
    base: _Baseline,
    cycle: list[BenchState],
    refs: list[RefState],
) -> tuple[float, float]:
    """The largest relative torque difference of the fast law against the baseline and against
    the library law over the states."""
    diff_base = diff_lib = 0.0
    for (q, qd, xd, xdd, xddd, p), (_, _, ref) in zip(cycle, refs, strict=True):
        t_fast = fast.compute(q, qd, ref).tau_unsaturated
        b_args: tuple = (q, qd, xd, xdd, xddd, p) if base.args is cycle else (q, qd, ref)
        t_base = np.asarray(base.fn(*b_args))
        t_lib = library.compute(q, qd, ref).tau_unsaturated
        scale = max(float(np.linalg.norm(t_lib)), 1e-300)
        diff_base = max(diff_base, float(np.linalg.norm(t_fast - t_base) / scale))
        diff_lib = max(diff_lib, float(np.linalg.norm(t_fast - t_lib) / scale))
    return diff_base, diff_lib


def _time_fast_calls(
    fast: FastLaw, cycle: list[BenchState], refs: list[RefState], calls: int, nq: int
) -> dict[str, np.ndarray]:
    """Per-call times [ns] of the fast law's ``compute_into`` ("into") and ``compute``."""
    tau = np.zeros(nq)

    def fast_into(
        q: np.ndarray,
        qd: np.ndarray,
        xd: np.ndarray,
        xdd: np.ndarray,
        xddd: np.ndarray,
        p: np.ndarray,
        _f: Callable[..., float] = fast.compute_into,
        _t: np.ndarray = tau,
    ) -> float:
        return _f(q, qd, xd, xdd, xddd, p, _t)

    def fast_compute(
        q: np.ndarray, qd: np.ndarray, ref: Reference, _f: Callable[..., Any] = fast.compute
    ) -> Any:
        return _f(q, qd, ref)

    for fn, a in ((fast_into, cycle), (fast_compute, refs)):
        _time(fn, a, 200)  # warm up
    return _interleaved(
        {"into": fast_into, "compute": fast_compute}, {"into": cycle, "compute": refs}, calls
    )


def _time_step(fast: FastLaw, cycle: list[BenchState], calls: int) -> np.ndarray:
    """Per-call times [ns] of the fast law's ``step()`` over changing states, each state copied
    into the law's buffer outside the timed call (200 warm-up calls first)."""
    step_states = [np.concatenate([*c, np.zeros(3)]) for c in cycle]  # fixed trocar
    state = fast.state
    step = fast.step
    t_cycle = np.empty(calls, dtype=np.int64)
    pc = time.perf_counter_ns
    k = len(step_states)
    for i in range(calls + 200):
        state[:] = step_states[i % k]
        t0 = pc()
        step()
        t1 = pc()
        if i >= 200:
            t_cycle[i - 200] = t1 - t0
    return t_cycle


def _cpu_count() -> int:
    import os

    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover
        return os.cpu_count() or 1


def format_table(report: dict[str, Any]) -> str:
    """The report of ``bench_control`` as a text table."""
    lines = [
        f"control step, robot {report['robot']}, {report['machine']['cpus']} CPUs, "
        f"Python {report['machine']['python']}",
        f"{'law':<24} {'implementation':<58} {'median µs':>10} {'p99 µs':>9}",
    ]
    for r in report["laws"]:
        for row in r["rows"]:
            lines.append(
                f"{r['law']:<24} {row['implementation']:<58} {row['median_us']:>10.2f} "
                f"{row['p99_us']:>9.2f}"
            )
        lines.append(
            f"{'':<24} baseline / fast step() = {r['ratio_baseline_over_step']:.1f}x, "
            f"baseline / fast compute() = {r['ratio_baseline_over_compute']:.1f}x, "
            f"step / eq.(15) step = {r['step_over_eq15_step']:.2f}, "
            f"torque diff vs baseline {r['max_rel_torque_diff_vs_baseline']:.1e} "
            f"(vs library {r['max_rel_torque_diff_vs_library']:.1e})"
        )
    return "\n".join(lines)
