"""The robot side's real-time loop: ``run_session``, its settings and its per-tick steps.

Each tick (``SessionLoop.tick``): advance the robot clock (over skipped periods when holding
through overruns); read every pending datagram through the ``SessionGate`` (``CommandReader``)
and feed the accepted commands to the safety chain; step the chain into the tick's reference
(``TeleopSafety``: scale, clutch, workspace, smoother, watchdog); observe the backend; the law's
torque, checked, or the safe hold (``TorqueGuard``); clip and slew-limit it; send it to the
backend; log the tick (``SessionRecorder``); every ``feedback_every`` ticks send feedback
(``FeedbackSender``). At the end: the log and its sidecar, and ``SessionStats``.

No packet can end the session. It ends at ``duration_s``, when ``stop`` is set, or when the robot
itself fails (the simulated plant diverges, the backend raises): then the log and statistics are
still written, and ``SimulationDiverged`` says why.
"""

from __future__ import annotations

import gc
import os
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, replace
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from trocar.control.law import ControlLaw, ControlOutput, Reference
from trocar.errors import ConfigurationError, SimulationDiverged
from trocar.teleop.backend import Backend, Observation, hold_torque
from trocar.teleop.commands import CommandReader
from trocar.teleop.feedback import FeedbackSender, send_fault
from trocar.teleop.protocol import Accepted, CommandPacket, FaultCode, RobotState
from trocar.teleop.rate import RateKeeper
from trocar.teleop.recorder import SessionRecorder, session_metadata
from trocar.teleop.safety import SafeReference, TeleopSafety
from trocar.teleop.session import SessionGate
from trocar.teleop.signals import StopFlag
from trocar.teleop.sockets import DatagramSocket, drain
from trocar.teleop.stats import SessionStats, hold_events, session_stats
from trocar.teleop.torque import TorqueGuard, per_joint


