"""The robot side of teleoperation: a real-time 1 kHz control loop fed by UDP commands.

Each tick (``run_session``, steps of ``_Loop``): read every pending datagram (non-blocking) through
the ``SessionGate`` (handshake, sessions, replay window, freshness), answer HELLOs; feed the
accepted commands to the safety chain (``TeleopSafety``: scale, clutch, workspace, smoother,
watchdog); build the ``Reference`` (the trocar from the scenario); ``law.compute`` on the
backend's measured state; check the torque (finite, within the limits: otherwise the safe hold of
``backend.hold_torque`` takes over, fault ``CONTROL``, and the session goes on); limit its slew;
send it to the backend; log; every ``feedback_every`` ticks send feedback to the address of the
active session's last accepted command. At the end: ``SessionStats`` and the session log in the
standard format (``trocar.sim.log``) with a sidecar ``<log>.teleop.npz``.

No packet can end the session. It ends at ``duration_s``, when ``stop`` is set (``serve`` sets it
on SIGINT and SIGTERM), or when the robot itself fails (the simulated plant diverges, the backend
raises): then the log and statistics are still written, and ``SimulationDiverged`` says why.
"""

from __future__ import annotations

import gc
import ipaddress
import signal
import socket
import threading
import time
from contextlib import contextmanager
from dataclasses import replace

import numpy as np

from trocar.control.law import Reference
from trocar.errors import ConfigurationError, SimulationDiverged
from trocar.run_config import RunConfig
from trocar.teleop.backend import Backend, Observation, SimulatedBackend, hold_torque
from trocar.teleop.protocol import DEFAULT_TAG_SIZE, Codec, FaultCode, FeedbackPacket, RobotState
from trocar.teleop.rate import RateKeeper
from trocar.teleop.safety import SafetyConfig, TeleopSafety, Workspace
from trocar.teleop.session import SessionGate
from trocar.teleop.stats import SessionStats, hold_events, session_stats

DEFAULT_PORT = 47000
MAX_CONTROL_FAULT_EVENTS = 20
TORQUE_LIMIT_TOLERANCE = 1e-9
"""Relative slack on ``tau_max`` before a law output counts as beyond the limits."""


# -- sockets ------------------------------------------------------------------------------------


def is_loopback(host: str) -> bool:
    """Whether ``host`` (a name or an address) resolves to a loopback address."""
    try:
        return ipaddress.ip_address(resolve_host(host)).is_loopback
    except ConfigurationError:
        return False


def resolve_host(host: str) -> str:
    """The IPv4 address of ``host``; ``ConfigurationError`` naming ``--host`` when it has none."""
    try:
        return socket.getaddrinfo(host, None, socket.AF_INET, socket.SOCK_DGRAM)[0][4][0]
    except (socket.gaierror, UnicodeError, IndexError) as exc:
        raise ConfigurationError(
            f"--host {host!r}: cannot resolve this name to an IPv4 address ({exc}); give an "
            "address such as 127.0.0.1"
        ) from None


def check_port(port, flag: str = "--port") -> int:
    if not isinstance(port, int) or isinstance(port, bool) or not 0 <= port <= 65535:
        raise ConfigurationError(
            f"{flag} {port!r}: a UDP port is an integer in [0, 65535] (0: any free port)"
        )
    return port


def open_socket(host: str = "127.0.0.1", port: int = DEFAULT_PORT, *, allow_remote=False):
    """A non-blocking UDP socket bound to ``host:port``. A non-loopback ``host`` needs
    ``allow_remote=True`` (``trocar serve --allow-remote``: the robot then listens to the network;
    use a strong key)."""
    check_port(port)
    address = resolve_host(host)
    if not ipaddress.ip_address(address).is_loopback and not allow_remote:
        raise ConfigurationError(
            f"--host {host!r} ({address}) is not a loopback address: add --allow-remote to "
            "listen on the network (with a strong key)"
        )
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        sock.bind((address, port))
    except OSError as exc:
        sock.close()
        raise ConfigurationError(
            f"--host {host} --port {port}: cannot bind UDP ({exc.strerror or exc}); choose "
            "another port, or stop what holds it"
        ) from None
    sock.setblocking(False)
    return sock


