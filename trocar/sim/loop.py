"""The closed loop: a control law drives a plant along a path, the trocar point given in time.

Controller at ``control_dt`` (1 ms, 1 kHz) with zero-order hold. At tick k, ``t = k · control_dt``:

1. read the true state of the plant; check it (divergence, see below);
2. sense it (``sensor.measure``: quantized, noisy position; finite-difference velocity);
3. build the ``Reference`` from ``path.sample(t)`` and ``trocar.sample(t)`` (both sampled for
   every tick before the loop, straight into the log; ``path.sample_many`` when the path has it);
4. ``law.compute`` (its wall time is measured with ``time.perf_counter_ns`` and logged);
5. ``plant.step(tau, control_dt)``: the torque is held for the period, sub-stepped by the plant.

Every array of the log is allocated before the loop; each tick writes one row in place.

Divergence: a non-finite state or torque, a runaway joint (``|q̇_j| > runaway_factor ·
qd_max_j``, 3× by default) or a joint beyond its limits by more than ``limit_margin`` of its
range (5 % by default) stops the run. ``simulate`` then still writes the log (the complete
ticks before the event, plus a ``divergence`` record in the metadata with the offending state) and
RETURNS a ``SimResult`` whose ``diverged`` says what happened, when and where the log is; it does
not raise, so that sweeps can record divergent runs and go on. Callers that want an exception
(the CLI) call ``result.raise_if_diverged()``, which raises ``trocar.SimulationDiverged`` with a
message naming the reason, the tick, the time and the log file. An exception raised by the law or
the plant is not a divergence: the partial log is written, then the exception propagates.
"""

from __future__ import annotations

import datetime as _dt
import importlib.metadata
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple, Protocol

import numpy as np
from numpy.typing import ArrayLike

from trocar.control.law import ControlLaw, Reference
from trocar.errors import ConfigurationError, SimulationDiverged
from trocar.paths import PathSample
from trocar.robot.protocol import Robot
from trocar.sim.log import Log
from trocar.sim.metrics import Metrics, path_metrics
from trocar.sim.plant import Plant, substep_count
from trocar.sim.sensors import IdealSensor, JointSensor
from trocar.validate import number


class PathSource(Protocol):
    """What the loop asks of a tip path (``trocar.paths.Path`` and its kin): the desired tip
    motion at time ``t`` [s]. Its length is its ``total_duration`` (or ``duration``) [s]; a
    ``sample_many(t)`` for an array of times is used when present."""

    def sample(self, t: float) -> PathSample:
        """Position [m], velocity [m/s], acceleration [m/s²] at ``t`` [s], (3,) each."""
        ...


class TrocarSource(Protocol):
    """What the loop asks of a trocar motion (``trocar.trocar_motion.TrocarMotion``)."""

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray | None]:
        """Trocar position [m] and velocity [m/s] (None: unknown) at ``t`` [s], base frame."""
        ...


RUNAWAY_FACTOR = 3.0
"""A joint faster than this many times its qd_max has run away."""
LIMIT_MARGIN = 0.05
"""A joint beyond its limits by more than this fraction of its range has diverged."""


@dataclass(frozen=True)
class Divergence:
    """Why and when a run was stopped."""

    step: int
    """Control tick at which the divergence was detected."""
    time_s: float
    """Simulated time of that tick [s]."""
    reason: str
    """What went wrong, in words (joint, value, threshold)."""
    kind: str
    """``"non-finite-state"``, ``"non-finite-torque"``, ``"runaway"`` or ``"limit"``."""

    def as_dict(self) -> dict:
        return {"step": self.step, "time_s": self.time_s, "reason": self.reason, "kind": self.kind}