@dataclass(frozen=True, eq=False)
class SessionSettings:
    """How ``run_session`` runs one session (everything but the parts it drives)."""

    duration_s: float
    """Session length [s] (at least one period)."""
    feedback_every: int = 2
    """Send feedback every this many ticks (at least 1)."""
    k_wall: float = 500.0
    """Stiffness of the virtual abdominal wall for the feedback force [N/m]."""
    rate_mode: str = "hybrid"
    """The rate keeper's mode: ``"hybrid"``, ``"spin"`` or ``"sleep"``."""
    spin_margin_s: float = 0.3e-3
    """In hybrid mode, how long before the deadline the sleep ends [s]."""
    log_path: str | os.PathLike | None = None
    """Where to write the session log (and its ``.teleop.npz`` sidecar); None: nowhere."""
    metadata: dict[str, Any] | None = None
    """Merged into the log's metadata."""
    max_datagrams_per_tick: int = 64
    """Datagrams read per tick at most (a flood cannot stall the loop)."""
    hold_through_overruns: bool = False
    """Integrate the held torque over skipped periods instead of pausing the simulated world."""
    torque_step_limit: Any = None
    """Largest change of each joint torque per tick [N, N·m] (scalar or (nq,)), or None."""
    tau_max: Any = None
    """Joint torque limits [N, N·m] (scalar or (nq,)), or None: a law output beyond them is a
    control fault (safe hold), and what reaches the backend is clipped to them."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "feedback_every", max(1, int(self.feedback_every)))
        object.__setattr__(self, "k_wall", float(self.k_wall))
        object.__setattr__(self, "max_datagrams_per_tick", int(self.max_datagrams_per_tick))
        object.__setattr__(self, "hold_through_overruns", bool(self.hold_through_overruns))


class SessionEnd(NamedTuple):
    """How the ticks ended."""

    done: int
    """Ticks completed."""
    failure: str | None
    """Why the robot stopped early (None: it did not)."""
    stopped_by: str
    """``duration``, the stop event's reason (``SIGINT``...), ``KeyboardInterrupt`` or
    ``failure``."""


class _Stop(Exception):
    """The robot itself failed: end the session (log and statistics are still written)."""


class SessionLoop:
    """The per-tick steps of ``run_session``, with the parts and the state they share."""

    def __init__(
        self,
        backend: Backend,
        law: ControlLaw,
        safety: TeleopSafety,
        gate: SessionGate,
        sock: DatagramSocket,
        p_tr: np.ndarray,
        settings: SessionSettings,
        n: int,
        announce: Callable[[str], None] | None = None,
    ) -> None:
        kin = backend.kinematics
        tau_max = per_joint(settings.tau_max, kin.nq, "tau_max")
        step_limit = per_joint(settings.torque_step_limit, kin.nq, "torque_step_limit")
        meta = session_metadata(
            backend,
            law,
            safety,
            p_tr,
            settings.rate_mode,
            settings.hold_through_overruns,
            n,
            settings.metadata,
        )
        self.recorder = SessionRecorder(n, kin, safety, p_tr, meta)
        self.rk = RateKeeper(
            1.0 / backend.period_s,
            mode=settings.rate_mode,
            spin_margin_s=settings.spin_margin_s,
            capacity=n + 1,
        )
        self.backend, self.law, self.safety, self.gate = backend, law, safety, gate
        self.p_tr, self.settings, self.announce = p_tr, settings, announce
        self.period = backend.period_s
        self.commands = CommandReader(sock, gate, safety, settings.max_datagrams_per_tick)
        self.torque = TorqueGuard(law, safety, kin, tau_max, step_limit)
        self.feedback = FeedbackSender(
            gate, sock, safety, kin, p_tr, every=settings.feedback_every, k_wall=settings.k_wall
        )
        self.hold_marks: list[tuple[int, float, float]] = []
        """Per watchdog trip: (tick, robot time since the last command [s], wall time [s])."""
        self.done = 0
        self.sim_time = 0.0
        self._skipped_before = 0
        self.mono = time.monotonic_ns

    def prepare(self) -> None:
        """Reset everything, with one warm-up step between the resets (``warm_up``)."""
        self.backend.reset()
        warm_up(self.law, self.backend, self.p_tr)
        self.law.reset()
        self.safety.reset()
        self.backend.reset()

    # -- the ticks -------------------------------------------------------------------------------
    def run(self, n: int, stop: StopFlag | None) -> SessionEnd:
        """Up to ``n`` ticks on the rate keeper's clock. A failing robot, or a bug of the loop,
        ends them with a ``failure``, KeyboardInterrupt without one; the backend is closed on the
        way out."""
        rk, duration_s = self.rk, self.settings.duration_s
        rk.reset()
        t0 = rk.next_deadline_s
        failure, stopped_by = None, "duration"
        try:
            for k in range(n):
                tick = rk.wait()
                if tick - t0 >= duration_s:  # late ticks were skipped: stop on the clock
                    break
                if stop is not None and stop.is_set():
                    stopped_by = getattr(stop, "reason", "stop")
                    break
                self.tick(k, tick - t0)
                self.done = k + 1
        except _Stop as exc:
            failure, stopped_by = str(exc), "failure"
            self.safety.state, self.safety.fault = RobotState.FAULT, FaultCode.CONTROL
        except KeyboardInterrupt:  # without stop_on_signals (API use): a clean stop all the same
            stopped_by = "KeyboardInterrupt"
        except Exception as exc:  # noqa: BLE001 — a bug of ours: stop, keep the log, say so
            failure = f"internal error at tick {self.done}: {type(exc).__name__}: {exc} (a bug)"
            stopped_by = "failure"
            self.safety.state, self.safety.fault = RobotState.FAULT, FaultCode.CONTROL
        finally:
            self.backend.close()
        return SessionEnd(self.done, failure, stopped_by)

    def tick(self, k: int, tick_s: float) -> None:
        """Tick ``k``, started ``tick_s`` [s] after the first deadline: the steps in order."""
        busy0 = time.perf_counter()
        now_ns = self.mono()
        t_robot, skipped = self.advance_clock(k)
        newest = self.receive(t_robot)
        ref = self.safety_reference(k, t_robot, skipped, now_ns)
        obs = self.observe(k)
        reference = Reference(ref.position, ref.velocity, ref.acceleration, self.p_tr)
        c0 = time.perf_counter()
        out, _ = self.torque.control(k, t_robot, obs, reference)
        c1 = time.perf_counter()
        tau = self.torque.torque(obs, out)
        self.recorder.latency(k, self.mono(), newest)
        self.apply(k, tau)
        self.recorder.record(
            k, t_robot, obs, ref, out, tau, c1 - c0, tick_s, self.rk.last_lateness_s
        )
        self.torque.applied(tau)
        self.send_feedback(k, obs, ref, out)
        self.recorder.ext["tick_busy_s"][k] = time.perf_counter() - busy0
        self.sim_time += self.period

    def advance_clock(self, k: int) -> tuple[float, int]:
        """The robot time of tick ``k`` [s] and the periods skipped before it. In lockstep (the
        default) the simulated world pauses during an overrun: 0 skipped; when holding through
        overruns the backend integrates the held torque over them (a raising backend ends the
        session)."""
        rk = self.rk
        skipped = rk.skipped_ticks - self._skipped_before
        self._skipped_before = rk.skipped_ticks
        if not self.settings.hold_through_overruns:
            skipped = 0
        elif skipped and self.torque.tau_prev is not None:
            held = self.torque.tau_prev  # the held torque over the missed periods
            self._step_backend(k, held, skipped, f" over {skipped} skipped periods")
        self.sim_time += skipped * self.period
        return self.sim_time, skipped

    def receive(self, t_robot: float) -> Accepted[CommandPacket] | None:
        """The socket through the gate into the safety chain; the tick's newest command."""
        newest = self.commands.receive(t_robot)
        if self.commands.new_session:
            self.feedback.new_session()
        self.commands.report_v1(self.announce)
        return newest

    def safety_reference(self, k: int, t_robot: float, skipped: int, now_ns: int) -> SafeReference:
        """The safety chain stepped to this tick (over the skipped periods too); a watchdog trip
        is marked for the statistics."""
        safety = self.safety
        trips = safety.watchdog_trips
        ref = safety.step(t_robot, periods=1 + skipped)
        if safety.watchdog_trips != trips:
            last = self.commands.last
            wall_gap = (now_ns - last.receive_time_ns) * 1e-9 if last else float("nan")
            t_cmd = safety.last_command_time_s  # set: the watchdog trips only once engaged
            since = t_robot - t_cmd if t_cmd is not None else float("nan")
            self.hold_marks.append((k, since, wall_gap))
        return ref

    def observe(self, k: int) -> Observation:
        """The backend's state; a raising backend or a non-finite measurement ends the session."""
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

    def apply(self, k: int, tau: np.ndarray) -> None:
        """``tau`` to the backend; a raising backend ends the session."""
        self._step_backend(k, tau)

    def _step_backend(self, k: int, tau: np.ndarray, periods: int = 1, when: str = "") -> None:
        """``backend.step(tau, periods)`` at tick ``k``; a raising backend ends the session, and
        the failure says it was the robot's (``when``: over which periods)."""
        try:
            if periods == 1:
                self.backend.step(tau)
            else:
                self.backend.step(tau, periods)
        except Exception as exc:  # noqa: BLE001
            raise _Stop(
                f"the robot's step() raised at tick {k}{when}: {type(exc).__name__}: {exc}"
            ) from None

    def send_feedback(
        self, k: int, obs: Observation, ref: SafeReference, out: ControlOutput | None
    ) -> None:
        """The feedback of tick ``k`` when one is due: the law's view of the tip and D, or the
        true ones (just logged) during a hold."""
        active = self.feedback.due(k)
        if active is None:
            return
        log = self.recorder.log
        tip = log.x[k] if out is None else out.tip_in_base
        dist = log.D[k] if out is None else out.trocar_distance
        self.feedback.send(active, obs.q_measured, ref.position, tip, dist, self.commands.last)


