"""The closed-loop benchmark: real-time factor of the reference helix through the compiled loop
per plant and plant step, each checked against a ten times finer step (``trocar.bench``)."""

from __future__ import annotations

from collections.abc import Iterable
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np

from trocar.robot.protocol import Robot

if TYPE_CHECKING:
    from trocar.fast.base import FastLaw
    from trocar.paths import Path as TipPath
    from trocar.scenario import Scenario
    from trocar.sim.loop import SimResult
    from trocar.sim.metrics import Metrics
    from trocar.sim.plant import Plant
    from trocar.trocar_motion import TrocarMotion

__all__ = [
    "CLOSED_LOOP_CASES",
    "METRIC_KEYS",
    "TOLERANCE",
    "bench_closed_loop",
    "format_closed_loop",
]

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

        return FastChainPlant(robot, dt=dt, generated_dynamics=True)
    from trocar.sim.pinocchio_plant import PinocchioPlant

    return PinocchioPlant(robot, dt=dt, integrator=integrator)


def _metric_diffs(m: Metrics, f: Metrics) -> dict[str, float]:
    """Relative difference of each compared metric of ``m`` against the reference ``f``."""
    out = {k: abs(getattr(m, k) - getattr(f, k)) / abs(getattr(f, k)) for k in METRIC_KEYS}
    peak = np.abs(np.subtract(m.peak_torque, f.peak_torque)) / np.abs(f.peak_torque)
    out["peak_torque"] = float(np.max(peak))
    return out


Case = tuple[str, str, float]
"""(plant, integrator, plant step [s]) of one closed-loop case."""


class _Helix(NamedTuple):
    """What every closed-loop run of the benchmark shares."""

    robot: Robot
    scenario: Scenario
    path: TipPath
    motion: TrocarMotion


def bench_closed_loop(
    law_name: str = "decoupling-compensated",
    duration: float | None = None,
    repeats: int = 3,
    baseline_duration: float = 2.0,
    cases: Iterable[Case] = CLOSED_LOOP_CASES,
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
    from trocar.fast.registry import make_fast_law

    helix = _Helix(*_helix())
    fast_law = make_fast_law(law_name, helix.robot, tau_limit=helix.robot.tau_max)
    rows = [_case_row(helix, fast_law, case, duration, repeats) for case in cases]
    return {
        "benchmark": "closed loop, reference helix (D2M2), 1 kHz control, ideal sensor",
        "law": law_name,
        "loop": "trocar.fast.loop.simulate_fast",
        "tolerance": TOLERANCE,
        "rows": rows,
        "chosen": _chosen(rows),
        "baselines": _python_loop_baselines(helix, law_name, fast_law, baseline_duration),
    }


def _steps(seconds: float | None) -> int | None:
    """Control ticks of ``seconds`` of simulated time at 1 kHz (None: the whole path)."""
    return None if seconds is None else int(round(seconds / 1e-3)) + 1


def _fast_run(
    helix: _Helix, fast_law: FastLaw, case: Case, duration: float | None, n: int
) -> tuple[SimResult, Metrics, float, float]:
    """The last of ``n`` runs on a fresh plant, its metrics, the median RTF and CPU RTF."""
    from trocar.errors import TrocarError
    from trocar.fast.loop import simulate_fast

    kind, integ, dt = case
    plant = _plant(kind, helix.robot, dt, integ)
    rtf, cpu = [], []
    for _ in range(n):
        res = simulate_fast(fast_law, plant, helix.path, helix.motion, q_guess=helix.scenario.q_nom,
                            max_steps=_steps(duration))  # fmt: skip
        rtf.append(res.real_time_factor)
        cpu.append(res.simulated_time_s / res.log.metadata["loop_cpu_time_s"])
    if not rtf or res.metrics is None:
        raise TrocarError(
            f"closed-loop bench {kind} {integ} {dt:g} s: no metrics (repeats must be >= 1 and "
            "the run must reach the path)"
        )
    return res, res.metrics, float(np.median(rtf)), float(np.median(cpu))


def _case_row(
    helix: _Helix, fast_law: FastLaw, case: Case, duration: float | None, repeats: int
) -> dict[str, Any]:
    """One plant and plant step: its RTF and metrics, and those at a ten times finer step."""
    kind, integ, dt = case
    res, metrics, rtf, cpu = _fast_run(helix, fast_law, case, duration, repeats)
    _, fine_metrics, rtf_fine, _ = _fast_run(helix, fast_law, (kind, integ, dt / 10), duration, 1)
    diffs = _metric_diffs(metrics, fine_metrics)
    return {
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


def _chosen(rows: list[dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """Per plant, the cheapest plant step that keeps the metrics within 1 % of the finer one."""
    chosen = {}
    for kind in sorted({r["plant"] for r in rows}):
        ok = [r for r in rows if r["plant"] == kind and r["within_tolerance"]]
        if ok:
            best = max(ok, key=lambda r: r["real_time_factor_cpu"])
            chosen[kind] = {"integrator": best["integrator"], "plant_dt_s": best["plant_dt_s"]}
    return chosen


def _python_loop_baselines(
    helix: _Helix, law_name: str, fast_law: FastLaw, baseline_duration: float
) -> list[dict[str, Any]]:
    """The per-tick Python loop, for reference: with the fast law and the straightforward one."""
    from trocar.control.registry import make_law
    from trocar.sim.loop import simulate

    robot = helix.robot
    base_cases = [("mujoco", "rk4", 1e-3), ("mujoco", "rk4", 1e-4), ("pinocchio", "rk4", 1e-4)]
    baselines = []
    slow_law = make_law(law_name, robot, tau_limit=robot.tau_max)
    for kind, integ, dt in base_cases:
        for label, law in (("fast law", fast_law), ("straightforward law", slow_law)):
            plant = _plant(kind, robot, dt, integ)
            res = simulate(law, plant, helix.path, helix.motion, q_guess=helix.scenario.q_nom,
                           max_steps=_steps(baseline_duration))  # fmt: skip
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
    return baselines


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
