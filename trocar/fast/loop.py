"""The fast closed loop: ``simulate_fast`` runs the whole of ``trocar.sim.loop.simulate`` in ONE
compiled call — no Python between ticks.

Same arguments, same ``SimResult``, same log (``trocar.sim.log.Log``, so metrics, figures and
replay work unchanged), same tick order and divergence rules as ``trocar.sim.loop`` (read its
docstring): at tick k the true state is read and checked, sensed, written straight into the fast
law's input buffer (``law.q``, ``law.qd``, ``law.x_d``, …), the law's kernel runs on that buffer,
the row is logged, and the plant advances one control period under the held torque:

- ``MujocoPlant``: the torque goes into ``data.ctrl`` (or ``qfrc_applied``) and MuJoCo's C
  ``mj_step`` is called ``control_dt / dt`` times on the plant's ``mjModel``/``mjData``, from the
  compiled loop through the function's address in the very ``libmujoco`` the Python bindings
  loaded (the same engine, the same state);
- ``trocar.fast.plant.FastChainPlant``: the compiled RK4 on the kernels' dynamics.

What is the same as ``simulate`` and what differs:

- the sensor model of ``trocar.sim.sensors.Sensor`` (noise, quantization rounding half to even,
  finite-difference velocity, first tick ``qd0``, the first-order / Butterworth filter in direct
  form II transposed started in steady state) is reimplemented in the kernel; the noise is drawn
  before the loop for every tick from ``numpy.random.default_rng(sensor.seed)``, which is the
  same stream that ``Sensor`` draws tick by tick, so the measurements are the same numbers;
- the true tip and D come from the plant's kinematics through the kernels' forward kinematics
  instead of Pinocchio (the same to ~1e-16 m);
- ``compute_time_s`` is the wall time of the law's kernel, read with ``clock_gettime
  (CLOCK_MONOTONIC)`` inside the loop (what ``time.perf_counter_ns`` reads); the log's metadata
  also holds ``loop_cpu_time_s``, the CPU time of the loop's thread [s] (on a shared machine the
  wall time also counts the waits for a core);
- the law must be a fast law (``trocar.fast``), possibly wrapped as ``build_law`` wraps it:
  ``ZohCompensated``, then ``ObservedLaw`` (observer, disturbance compensation), then
  ``TrocarGuard`` (its safe hold too: ``holding``, the trip tick and reason as in ``simulate``); the
  plant one of the two above; anything else raises ``ConfigurationError`` (use
  ``trocar.sim.simulate``).

MuJoCo's ``data.site_xpos`` is not used for the true tip: after ``mj_step`` it describes the state
before the last sub-step. MuJoCo warnings (bad accelerations and its auto-reset) behave as under
``mj_step`` from Python; a fatal ``mju_error`` inside the compiled loop (not seen with these models)
would meet the bindings' error handler with compiled frames on the stack.

A law step that fails for another reason than a non-finite torque (A(q) not positive definite)
raises the fast law's own error after the partial log is written, as ``simulate`` does when a law
raises.
"""

from __future__ import annotations

import ctypes
import glob
import os
import time
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from trocar.control.law import ControlLaw
from trocar.errors import ConfigurationError
from trocar.fast.generated import describe, dynamics_terms_address
from trocar.sim.log import Log
from trocar.sim.loop import (
    LIMIT_MARGIN,
    RUNAWAY_FACTOR,
    Divergence,
    PathSource,
    SimResult,
    StateBounds,
    TrocarSource,
    _check_state,
    _finish,
    check_loop_arguments,
    divergence_bounds,
    finish_run,
    prepare_run,
    sample_reference,
)
from trocar.sim.plant import Plant, substep_count
from trocar.sim.sensors import IdealSensor, JointSensor, Sensor

if TYPE_CHECKING:
    from trocar.control.guard import TrocarGuard
    from trocar.control.observer import ObservedLaw
    from trocar.control.zoh import ZohCompensated
    from trocar.robot.protocol import Robot

__all__ = ["simulate_fast", "supports"]