@dataclass(frozen=True)
class SimResult:
    """The outcome of ``simulate``."""

    log: Log
    """The log of the complete ticks (``log.n`` of them)."""
    metrics: Metrics | None
    """``path_metrics(log)``: over the path (after a settle phase, ``metrics_from_s`` in the
    metadata); None when no tick completed, or none reached the path."""
    diverged: Divergence | None
    """None for a run that went to the end; else what stopped it."""
    log_path: Path | None
    """Where the log was written (None when ``log_path`` was not given)."""
    q_final: np.ndarray
    """True joint position after the last step (or at the divergence) [m, rad]."""
    qd_final: np.ndarray
    """True joint velocity after the last step (or at the divergence) [m/s, rad/s]."""
    wall_time_s: float
    """Wall time of the loop [s]."""
    simulated_time_s: float
    """Simulated time covered by the completed ticks [s]."""

    @property
    def real_time_factor(self) -> float:
        """Simulated time / wall time (> 1: faster than real time)."""
        return self.simulated_time_s / self.wall_time_s if self.wall_time_s > 0 else float("inf")

    def raise_if_diverged(self) -> None:
        """Raise ``SimulationDiverged`` when the run diverged (the log is already written)."""
        if self.diverged is None:
            return
        d = self.diverged
        where = f"; log written to {self.log_path}" if self.log_path else ""
        raise SimulationDiverged(
            f"simulation diverged at tick {d.step} (t = {d.time_s:.4f} s): {d.reason}{where}",
            step=d.step,
            log_path=None if self.log_path is None else str(self.log_path),
        )


def package_versions() -> dict[str, str | None]:
    """Versions of trocar and of the numerical packages, for the log's metadata."""
    out: dict[str, str | None] = {}
    for dist, module in (("trocar", "trocar"), ("numpy", "numpy"), ("pin", "pinocchio")):
        try:
            out[module] = importlib.metadata.version(dist)
        except importlib.metadata.PackageNotFoundError:
            out[module] = getattr(__import__(module), "__version__", "unknown")
    try:
        import mujoco

        out["mujoco"] = mujoco.__version__
    except ImportError:  # pragma: no cover - mujoco is a dependency
        out["mujoco"] = None
    import scipy

    out["scipy"] = scipy.__version__
    return out


def _describe(obj: object) -> dict | str:
    if hasattr(obj, "describe"):
        try:
            return obj.describe()
        except Exception as exc:  # a describe() failing must not lose the run
            return f"{type(obj).__name__} (describe() failed: {exc})"
    return type(obj).__name__


def _robot_record(robot: Robot) -> dict[str, Any]:
    d = robot.description
    return {
        "name": d.name,
        "source": d.source,
        "modifications": list(d.modifications),
        "repaired": bool(getattr(robot, "is_repaired", False)),
    }


def _duration(path: PathSource) -> float:
    for name in ("total_duration", "duration"):
        if hasattr(path, name):
            return float(getattr(path, name))
    raise ConfigurationError("the path has no duration: give max_steps")


def _start_configuration(
    robot: Robot, path: PathSource, trocar: TrocarSource, q_guess: np.ndarray
) -> np.ndarray:
    from trocar.paths import solve_start_configuration

    p_tr, _ = trocar.sample(0.0)
    return np.asarray(
        solve_start_configuration(robot, path.sample(0.0).position, p_tr, q_guess), dtype=float
    )


def simulate(
    law: ControlLaw,
    plant: Plant,
    path: PathSource,
    trocar: TrocarSource,
    *,
    sensor: JointSensor | None = None,
    control_dt: float = 1e-3,
    q0: ArrayLike | None = None,
    qd0: ArrayLike | None = None,
    q_guess: ArrayLike | None = None,
    max_steps: int | None = None,
    log_path: str | Path | None = None,
    metadata: dict[str, Any] | None = None,
    stop_on_divergence: bool = True,
    runaway_factor: float = RUNAWAY_FACTOR,
    limit_margin: float = LIMIT_MARGIN,
) -> SimResult:
    """Run ``law`` on ``plant`` along ``path`` with the trocar point ``trocar.sample(t)``.

    ``law``: a ``ControlLaw``. ``plant``: a ``Plant``. ``path``: has ``sample(t)`` →
    ``PathSample`` and ``total_duration`` (or ``duration``) [s]. ``trocar``: has ``sample(t)`` →
    ``(position, velocity)``. ``sensor``: ``Sensor`` / ``IdealSensor`` (default ideal).
    ``control_dt`` [s]: the control period; the plant step must divide it (else
    ``ConfigurationError`` before anything runs). ``q0`` / ``qd0``: initial true state; when
    ``q0`` is None it is solved with ``trocar.paths.solve_start_configuration`` (tip on the path
    start, D = 0) from ``q_guess`` (default: middle of the joint ranges). The run has
    ``floor(duration / control_dt) + 1`` ticks (t = 0 … duration), capped at ``max_steps``.
    ``log_path``: where to write the NPZ log (also on divergence). ``metadata``: extra entries for
    the log's metadata (scenario, CLI options, ...). ``stop_on_divergence=False`` records the first
    runaway or limit violation but goes on (a non-finite state or torque always stops).
    See the module docstring for divergence handling.
    """
    control_dt = check_loop_arguments(law, plant, control_dt, runaway_factor, limit_margin)
    sensor = IdealSensor() if sensor is None else sensor
    n, q_start, qd_start, meta = prepare_run(
        law, plant, path, trocar, sensor, control_dt, q0, qd0, q_guess, max_steps,
        runaway_factor, limit_margin,
    )  # fmt: skip
    if metadata:
        meta.update(metadata)
    log = Log.allocate(n, plant.nq, meta)
    bounds = divergence_bounds(plant.kinematics, runaway_factor, limit_margin)
    # The whole reference, before the loop: the path and the trocar are known functions of time.
    pd_tr_all = sample_reference(path, trocar, log, control_dt)

    plant.reset(q_start, qd_start)
    sensor.reset(control_dt, q_start, qd_start)
    law.reset()
    done, diverged, wall = _run_ticks(
        law, plant, sensor, log, pd_tr_all, bounds, control_dt, stop_on_divergence, log_path
    )
    return finish_run(log, done, control_dt, diverged, plant, law, wall, log_path)