def warm_up(law: ControlLaw, backend: Backend, p_tr: np.ndarray) -> None:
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


@contextmanager
def gc_paused() -> Iterator[None]:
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


def run_session(
    backend: Backend,
    law: ControlLaw,
    safety: TeleopSafety,
    gate: SessionGate,
    sock: DatagramSocket,
    p_tr: ArrayLike,
    settings: SessionSettings | None = None,
    *,
    ready: Callable[[], None] | None = None,
    stop: StopFlag | None = None,
    announce: Callable[[str], None] | None = None,
    **options: Any,
) -> SessionStats:
    """Run the real-time loop for ``settings.duration_s`` [s] at ``1 / backend.period_s``.

    ``p_tr``: the trocar point [m] (fixed). ``settings``: a ``SessionSettings``; ``options``: its
    fields given by name instead, or over it (``run_session(..., duration_s=1.0,
    tau_max=robot.tau_max)``). ``ready``: called once, after the warm-up and the discarding of
    whatever was queued, just before the first tick. ``stop``: an event that ends the session
    cleanly at the next tick. ``announce``: where a one-off notice goes (a version-1 master).

    Overruns: when a tick starts so late that whole periods were skipped, by default the
    simulated robot and the smoother advance one period per executed tick (lockstep: the
    simulated world pauses during the overrun, and the statistics say how often).
    ``hold_through_overruns=True`` integrates the held torque over the skipped periods instead, as
    a real robot would live them. The safety chain (watchdog, extrapolation, smoother) runs on the
    robot's clock (``log.t``). Never raises on packets or on a failing law; raises
    ``SimulationDiverged`` (after writing the log) only when the robot itself fails.
    """
    settings = SessionSettings(**options) if settings is None else replace(settings, **options)
    n = _tick_count(settings.duration_s, backend.period_s)
    p_tr = np.asarray(p_tr, dtype=float)
    loop = SessionLoop(backend, law, safety, gate, sock, p_tr, settings, n, announce)
    loop.prepare()
    with gc_paused():
        gate.discard(drain(sock))  # what was queued while warming up is too old to act on
        if ready is not None:
            ready()
        end = loop.run(n, stop)
    if end.failure is not None and gate.active is not None and gate.active.address is not None:
        send_fault(gate, sock, safety)
    return _finish(loop, end)


