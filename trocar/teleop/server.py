"""The robot side of teleoperation: a real-time 1 kHz control loop fed by UDP commands.

Each tick (``run_session``): read every pending datagram (non-blocking) through the
``PacketValidator``; feed the accepted commands to the safety chain (``TeleopSafety``: scale,
clutch, workspace, smoother, watchdog); build the ``Reference`` (the trocar from the scenario);
``law.compute`` on the backend's measured state; send the torque to the backend; log; every
``feedback_every`` ticks send a feedback packet to the address of the last authenticated command.
At the end: ``SessionStats`` (loop timing, compute time, packets by drop reason, command → torque
latency, tracking error and D), and the session log in the standard format (``trocar.sim.log``)
with a sidecar ``<log>.teleop.npz`` of the teleoperation-only arrays.

The plant sits behind ``Backend`` (``reset / observe / step / close``, as upkie's backends): the
loop does not know whether it drives ``SimulatedBackend`` or a real robot.
"""

from __future__ import annotations

import gc
import ipaddress
import socket
import time
from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from trocar.control.law import Reference
from trocar.errors import ConfigurationError, SimulationDiverged
from trocar.teleop.protocol import (
    DEFAULT_TAG_SIZE,
    Codec,
    FaultCode,
    FeedbackPacket,
    PacketType,
    PacketValidator,
    RobotState,
)
from trocar.teleop.rate import RateKeeper, RateStats
from trocar.teleop.safety import SafetyConfig, TeleopSafety, Workspace

PLANTS = ("fast-chain", "pinocchio", "mujoco")
"""Simulated plants of ``serve``: the compiled RK4 twin of the Pinocchio plant (published
parameters; the default, cheap enough to leave the 1 ms tick to the loop), the Python Pinocchio RK4
plant, or MuJoCo (repaired parameters)."""
DEFAULT_PORT = 47000


# -- backend ------------------------------------------------------------------------------------


class Observation(NamedTuple):
    """The robot's state at one tick."""

    q_measured: np.ndarray
    """Joint positions as the controller sees them [m, rad] (nq,)."""
    qd_measured: np.ndarray
    """Joint velocities as the controller sees them [m/s, rad/s] (nq,)."""
    q: np.ndarray
    """True joint positions (a real robot: = measured) [m, rad] (nq,)."""
    qd: np.ndarray
    """True joint velocities [m/s, rad/s] (nq,)."""


class Backend(ABC):
    """What the loop needs from a robot, simulated or real. ``period_s``: the control period [s];
    ``kinematics``: a ``trocar.Robot`` with the robot's geometry (true tip and D for the log)."""

    period_s: float
    kinematics: object

    @abstractmethod
    def reset(self) -> Observation:
        """Bring the robot to its start state (simulation) or read it (real robot)."""

    @abstractmethod
    def observe(self) -> Observation:
        """The state now."""

    @abstractmethod
    def step(self, tau: np.ndarray, periods: int = 1) -> None:
        """Apply the joint torque ``tau`` [N, N·m] (simulation: integrate it over ``periods``
        control periods; real robot: send it and return). The loop passes ``periods > 1`` when it
        skipped late ticks, so that a simulated robot keeps pace with the clock, holding the torque
        as a real one would."""

    def close(self) -> None:
        """Release the robot (real robot: zero torque / brakes). Nothing to do in simulation."""
        return None

    def describe(self) -> dict:
        return {"backend": type(self).__name__}


class SimulatedBackend(Backend):
    """A ``trocar.sim`` plant with a sensor: ``step`` integrates one control period."""

    def __init__(self, plant, q0, *, period_s: float = 1e-3, sensor=None) -> None:
        from trocar.sim.plant import substep_count
        from trocar.sim.sensors import IdealSensor

        substep_count(period_s, plant.dt)  # the plant step must divide the period
        self.plant = plant
        self.kinematics = plant.kinematics
        self.period_s = float(period_s)
        self.sensor = IdealSensor() if sensor is None else sensor
        self.q0 = np.array(q0, dtype=float)
        self._q = np.zeros(plant.nq)
        self._qd = np.zeros(plant.nq)

    def reset(self) -> Observation:
        self.plant.reset(self.q0, np.zeros_like(self.q0))
        self.sensor.reset(self.period_s, self.q0, np.zeros_like(self.q0))
        return self.observe()

    def observe(self) -> Observation:
        self.plant.read_state(self._q, self._qd)
        m = self.sensor.measure(self._q, self._qd)
        return Observation(m.q, m.qd, self._q.copy(), self._qd.copy())

    def step(self, tau, periods: int = 1) -> None:
        self.plant.step(tau, self.period_s * int(periods))

    def describe(self) -> dict:
        d = {"backend": "simulated", "plant": self.plant.describe()}
        if hasattr(self.sensor, "describe"):
            d["sensor"] = self.sensor.describe()
        return d