def check_loop_arguments(
    law: ControlLaw, plant: Plant, control_dt: float, runaway_factor: float, limit_margin: float
) -> float:
    """The control period ``control_dt`` [s] as a float, checked with what every closed loop
    checks before it starts: ``ConfigurationError`` when it is not > 0, when the plant step does
    not divide it, when a divergence threshold is out of range or when the law and the plant
    differ in joints."""
    control_dt = number(control_dt, "control_dt [s]", positive=True)
    substep_count(control_dt, plant.dt)  # refuse a plant step that does not divide the period
    number(runaway_factor, "runaway_factor", positive=True)
    number(limit_margin, "limit_margin", nonnegative=True)
    if law.nq != plant.nq:
        raise ConfigurationError(f"the law is for {law.nq} joints, the plant has {plant.nq}")
    return control_dt


class StateBounds(NamedTuple):
    """Where a true state has diverged (``_check_state``), per joint."""

    lo: np.ndarray
    """Lower joint limit widened by the margin [m, rad]."""
    hi: np.ndarray
    """Upper joint limit widened by the margin [m, rad]."""
    qd_lim: np.ndarray
    """Runaway speed ``runaway_factor · qd_max`` [m/s, rad/s]."""
    names: list[str]
    """Joint names, for the messages."""


def divergence_bounds(kin: Robot, runaway_factor: float, limit_margin: float) -> StateBounds:
    """The divergence thresholds of the plant's robot ``kin`` (module docstring)."""
    q_min, q_max = kin.q_min, kin.q_max
    margin = limit_margin * (q_max - q_min)
    return StateBounds(
        q_min - margin,
        q_max + margin,
        runaway_factor * kin.qd_max,
        [j.name for j in kin.description.joints],
    )


def sample_reference(
    path: PathSource, trocar: TrocarSource, log: Log, control_dt: float
) -> list[np.ndarray | None]:
    """Fill the log's times, reference tip motion and trocar point for every tick; returns the
    trocar velocity per tick (None where unknown)."""
    t_all = np.arange(log.n) * control_dt
    log.t[:] = t_all
    _sample_path(path, t_all, log)
    return _sample_trocar(trocar, t_all, log)


