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
"""

from __future__ import annotations

import platform
import time
from collections.abc import Callable, Iterable, Sequence
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np

from trocar.robot.protocol import Robot

if TYPE_CHECKING:
    from trocar.paths import Path as TipPath
    from trocar.scenario import Scenario
    from trocar.sim.loop import SimResult
    from trocar.sim.metrics import Metrics
    from trocar.sim.plant import Plant
    from trocar.trocar_motion import TrocarMotion

__all__ = [
    "StepTiming",
    "StraightforwardDecoupling",
    "bench_closed_loop",
    "bench_control",
    "bench_sweep",
    "format_closed_loop",
    "format_sweep",
    "format_table",
]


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
        kp: float | np.ndarray = 3000.0,
        kd: float | np.ndarray = 25.0,
        alpha: float = -4600.0,
        floor: float = 1e-3,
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
    from trocar.control.law import ControlLaw, Reference
    from trocar.control.registry import make_law
    from trocar.errors import TrocarError
    from trocar.fast.base import FastLaw
    from trocar.fast.registry import fast_law_names, make_fast_law

    robot = trocar.load_robot(robot_name)
    names = list(fast_law_names() if laws is None else laws)
    cycle = _states(robot, states, seed)
    refs = [(q, qd, Reference(xd, xdd, xddd, p)) for q, qd, xd, xdd, xddd, p in cycle]
    results = []
    for name in names:
        fast = make_fast_law(name, robot)
        if not isinstance(fast, FastLaw):
            raise TrocarError(f"the fast law {name!r} has no step() to time")
        library = make_law(name, robot)
        base_fn: Callable[..., np.ndarray]
        base_args: Sequence[tuple]
        if name.startswith("decoupling-"):
            base = StraightforwardDecoupling(robot, reading=name.split("-", 1)[1])
            base_label = "straightforward (frozen: Pinocchio calls + NumPy + inv)"

            def eq15_fn(
                q: np.ndarray,
                qd: np.ndarray,
                xd: np.ndarray,
                xdd: np.ndarray,
                xddd: np.ndarray,
                p: np.ndarray,
                _b: StraightforwardDecoupling = base,
            ) -> np.ndarray:
                return _b.torque(q, qd, xd, xdd, xddd, p)

            base_fn, base_args = eq15_fn, cycle
        else:
            base_label = "library law (trocar.control, straightforward)"

            def library_fn(
                q: np.ndarray, qd: np.ndarray, ref: Reference, _l: ControlLaw = library
            ) -> np.ndarray:
                return _l.compute(q, qd, ref).tau

            base_fn, base_args = library_fn, refs

        # correctness of the comparison: fast torque vs baseline and vs the library law
        diff_base = diff_lib = 0.0
        for (q, qd, xd, xdd, xddd, p), (_, _, ref) in zip(cycle, refs, strict=True):
            t_fast = fast.compute(q, qd, ref).tau_unsaturated
            b_args: tuple = (q, qd, xd, xdd, xddd, p) if base_args is cycle else (q, qd, ref)
            t_base = np.asarray(base_fn(*b_args))
            t_lib = library.compute(q, qd, ref).tau_unsaturated
            scale = max(float(np.linalg.norm(t_lib)), 1e-300)
            diff_base = max(diff_base, float(np.linalg.norm(t_fast - t_base) / scale))
            diff_lib = max(diff_lib, float(np.linalg.norm(t_fast - t_lib) / scale))

        # fast step(): the state is written into the law's buffer outside the timed call
        step_states = [np.concatenate([*c, np.zeros(3)]) for c in cycle]  # fixed trocar
        state = fast.state
        step = fast.step

        tau = np.zeros(robot.nq)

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
        t_fast_calls = _interleaved(
            {"into": fast_into, "compute": fast_compute}, {"into": cycle, "compute": refs}, calls
        )
        # step() over changing states: each state copied into the buffer outside the timed call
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
        _time(base_fn, base_args, 50)
        t_base = _interleaved({"base": base_fn}, {"base": base_args}, baseline_calls)["base"]

        def row(impl: str, ts: np.ndarray, name: str = name) -> dict[str, Any]:
            return StepTiming(
                name, impl, float(np.median(ts)) / 1e3, float(np.percentile(ts, 99)) / 1e3, len(ts)
            )._asdict()

        r_step = row("fast step() [zero allocation]", t_cycle)
        r_into = row("fast compute_into()", t_fast_calls["into"])
        r_comp = row("fast compute() [ControlOutput]", t_fast_calls["compute"])
        r_base = row(base_label, t_base)
        results.append(
            {
                "law": name,
                "rows": [r_step, r_into, r_comp, r_base],
                "ratio_baseline_over_step": r_base["median_us"] / r_step["median_us"],
                "ratio_baseline_over_compute": r_base["median_us"] / r_comp["median_us"],
                "max_rel_torque_diff_vs_baseline": diff_base,
                "max_rel_torque_diff_vs_library": diff_lib,
            }
        )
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


# -- closed loop ---------------------------------------------------------------------------------
METRIC_KEYS = (
    "tracking_error_max_m",
    "tracking_error_rms_m",
    "trocar_distance_max_m",
    "trocar_distance_rms_m",
)
"""Metrics compared against the ten times finer plant step (plus the peak torque per joint)."""
TOLERANCE = 0.01
"""Largest relative metric difference against the ten times finer step for a plant step to
qualify (1 %)."""

CLOSED_LOOP_CASES = (
    ("mujoco", "rk4", 1e-4),
    ("mujoco", "rk4", 1e-3),
    ("mujoco", "euler", 1e-3),
    ("mujoco", "euler", 5e-4),
    ("mujoco", "euler", 2e-4),
    ("mujoco", "implicitfast", 1e-3),
    ("mujoco", "implicitfast", 5e-4),
    ("mujoco", "implicitfast", 2e-4),
    ("fast-chain", "rk4", 1e-4),
    ("fast-chain", "rk4", 1e-3),
)
"""(plant, integrator, step [s]) timed by ``bench_closed_loop``: MuJoCo at its default step
(RK4, 0.1 ms) and the coarser candidates; the compiled RK4 on the published model
(``FastChainPlant``, the twin of ``PinocchioPlant``)."""


def _helix(robot_name: str = "d2m2") -> tuple[Robot, Scenario, TipPath, TrocarMotion]:
    import trocar
    from trocar.experiment import build_trocar_motion
    from trocar.scenario import reference_scenario

    robot = trocar.load_robot(robot_name)
    scenario = reference_scenario(robot)
    return robot, scenario, scenario.path("helix"), build_trocar_motion("fixed", scenario.p_tr)


def _plant(kind: str, robot: Robot, dt: float, integrator: str) -> Plant:
    import warnings

    if kind == "mujoco":
        from trocar.sim.mujoco_plant import MujocoPlant

        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the MJCF repair is reported in describe()
            return MujocoPlant(robot.description, dt=dt, integrator=integrator)
    if kind == "fast-chain":
        from trocar.fast.plant import FastChainPlant

        return FastChainPlant(robot, dt=dt)
    from trocar.sim.pinocchio_plant import PinocchioPlant

    return PinocchioPlant(robot, dt=dt, integrator=integrator)


def _metric_diffs(m: Metrics, f: Metrics) -> dict[str, float]:
    """Relative difference of each compared metric of ``m`` against the reference ``f``."""
    out = {k: abs(getattr(m, k) - getattr(f, k)) / abs(getattr(f, k)) for k in METRIC_KEYS}
    peak = np.abs(np.subtract(m.peak_torque, f.peak_torque)) / np.abs(f.peak_torque)
    out["peak_torque"] = float(np.max(peak))
    return out


def bench_closed_loop(
    law_name: str = "decoupling-compensated",
    duration: float | None = None,
    repeats: int = 3,
    baseline_duration: float = 2.0,
    cases: Iterable[tuple[str, str, float]] = CLOSED_LOOP_CASES,
) -> dict[str, Any]:
    """Real-time factor of the reference helix (D2M2, 1 kHz control, ideal sensor, torque limits)
    through ``trocar.fast.loop.simulate_fast``, per plant and plant step, each checked against the
    same run at a ten times finer step (``TOLERANCE``); and, for reference, the per-tick Python
    loop ``trocar.sim.simulate`` with the fast law and with the straightforward one.

    ``duration``: cap on the simulated time of the fast runs [s] (None: the whole helix, 8.5 s);
    ``repeats``: fast runs per case (median RTF); ``baseline_duration`` [s]: simulated time of the
    slower ``trocar.sim.simulate`` runs. RTF = simulated time / wall time of the loop; the CPU
    RTF divides by the loop thread's CPU time instead (what one core delivers when the machine
    is not shared).
    """
    from trocar.control.registry import make_law
    from trocar.errors import TrocarError
    from trocar.fast.loop import simulate_fast
    from trocar.fast.registry import make_fast_law
    from trocar.sim.loop import simulate

    robot, scenario, path, motion = _helix()
    fast_law = make_fast_law(law_name, robot, tau_limit=robot.tau_max)

    def steps(seconds: float | None) -> int | None:
        return None if seconds is None else int(round(seconds / 1e-3)) + 1

    def fast_run(
        kind: str, integ: str, dt: float, n: int = 1
    ) -> tuple[SimResult, Metrics, float, float]:
        """The last of ``n`` runs on a fresh plant, its metrics, the median RTF and CPU RTF."""
        plant = _plant(kind, robot, dt, integ)
        rtf, cpu = [], []
        for _ in range(n):
            res = simulate_fast(fast_law, plant, path, motion, q_guess=scenario.q_nom,
                                max_steps=steps(duration))  # fmt: skip
            rtf.append(res.real_time_factor)
            cpu.append(res.simulated_time_s / res.log.metadata["loop_cpu_time_s"])
        if not rtf or res.metrics is None:
            raise TrocarError(
                f"closed-loop bench {kind} {integ} {dt:g} s: no metrics (repeats must be >= 1 and "
                "the run must reach the path)"
            )
        return res, res.metrics, float(np.median(rtf)), float(np.median(cpu))

    rows: list[dict[str, Any]] = []
    for kind, integ, dt in cases:
        res, metrics, rtf, cpu = fast_run(kind, integ, dt, repeats)
        fine, fine_metrics, rtf_fine, _ = fast_run(kind, integ, dt / 10)
        diffs = _metric_diffs(metrics, fine_metrics)
        rows.append(
            {
                "plant": kind,
                "integrator": integ,
                "plant_dt_s": dt,
                "simulated_s": res.simulated_time_s,
                "real_time_factor": rtf,
                "real_time_factor_cpu": cpu,
                "real_time_factor_fine_step": rtf_fine,
                "us_per_tick": 1e6 * 1e-3 / rtf,
                "metrics": metrics.as_dict(),
                "metrics_fine_step": fine_metrics.as_dict(),
                "rel_metric_diff_vs_fine_step": diffs,
                "max_rel_metric_diff_vs_fine_step": max(diffs.values()),
                "within_tolerance": max(diffs.values()) <= TOLERANCE,
                "diverged": res.diverged is not None,
            }
        )
    chosen = {}
    for kind in sorted({r["plant"] for r in rows}):
        ok = [r for r in rows if r["plant"] == kind and r["within_tolerance"]]
        if ok:  # the cheapest plant step that keeps the metrics within 1 % of the finer one
            best = max(ok, key=lambda r: r["real_time_factor_cpu"])
            chosen[kind] = {"integrator": best["integrator"], "plant_dt_s": best["plant_dt_s"]}
    # the per-tick Python loop, for reference
    base_cases = [("mujoco", "rk4", 1e-3), ("mujoco", "rk4", 1e-4), ("pinocchio", "rk4", 1e-4)]
    baselines = []
    slow_law = make_law(law_name, robot, tau_limit=robot.tau_max)
    for kind, integ, dt in base_cases:
        for label, law in (("fast law", fast_law), ("straightforward law", slow_law)):
            plant = _plant(kind, robot, dt, integ)
            res = simulate(law, plant, path, motion, q_guess=scenario.q_nom,
                           max_steps=steps(baseline_duration))  # fmt: skip
            baselines.append(
                {
                    "loop": f"trocar.sim.simulate + {label}",
                    "plant": kind,
                    "integrator": integ,
                    "plant_dt_s": dt,
                    "simulated_s": res.simulated_time_s,
                    "real_time_factor": res.real_time_factor,
                    "us_per_tick": 1e6 * res.wall_time_s / max(res.log.n, 1),
                }
            )
    return {
        "benchmark": "closed loop, reference helix (D2M2), 1 kHz control, ideal sensor",
        "law": law_name,
        "loop": "trocar.fast.loop.simulate_fast",
        "tolerance": TOLERANCE,
        "rows": rows,
        "chosen": chosen,
        "baselines": baselines,
    }


def format_closed_loop(report: dict[str, Any]) -> str:
    lines = [
        f"closed loop: {report['benchmark']}, law {report['law']}, {report['loop']}",
        f"{'plant':<11}{'integr.':>13}{'dt':>8}{'sim s':>7}{'RTF':>8}{'RTF cpu':>9}"
        f"{'µs/tick':>9}{'RTF dt/10':>10}{'e_max mm':>10}{'D_max mm':>10}"
        f"{'max diff vs dt/10':>19}",
    ]
    for r in report["rows"]:
        chosen = report["chosen"].get(r["plant"], {})
        mark = (
            "  <- chosen"
            if chosen.get("integrator") == r["integrator"]
            and chosen.get("plant_dt_s") == r["plant_dt_s"]
            else ""
        )
        ok = "ok" if r["within_tolerance"] else "> 1%"
        lines.append(
            f"{r['plant']:<11}{r['integrator']:>13}{r['plant_dt_s']:>8.0e}"
            f"{r['simulated_s']:>7.2f}{r['real_time_factor']:>8.1f}"
            f"{r['real_time_factor_cpu']:>9.1f}{r['us_per_tick']:>9.2f}"
            f"{r['real_time_factor_fine_step']:>10.1f}"
            f"{r['metrics']['tracking_error_max_m'] * 1e3:>10.4f}"
            f"{r['metrics']['trocar_distance_max_m'] * 1e3:>10.4f}"
            f"{r['max_rel_metric_diff_vs_fine_step'] * 100:>13.3f}% {ok:<4}{mark}"
        )
    lines.append("per-tick Python loop (trocar.sim.simulate), for reference:")
    for b in report["baselines"]:
        lines.append(
            f"  {b['loop']:<42}{b['plant']:<10}{b['integrator']:>5}{b['plant_dt_s']:>8.0e}"
            f"  RTF {b['real_time_factor']:>7.2f}  {b['us_per_tick']:>8.1f} µs/tick"
        )
    return "\n".join(lines)


# -- sweep throughput ----------------------------------------------------------------------------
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