def drain(sock, limit: int = 1_000_000) -> int:
    """Read and discard every datagram queued on ``sock``; returns how many."""
    n = 0
    while n < limit:
        try:
            sock.recvfrom(2048)
        except (BlockingIOError, InterruptedError):
            break
        except OSError:
            break
        n += 1
    return n


# -- the loop ------------------------------------------------------------------------------------


def _trocar_force(kin, q, p_tr, k_wall) -> np.ndarray:
    line = kin.instrument_line(q)
    u = line.direction_in_base
    p_l = line.origin_in_base + float((p_tr - line.origin_in_base) @ u) * u
    return k_wall * (p_l - p_tr)


def _warm_up(law, backend, p_tr) -> None:
    """One law evaluation and one plant step before the clock starts (the caller resets the
    backend afterwards): a compiled law or plant (numba) compiles on its first call, which in a
    fresh environment takes seconds and would blow the first deadline."""
    q = np.asarray(backend.observe()[0], dtype=float)
    tau = np.zeros_like(q)
    try:
        tip = backend.kinematics.tip_position(q)
        tau = np.asarray(law.compute(q, np.zeros_like(q), Reference.fixed(tip, p_tr)).tau, float)
    except Exception:  # noqa: BLE001 - the loop's control-fault path handles a failing law
        pass
    if not np.all(np.isfinite(tau)):
        tau = np.zeros_like(q)
    backend.step(tau)
    hold_torque(backend.kinematics, q, np.zeros_like(q))


class _Stop(Exception):
    """The robot itself failed: end the session (log and statistics are still written)."""