_ADDRESSES: dict[str, int] = {}


def _mj_step_address() -> int:
    """Address of ``mj_step`` in the libmujoco that the ``mujoco`` bindings loaded."""
    if "mj_step" not in _ADDRESSES:
        import mujoco

        here = os.path.dirname(mujoco.__file__)
        libs = sorted(glob.glob(os.path.join(here, "libmujoco.so*")))
        libs += sorted(glob.glob(os.path.join(here, "libmujoco*.dylib")))
        if not libs:
            raise ConfigurationError(
                f"simulate_fast: no libmujoco shared library next to {mujoco.__file__}; run the "
                "MuJoCo plant through trocar.sim.simulate instead"
            )
        lib = ctypes.CDLL(libs[0])  # already loaded by the bindings: the same handle
        address = ctypes.cast(lib.mj_step, ctypes.c_void_p).value
        if not address:
            raise ConfigurationError(f"simulate_fast: no mj_step in {libs[0]}")
        _ADDRESSES["mj_step"] = address
    return _ADDRESSES["mj_step"]


def _clock_address() -> int:
    """Address of libc's ``clock_gettime`` (0 where there is none: compute times are NaN)."""
    if "clock" not in _ADDRESSES:
        try:
            fn = ctypes.CDLL(None).clock_gettime
            _ADDRESSES["clock"] = ctypes.cast(fn, ctypes.c_void_p).value or 0
        except (OSError, AttributeError):  # pragma: no cover - not Linux
            _ADDRESSES["clock"] = 0
    return _ADDRESSES["clock"]


def _split(
    law: ControlLaw,
) -> tuple[Any, ObservedLaw | None, ZohCompensated | None]:
    """(the fast law whose kernel runs, the ``ObservedLaw`` around it or None, the
    ``ZohCompensated`` around it or None, the ``TrocarGuard`` around everything or None): the
    compositions ``build_law`` makes."""
    return _layers(law)[:3]


def _layers(
    law: ControlLaw,
) -> tuple[Any, ObservedLaw | None, ZohCompensated | None, TrocarGuard | None]:
    # the innermost law is Any: a FastLaw once _law_step_at accepted it, whose buffer
    # simulate_fast reads
    from trocar.control.guard import TrocarGuard
    from trocar.control.observer import ObservedLaw
    from trocar.control.zoh import ZohCompensated

    observed = zoh = guard = None
    if isinstance(law, TrocarGuard):
        guard, law = law, law.law
    if isinstance(law, ObservedLaw):
        observed, law = law, law.law
    if isinstance(law, ZohCompensated):
        zoh, law = law, law.law
    return law, observed, zoh, guard


def _model_arrays(prefix: str, robot: Robot | None, nq: int, terms: bool = False) -> dict[str, Any]:
    """``{prefix}_P`` and ``{prefix}_ws``: a wrapper's robot model as the kernel reads it (the
    packed chain rows, a workspace for ``nq`` joints); the dummies of no wrapper when ``robot`` is
    None. ``terms``: also ``{prefix}_terms_fn`` and ``{prefix}_terms``, the address of the robot's
    generated dynamics (``trocar.fast.generated``; 0: the chain kernels) and its scratch array
    (``loop_kernels._forward_dynamics``)."""
    from trocar.fast import kernels
    from trocar.fast.chain import pack_robot

    out: dict[str, Any] = {}
    if terms:
        out[f"{prefix}_terms_fn"] = dynamics_terms_address(robot)
        out[f"{prefix}_terms"] = np.zeros((nq + 1, nq))
    if robot is None:
        return {**out, f"{prefix}_P": np.zeros((nq + 1, 32)), f"{prefix}_ws": kernels.workspace(1)}
    rows = np.ascontiguousarray(pack_robot(robot).rows)
    return {**out, f"{prefix}_P": rows, f"{prefix}_ws": kernels.workspace(nq)}