def _run_ticks(
    law: ControlLaw,
    plant: Plant,
    sensor: JointSensor,
    log: Log,
    pd_tr_all: list[np.ndarray | None],
    bounds: StateBounds,
    control_dt: float,
    stop_on_divergence: bool,
    log_path: str | Path | None,
) -> tuple[int, Divergence | None, float]:
    """The ticks of the run, each row written in place (module docstring); returns the number of
    complete ticks, the divergence (None) and the wall time of the loop [s]. When the law or the
    plant raises, the partial log is written (``log_path``), then the exception propagates."""
    kin = plant.kinematics
    lo, hi, qd_lim, names = bounds
    diverged: Divergence | None = None
    done = 0
    perf = time.perf_counter_ns
    norm = np.linalg.norm
    wall0 = time.perf_counter()
    try:
        for k in range(log.n):
            q = log.q[k]
            qd = log.qd[k]
            plant.read_state(q, qd)
            problem = _check_state(q, qd, lo, hi, qd_lim, names)
            if problem is not None:
                kind, reason = problem
                if diverged is None:
                    diverged = Divergence(k, k * control_dt, reason, kind)
                if stop_on_divergence or kind == "non-finite-state":
                    break
            meas = sensor.measure(q, qd)
            x_d = log.x_d[k]
            p_tr = log.p_tr[k]
            ref = Reference(x_d, log.xd_d[k], log.xdd_d[k], p_tr, pd_tr_all[k])
            t0 = perf()
            out = law.compute(meas.q, meas.qd, ref)
            t1 = perf()
            tau = out.tau
            if not np.isfinite(tau).all():
                diverged = Divergence(
                    k,
                    k * control_dt,
                    f"the law returned a non-finite torque {np.asarray(tau).tolist()}",
                    "non-finite-torque",
                )
                break
            line = kin.instrument_line(q)
            log.q_measured[k] = meas.q
            log.qd_measured[k] = meas.qd
            log.tau[k] = tau
            log.tau_unsaturated[k] = out.tau_unsaturated
            log.n_saturated[k] = out.n_saturated
            log.holding[k] = out.holding
            log.x[k] = line.tip_in_base
            log.x_measured[k] = out.tip_in_base
            log.D[k] = _line_distance(p_tr, line.origin_in_base, line.direction_in_base)
            log.D_measured[k] = out.trocar_distance
            log.e[k] = norm(line.tip_in_base - x_d)
            log.compute_time_s[k] = (t1 - t0) * 1e-9
            plant.step(tau, control_dt)
            done = k + 1
    except BaseException as exc:
        wall = time.perf_counter() - wall0
        log.metadata["exception"] = f"{type(exc).__name__}: {exc}"
        _finish(log, done, control_dt, None, plant, wall, log_path)
        raise
    return done, diverged, time.perf_counter() - wall0


def finish_run(
    log: Log,
    done: int,
    control_dt: float,
    diverged: Divergence | None,
    plant: Plant,
    law: ControlLaw,
    wall: float,
    log_path: str | Path | None,
) -> SimResult:
    """The result of a run that went to its end or diverged after ``done`` ticks: the final
    state, the divergence and guard records in the metadata, the log truncated and written."""
    q_f, qd_f = plant.state()
    if diverged is not None:
        log.metadata["divergence"] = {
            **diverged.as_dict(),
            "q": np.asarray(q_f).tolist(),
            "qd": np.asarray(qd_f).tolist(),
        }
    else:
        log.metadata["divergence"] = None
    log.metadata["guard"] = _guard_record(log, done, control_dt, law)
    out_log, written = _finish(log, done, control_dt, diverged, plant, wall, log_path)
    return SimResult(
        log=out_log,
        metrics=path_metrics(out_log),
        diverged=diverged,
        log_path=written,
        q_final=q_f,
        qd_final=qd_f,
        wall_time_s=wall,
        simulated_time_s=done * control_dt,
    )


def _guard_record(log: Log, done: int, control_dt: float, law: ControlLaw) -> dict | None:
    """When a guard switched the law to a safe hold: when, and why (None otherwise)."""
    held = np.flatnonzero(np.asarray(log.holding[:done], dtype=bool))
    if held.size == 0:
        return None
    k = int(held[0])
    return {
        "tripped_at_tick": k,
        "tripped_at_s": k * control_dt,
        "holding_ticks": int(held.size),
        "reason": getattr(law, "trip_reason", None) or "the law reported a safe hold",
    }