class _Loop:
    """The per-tick steps of ``run_session``, with the state they share."""

    def __init__(self, backend, law, safety, gate, sock, p_tr, options: dict, log, ext):
        self.backend, self.law, self.safety, self.gate, self.sock = backend, law, safety, gate, sock
        self.kin = backend.kinematics
        self.p_tr = p_tr
        self.period = backend.period_s
        self.log, self.ext = log, ext
        self.feedback_every = options["feedback_every"]
        self.k_wall = options["k_wall"]
        self.max_datagrams = options["max_datagrams_per_tick"]
        self.tau_max = options["tau_max"]
        self.step_limit = options["torque_step_limit"]
        self.hold_through = options["hold_through_overruns"]
        nq = self.kin.nq
        self.received = 0
        self.last = None  # last accepted command of the active session
        self.fb_seq = 0
        self.feedback_sent = 0
        self.tau_prev: np.ndarray | None = None
        self.dtau_max = np.zeros(nq)
        self.torque_limited_ticks = 0
        self.hold_marks: list = []
        self.fault_events: list = []
        self.v1_reported = False
        self.in_control_hold = False
        self.workspace_excursion = 0.0
        self.mono = time.monotonic_ns

    # -- receive ---------------------------------------------------------------------------------
    def receive(self, t_robot: float):
        """Read what is pending; returns the newest accepted command of this tick (or None)."""
        newest = None
        gate, safety = self.gate, self.safety
        for _ in range(self.max_datagrams):
            try:
                data, addr = self.sock.recvfrom(2048)
            except (BlockingIOError, InterruptedError):
                break
            except OSError:  # e.g. ICMP errors surfacing on the socket
                break
            self.received += 1
            res = gate.receive(data, addr, self.mono())
            if res.reply is not None:
                try:
                    self.sock.sendto(res.reply, addr)
                except OSError:
                    pass
            if res.command is None:
                continue
            if res.new_session:
                safety.new_session()
                self.last = None
                self.fb_seq = 0
            safety.on_command(res.command.packet, t_robot)
            newest = res.command
        if newest is not None:
            self.last = newest
        return newest

    # -- safety, law, torque -------------------------------------------------------------------
    def reference(self, k: int, t_robot: float, skipped: int, now_ns: int):
        safety = self.safety
        trips = safety.watchdog_trips
        ref = safety.step(t_robot, periods=1 + skipped)
        if safety.watchdog_trips != trips:
            last = self.last
            wall_gap = (now_ns - last.receive_time_ns) * 1e-9 if last else float("nan")
            self.hold_marks.append((k, t_robot - safety.last_command_time_s, wall_gap))
        return ref

    def observe(self, k: int) -> Observation:
        try:
            obs = self.backend.observe()
        except Exception as exc:  # noqa: BLE001
            raise _Stop(
                f"the robot's observe() raised at tick {k}: {type(exc).__name__}: {exc}"
            ) from None
        if not (np.all(np.isfinite(obs.q_measured)) and np.all(np.isfinite(obs.qd_measured))):
            raise _Stop(
                f"the robot's measured state is not finite at tick {k} (q {obs.q_measured}, "
                f"qd {obs.qd_measured}): the simulated plant diverged or a sensor failed"
            )
        return obs

    def law_torque(self, obs: Observation, reference: Reference):
        """(output or None, why it failed or None). Never raises."""
        try:
            out = self.law.compute(obs.q_measured, obs.qd_measured, reference)
            tau = np.asarray(out.tau, dtype=float)
        except Exception as exc:  # noqa: BLE001 — a failing law is a control fault, not an exit
            return None, f"the law raised {type(exc).__name__}: {exc}"
        if tau.shape != obs.q_measured.shape or not np.all(np.isfinite(tau)):
            return None, f"the law returned a non-finite or misshapen torque {tau.tolist()}"
        tmax = self.tau_max
        if tmax is not None and np.any(np.abs(tau) > tmax * (1 + TORQUE_LIMIT_TOLERANCE)):
            j = int(np.argmax(np.abs(tau) / tmax))
            return None, f"the law's torque {tau[j]:.4g} on joint {j + 1} exceeds ±{tmax[j]:.4g}"
        return out, None

    def control(self, k: int, t_robot: float, obs: Observation, reference: Reference):
        """(the law's output, None) or (None, why) when the safe hold acts this tick: the law just
        failed, or failed earlier and the operator has not re-enabled yet."""
        safety = self.safety
        if safety.fault is FaultCode.CONTROL:
            safety.measured_tip_in_base = self.kin.tip_position(obs.q_measured)
            self.in_control_hold = True
            return None, "holding after a control fault"
        if self.in_control_hold:  # re-enabled after a control fault: the law starts afresh
            self.in_control_hold = False
            self.law.reset()
        out, why = self.law_torque(obs, reference)
        if why is None:
            return out, None
        safety.control_fault()
        safety.measured_tip_in_base = self.kin.tip_position(obs.q_measured)
        self.in_control_hold = True
        if len(self.fault_events) < MAX_CONTROL_FAULT_EVENTS:
            self.fault_events.append({"tick": k, "t_s": t_robot, "why": why})
        return None, why

    def limit(self, tau: np.ndarray) -> np.ndarray:
        """Clip to ±tau_max and to the slew limit: what reaches the backend."""
        if self.tau_max is not None:
            tau = np.clip(tau, -self.tau_max, self.tau_max)
        prev = self.tau_prev
        if self.step_limit is not None and prev is not None:
            dtau = tau - prev
            limited = np.clip(dtau, -self.step_limit, self.step_limit)
            if np.any(limited != dtau):
                self.torque_limited_ticks += 1
                tau = prev + limited
        if not np.all(np.isfinite(tau)):  # cannot happen: both inputs are finite; belt and braces
            tau = np.zeros_like(tau) if prev is None else prev.copy()
        return tau

    def apply(self, k: int, tau: np.ndarray) -> None:
        try:
            self.backend.step(tau)
        except Exception as exc:  # noqa: BLE001
            raise _Stop(
                f"the robot's step() raised at tick {k}: {type(exc).__name__}: {exc}"
            ) from None

    # -- log and feedback ------------------------------------------------------------------------
    def record(self, k, t_robot, obs, ref, out, tau, compute_s, tick_s, lateness_s) -> None:
        log, ext, p_tr = self.log, self.ext, self.p_tr
        line = self.kin.instrument_line(obs.q)
        log.t[k] = t_robot
        log.q[k] = obs.q
        log.qd[k] = obs.qd
        log.q_measured[k] = obs.q_measured
        log.qd_measured[k] = obs.qd_measured
        log.tau[k] = tau
        log.tau_unsaturated[k] = tau if out is None else out.tau_unsaturated
        log.n_saturated[k] = 0 if out is None else out.n_saturated
        log.holding[k] = ref.state is not RobotState.RUNNING
        log.x[k] = line.tip_in_base
        log.x_measured[k] = line.tip_in_base if out is None else out.tip_in_base
        log.x_d[k] = ref.position
        log.xd_d[k] = ref.velocity
        log.xdd_d[k] = ref.acceleration
        log.p_tr[k] = p_tr
        u = line.direction_in_base
        w = p_tr - line.origin_in_base
        log.D[k] = float(np.linalg.norm(w - (w @ u) * u))
        log.D_measured[k] = log.D[k] if out is None else out.trocar_distance
        log.e[k] = float(np.linalg.norm(line.tip_in_base - ref.position))
        log.compute_time_s[k] = compute_s
        ext["tick_time_s"][k] = tick_s
        ext["lateness_s"][k] = lateness_s
        ext["state"][k] = int(self.safety.state)
        ext["fault"][k] = int(self.safety.fault)
        ext["command_sequence"][k] = ref.command_sequence
        ws = self.safety.config.workspace
        if ws is not None:
            self.workspace_excursion = max(
                self.workspace_excursion, ws.distance_outside(line.tip_in_base)
            )
        if self.tau_prev is not None:
            np.maximum(self.dtau_max, np.abs(tau - self.tau_prev), out=self.dtau_max)
        self.tau_prev = tau

    def feedback(self, k: int, obs, ref, out) -> None:
        active = self.gate.active
        if active is None or active.address is None or k % self.feedback_every:
            return
        tip = self.log.x[k] if out is None else out.tip_in_base
        dist = self.log.D[k] if out is None else out.trocar_distance
        force = _trocar_force(self.kin, obs.q_measured, self.p_tr, self.k_wall)
        self.fb_seq += 1
        last = self.last
        pkt = FeedbackPacket(
            self.fb_seq,
            self.mono(),
            last.packet.sequence if last else 0,
            last.packet.master_time_ns if last else 0,
            tuple(float(v) for v in tip),
            tuple(float(v) for v in ref.position),
            float(dist),
            tuple(float(v) for v in force),
            self.safety.state,
            self.safety.fault,
            active.session,
        )
        try:
            self.sock.sendto(self.gate.codec.encode(pkt), active.address)
            self.feedback_sent += 1
        except Exception:  # noqa: BLE001 — OSError, or a value beyond the wire's bounds: skip it
            pass

    def report_v1(self, announce) -> None:
        if not self.v1_reported and self.gate.v1_address is not None and announce:
            self.v1_reported = True
            announce(
                f"trocar serve: dropped a protocol-version-1 datagram from {_addr(self.gate.v1_address)}: "
                "this robot speaks version 2 (HELLO/WELCOME handshake); update the master"
            )