def _guard_arrays(guard: TrocarGuard | None, nq: int) -> dict[str, Any]:
    """The ``TrocarGuard`` wrapper as the kernel reads it (dummies without one)."""
    from trocar.fast import loop_kernels as LK

    opts = np.zeros(5)
    out = {
        "guard_opts": opts,
        **_model_arrays("guard", None, nq),
        "guard_qhold": np.zeros(nq),
        "guard_limit": np.zeros(nq),
        "guard_out": np.zeros(3),
    }
    if guard is None:
        return out
    limit = guard.tau_limit
    opts[LK.GO_ON] = 1.0
    opts[LK.GO_DLIM] = guard.d_limit
    opts[LK.GO_W] = guard.hold_bandwidth
    opts[LK.GO_ZETA] = guard.hold_damping_ratio
    opts[LK.GO_HASLIM] = 0.0 if limit is None else 1.0
    out.update(
        _model_arrays("guard", guard.robot, nq),
        guard_limit=np.zeros(nq) if limit is None else np.array(limit, dtype=float),
    )
    return out


def _guard_after(guard: TrocarGuard | None, out: np.ndarray, q_hold: np.ndarray) -> None:
    """Leave the ``TrocarGuard`` object as the straightforward loop would (trip step, reason)."""
    from trocar.fast import loop_kernels as LK

    if guard is None or out[LK.GR_TRIPPED] == 0.0:
        return
    guard.q_hold = q_hold.copy()
    guard.tripped_at_step = int(out[LK.GR_TICK])
    guard.trip_reason = (
        f"trocar distance D = {out[LK.GR_D] * 1e3:.3f} mm exceeded the guard limit "
        f"{guard.d_limit * 1e3:.3f} mm: safe hold engaged"
    )


def _law_step_at(law: ControlLaw) -> int:
    """The C entry point of the fast law's kernel on its buffer (its spec's kernel id)."""
    from trocar.fast.base import FastLaw

    law = _split(law)[0]
    if not isinstance(law, FastLaw):
        raise ConfigurationError(
            f"simulate_fast needs a fast law (trocar.fast.make_fast_law), got "
            f"{type(law).__name__}; run it through trocar.sim.simulate"
        )
    return law.step_at_address


def supports(law: ControlLaw, plant: Plant) -> bool:
    """Whether ``simulate_fast`` can run ``law`` on ``plant`` (else use ``trocar.sim.simulate``)."""
    from trocar.fast.base import FastLaw
    from trocar.fast.plant import FastChainPlant
    from trocar.sim.mujoco_plant import MujocoPlant

    inner = _split(law)[0]
    return isinstance(inner, FastLaw) and isinstance(plant, MujocoPlant | FastChainPlant)


def _zoh_arrays(zoh: ZohCompensated | None, nq: int) -> dict[str, Any]:
    """The ``ZohCompensated`` wrapper as the kernel reads it (dummies without one)."""
    from trocar.fast import loop_kernels as LK

    opts = np.zeros(3)
    out = {
        "zoh_opts": opts,
        **_model_arrays("zoh", None, nq, terms=True),
        "zoh_tau_prev": np.zeros(nq),
    }
    if zoh is None:
        return out
    opts[LK.ZO_ON] = 1.0
    opts[LK.ZO_HALF] = 0.5 * zoh.period
    opts[LK.ZO_FRICTION] = 1.0 if zoh.friction else 0.0
    out.update(_model_arrays("zoh", zoh.robot, nq, terms=True))
    return out


