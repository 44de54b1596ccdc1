"""Benchmarks of the control step: the fast laws against straightforward implementations.

``bench_control(...)`` times, for D2M2 (or any robot) and each law that has a fast implementation,
the fast path and a straightforward baseline on the same states, in the same run, interleaved in
blocks so that both see the same machine load; it reports median and 99th percentile per call
[µs], the ratio of medians, and the largest torque difference between the two (a benchmark whose
two sides disagree measures nothing).

Baselines:

- eq. (15) (``decoupling-*``): ``StraightforwardDecoupling`` below, FROZEN on purpose (separate
  Pinocchio calls, NumPy, ``np.linalg.inv``): it is the fixed yardstick of issue 5 and must not
  get faster when the library does;
- the other laws: the library's own straightforward implementation
  (``trocar.control.registry.make_law``), reported as such.

Timing: ``time.perf_counter_ns`` around each call, many calls, a cycle of distinct states near
the reference posture. The numbers depend on the machine and its load; compare ratios measured in
the same run.
"""

from __future__ import annotations

import platform
import time
from typing import NamedTuple

import numpy as np

__all__ = ["StepTiming", "StraightforwardDecoupling", "bench_control", "format_table"]


class StraightforwardDecoupling:
    """Eq. (15) the straightforward way (the frozen baseline of issue 5; do not optimise).

    Pinocchio: ``framesForwardKinematics``, ``computeFrameJacobian``, ``forwardKinematics`` with
    q̈ = 0 and ``getFrameClassicalAcceleration``, ``crba``, ``nonLinearEffects``,
    ``computeJointJacobian``; NumPy for the rest, with explicit inverses ``np.linalg.inv`` of A and
    of J A⁻¹ Jᵀ (the damping floor of ``DecouplingLaw`` applied through ``eigh``).
    """

    def __init__(self, robot, reading="compensated", kp=3000.0, kd=25.0, alpha=-4600.0, floor=1e-3):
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

    def torque(self, q, qd, x_d, xd_d, xdd_d, p_tr) -> np.ndarray:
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


def _states(robot, n: int, seed: int):
    """``n`` states near the reference posture: q, q̇, and a reference (x_d, ẋ_d, ẍ_d, p_tr)."""
    from trocar.scenario import reference_scenario

    rng = np.random.default_rng(seed)
    scenario = reference_scenario(robot)
    q_nom = np.asarray(scenario.q_nom, float)
    p_tr = np.asarray(scenario.p_tr, float)
    out = []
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


def _time(fn, args_cycle, calls: int) -> np.ndarray:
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