# -- statistics -------------------------------------------------------------------------------


def _pct(a, q) -> float:
    a = np.asarray(a, float)
    a = a[np.isfinite(a)]
    return float(np.percentile(a, q)) if a.size else float("nan")


@dataclass
class SessionStats:
    """What a teleoperation session measured. Times [s], lengths [m], torques [N, N·m]."""

    ticks: int
    rate: RateStats
    compute_median_s: float
    """``law.compute`` wall time, median [s]."""
    compute_p99_s: float
    tick_busy_p99_s: float
    """Whole tick (receive, safety, law, plant, log, feedback), p99 [s]."""
    packets_received: int
    packets_accepted: int
    dropped: dict
    """Drop reason → count."""
    latency_median_s: float
    """Command read → torque computed from it, median [s]."""
    latency_p99_s: float
    latency_e2e_median_s: float
    """Master send → torque, median [s]; meaningful only when the master shares this machine's
    monotonic clock (loopback)."""
    latency_e2e_p99_s: float
    tracking_error_max_m: float
    tracking_error_rms_m: float
    """‖x − x_d‖ while running (true tip vs the smoothed reference) [m]."""
    trocar_distance_max_m: float
    trocar_distance_rms_m: float
    torque_step_max: list
    """Largest |τ[k] − τ[k−1]| per joint [N, N·m]."""
    saturated_ticks: int
    watchdog_trips: int
    engagements: int
    clamped_commands: int
    feedback_sent: int
    final_state: str
    torque_limited_ticks: int = 0
    """Ticks where the torque slew limit clipped the law's torque."""
    hold_events: list = field(default_factory=list)
    """Per watchdog trip: ``{"t_s", "since_last_command_s", "tip_motion_after_m"}``."""
    log_path: str | None = None

    def summary(self) -> str:
        ms, mm = 1e3, 1e3
        r = self.rate
        drops = {k: v for k, v in self.dropped.items() if v}
        lines = [
            f"robot: {self.ticks} ticks, final state {self.final_state}",
            f"  loop period: median {r.period_median_s * ms:.3f} ms, p99 {r.period_p99_s * ms:.3f} "
            f"ms, max {r.period_max_s * ms:.3f} ms; |error| p99 {r.period_error_p99_s * ms:.3f} ms",
            f"  deadline misses: {r.late_ticks} ({100 * r.late_fraction:.3f} %), skipped ticks "
            f"{r.skipped_ticks}",
            f"  compute per step: law median {self.compute_median_s * ms:.3f} ms, p99 "
            f"{self.compute_p99_s * ms:.3f} ms; whole tick p99 {self.tick_busy_p99_s * ms:.3f} ms",
            f"  packets: {self.packets_received} received, {self.packets_accepted} accepted, "
            f"dropped {drops or 0}",
            f"  command → torque latency: read→torque median {self.latency_median_s * ms:.3f} ms, "
            f"p99 {self.latency_p99_s * ms:.3f} ms; send→torque (same clock) median "
            f"{self.latency_e2e_median_s * ms:.3f} ms, p99 {self.latency_e2e_p99_s * ms:.3f} ms",
            f"  tracking error (running): max {self.tracking_error_max_m * mm:.3f} mm, RMS "
            f"{self.tracking_error_rms_m * mm:.3f} mm",
            f"  trocar distance D: max {self.trocar_distance_max_m * mm:.3f} mm, RMS "
            f"{self.trocar_distance_rms_m * mm:.3f} mm",
            "  max torque step per tick: "
            + ", ".join(f"{x:.2f}" for x in self.torque_step_max)
            + f"; saturated ticks {self.saturated_ticks}, slew-limited ticks "
            f"{self.torque_limited_ticks}",
            f"  safety: engagements {self.engagements}, watchdog trips {self.watchdog_trips}, "
            f"clamped commands {self.clamped_commands}; feedback sent {self.feedback_sent}",
        ]
        for ev in self.hold_events:
            lines.append(
                f"  hold at t={ev['t_s']:.3f} s, {ev['since_last_command_s'] * ms:.1f} ms (robot "
                f"clock; wall {ev['since_last_command_wall_s'] * ms:.1f} ms) after the last command, held {ev['hold_length_s']:.3f} s; tip motion during the hold: "
                f"{ev['tip_motion_after_m'] * mm:.3f} mm"
            )
        if self.log_path:
            lines.append(f"  log: {self.log_path}")
        return "\n".join(lines)

    def as_dict(self) -> dict:
        d = {k: v for k, v in self.__dict__.items() if k != "rate"}
        d["rate"] = self.rate._asdict()
        return d


