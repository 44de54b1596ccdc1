"""A simulated master: streams a path (or a recorded master log) to the robot over UDP.

``stream_master(source, ...)`` plays ``source.sample(t).position`` (and ``.velocity``) at
``rate_hz`` to ``host:port`` for ``source.total_duration`` seconds, through an optional
``FaultInjector`` (delay, jitter, loss, duplication, reordering), reads the robot's feedback, and
returns ``MasterStats``. The sources are in ``trocar.teleop.sources``; ``CommandSender``
(``trocar.teleop.sender``) is the part a real haptic-device bridge reuses (see
``docs/teleop_protocol.md``, "Plugging in a real haptic device"). Both are importable from here.

The master's clock is ``time.monotonic_ns`` (on Linux the same clock as ``time.perf_counter``):
on one machine the robot side can therefore measure the true send → torque latency.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from trocar.errors import ConfigurationError, TrocarError
from trocar.teleop.faults import FaultConfig, FaultInjector
from trocar.teleop.protocol import DEFAULT_TAG_SIZE, Codec, FaultCode, FeedbackPacket, RobotState
from trocar.teleop.rate import RateKeeper, RateStats
from trocar.teleop.sender import CommandSender
from trocar.teleop.sources import (
    MasterSample,
    MasterSource,
    PingPong,
    RecordedMaster,
    source_duration,
)


class TeleopTimeoutError(TrocarError, TimeoutError):
    """The other side of the teleoperation link did not answer in time; the message says what to
    check."""


@dataclass
class MasterStats:
    """What a master session did. Times [s]."""

    duration_s: float
    rate: RateStats
    packets_sent: int
    """Datagrams handed to the socket (after the fault injector)."""
    commands: int
    """Command packets made."""
    faults: dict = field(default_factory=dict)
    feedback_received: int = 0
    feedback_dropped: dict = field(default_factory=dict)
    rtt_median_s: float = float("nan")
    rtt_p99_s: float = float("nan")
    """Round trip command → feedback echo, including the robot's feedback period [s]."""
    reenables: int = 0
    last_state: str = "none"
    max_trocar_distance_m: float = float("nan")
    """Largest D reported by the robot [m]."""
    send_errors: int = 0
    handshakes: int = 0
    """Sessions the robot gave this master (1 unless it had to reconnect)."""
    resyncs: int = 0
    """New handshakes started because the feedback stopped."""

    def summary(self) -> str:
        lines = [
            f"master: {self.commands} commands in {self.duration_s:.2f} s, {self.packets_sent} "
            f"datagrams sent ({self.send_errors} send errors)",
            f"  loop: {self.rate.summary()}",
        ]
        if self.faults:
            lines.append(
                "  faults injected: " + ", ".join(f"{k} {v}" for k, v in self.faults.items())
            )
        drops = {k: v for k, v in self.feedback_dropped.items() if v}
        lines.append(
            f"  feedback: {self.feedback_received} received, dropped {drops or 0}; round trip "
            f"median {self.rtt_median_s * 1e3:.2f} ms, p99 {self.rtt_p99_s * 1e3:.2f} ms"
        )
        lines.append(
            f"  robot: last state {self.last_state}, max D reported "
            f"{self.max_trocar_distance_m * 1e3:.3f} mm, re-enables {self.reenables}, "
            f"handshakes {self.handshakes} (resyncs {self.resyncs})"
        )
        return "\n".join(lines)


def stream_master(
    source: MasterSource,
    *,
    key: bytes,
    host: str = "127.0.0.1",
    port: int = 47000,
    rate_hz: float = 1000.0,
    duration_s: float | None = None,
    faults: FaultConfig | None = None,
    silence: tuple[float, float] | None = None,
    reenable_s: float = 0.02,
    auto_reenable: bool = True,
    wait_for_robot_s: float | None = 10.0,
    tail_s: float = 0.2,
    rate_mode: str = "hybrid",
    record: str | os.PathLike | None = None,
    tag_size: int | None = None,
    verbose: bool = False,
) -> MasterStats:
    """Stream ``source`` to the robot at ``host:port``; returns the statistics.

    ``source``: ``sample(t)`` with ``.position`` [m] (and ``.velocity`` [m/s]) and
    ``total_duration`` [s] (a ``trocar.paths.Path`` or a ``RecordedMaster``). ``rate_hz``: command
    rate [Hz]. ``duration_s``: stream this long (default: the source's duration). ``faults``: what
    to inject on the way. ``silence``: ``(start_s, length_s)``: send nothing in that window, then
    re-enable. ``reenable_s``: how long ``enable`` is cleared during a re-enable handshake [s].
    ``auto_reenable``: re-enable when the robot reports a watchdog hold. ``wait_for_robot_s``: send
    ``enable = 0`` commands until the robot's first feedback, at most this long, else raise
    ``TeleopTimeoutError`` (None: do not wait). ``tail_s``: keep sending the last point this long
    after the end so delayed datagrams drain [s]. ``record``: write what was sent to this NPZ, a
    master log that ``RecordedMaster`` plays back (up to the end: the tail repeats its last point).
    """

    codec = Codec(key, DEFAULT_TAG_SIZE if tag_size is None else tag_size)
    duration_s = _streaming_duration(source, duration_s)
    injector = FaultInjector(faults) if faults is not None and faults.active else None
    sender = CommandSender(codec, (host, int(port)), faults=injector)
    rk = RateKeeper(rate_hz, mode=rate_mode, capacity=int((duration_s + tail_s + 1) * rate_hz) + 10)
    p0 = source.sample(0.0)
    try:
        if wait_for_robot_s is not None:
            _wait_for_robot(sender, p0.position, rate_hz, wait_for_robot_s, host, port)
        reenabler = _Reenabler(silence, reenable_s, auto_reenable)
        stream = _Stream(source, sender, rk, rate_hz, duration_s, tail_s, reenabler, verbose)
        stream.run()
        _release_held(sender, injector)
        sender.poll()
    finally:
        sender.close()
    if record is not None:
        stream.recording.save(record)
    return _master_stats(stream, injector)