def prepare_run(
    law: ControlLaw,
    plant: Plant,
    path: PathSource,
    trocar: TrocarSource,
    sensor: object,
    control_dt: float,
    q0: ArrayLike | None,
    qd0: ArrayLike | None,
    q_guess: ArrayLike | None,
    max_steps: int | None,
    runaway_factor: float,
    limit_margin: float,
) -> tuple[int, np.ndarray, np.ndarray, dict[str, Any]]:
    """What every closed loop (this one and ``trocar.fast.loop``) settles before the first tick:
    the number of ticks, the initial state (solved when ``q0`` is None) and the log's metadata."""
    kin = plant.kinematics
    n = int(np.floor(_duration(path) / control_dt + 1e-9)) + 1
    if max_steps is not None:
        if max_steps < 1:
            raise ConfigurationError(f"max_steps must be >= 1, got {max_steps}")
        n = min(n, int(max_steps))
    if q0 is None:
        guess = 0.5 * (kin.q_min + kin.q_max) if q_guess is None else np.asarray(q_guess, float)
        q0 = _start_configuration(kin, path, trocar, guess)
    q_start = np.array(q0, dtype=float)
    qd_start = np.zeros(plant.nq) if qd0 is None else np.array(qd0, dtype=float)
    meta = {
        "start_time_utc": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
        "versions": package_versions(),
        "control_dt_s": control_dt,
        "n_ticks_planned": n,
        "robot": _robot_record(kin),
        "controller_robot": _robot_record(law.robot),
        "law": {"name": getattr(law, "name", type(law).__name__), **_safe_params(law)},
        "path": _describe(path),
        "trocar": _describe(trocar),
        "plant": _describe(plant),
        "sensor": _describe(sensor),
        "seed": getattr(sensor, "seed", None),
        "q0": q_start.tolist(),
        "qd0": qd_start.tolist(),
        "divergence_thresholds": {"runaway_factor": runaway_factor, "limit_margin": limit_margin},
    }
    return n, q_start, qd_start, meta


def _safe_params(law: ControlLaw) -> dict:
    try:
        params = law.parameters()
    except Exception as exc:
        return {"parameters_error": str(exc)}
    return dict(params) if isinstance(params, dict) else {"parameters": params}


def _sample_path(path: PathSource, t_all: np.ndarray, log: Log) -> None:
    if hasattr(path, "sample_many"):
        ps = path.sample_many(t_all)
        log.x_d[:], log.xd_d[:], log.xdd_d[:] = ps.position, ps.velocity, ps.acceleration
        return
    for k, t in enumerate(t_all):
        ps = path.sample(float(t))
        log.x_d[k], log.xd_d[k], log.xdd_d[k] = ps.position, ps.velocity, ps.acceleration


def _sample_trocar(trocar: TrocarSource, t_all: np.ndarray, log: Log) -> list[np.ndarray | None]:
    """Fill ``log.p_tr``; returns the trocar velocity per tick (None where unknown)."""
    if getattr(trocar, "is_fixed", False):
        p, v = trocar.sample(0.0)
        log.p_tr[:] = p
        v = None if v is None else np.asarray(v, dtype=float)
        return [v] * len(t_all)
    out: list[np.ndarray | None] = []
    for k, t in enumerate(t_all):
        p, v = trocar.sample(float(t))
        log.p_tr[k] = p
        out.append(None if v is None else np.asarray(v, dtype=float))
    return out


def _finish(
    log: Log,
    done: int,
    control_dt: float,
    diverged: Divergence | None,
    plant: Plant,
    wall: float,
    log_path: str | Path | None,
) -> tuple[Log, Path | None]:
    log.metadata["n_ticks"] = done
    log.metadata["wall_time_s"] = wall
    log.metadata["plant_time_s"] = plant.time
    out = log.truncated(done) if done < log.n else log
    written = None
    if log_path is not None:
        written = out.save(log_path)
    return out, written


def _line_distance(p: np.ndarray, origin: np.ndarray, direction: np.ndarray) -> float:
    """Distance [m] from point ``p`` to the line through ``origin`` along the unit ``direction``."""
    r = np.asarray(p, dtype=float) - origin
    return float(np.linalg.norm(r - (r @ direction) * direction))


def _check_state(
    q: np.ndarray,
    qd: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    qd_lim: np.ndarray,
    names: list[str],
) -> tuple[str, str] | None:
    if (abs(qd) <= qd_lim).all() and (q >= lo).all() and (q <= hi).all():
        return None  # fast path; NaN fails every comparison, so it lands below
    if not (np.isfinite(q).all() and np.isfinite(qd).all()):
        return "non-finite-state", f"non-finite state q={q.tolist()}, qd={qd.tolist()}"
    fast = np.abs(qd) > qd_lim
    if np.any(fast):
        j = int(np.argmax(np.abs(qd) / qd_lim))
        return (
            "runaway",
            f"runaway joint {names[j]}: |q̇| = {abs(qd[j]):.4g} > {qd_lim[j]:.4g} "
            "(runaway_factor × qd_max)",
        )
    out = (q < lo) | (q > hi)
    if np.any(out):
        j = int(np.flatnonzero(out)[0])
        return (
            "limit",
            f"joint {names[j]} beyond its limits: q = {q[j]:.4g} outside [{lo[j]:.4g}, {hi[j]:.4g}] "
            "(limits widened by the margin)",
        )
    return None