# -- the loop ----------------------------------------------------------------------------------


def is_loopback(host: str) -> bool:
    if host in ("localhost",):
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def open_socket(host: str = "127.0.0.1", port: int = DEFAULT_PORT, *, allow_remote=False):
    """A non-blocking UDP socket bound to ``host:port``. A non-loopback ``host`` needs
    ``allow_remote=True`` (the robot then listens to the network: use a strong key)."""
    if not is_loopback(host) and not allow_remote:
        raise ConfigurationError(
            f"refusing to bind {host!r}: not a loopback address. Pass allow_remote=True "
            "(trocar serve --allow-remote) to listen on the network, with a strong key"
        )
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        sock.bind((host, int(port)))
    except OSError as exc:
        sock.close()
        raise ConfigurationError(f"cannot bind UDP {host}:{port}: {exc}") from exc
    sock.setblocking(False)
    return sock


def _trocar_force(kin, q, p_tr, k_wall) -> tuple[np.ndarray, float]:
    line = kin.instrument_line(q)
    u = line.direction_in_base
    p_l = line.origin_in_base + float((p_tr - line.origin_in_base) @ u) * u
    return k_wall * (p_l - p_tr), float(np.linalg.norm(p_l - p_tr))


def _warm_up(law, backend, p_tr) -> None:
    """One law evaluation and one plant step before the clock starts (the caller resets the
    backend afterwards): a compiled law or plant (numba) compiles on its first call, which in a
    fresh environment takes seconds and would blow the first deadline. A law that fails here fails
    again in the loop, which stops the session and keeps the log."""
    from trocar.control.law import Reference

    q = np.asarray(backend.observe()[0], dtype=float)
    tau = np.zeros_like(q)
    try:
        tip = backend.kinematics.tip_position(q)
        tau = np.asarray(law.compute(q, np.zeros_like(q), Reference.fixed(tip, p_tr)).tau, float)
    except Exception:  # noqa: BLE001 - reported by the loop itself
        pass
    if np.all(np.isfinite(tau)):
        backend.step(tau)