def _streaming_duration(source: MasterSource, duration_s: float | None) -> float:
    """How long to stream [s]: ``duration_s``, else the source's duration; finite and > 0."""
    duration_s = source_duration(source) if duration_s is None else float(duration_s)
    if not np.isfinite(duration_s):
        raise ConfigurationError("the source never ends: give duration_s")
    if duration_s <= 0:
        raise ConfigurationError(f"duration_s must be > 0, got {duration_s}")
    return duration_s


class _Recording:
    """What the master sent, one row per tick: ``t`` [s], ``position`` [m], ``velocity`` [m/s],
    ``enable`` (preallocated for ``n`` ticks; the streaming stops when it is full). Its times
    increase strictly, so that ``RecordedMaster`` plays it back: a tick at a time already recorded
    (the tail that holds the last point after the end) is not recorded again."""

    def __init__(self, n: int) -> None:
        self.t = np.empty(n)
        self.position = np.empty((n, 3))
        self.velocity = np.empty((n, 3))
        self.enable = np.zeros(n, dtype=bool)
        self.n = 0

    @property
    def full(self) -> bool:
        return self.n >= self.t.size

    def add(self, t: float, position: ArrayLike, velocity: ArrayLike | None, enable: bool) -> None:
        k = self.n
        if k and t <= self.t[k - 1]:
            return
        self.t[k] = t
        self.position[k] = position
        self.velocity[k] = np.zeros(3) if velocity is None else velocity
        self.enable[k] = enable
        self.n += 1

    def save(self, path: str | os.PathLike) -> None:
        """An NPZ that ``RecordedMaster`` plays back."""
        m = self.n
        np.savez(
            path,
            t=self.t[:m],
            position=self.position[:m],
            velocity=self.velocity[:m],
            enable=self.enable[:m],
        )


class _Reenabler:
    """When the master clears ``enable`` for ``reenable_s`` [s], so that the robot sees the rising
    edge it waits for: after the robot reports a watchdog hold (``auto``), and when the master
    comes back from its ``silence`` (``(start_s, length_s)``: nothing is sent in that window)."""

    def __init__(self, silence: tuple[float, float] | None, reenable_s: float, auto: bool) -> None:
        self.silence, self.reenable_s, self.auto = silence, reenable_s, auto
        self.until = -1.0
        """Enable is cleared until this time [s]."""
        self.count = 0
        """Re-enables done."""
        self._back_from_silence = False

    def silent(self, t: float) -> bool:
        s = self.silence
        return s is not None and s[0] <= t < s[0] + s[1]

    def on_feedback(self, fb: FeedbackPacket, t: float, silent: bool) -> None:
        if (
            self.auto
            and fb.state is RobotState.HOLDING
            and fb.fault is FaultCode.WATCHDOG
            and t >= self.until + 0.1  # one handshake, then give it time to land
            and not silent
        ):
            self._reenable(t)

    def enable(self, t: float) -> bool:
        """The enable button at time ``t`` [s]."""
        s = self.silence
        if s is not None and not self._back_from_silence and t >= s[0] + s[1]:
            self._back_from_silence = True  # coming back from the silence: re-enable
            self._reenable(t)
        return t >= self.until

    def _reenable(self, t: float) -> None:
        self.until = t + self.reenable_s
        self.count += 1