def _tick_count(duration_s: float, period_s: float) -> int:
    """The ticks of a session of ``duration_s`` [s] at ``period_s`` [s]; ``ConfigurationError``
    unless it is finite and at least one period."""
    ticks = duration_s / period_s if np.isfinite(duration_s) else float("nan")
    if not ticks >= 0.5:  # NaN too
        raise ConfigurationError(
            f"duration_s must be finite and at least one period ({period_s:g} s), got {duration_s}"
        )
    return int(round(ticks))


def _finish(loop: SessionLoop, end: SessionEnd) -> SessionStats:
    """Write the log and the sidecar, build the statistics; raise if the robot failed."""
    done, failure = end.done, end.failure
    rec = loop.recorder
    used, written = rec.write(done, failure, end.stopped_by, loop.settings.log_path)
    stats = session_stats(
        used,
        rec.ext,
        done,
        loop.rk,
        loop.gate,
        loop.commands.received,
        loop.safety,
        loop.torque.dtau_max,
        loop.feedback.sent,
    )
    stats.torque_limited_ticks = loop.torque.torque_limited_ticks
    stats.hold_events = hold_events(used, loop.hold_marks, rec.ext["state"][:done])
    stats.control_fault_events = loop.torque.fault_events
    ws = loop.safety.config.workspace
    stats.workspace = None if ws is None else ws.describe()
    stats.workspace_excursion_max_m = rec.workspace_excursion
    stats.stopped_by = end.stopped_by
    stats.failure = failure
    stats.log_path = None if written is None else str(written)
    if failure is not None:
        exc = SimulationDiverged(failure, step=done, log_path=stats.log_path)
        exc.stats = stats  # type: ignore[attr-defined]  # the CLI still writes them
        raise exc
    return stats