def run_session(
    backend: Backend,
    law,
    safety: TeleopSafety,
    validator: PacketValidator,
    sock,
    p_tr,
    *,
    duration_s: float,
    feedback_every: int = 2,
    k_wall: float = 500.0,
    rate_mode: str = "hybrid",
    spin_margin_s: float = 0.3e-3,
    log_path=None,
    metadata: dict | None = None,
    max_datagrams_per_tick: int = 64,
    hold_through_overruns: bool = False,
    torque_step_limit=None,
    ready=None,
) -> SessionStats:
    """Run the real-time loop for ``duration_s`` [s] at ``1 / backend.period_s``.

    ``p_tr``: the trocar point [m] (fixed). ``feedback_every``: send feedback every this many ticks.
    ``k_wall``: stiffness of the virtual abdominal wall for the feedback force [N/m].
    ``torque_step_limit``: largest change of each joint torque per tick [N, N·m] (nq,) or None;
    steps beyond it are clipped and counted (``torque_limited_ticks``). ``ready``:
    called once, just before the first tick (tests start their master from it).

    Overruns: when a tick starts so late that whole periods were skipped (``RateStats.skipped_ticks``),
    by default the simulated robot and the smoother advance one period per executed tick
    (lockstep: the simulated world pauses during the overrun, and the statistics say how often).
    ``hold_through_overruns=True`` instead integrates the held torque over the skipped periods, as
    a real robot would experience them; on an overloaded machine that destabilises the loop,
    which is the honest answer for a real robot, but not a useful simulation. The safety chain
    (watchdog, extrapolation, smoother) runs on the robot's clock (``log.t``), so that in lockstep
    the watchdog's 30 ms are 30 ms of the simulated world. Never raises on
    bad packets; a non-finite torque stops the session (state ``fault``), writes the log and raises
    ``SimulationDiverged``.
    """
    from trocar.sim.log import Log

    period = backend.period_s
    n = int(round(duration_s / period))
    if n < 1:
        raise ConfigurationError(f"duration_s must be at least one period, got {duration_s}")
    kin = backend.kinematics
    nq = kin.nq
    p_tr = np.asarray(p_tr, dtype=float)
    codec = validator.codec
    meta = {
        "kind": "teleoperation",
        "control_dt_s": period,
        "n_ticks_planned": n,
        "law": {"name": getattr(law, "name", type(law).__name__), **_params(law)},
        "backend": backend.describe(),
        "safety": _safety_record(safety.config),
        "p_tr": p_tr.tolist(),
        "rate_mode": rate_mode,
        "hold_through_overruns": hold_through_overruns,
        "time_note": "t is the robot (plant) time: k·control_dt, plus the periods of skipped late "
        "ticks when hold_through_overruns (the previous torque held over them)",
    }
    meta.update(metadata or {})
    log = Log.allocate(n, nq, meta)
    ext = {
        "tick_time_s": np.full(n, np.nan),
        "lateness_s": np.full(n, np.nan),
        "state": np.zeros(n, np.int8),
        "fault": np.zeros(n, np.int8),
        "command_sequence": np.zeros(n, np.uint64),
        "latency_s": np.full(n, np.nan),
        "latency_e2e_s": np.full(n, np.nan),
        "tick_busy_s": np.full(n, np.nan),
    }
    rk = RateKeeper(1.0 / period, mode=rate_mode, spin_margin_s=spin_margin_s, capacity=n + 1)
    backend.reset()
    _warm_up(law, backend, p_tr)
    law.reset()
    safety.reset()
    backend.reset()
    reply_to = None
    fb_seq = 0
    feedback_sent = 0
    received = 0
    last = None  # last accepted command
    tau_prev = None
    dtau_max = np.zeros(nq)
    failure = None
    done = 0
    hold_marks = []  # (tick index, since last command)
    skipped_before = 0
    sim_time = 0.0
    torque_limited_ticks = 0
    if torque_step_limit is not None:
        torque_step_limit = np.broadcast_to(np.asarray(torque_step_limit, float), (nq,)).copy()
        if not np.all(torque_step_limit > 0):
            raise ConfigurationError(f"torque_step_limit must be > 0, got {torque_step_limit}")
    mono = time.monotonic_ns
    # A collection of the cyclic garbage collector can take milliseconds: freeze what exists and
    # collect only after the session (the loop allocates little and nothing cyclic).
    gc_was_enabled = gc.isenabled()
    gc.collect()
    gc.freeze()
    gc.disable()
    if ready is not None:
        ready()
    rk.reset()
    t0 = rk.next_deadline_s
    try:
        for k in range(n):
            tick = rk.wait()
            if tick - t0 >= duration_s:  # late ticks were skipped: stop on the clock
                break
            busy0 = time.perf_counter()
            now_ns = mono()
            skipped = rk.skipped_ticks - skipped_before
            skipped_before = rk.skipped_ticks
            if not hold_through_overruns:
                skipped = 0  # lockstep: the simulated world pauses during an overrun
            elif skipped and tau_prev is not None:
                # late tick: the held torque acted over the missed periods too (ZOH, as on a robot)
                backend.step(tau_prev, skipped)
            sim_time += skipped * period
            # the safety chain (watchdog, extrapolation, smoother) runs on the robot's clock
            t_robot = sim_time
            # -- receive ------------------------------------------------------------------
            newest = None
            for _ in range(max_datagrams_per_tick):
                try:
                    data, addr = sock.recvfrom(2048)
                except (BlockingIOError, InterruptedError):
                    break
                except OSError:  # e.g. ICMP errors surfacing on the socket
                    break
                received += 1
                rx_ns = mono()
                acc = validator.accept(data, rx_ns)
                if acc is None:
                    continue
                safety.on_command(acc.packet, t_robot)
                newest = acc
                reply_to = addr
            if newest is not None:
                last = newest
            # -- safety → reference → law → torque ----------------------------------------
            trips = safety.watchdog_trips
            ref = safety.step(t_robot, periods=1 + skipped)
            if safety.watchdog_trips != trips:
                wall_gap = (now_ns - last.receive_time_ns) * 1e-9 if last else float("nan")
                hold_marks.append((k, t_robot - safety.last_command_time_s, wall_gap))
            obs = backend.observe()
            reference = Reference(ref.position, ref.velocity, ref.acceleration, p_tr)
            c0 = time.perf_counter()
            try:
                out = law.compute(obs.q_measured, obs.qd_measured, reference)
            except Exception as exc:  # noqa: BLE001 — stop safely, write the log, then raise
                failure = f"the law raised at tick {k}: {type(exc).__name__}: {exc}"
                safety.state, safety.fault = RobotState.FAULT, FaultCode.CONTROL
                break
            c1 = time.perf_counter()
            tau = out.tau
            tau_ns = mono()
            if newest is not None:
                ext["latency_s"][k] = (tau_ns - newest.receive_time_ns) * 1e-9
                ext["latency_e2e_s"][k] = (tau_ns - newest.packet.master_time_ns) * 1e-9
            if not np.all(np.isfinite(tau)):
                failure = (
                    f"the law returned a non-finite torque {np.asarray(tau).tolist()} at tick {k}"
                )
                safety.state, safety.fault = RobotState.FAULT, FaultCode.CONTROL
                break
            if torque_step_limit is not None and tau_prev is not None:
                # last line of defence: the torque slews at most torque_step_limit per tick
                dtau = tau - tau_prev
                limited = np.clip(dtau, -torque_step_limit, torque_step_limit)
                if np.any(limited != dtau):
                    torque_limited_ticks += 1
                    tau = tau_prev + limited
            backend.step(tau)
            sim_time_next = sim_time + period
            # -- log ------------------------------------------------------------------------
            line = kin.instrument_line(obs.q)
            log.t[k] = sim_time  # = k · period unless ticks were skipped (hold-through)
            log.q[k] = obs.q
            log.qd[k] = obs.qd
            log.q_measured[k] = obs.q_measured
            log.qd_measured[k] = obs.qd_measured
            log.tau[k] = tau
            log.tau_unsaturated[k] = out.tau_unsaturated
            log.n_saturated[k] = out.n_saturated
            log.holding[k] = ref.state is not RobotState.RUNNING
            log.x[k] = line.tip_in_base
            log.x_measured[k] = out.tip_in_base
            log.x_d[k] = ref.position
            log.xd_d[k] = ref.velocity
            log.xdd_d[k] = ref.acceleration
            log.p_tr[k] = p_tr
            u = line.direction_in_base
            w = p_tr - line.origin_in_base
            log.D[k] = float(np.linalg.norm(w - (w @ u) * u))
            log.D_measured[k] = out.trocar_distance
            log.e[k] = float(np.linalg.norm(line.tip_in_base - ref.position))
            log.compute_time_s[k] = c1 - c0
            ext["tick_time_s"][k] = tick - t0
            ext["lateness_s"][k] = rk.last_lateness_s
            ext["state"][k] = int(ref.state)
            ext["fault"][k] = int(ref.fault)
            ext["command_sequence"][k] = ref.command_sequence
            if tau_prev is not None:
                np.maximum(dtau_max, np.abs(tau - tau_prev), out=dtau_max)
            tau_prev = tau
            # -- feedback -------------------------------------------------------------------
            if reply_to is not None and k % feedback_every == 0:
                force, _ = _trocar_force(kin, obs.q_measured, p_tr, k_wall)
                fb_seq += 1
                pkt = FeedbackPacket(
                    fb_seq,
                    mono(),
                    last.packet.sequence if last else 0,
                    last.packet.master_time_ns if last else 0,
                    tuple(out.tip_in_base),
                    tuple(ref.position),
                    float(out.trocar_distance),
                    tuple(force),
                    ref.state,
                    ref.fault,
                )
                try:
                    sock.sendto(codec.encode(pkt), reply_to)
                    feedback_sent += 1
                except OSError:
                    pass
            ext["tick_busy_s"][k] = time.perf_counter() - busy0
            sim_time = sim_time_next
            done = k + 1
    finally:
        if gc_was_enabled:
            gc.enable()
        gc.unfreeze()
        backend.close()
    if failure is not None and reply_to is not None:
        _send_fault(codec, sock, reply_to, fb_seq + 1, safety)
    written = None
    used = log.truncated(done)
    used.metadata["ticks_done"] = done
    used.metadata["failure"] = failure
    if log_path is not None:
        written = used.save(log_path)
        side = written.with_name(written.name[: -len(".npz")] + ".teleop.npz")
        np.savez(side, **{k: v[:done] for k, v in ext.items()})
    stats = _session_stats(
        used, ext, done, rk, validator, received, safety, dtau_max, feedback_sent
    )
    stats.torque_limited_ticks = torque_limited_ticks
    stats.hold_events = _hold_events(used, hold_marks, ext["state"][:done])
    stats.log_path = None if written is None else str(written)
    if failure is not None:
        raise SimulationDiverged(failure, step=done, log_path=stats.log_path)
    return stats