def _interleaved(fns: dict, args: dict, calls: int, blocks: int = 10) -> dict:
    """Run each implementation in ``blocks`` alternating blocks; per-call times [ns]."""
    per = max(1, calls // blocks)
    times: dict[str, list] = {k: [] for k in fns}
    for _ in range(blocks):
        for k, fn in fns.items():
            times[k].append(_time(fn, args[k], per))
    return {k: np.concatenate(v) for k, v in times.items()}


def bench_control(
    robot_name: str = "d2m2",
    laws=None,
    calls: int = 20000,
    baseline_calls: int = 2000,
    states: int = 64,
    seed: int = 0,
) -> dict:
    """Time the control step of every law with a fast implementation (or ``laws``).

    Returns a JSON-serialisable dict: machine, robot, and per law the rows of ``StepTiming`` for
    ``fast step()`` (the zero-allocation entry point the closed loop uses), ``fast compute()``
    (the ``ControlLaw`` interface), the baseline, the ratio baseline / fast step, and the largest
    relative torque difference between fast and baseline over the states.
    """
    import trocar
    from trocar.control.law import Reference
    from trocar.control.registry import make_law
    from trocar.fast.registry import fast_law_names, make_fast_law

    robot = trocar.load_robot(robot_name)
    names = list(fast_law_names() if laws is None else laws)
    cycle = _states(robot, states, seed)
    refs = [(q, qd, Reference(xd, xdd, xddd, p)) for q, qd, xd, xdd, xddd, p in cycle]
    results = []
    for name in names:
        fast = make_fast_law(name, robot)
        library = make_law(name, robot)
        if name.startswith("decoupling-"):
            base = StraightforwardDecoupling(robot, reading=name.split("-", 1)[1])
            base_label = "straightforward (frozen: Pinocchio calls + NumPy + inv)"

            def base_fn(q, qd, xd, xdd, xddd, p, _b=base):
                return _b.torque(q, qd, xd, xdd, xddd, p)

            base_args = cycle
        else:
            base_label = "library law (trocar.control, straightforward)"

            def base_fn(q, qd, ref, _l=library):
                return _l.compute(q, qd, ref).tau

            base_args = refs

        # correctness of the comparison: fast torque vs baseline and vs the library law
        diff_base = diff_lib = 0.0
        for (q, qd, xd, xdd, xddd, p), (_, _, ref) in zip(cycle, refs, strict=True):
            t_fast = fast.compute(q, qd, ref).tau_unsaturated
            b_args = (q, qd, xd, xdd, xddd, p) if base_args is cycle else (q, qd, ref)
            t_base = np.asarray(base_fn(*b_args))
            t_lib = library.compute(q, qd, ref).tau_unsaturated
            scale = max(np.linalg.norm(t_lib), 1e-300)
            diff_base = max(diff_base, float(np.linalg.norm(t_fast - t_base) / scale))
            diff_lib = max(diff_lib, float(np.linalg.norm(t_fast - t_lib) / scale))

        # fast step(): the state is written into the law's buffer outside the timed call
        step_states = [np.concatenate([*c, np.zeros(3)]) for c in cycle]  # fixed trocar
        state = fast.state
        step = fast.step

        tau = np.zeros(robot.nq)

        def fast_into(q, qd, xd, xdd, xddd, p, _f=fast.compute_into, _t=tau):
            return _f(q, qd, xd, xdd, xddd, p, _t)

        def fast_compute(q, qd, ref, _f=fast.compute):
            return _f(q, qd, ref)

        for fn, a in ((fast_into, cycle), (fast_compute, refs)):
            _time(fn, a, 200)  # warm up
        t_fast = _interleaved(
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

        def row(impl, ts, name=name):
            return StepTiming(
                name, impl, float(np.median(ts)) / 1e3, float(np.percentile(ts, 99)) / 1e3, len(ts)
            )._asdict()

        r_step = row("fast step() [zero allocation]", t_cycle)
        r_into = row("fast compute_into()", t_fast["into"])
        r_comp = row("fast compute() [ControlOutput]", t_fast["compute"])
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


def format_table(report: dict) -> str:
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


def _helix_run(law_name: str, fast: bool, plant_dt: float, integrator: str, duration):
    """One closed-loop run of the reference helix on the MuJoCo plant; (SimResult, law impl)."""
    import warnings

    import trocar
    from trocar.control.registry import make_law
    from trocar.experiment import build_trocar_motion
    from trocar.fast.registry import make_fast_law
    from trocar.scenario import reference_scenario
    from trocar.sim.loop import simulate
    from trocar.sim.mujoco_plant import MujocoPlant

    robot = trocar.load_robot("d2m2")
    scenario = reference_scenario(robot)
    path = scenario.path("helix")
    motion = build_trocar_motion("fixed", scenario.p_tr)
    law = (make_fast_law if fast else make_law)(law_name, robot, tau_limit=robot.tau_max)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the MJCF repair is reported in the plant's describe()
        plant = MujocoPlant(robot.description, dt=plant_dt, integrator=integrator)
    max_steps = None if duration is None else int(round(duration / 1e-3)) + 1
    return simulate(law, plant, path, motion, q_guess=scenario.q_nom, max_steps=max_steps)


def bench_closed_loop(
    law_name: str = "decoupling-compensated",
    plant_dts=(1e-4, 1e-3),
    integrator: str = "rk4",
    duration: float | None = None,
) -> dict:
    """Real-time factor of the reference helix (1 kHz control, ideal sensor, torque limits) on
    the MuJoCo plant, with the fast law and with the straightforward one, through
    ``trocar.sim.simulate``; for each plant step, the same run at a ten times finer step and the
    largest relative difference of the metrics (tracking error and D, max and RMS; peak torques).
    ``duration``: cap on the simulated time [s] (None: the whole helix and its hold)."""
    rows = []
    for dt in plant_dts:
        res_fast = _helix_run(law_name, True, dt, integrator, duration)
        res_slow = _helix_run(law_name, False, dt, integrator, duration)
        res_fine = _helix_run(law_name, True, dt / 10, integrator, duration)
        m, f = res_fast.metrics, res_fine.metrics
        keys = (
            "tracking_error_max_m",
            "tracking_error_rms_m",
            "trocar_distance_max_m",
            "trocar_distance_rms_m",
        )
        diffs = {k: abs(getattr(m, k) - getattr(f, k)) / abs(getattr(f, k)) for k in keys}
        peak = np.abs(np.subtract(m.peak_torque, f.peak_torque)) / np.abs(f.peak_torque)
        diffs["peak_torque"] = float(np.max(peak))
        rows.append(
            {
                "plant_dt_s": dt,
                "integrator": integrator,
                "simulated_s": res_fast.simulated_time_s,
                "real_time_factor_fast": res_fast.simulated_time_s / res_fast.wall_time_s,
                "real_time_factor_straightforward": res_slow.simulated_time_s
                / res_slow.wall_time_s,
                "real_time_factor_fine_step": res_fine.simulated_time_s / res_fine.wall_time_s,
                "metrics": m.as_dict(),
                "metrics_fine_step": f.as_dict(),
                "max_rel_metric_diff_vs_fine_step": max(diffs.values()),
                "rel_metric_diff_vs_fine_step": diffs,
                "diverged": res_fast.diverged is not None,
            }
        )
    return {
        "benchmark": "closed loop, reference helix, MuJoCo plant",
        "law": law_name,
        "rows": rows,
    }


def format_closed_loop(report: dict) -> str:
    lines = [
        f"closed loop: reference helix, MuJoCo plant, law {report['law']}, 1 kHz control",
        f"{'plant dt':>9} {'integr.':>7} {'sim s':>6} {'RTF fast':>9} {'RTF straightf.':>15} "
        f"{'RTF dt/10':>10} {'e_max mm':>9} {'D_max mm':>9} {'max metric diff vs dt/10':>25}",
    ]
    for r in report["rows"]:
        lines.append(
            f"{r['plant_dt_s']:>9.0e} {r['integrator']:>7} {r['simulated_s']:>6.2f} "
            f"{r['real_time_factor_fast']:>9.1f} {r['real_time_factor_straightforward']:>15.1f} "
            f"{r['real_time_factor_fine_step']:>10.1f} "
            f"{r['metrics']['tracking_error_max_m'] * 1e3:>9.4f} "
            f"{r['metrics']['trocar_distance_max_m'] * 1e3:>9.4f} "
            f"{r['max_rel_metric_diff_vs_fine_step'] * 100:>24.3f}%"
        )
    return "\n".join(lines)