def _addr(address) -> str:
    try:
        return f"{address[0]}:{address[1]}"
    except (TypeError, IndexError):
        return str(address)


def _allocate(n: int, nq: int, meta: dict):
    from trocar.sim.log import Log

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
    return log, ext


def _metadata(backend, law, safety, p_tr, rate_mode, hold_through_overruns, n, extra) -> dict:
    meta = {
        "kind": "teleoperation",
        "control_dt_s": backend.period_s,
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
    meta.update(extra or {})
    return meta


def run_session(
    backend: Backend,
    law,
    safety: TeleopSafety,
    gate: SessionGate,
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
    tau_max=None,
    ready=None,
    stop: threading.Event | None = None,
    announce=None,
) -> SessionStats:
    """Run the real-time loop for ``duration_s`` [s] at ``1 / backend.period_s``.

    ``p_tr``: the trocar point [m] (fixed). ``feedback_every``: send feedback every this many ticks.
    ``k_wall``: stiffness of the virtual abdominal wall for the feedback force [N/m].
    ``tau_max``: joint torque limits [N, N·m] (nq,) or None: a law output beyond them is a
    control fault (safe hold), and what reaches the backend is clipped to them.
    ``torque_step_limit``: largest change of each joint torque per tick [N, N·m] (nq,) or None;
    steps beyond it are clipped and counted (``torque_limited_ticks``). ``ready``: called once,
    after the warm-up and the discarding of whatever was queued, just before the first tick.
    ``stop``: an event that ends the session cleanly at the next tick.

    Overruns: when a tick starts so late that whole periods were skipped, by default the
    simulated robot and the smoother advance one period per executed tick (lockstep: the
    simulated world pauses during the overrun, and the statistics say how often).
    ``hold_through_overruns=True`` integrates the held torque over the skipped periods instead, as
    a real robot would live them. The safety chain (watchdog, extrapolation, smoother) runs on the
    robot's clock (``log.t``). Never raises on packets or on a failing law; raises
    ``SimulationDiverged`` (after writing the log) only when the robot itself fails.
    """
    period = backend.period_s
    n = int(round(duration_s / period))
    if not np.isfinite(duration_s) or n < 1:
        raise ConfigurationError(f"duration_s must be at least one period, got {duration_s}")
    kin = backend.kinematics
    nq = kin.nq
    p_tr = np.asarray(p_tr, dtype=float)
    options = {
        "feedback_every": max(1, int(feedback_every)),
        "k_wall": float(k_wall),
        "max_datagrams_per_tick": int(max_datagrams_per_tick),
        "hold_through_overruns": bool(hold_through_overruns),
        "tau_max": _per_joint(tau_max, nq, "tau_max"),
        "torque_step_limit": _per_joint(torque_step_limit, nq, "torque_step_limit"),
    }
    meta = _metadata(backend, law, safety, p_tr, rate_mode, hold_through_overruns, n, metadata)
    log, ext = _allocate(n, nq, meta)
    rk = RateKeeper(1.0 / period, mode=rate_mode, spin_margin_s=spin_margin_s, capacity=n + 1)
    backend.reset()
    _warm_up(law, backend, p_tr)
    law.reset()
    safety.reset()
    backend.reset()
    loop = _Loop(backend, law, safety, gate, sock, p_tr, options, log, ext)
    failure = None
    stopped_by = "duration"
    done = 0
    sim_time = 0.0
    skipped_before = 0
    with _gc_paused():
        gate.discard(drain(sock))  # what was queued while warming up is too old to act on
        if ready is not None:
            ready()
        rk.reset()
        t0 = rk.next_deadline_s
        try:
            for k in range(n):
                tick = rk.wait()
                if tick - t0 >= duration_s:  # late ticks were skipped: stop on the clock
                    break
                if stop is not None and stop.is_set():
                    stopped_by = getattr(stop, "reason", "stop")
                    break
                busy0 = time.perf_counter()
                now_ns = loop.mono()
                skipped = rk.skipped_ticks - skipped_before
                skipped_before = rk.skipped_ticks
                if not loop.hold_through:
                    skipped = 0  # lockstep: the simulated world pauses during an overrun
                elif skipped and loop.tau_prev is not None:
                    backend.step(loop.tau_prev, skipped)  # the held torque over missed periods
                sim_time += skipped * period
                t_robot = sim_time
                newest = loop.receive(t_robot)
                loop.report_v1(announce)
                ref = loop.reference(k, t_robot, skipped, now_ns)
                obs = loop.observe(k)
                reference = Reference(ref.position, ref.velocity, ref.acceleration, p_tr)
                c0 = time.perf_counter()
                out, why = loop.control(k, t_robot, obs, reference)
                c1 = time.perf_counter()
                if out is None:  # safe hold: gravity compensation and joint damping
                    tau = hold_torque(kin, obs.q_measured, obs.qd_measured, options["tau_max"])
                else:
                    tau = np.asarray(out.tau, dtype=float)
                tau = loop.limit(tau)
                tau_ns = loop.mono()
                if newest is not None:
                    ext["latency_s"][k] = (tau_ns - newest.receive_time_ns) * 1e-9
                    ext["latency_e2e_s"][k] = (tau_ns - newest.packet.master_time_ns) * 1e-9
                loop.apply(k, tau)
                loop.record(k, t_robot, obs, ref, out, tau, c1 - c0, tick - t0, rk.last_lateness_s)
                loop.feedback(k, obs, ref, out)
                ext["tick_busy_s"][k] = time.perf_counter() - busy0
                sim_time += period
                done = k + 1
        except _Stop as exc:
            failure = str(exc)
            stopped_by = "failure"
            safety.state, safety.fault = RobotState.FAULT, FaultCode.CONTROL
        except KeyboardInterrupt:  # without stop_on_signals (API use): a clean stop all the same
            stopped_by = "KeyboardInterrupt"
        except Exception as exc:  # noqa: BLE001 — a bug of ours: stop, keep the log, say so
            failure = f"internal error at tick {done}: {type(exc).__name__}: {exc} (a bug)"
            stopped_by = "failure"
            safety.state, safety.fault = RobotState.FAULT, FaultCode.CONTROL
        finally:
            backend.close()
    if failure is not None and gate.active is not None and gate.active.address is not None:
        _send_fault(gate, sock, safety)
    return _finish(loop, rk, done, failure, stopped_by, log_path)


def _finish(loop: _Loop, rk, done, failure, stopped_by, log_path) -> SessionStats:
    """Write the log and the sidecar, build the statistics; raise if the robot failed."""
    used = loop.log.truncated(done)
    used.metadata["ticks_done"] = done
    used.metadata["failure"] = failure
    used.metadata["stopped_by"] = stopped_by
    written = None
    if log_path is not None:
        written = used.save(log_path)
        side = written.with_name(written.name[: -len(".npz")] + ".teleop.npz")
        np.savez(side, **{k: v[:done] for k, v in loop.ext.items()})
    stats = session_stats(
        used,
        loop.ext,
        done,
        rk,
        loop.gate,
        loop.received,
        loop.safety,
        loop.dtau_max,
        loop.feedback_sent,
    )
    stats.torque_limited_ticks = loop.torque_limited_ticks
    stats.hold_events = hold_events(used, loop.hold_marks, loop.ext["state"][:done])
    stats.control_fault_events = loop.fault_events
    ws = loop.safety.config.workspace
    stats.workspace = None if ws is None else ws.describe()
    stats.workspace_excursion_max_m = loop.workspace_excursion
    stats.stopped_by = stopped_by
    stats.failure = failure
    stats.log_path = None if written is None else str(written)
    if failure is not None:
        exc = SimulationDiverged(failure, step=done, log_path=stats.log_path)
        exc.stats = stats  # type: ignore[attr-defined]  (the CLI still writes them)
        raise exc
    return stats


@contextmanager
def _gc_paused():
    """A collection of the cyclic garbage collector can take milliseconds: freeze what exists and
    collect only after the session (the loop allocates little and nothing cyclic)."""
    was_enabled = gc.isenabled()
    gc.collect()
    gc.freeze()
    gc.disable()
    try:
        yield
    finally:
        if was_enabled:
            gc.enable()
        gc.unfreeze()


def _per_joint(value, nq: int, name: str) -> np.ndarray | None:
    if value is None:
        return None
    a = np.broadcast_to(np.asarray(value, float), (nq,)).copy()
    if not np.all(np.isfinite(a)) or not np.all(a > 0):
        raise ConfigurationError(f"{name} must be > 0 per joint, got {a}")
    return a


def _send_fault(gate: SessionGate, sock, safety) -> None:
    x = tuple(float(np.clip(v, -10.0, 10.0)) for v in safety.smoother.x)
    active = gate.active
    pkt = FeedbackPacket(
        2**63,
        time.monotonic_ns(),
        0,
        0,
        x,
        x,
        0.0,
        (0.0, 0.0, 0.0),
        RobotState.FAULT,
        FaultCode.CONTROL,
        active.session,
    )
    try:
        sock.sendto(gate.codec.encode(pkt), active.address)
    except Exception:  # noqa: BLE001 — best effort on the way out
        pass


LAW_IMPLS = ("auto", "fast", "python")


def _build_law(config, robot, impl: str):
    """The law of ``config`` and the implementation used (``"fast"`` or ``"python"``). The plant
    is chosen elsewhere: ``config.fast`` is ignored here."""
    from trocar.experiment import build_law

    if impl not in LAW_IMPLS:
        raise ConfigurationError(f"--law-impl must be one of {LAW_IMPLS}, got {impl!r}")
    if impl in ("auto", "fast"):
        try:
            import numba  # noqa: F401

            from trocar.fast import fast_law_names, make_fast_law
        except ImportError as exc:
            if impl == "fast":
                raise ConfigurationError(
                    f"--law-impl fast needs numba ({exc}): pip install numba, or use python"
                ) from exc
        else:
            if config.law in fast_law_names():
                options = dict(config.law_options)
                if config.tau_limit and "tau_limit" not in options:
                    options["tau_limit"] = robot.tau_max
                return make_fast_law(config.law, robot, **options), "fast"
            if impl == "fast":
                raise ConfigurationError(
                    f"--law-impl fast: no compiled implementation of {config.law!r}; compiled "
                    f"laws: {', '.join(fast_law_names())}"
                )
    return build_law(replace(config, fast=False), robot), "python"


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
        "workspace_margin_m": c.workspace_margin,
    }