def _send_fault(codec, sock, addr, seq, safety) -> None:
    x = tuple(float(v) for v in safety.smoother.x)
    pkt = FeedbackPacket(
        seq,
        time.monotonic_ns(),
        0,
        0,
        x,
        x,
        0.0,
        (0.0, 0.0, 0.0),
        RobotState.FAULT,
        FaultCode.CONTROL,
    )
    try:
        sock.sendto(codec.encode(pkt), addr)
    except OSError:
        pass


LAW_IMPLS = ("auto", "fast", "python")


def _build_law(config, robot, impl: str):
    """The law of ``config`` and the implementation used (``"fast"`` or ``"python"``)."""
    from trocar.experiment import build_law

    if impl not in LAW_IMPLS:
        raise ConfigurationError(f"law_impl must be one of {LAW_IMPLS}, got {impl!r}")
    if impl in ("auto", "fast"):
        try:
            import numba  # noqa: F401

            from trocar.fast import fast_law_names, make_fast_law
        except ImportError as exc:
            if impl == "fast":
                raise ConfigurationError(
                    f"law_impl='fast' needs numba ({exc}): pip install numba, or use 'python'"
                ) from exc
        else:
            if config.law in fast_law_names():
                options = dict(config.law_options)
                if config.tau_limit and "tau_limit" not in options:
                    options["tau_limit"] = robot.tau_max
                return make_fast_law(config.law, robot, **options), "fast"
            if impl == "fast":
                raise ConfigurationError(
                    f"no fast implementation of {config.law!r}; fast laws: "
                    f"{', '.join(fast_law_names())}"
                )
    return build_law(config, robot), "python"