def _observer_arrays(
    observed: ObservedLaw | None, nq: int, law_P: np.ndarray, zoh: ZohCompensated | None = None
) -> dict[str, Any]:
    """The ``ObservedLaw`` wrapper (model observer, disturbance compensation) as the kernel reads
    it; the dummies of ``obs_kind = OBS_NONE`` without one."""
    from trocar.fast import loop_kernels as LK
    from trocar.fast.chain import pack_robot

    out = {
        "obs_kind": LK.OBS_NONE,
        **_model_arrays("obs", None, nq, terms=True),
        "obs_state": np.zeros((LK.OBS_ROWS, nq)),
        "obs_gain": np.zeros((nq, 3)),
        "obs_tau_prev": np.zeros(nq),
        "obs_limit": np.zeros(nq),
        "obs_opts": np.zeros(6),
    }
    if observed is None:
        return out
    ob = observed.observer
    if ob.robot.nq != nq:
        raise ConfigurationError(f"the observer is for {ob.robot.nq} joints, the plant has {nq}")
    limit = observed.tau_limit
    opts = np.zeros(6)
    opts[LK.OO_PERIOD] = ob.period
    opts[LK.OO_FRICTION] = 1.0 if ob.friction else 0.0
    opts[LK.OO_MIDPOINT] = 1.0 if ob.prediction == "midpoint" else 0.0
    opts[LK.OO_BLEND] = observed._blend
    opts[LK.OO_HASLIM] = 0.0 if limit is None else 1.0
    obs_P = np.ascontiguousarray(pack_robot(ob.robot).rows)
    # the previous tick's workspace (the law's, or the zero-order-hold prediction's) already
    # factored this model at the estimate the prediction starts from, and with the zero-order
    # hold the law's factored it where the midpoint acceleration is taken: reuse them when they
    # are the same model (they always are when RunConfig builds the law)
    same_model = np.array_equal(obs_P, law_P) and (
        zoh is None or np.array_equal(obs_P, pack_robot(zoh.robot).rows)
    )
    opts[LK.OO_REUSE] = 1.0 if same_model else 0.0
    out.update(
        _model_arrays("obs", ob.robot, nq, terms=True),
        obs_kind=LK.OBS_DOB if observed.compensate_disturbance else LK.OBS_OBSERVER,
        obs_P=obs_P,
        obs_gain=np.ascontiguousarray(ob.gain, dtype=float),
        obs_limit=np.zeros(nq) if limit is None else np.array(limit, dtype=float),
        obs_opts=opts,
    )
    return out


def _sensor_arrays(
    sensor: JointSensor, n: int, nq: int, control_dt: float, q0: np.ndarray, qd0: np.ndarray
) -> dict[str, Any]:
    """The sensor's model as the kernel reads it (after ``sensor.reset``, as ``simulate``)."""
    from trocar.fast import loop_kernels as LK

    sensor.reset(control_dt, q0, qd0)
    out = {
        "sensor_kind": LK.SENSOR_IDEAL,
        "sigma": np.zeros(nq),
        "quant_step": np.ones(nq),
        "quantized": np.zeros(nq, dtype=np.bool_),
        "noise": np.zeros((1, nq)),
        "noisy": False,
        "has_filter": False,
        "fb": np.zeros(3),
        "fa": np.zeros(2),
        "z1": np.zeros(nq),
        "z2": np.zeros(nq),
        "qd0": np.zeros(nq),
        "q_prev": np.zeros(nq),
        "period": float(control_dt),
    }
    if isinstance(sensor, IdealSensor):
        return out
    if type(sensor) is not Sensor:
        raise ConfigurationError(
            f"simulate_fast models IdealSensor and Sensor, got {type(sensor).__name__}; run it "
            "through trocar.sim.simulate"
        )
    if sensor.nq != nq:
        raise ConfigurationError(f"the sensor is for {sensor.nq} joints, the plant has {nq}")
    out["sensor_kind"] = LK.SENSOR_TRUE_VELOCITY if sensor.velocity == "true" else LK.SENSOR_FD
    out["sigma"] = np.array(sensor.sigma, dtype=float)
    out["quant_step"] = np.array(sensor._step, dtype=float)
    out["quantized"] = np.array(sensor._quantized, dtype=np.bool_)
    if sensor._noisy:
        out["noisy"] = True
        # the generator Sensor.reset made, drawn for every tick at once: the same stream
        out["noise"] = np.random.default_rng(sensor.seed).standard_normal((n, nq))
    out["qd0"] = np.array(sensor._qd0, dtype=float)
    if sensor._b is not None and sensor.velocity != "true":
        out["has_filter"] = True
        out["fb"] = np.array(sensor._b, dtype=float)
        out["fa"] = np.array(sensor._a, dtype=float)
        out["z1"] = np.array(sensor._z1, dtype=float)
        out["z2"] = np.array(sensor._z2, dtype=float)
    return out