# -- signals -------------------------------------------------------------------------------------


class StopEvent(threading.Event):
    """An event that remembers why it was set (``reason``: ``SIGINT``, ``SIGTERM``...)."""

    reason = "stop"

    def stop(self, reason: str) -> None:
        self.reason = reason
        self.set()


@contextmanager
def stop_on_signals(event: StopEvent, signals=(signal.SIGINT, signal.SIGTERM)):
    """While inside, SIGINT and SIGTERM set ``event`` (the loop ends cleanly at the next tick)
    instead of interrupting; the previous handlers come back on exit. Only in the main thread."""
    if threading.current_thread() is not threading.main_thread():
        yield event
        return
    previous = {}
    for s in signals:
        previous[s] = signal.signal(
            s, lambda signum, _frame: event.stop(signal.Signals(signum).name)
        )
    try:
        yield event
    finally:
        for s, h in previous.items():
            signal.signal(s, h)


# -- the whole thing, from names ------------------------------------------------------------------


def serve(
    *,
    key: bytes,
    config: RunConfig | None = None,
    law_impl: str = "auto",
    host: str = "127.0.0.1",
    port: int = DEFAULT_PORT,
    allow_remote: bool = False,
    duration_s: float = 60.0,
    feedback_hz: float = 500.0,
    start_path: str | None = None,
    safety: SafetyConfig | None = None,
    workspace: Workspace | str | None = "auto",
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
    stop: threading.Event | None = None,
) -> SessionStats:
    """Build the robot side from a ``RunConfig`` and run one session (``run_session``).

    ``config``: what runs (None: ``trocar.run_config.served_config()``, the defaults of ``trocar
    serve``); only the fields declared ``serve`` may differ from RunConfig's defaults: ``robot``
    (the plant and the controller's model), ``law`` / ``law_options`` (a control law of
    ``trocar.control.registry``, always saturated at the robot file's ``tau_max``), ``plant`` and
    ``fast`` (``plant = "pinocchio"`` with ``fast``: its compiled RK4 twin, ``fast-chain``),
    ``plant_dt`` [s] (must divide the period), ``control_dt`` (the period, 1/rate [s]), and the
    sensor (``noise``, ``filter_cutoff_hz``, ``seed``, ``noise_sigma_scale``). ``law_impl``:
    ``"fast"`` (the compiled kernels of ``trocar.fast``), ``"python"`` (``trocar.control``), or
    ``"auto"`` (fast when numba is installed and the law has a kernel); chosen independently of
    the plant. ``start_path``: start with the tip at the start of this scenario path
    (``"helix"``...; D = 0), else at the scenario's ``q_nom``. ``safety``: the chain's options (its
    ``dt`` is set to the period). ``workspace``: ``"auto"`` (the default: the box bounding the
    scenario's reference paths, grown by 2 cm, ``scenario_workspace``), None or ``"none"`` (no
    limit), or a ``Workspace``; it overrides ``safety.workspace``. ``max_age_s``: stale-packet
    threshold [s]. ``torque_step_fraction``: the torque slew limit per tick as a fraction of
    ``tau_max`` (None or 0: none). ``sock``: an already bound socket (tests), else one bound to
    ``host:port``. ``stop``: an event that ends the session cleanly (the CLI sets it on SIGINT /
    SIGTERM). ``announce``: where the start-up lines go (None: nowhere); "ready" is announced only
    once the law and the plant are warm and the socket has been emptied.
    """
    from trocar.experiment import build_plant, build_sensor
    from trocar.robot import load_robot
    from trocar.run_config import check_served, plant_name, served_config
    from trocar.scenario import reference_scenario

    config = served_config() if config is None else config
    check_served(config)
    rate_hz, period = 1.0 / config.control_dt, config.control_dt
    plant, plant_dt = plant_name(config), config.plant_dt
    codec = Codec(key, tag_size)
    if not np.isfinite(feedback_hz) or feedback_hz <= 0:
        raise ConfigurationError(f"--feedback-rate must be > 0 [Hz], got {feedback_hz}")
    if feedback_hz > rate_hz:
        raise ConfigurationError(
            f"--feedback-rate must be in (0, {rate_hz:g}] Hz (at most the control rate), "
            f"got {feedback_hz:g}"
        )
    if not np.isfinite(max_age_s) or max_age_s <= 0:
        raise ConfigurationError(f"--max-age-ms must be > 0, got {max_age_s * 1e3:g}")
    if not np.isfinite(duration_s) or duration_s <= 0:
        raise ConfigurationError(f"--duration must be > 0 [s], got {duration_s:g}")
    if torque_step_fraction is not None and not 0 <= torque_step_fraction <= 1:
        raise ConfigurationError(
            f"--torque-step must be in [0, 1] (a fraction of tau_max per tick; 0: no slew "
            f"limit), got {torque_step_fraction:g}"
        )
    from trocar.sim.plant import substep_count

    try:
        substep_count(period, plant_dt)
    except ConfigurationError as exc:
        raise ConfigurationError(
            f"--plant-dt {plant_dt:g}: must divide the control period 1/--rate = {period:g} s "
            f"({exc})"
        ) from None
    rob = load_robot(config.robot)
    scenario = reference_scenario(rob)
    controller, law_impl = _build_law(config, rob, law_impl)
    plant_obj = build_plant(config, rob)
    if start_path:
        q0 = scenario.start_configuration(rob, scenario.path(start_path))
    else:
        q0 = np.array(scenario.q_nom, dtype=float)
    sensor = build_sensor(config, rob)
    backend = SimulatedBackend(plant_obj, q0, period_s=period, sensor=sensor)
    safety = replace(safety or SafetyConfig(), dt=period)
    if isinstance(workspace, str):
        from trocar.teleop.safety import parse_workspace

        workspace = parse_workspace(workspace, scenario)
    safety = replace(safety, workspace=workspace)
    start_tip = rob.tip_position(q0)
    if workspace is not None and not workspace.contains(start_tip):
        raise ConfigurationError(
            f"the start tip {np.round(start_tip, 4).tolist()} m lies outside the workspace "
            f"({workspace.summary()}): widen --workspace or choose another --start-at"
        )
    chain = TeleopSafety(safety, start_tip)
    gate = SessionGate(
        codec,
        max_age_ns=int(max_age_s * 1e9),
        takeover_after_ns=int(safety.watchdog_s * 1e9),
    )
    own_sock = sock is None
    if own_sock:
        sock = open_socket(host, port, allow_remote=allow_remote)
    bound = sock.getsockname()
    meta = {
        "scenario": scenario.describe(),
        "start_path": start_path,
        "law_impl": law_impl,
        "q0": q0.tolist(),
        "robot": rob.name,
        "teleop": {
            "port": bound[1],
            "protocol_version": 2,
            "feedback_hz": feedback_hz,
            "max_age_s": max_age_s,
            "torque_step_fraction": torque_step_fraction,
        },
    }

    def on_ready() -> None:
        if announce:
            announce(
                f"trocar serve: ready on {bound[0]}:{bound[1]} (UDP, protocol 2), {rate_hz:g} Hz, "
                f"{duration_s:g} s, law {controller.name} ({law_impl}), plant {plant} dt "
                f"{plant_dt:g} s\n  workspace: "
                + ("none" if workspace is None else workspace.summary())
            )
        if ready is not None:
            ready()

    try:
        return run_session(
            backend,
            controller,
            chain,
            gate,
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
            tau_max=np.asarray(rob.tau_max, float),
            ready=on_ready,
            stop=stop,
            announce=announce,
        )
    finally:
        if own_sock:
            sock.close()


__all__ = [
    "Backend",
    "Observation",
    "SessionStats",
    "SimulatedBackend",
    "StopEvent",
    "open_socket",
    "run_session",
    "serve",
    "stop_on_signals",
]