def _params(law) -> dict:
    try:
        return dict(law.parameters())
    except Exception:  # noqa: BLE001 — metadata only
        return {}


def _safety_record(c: SafetyConfig) -> dict:
    return {
        "dt_s": c.dt,
        "scale": c.scale,
        "v_max_m_s": c.v_max,
        "a_max_m_s2": c.a_max,
        "j_max_m_s3": c.j_max,
        "watchdog_s": c.watchdog_s,
        "extrapolation_s": c.extrapolation_s,
        "workspace": None if c.workspace is None else c.workspace.describe(),
    }


def _hold_events(log, marks, state) -> list:
    """Per watchdog trip: when, how long after the last command (robot clock, and wall clock),
    and how far the true tip moved from the trip until the hold ended (re-enable) or the session
    did [m]."""
    events = []
    holding = int(RobotState.HOLDING)
    for k, since, wall_gap in marks:
        if k >= log.n:
            continue
        end = k
        while end < log.n and state[end] == holding:
            end += 1
        seg = log.x[k : max(end, k + 1)]
        motion = float(np.max(np.linalg.norm(seg - seg[0], axis=1)))
        events.append(
            {
                "t_s": float(log.t[k]),
                "since_last_command_s": since,
                "since_last_command_wall_s": wall_gap,
                "tip_motion_after_m": motion,
                "hold_length_s": float(log.t[end - 1] - log.t[k]) if end > k else 0.0,
            }
        )
    return events