def _plant_arrays(plant: Plant, law_nq: int, control_dt: float) -> dict[str, Any]:
    from trocar.fast import kernels
    from trocar.fast import loop_kernels as LK
    from trocar.fast.plant import FastChainPlant
    from trocar.sim.mujoco_plant import MujocoPlant

    nstep = substep_count(control_dt, plant.dt)
    i0 = np.zeros(law_nq, dtype=np.int64)
    common = {
        "nstep": nstep,
        "mj_step_fn": 0,
        "m_address": 0,
        "d_address": 0,
        "qpos": np.zeros(1),
        "qvel": np.zeros(1),
        "actuation": np.zeros(1),
        "qpos_adr": i0,
        "dof_adr": i0,
        "act_idx": i0,
        "plant_P": np.zeros((law_nq + 1, 32)),
        "plant_ws": kernels.workspace(1),
        "plant_q": np.zeros(1),
        "plant_qd": np.zeros(1),
        "plant_h": 0.0,
        "plant_vc": 0.0,
        "plant_terms_fn": 0,
        "plant_terms": np.zeros((law_nq + 1, law_nq)),
    }
    if isinstance(plant, MujocoPlant):
        m, d = plant.model, plant.data
        motors = plant._actuation
        common.update(
            plant_kind=LK.PLANT_MUJOCO,
            mj_step_fn=_mj_step_address(),
            m_address=int(m._address),
            d_address=int(d._address),
            qpos=d.qpos,
            qvel=d.qvel,
            actuation=d.ctrl if motors is not None else d.qfrc_applied,
            qpos_adr=np.asarray(plant._qpos_adr, dtype=np.int64),
            dof_adr=np.asarray(plant._dof_adr, dtype=np.int64),
            act_idx=np.asarray(motors if motors is not None else plant._dof_adr, dtype=np.int64),
        )
        return common
    if isinstance(plant, FastChainPlant):
        common.update(
            plant_kind=LK.PLANT_CHAIN,
            plant_P=plant.parameters,
            plant_ws=plant.workspace,
            plant_q=plant.q,
            plant_qd=plant.qd,
            plant_h=float(plant.dt),
            plant_vc=float(plant.coulomb_velocity),
        )
        common["plant_terms_fn"], common["plant_terms"] = plant.dynamics_terms()
        return common
    raise ConfigurationError(
        f"simulate_fast runs MujocoPlant and trocar.fast.plant.FastChainPlant, got "
        f"{type(plant).__name__}; run it through trocar.sim.simulate"
    )


def _divergence_reason(
    kind: int,
    j: int,
    q: np.ndarray,
    qd: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    qd_lim: np.ndarray,
    names: list[str],
    tau: np.ndarray,
) -> tuple[str, str]:
    """The kind and message of ``trocar.sim.loop`` for a divergence found by the kernel: the state
    checks are ``trocar.sim.loop._check_state`` itself, so both loops word them identically."""
    from trocar.fast import loop_kernels as LK

    if kind != LK.DIV_NONFINITE_TORQUE:
        problem = _check_state(q, qd, lo, hi, qd_lim, names)
        if problem is not None:
            return problem
    return (
        "non-finite-torque",
        f"the law returned a non-finite torque {np.asarray(tau).tolist()}",
    )