class _Stream:
    """The streaming loop: one command per tick of ``rk`` (a ``RateKeeper`` at ``rate_hz``) for
    ``duration_s`` [s], then the last point for ``tail_s`` [s] more; the feedback read each
    tick."""

    def __init__(
        self,
        source: MasterSource,
        sender: CommandSender,
        rk: RateKeeper,
        rate_hz: float,
        duration_s: float,
        tail_s: float,
        reenabler: _Reenabler,
        verbose: bool,
    ):
        self.source, self.sender, self.rk = source, sender, rk
        self.rate_hz, self.duration_s, self.tail_s = rate_hz, duration_s, tail_s
        self.reenabler: _Reenabler = reenabler
        self.verbose = verbose
        self.recording = _Recording(int(np.ceil((duration_s + tail_s) * rate_hz)) + 2)
        self.max_trocar_distance = 0.0
        """Largest D the robot reported [m]."""

    def run(self) -> None:
        rk, recording = self.rk, self.recording
        rk.reset()
        t0 = rk.next_deadline_s
        k = -1
        while True:
            tick = rk.wait()
            if tick - t0 >= self.duration_s + self.tail_s or recording.full:
                break
            k += 1
            self.tick(k, min(tick - t0, self.duration_s))

    def tick(self, k: int, t: float) -> None:
        """Tick ``k`` at source time ``t`` [s]: read the feedback, decide enable, record, send."""
        s = self.source.sample(t)
        v = getattr(s, "velocity", None)
        silent = self.reenabler.silent(t)
        fb = self.sender.poll()
        if fb is not None:
            self.max_trocar_distance = max(self.max_trocar_distance, fb.trocar_distance)
            self.reenabler.on_feedback(fb, t, silent)
        enable = self.reenabler.enable(t)
        self.recording.add(t, s.position, v, enable and not silent)
        if silent:
            self.sender.flush()
            return
        self.sender.send(s.position, v, enable=enable)
        if self.verbose and k % int(self.rate_hz) == 0 and self.sender.last_feedback is not None:
            f = self.sender.last_feedback
            print(
                f"t={t:6.2f} s  state {f.state.name.lower():8s} D "
                f"{f.trocar_distance * 1e3:7.3f} mm  tip {np.round(f.tip_in_base, 4)}"
            )


def _release_held(sender: CommandSender, injector: FaultInjector | None) -> None:
    """Let the datagrams still held by the fault injector go out (their longest delay, then
    give up)."""
    if injector is None:
        return
    c = injector.config
    t_end = time.monotonic() + c.delay_s + c.jitter_s + c.reorder_delay_s + 0.01
    while injector.pending and time.monotonic() < t_end:
        sender.flush()
        time.sleep(0.5e-3)


def _master_stats(stream: _Stream, injector: FaultInjector | None) -> MasterStats:
    sender = stream.sender
    rtt = np.asarray(sender.rtt_ns, float) * 1e-9
    return MasterStats(
        duration_s=stream.duration_s,
        rate=stream.rk.stats(),
        packets_sent=sender.sent,
        commands=sender.commands,
        faults=injector.counters() if injector else {},
        feedback_received=sender.feedback_received,
        feedback_dropped=sender.drop_counts(),
        rtt_median_s=float(np.median(rtt)) if rtt.size else float("nan"),
        rtt_p99_s=float(np.percentile(rtt, 99)) if rtt.size else float("nan"),
        reenables=stream.reenabler.count,
        last_state=sender.last_feedback.state.name.lower() if sender.last_feedback else "none",
        max_trocar_distance_m=(
            stream.max_trocar_distance if sender.feedback_received else float("nan")
        ),
        send_errors=sender.send_errors,
        handshakes=sender.handshakes,
        resyncs=sender.resyncs,
    )


def _wait_for_robot(
    sender: CommandSender,
    position: np.ndarray,
    rate_hz: float,
    timeout_s: float,
    host: str,
    port: int,
) -> None:
    """Handshake, then send ``enable = 0`` commands until the robot's first feedback of the
    session; raise ``TeleopTimeoutError`` if that does not happen within ``timeout_s``."""
    deadline = time.monotonic() + timeout_s
    period = 1.0 / rate_hz
    while time.monotonic() < deadline:
        sender.send(position, enable=False)
        sender.poll()
        if sender.confirmed:
            return
        time.sleep(max(period, 1e-3))
    if sender.handshakes and sender.busy:
        why = (
            "the robot answered the handshake but another master session holds it: stop that "
            "master (the robot takes the new session once the old one is silent for its watchdog "
            "time)"
        )
    elif sender.handshakes:
        why = "the robot answered the handshake but sent no feedback of the session"
    else:
        why = (
            "no answer to the handshake: is `trocar serve` running on that port, with the same "
            "key (--key-file / $TROCAR_TELEOP_KEY) and protocol version 2?"
        )
    raise TeleopTimeoutError(
        f"no session with the robot at {host}:{port} within {timeout_s:g} s: {why}. Dropped "
        "replies: " + str({k: v for k, v in sender.drop_counts().items() if v} or "none")
    )


__all__ = [
    "CommandSender",
    "MasterSample",
    "MasterStats",
    "PingPong",
    "RecordedMaster",
    "TeleopTimeoutError",
    "source_duration",
    "stream_master",
]