def _session_stats(log, ext, done, rk, validator, received, safety, dtau_max, fb_sent):
    running = ext["state"][:done] == int(RobotState.RUNNING)
    e = log.e[running] if np.any(running) else np.array([np.nan])
    D = log.D if log.n else np.array([np.nan])
    lat = ext["latency_s"][:done]
    e2e = ext["latency_e2e_s"][:done]
    return SessionStats(
        ticks=done,
        rate=rk.stats(),
        compute_median_s=_pct(log.compute_time_s, 50),
        compute_p99_s=_pct(log.compute_time_s, 99),
        tick_busy_p99_s=_pct(ext["tick_busy_s"][:done], 99),
        packets_received=received,
        packets_accepted=validator.accepted,
        dropped=validator.drop_counts(),
        latency_median_s=_pct(lat, 50),
        latency_p99_s=_pct(lat, 99),
        latency_e2e_median_s=_pct(e2e, 50),
        latency_e2e_p99_s=_pct(e2e, 99),
        tracking_error_max_m=float(np.nanmax(e)) if np.any(np.isfinite(e)) else float("nan"),
        tracking_error_rms_m=float(np.sqrt(np.nanmean(e**2)))
        if np.any(np.isfinite(e))
        else float("nan"),
        trocar_distance_max_m=float(np.nanmax(D)) if np.any(np.isfinite(D)) else float("nan"),
        trocar_distance_rms_m=float(np.sqrt(np.nanmean(D**2)))
        if np.any(np.isfinite(D))
        else float("nan"),
        torque_step_max=[float(x) for x in dtau_max],
        saturated_ticks=int(np.count_nonzero(log.n_saturated)),
        watchdog_trips=safety.watchdog_trips,
        engagements=safety.engagements,
        clamped_commands=safety.clamped_commands,
        feedback_sent=fb_sent,
        final_state=safety.state.name.lower(),
    )


# -- the whole thing, from names ------------------------------------------------------------------