def simulate_fast(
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
    """``trocar.sim.simulate`` in one compiled call: the same arguments and result.

    ``law``: a fast law (``trocar.fast.make_fast_law``). ``plant``: ``MujocoPlant`` or
    ``trocar.fast.plant.FastChainPlant``. ``sensor``: ``IdealSensor`` (default) or ``Sensor``.
    ``control_dt`` [s]: the control period (the plant step must divide it). The other arguments
    as ``simulate``. ``SimResult.wall_time_s`` is the wall time of the compiled loop [s].
    """
    from trocar.fast import loop_kernels as LK

    control_dt = check_loop_arguments(law, plant, control_dt, runaway_factor, limit_margin)
    sensor = IdealSensor() if sensor is None else sensor
    nq = plant.nq
    law_step_at = _law_step_at(law)
    fast_law, observed, zoh, guard = _layers(law)
    plant_args = _plant_arrays(plant, nq, control_dt)
    wrappers = {
        **_observer_arrays(observed, nq, fast_law._P, zoh),
        **_zoh_arrays(zoh, nq),
        **_guard_arrays(guard, nq),
    }

    n, q0, qd0, meta = prepare_run(
        law, plant, path, trocar, sensor, control_dt, q0, qd0, q_guess, max_steps,
        runaway_factor, limit_margin,
    )  # fmt: skip
    meta["loop"] = "trocar.fast.loop.simulate_fast (one compiled call)"
    meta["forward_dynamics"] = _forward_dynamics_used(observed, zoh, wrappers, plant_args)
    if metadata:
        meta.update(metadata)
    log = Log.allocate(n, nq, meta)
    bounds = divergence_bounds(plant.kinematics, runaway_factor, limit_margin)
    bounds = bounds._replace(
        lo=_contiguous(bounds.lo), hi=_contiguous(bounds.hi), qd_lim=_contiguous(bounds.qd_lim)
    )
    ref = _reference_rows(log, sample_reference(path, trocar, log, control_dt))

    plant.reset(q0, qd0)
    sensor_args = _sensor_arrays(sensor, n, nq, control_dt, q0, qd0)
    law.reset()
    info = np.zeros(LK.INFO_SIZE, dtype=np.int64)
    args = dict(
        law_step_at=law_step_at,
        law_address=fast_law._address,
        nk=fast_law._nk,
        **plant_args,
        kin_P=_packed(plant.kinematics),
        **sensor_args,
        ref=ref,
        lo=bounds.lo,
        hi=bounds.hi,
        qd_lim=bounds.qd_lim,
        stop_on_divergence=bool(stop_on_divergence),
        clock_fn=_clock_address(),
        **_log_arrays(log),
        info=info,
        **wrappers,
    )
    done, wall = _run_kernel(n, args, log, control_dt, plant, log_path)
    _guard_after(guard, wrappers["guard_out"], wrappers["guard_qhold"])
    if hasattr(plant, "advance"):
        plant.advance(done * plant_args["nstep"])  # FastChainPlant counts its steps
    diverged = _kernel_divergence(info, log, bounds, fast_law.tau, control_dt)
    _raise_on_failure(info, done, fast_law, law.name, log, control_dt, plant, wall, log_path)
    return finish_run(log, done, control_dt, diverged, plant, law, wall, log_path)


def _forward_dynamics_used(
    observed: ObservedLaw | None,
    zoh: ZohCompensated | None,
    wrappers: dict[str, Any],
    plant_args: dict[str, Any],
) -> dict[str, str]:
    """What each forward dynamics of the loop runs on (``trocar.fast.generated.describe``), from
    the addresses the kernel is given."""
    from trocar.fast import loop_kernels as LK

    out = {}
    if observed is not None:
        out["observer"] = describe(wrappers["obs_terms_fn"])
    if zoh is not None:
        out["zero_order_hold"] = describe(wrappers["zoh_terms_fn"])
    if plant_args["plant_kind"] == LK.PLANT_CHAIN:
        out["plant"] = describe(plant_args["plant_terms_fn"])
    return out


def _contiguous(a: ArrayLike) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=float)


def _packed(robot: Robot) -> np.ndarray:
    """The robot's chain as the kernels read it (``trocar.fast.chain.pack_robot``)."""
    from trocar.fast.chain import pack_robot

    return np.ascontiguousarray(pack_robot(robot).rows)


def _reference_rows(log: Log, pd_all: Sequence[np.ndarray | None]) -> np.ndarray:
    """Per tick: x_d, ẋ_d, ẍ_d, p_tr and the trocar velocity (zeros where unknown), (n, 15)."""
    ref = np.zeros((log.n, 15))
    ref[:, 0:3], ref[:, 3:6], ref[:, 6:9] = log.x_d, log.xd_d, log.xdd_d
    ref[:, 9:12] = log.p_tr
    for k, v in enumerate(pd_all):
        if v is not None:
            ref[k, 12:15] = v
    return ref


def _log_arrays(log: Log) -> dict:
    """The log's arrays the kernel writes each tick, by the kernel's argument names."""
    return dict(
        log_q=log.q,
        log_qd=log.qd,
        log_qm=log.q_measured,
        log_qdm=log.qd_measured,
        log_tau=log.tau,
        log_tau_u=log.tau_unsaturated,
        log_nsat=log.n_saturated,
        log_x=log.x,
        log_xm=log.x_measured,
        log_D=log.D,
        log_Dm=log.D_measured,
        log_e=log.e,
        log_ct=log.compute_time_s,
        log_holding=log.holding,
    )


def _run_kernel(
    n: int, args: dict, log: Log, control_dt: float, plant: Plant, log_path: str | Path | None
):
    """The compiled loop over ``n`` ticks, timed: (ticks done, wall time [s]); the loop thread's
    CPU time goes into the log's metadata (``loop_cpu_time_s``)."""
    from trocar.fast import loop_kernels as LK

    kernel = LK.run_loop
    kernel(0, **args)  # 0 ticks: loads (or compiles) the kernel outside the timed call
    cpu0 = time.thread_time()
    wall0 = time.perf_counter()
    try:
        done = int(kernel(n, **args))
    except BaseException as exc:  # pragma: no cover - the kernel raises nothing itself
        wall = time.perf_counter() - wall0
        log.metadata["exception"] = f"{type(exc).__name__}: {exc}"
        _finish(log, 0, control_dt, None, plant, wall, log_path)
        raise
    wall = time.perf_counter() - wall0
    log.metadata["loop_cpu_time_s"] = time.thread_time() - cpu0  # without time-sharing waits
    return done, wall


def _kernel_divergence(
    info: np.ndarray, log: Log, bounds: StateBounds, tau: np.ndarray, control_dt: float
) -> Divergence | None:
    """The divergence the kernel found (None), worded as ``trocar.sim.loop`` words it."""
    from trocar.fast import loop_kernels as LK

    if info[LK.I_DIV_TICK] < 0:
        return None
    k = int(info[LK.I_DIV_TICK])
    kind, reason = _divergence_reason(
        int(info[LK.I_DIV_KIND]), int(info[LK.I_DIV_JOINT]), log.q[k], log.qd[k],
        bounds.lo, bounds.hi, bounds.qd_lim, bounds.names, tau,
    )  # fmt: skip
    return Divergence(k, k * control_dt, reason, kind)


def _raise_on_failure(
    info: np.ndarray,
    done: int,
    fast_law: Any,
    name: str,
    log: Log,
    control_dt: float,
    plant: Plant,
    wall: float,
    log_path: str | Path | None,
) -> None:
    """When the law's kernel or the plant failed at tick ``done``: write the partial log, then
    raise the fast law's own error (or a ``ConfigurationError``)."""
    from trocar.fast import loop_kernels as LK

    if info[LK.I_LAW_STATUS] != 0:
        status = int(info[LK.I_LAW_STATUS])
    elif info[LK.I_PLANT_STATUS] != 0:
        status = -1
    else:
        return
    message = (
        f"law {name}: kernel status {status} at tick {done}"
        if status > 0
        else f"plant: A(q) not positive definite during tick {done}"
    )
    log.metadata["exception"] = message
    _finish(log, done, control_dt, None, plant, wall, log_path)
    if status > 0:
        from trocar.control.law import Reference

        fl = fast_law
        ref_k = Reference(fl.x_d.copy(), fl.xd_d.copy(), fl.xdd_d.copy(), fl.p_tr.copy(),
                          fl.pd_tr.copy())  # fmt: skip
        fl._fail(-float(status), fl.q.copy(), fl.qd.copy(), ref_k)
    raise ConfigurationError(message)