def serve(
    *,
    key: bytes,
    host: str = "127.0.0.1",
    port: int = DEFAULT_PORT,
    allow_remote: bool = False,
    duration_s: float = 60.0,
    robot: str = "d2m2",
    law: str = "decoupling-compensated",
    law_options: dict | None = None,
    law_impl: str = "auto",
    plant: str = "fast-chain",
    plant_dt: float = 1e-3,
    rate_hz: float = 1000.0,
    feedback_hz: float = 500.0,
    start_path: str | None = None,
    safety: SafetyConfig | None = None,
    workspace_radius: float | None = None,
    max_age_s: float = 0.1,
    tag_size: int = DEFAULT_TAG_SIZE,
    rate_mode: str = "hybrid",
    k_wall: float = 500.0,
    log_path=None,
    hold_through_overruns: bool = False,
    torque_step_fraction: float | None = 0.05,
    sock=None,
    ready=None,
    announce=print,
) -> SessionStats:
    """Build the robot side from names and run one session (``run_session``).

    ``robot``: built-in name or robot file (the plant and the controller's model). ``law`` /
    ``law_options``: a control law of ``trocar.control.registry``. ``law_impl``: ``"fast"`` (the
    compiled kernels of ``trocar.fast``, ~100× faster), ``"python"`` (``trocar.control``), or
    ``"auto"`` (fast when numba is installed and the law has a kernel). ``plant``: ``"pinocchio"``
    (RK4, published parameters), ``"fast-chain"`` (its compiled twin, the default) or ``"mujoco"``;
    ``plant_dt`` [s] must divide the period (1 ms by default: with RK4 the reference helix's
    metrics equal those at 0.1 ms to 1e-8, ``docs/results/bench_quiet.txt``, and the plant then
    leaves the 1 ms tick to the loop on a small machine). ``start_path``: start with the tip at the start of
    this scenario path (``"helix"``...; D = 0), else at the scenario's ``q_nom``. ``safety``: the
    chain's options (its ``dt`` is set to the period). ``workspace_radius``: clamp the target to
    a sphere of this radius [m] around the start tip (overrides ``safety.workspace``). ``max_age_s``: stale-packet threshold [s].
    ``hold_through_overruns``: see ``run_session``. ``torque_step_fraction``: the torque slew
    limit per tick as a fraction of the robot file's ``tau_max`` (None or 0: none). ``sock``: an already bound socket (tests),
    else one bound to ``host:port``.
    """
    from dataclasses import replace

    from trocar.experiment import RunConfig, build_plant
    from trocar.robot import load_robot
    from trocar.scenario import reference_scenario

    codec = Codec(key, tag_size)
    period = 1.0 / float(rate_hz)
    if feedback_hz <= 0 or feedback_hz > rate_hz:
        raise ConfigurationError(f"feedback_hz must be in (0, {rate_hz}], got {feedback_hz}")
    rob = load_robot(robot)
    scenario = reference_scenario(rob)
    if plant not in PLANTS:
        raise ConfigurationError(f"plant must be one of {PLANTS}, got {plant!r}")
    config = RunConfig(
        robot=robot,
        law=law,
        law_options=dict(law_options or {}),
        plant="pinocchio" if plant == "fast-chain" else plant,
        plant_dt=plant_dt,
        control_dt=period,
        fast=plant == "fast-chain",
    )
    controller, law_impl = _build_law(config, rob, law_impl)
    plant_obj = build_plant(config, rob)
    if start_path:
        q0 = scenario.start_configuration(rob, scenario.path(start_path))
    else:
        q0 = np.array(scenario.q_nom, dtype=float)
    backend = SimulatedBackend(plant_obj, q0, period_s=period)
    safety = replace(safety or SafetyConfig(), dt=period)
    start_tip = rob.tip_position(q0)
    if workspace_radius is not None:
        safety = replace(safety, workspace=Workspace.sphere(start_tip, workspace_radius))
    chain = TeleopSafety(safety, start_tip)
    validator = PacketValidator(codec, PacketType.COMMAND, max_age_ns=int(max_age_s * 1e9))
    own_sock = sock is None
    if own_sock:
        sock = open_socket(host, port, allow_remote=allow_remote)
    bound = sock.getsockname()
    if announce:
        announce(
            f"trocar serve: listening on {bound[0]}:{bound[1]} (UDP), {rate_hz:g} Hz, "
            f"{duration_s:g} s, law {controller.name} ({law_impl}), plant {plant} dt {plant_dt:g} s"
        )
    meta = {
        "scenario": scenario.describe(),
        "start_path": start_path,
        "law_impl": law_impl,
        "q0": q0.tolist(),
        "robot": rob.name,
        "teleop": {
            "port": bound[1],
            "feedback_hz": feedback_hz,
            "max_age_s": max_age_s,
            "torque_step_fraction": torque_step_fraction,
        },
    }
    try:
        return run_session(
            backend,
            controller,
            chain,
            validator,
            sock,
            scenario.p_tr,
            duration_s=duration_s,
            feedback_every=max(1, int(round(rate_hz / feedback_hz))),
            k_wall=k_wall,
            rate_mode=rate_mode,
            log_path=log_path,
            metadata=meta,
            hold_through_overruns=hold_through_overruns,
            torque_step_limit=(
                torque_step_fraction * np.asarray(rob.tau_max, float)
                if torque_step_fraction
                else None
            ),
            ready=ready,
        )
    finally:
        if own_sock:
            sock.close()


__all__ = [
    "Backend",
    "Observation",
    "SessionStats",
    "SimulatedBackend",
    "open_socket",
    "run_session",
    "serve",
]
