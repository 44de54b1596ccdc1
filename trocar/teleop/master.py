"""A simulated master: streams a path (or a recorded master log) to the robot over UDP.

``stream_master(source, ...)`` plays ``source.sample(t).position`` (and ``.velocity``) at
``rate_hz`` to ``host:port`` for ``source.total_duration`` seconds, through an optional
``FaultInjector`` (delay, jitter, loss, duplication, reordering), reads the robot's feedback, and
returns ``MasterStats``. ``CommandSender`` is the part a real haptic-device bridge reuses (see
``docs/teleop_protocol.md``, "Plugging in a real haptic device").

The master's clock is ``time.monotonic_ns`` (on Linux the same clock as ``time.perf_counter``):
on one machine the robot side can therefore measure the true send → torque latency.
"""

from __future__ import annotations

import os
import socket
import time
from dataclasses import dataclass, field
from pathlib import Path as FilePath
from typing import NamedTuple

import numpy as np

from trocar.errors import ConfigurationError, TrocarError
from trocar.teleop.faults import FaultConfig, FaultInjector
from trocar.teleop.protocol import (
    NONCE_SIZE,
    ClockCheck,
    Codec,
    CommandPacket,
    DropReason,
    FaultCode,
    FeedbackPacket,
    HelloPacket,
    PacketType,
    RobotState,
    SequenceWindow,
    WelcomePacket,
    check_stream,
    new_counts,
)
from trocar.teleop.rate import RateKeeper, RateStats


class TeleopTimeoutError(TrocarError, TimeoutError):
    """The other side of the teleoperation link did not answer in time; the message says what to
    check."""


# -- sources ------------------------------------------------------------------------------------


class MasterSample(NamedTuple):
    position: np.ndarray
    """Master position [m] (3,), robot-base axes."""
    velocity: np.ndarray
    """Master velocity [m/s] (3,)."""


class RecordedMaster:
    """A recorded master log played back: an NPZ with ``t`` [s] (n,) and ``position`` [m] (n, 3)
    (optionally ``velocity`` [m/s] (n, 3)), as written by ``stream_master(record=...)``; a trocar
    simulation log (fields ``t``, ``x_d``, ``xd_d``) is read too. Linear interpolation, held at the
    ends."""

    def __init__(self, path) -> None:
        path = FilePath(path)
        try:
            with np.load(path, allow_pickle=False) as npz:
                names = set(npz.files)
                if {"t", "position"} <= names:
                    t, p = npz["t"], npz["position"]
                    v = npz["velocity"] if "velocity" in names else None
                elif {"t", "x_d"} <= names:
                    t, p = npz["t"], npz["x_d"]
                    v = npz["xd_d"] if "xd_d" in names else None
                else:
                    raise ConfigurationError(
                        f"{path}: a master log needs arrays 't' and 'position' (or 't' and 'x_d')"
                    )
        except (OSError, ValueError) as exc:
            raise ConfigurationError(f"{path}: not a readable NPZ master log ({exc})") from exc
        t = np.asarray(t, float)
        p = np.asarray(p, float)
        if t.ndim != 1 or p.shape != (t.size, 3) or t.size < 2 or np.any(np.diff(t) <= 0):
            raise ConfigurationError(
                f"{path}: 't' must be increasing (n,) and 'position' (n, 3), got {t.shape}, {p.shape}"
            )
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(p))):
            raise ConfigurationError(f"{path}: the master log holds non-finite values")
        if v is None:
            v = np.gradient(p, t, axis=0)
        self.name = path.name
        self._t = t - t[0]
        self._p = p
        self._v = np.asarray(v, float)
        self.total_duration = float(self._t[-1])

    def sample(self, t: float) -> MasterSample:
        p = np.array([np.interp(t, self._t, self._p[:, i]) for i in range(3)])
        v = np.array([np.interp(t, self._t, self._v[:, i]) for i in range(3)])
        return MasterSample(p, v)

    def describe(self) -> dict:
        return {"recorded_master": self.name, "duration_s": self.total_duration}


class PingPong:
    """Plays ``source`` forward then backward, forever: continuous for a path that starts and ends
    at rest (the paths of ``trocar.paths``), for long sessions. ``total_duration`` is infinite;
    give the streaming a duration."""

    def __init__(self, source) -> None:
        self.source = source
        self.period_s = source_duration(source)
        self.total_duration = float("inf")

    def sample(self, t: float) -> MasterSample:
        T = self.period_s
        k, r = divmod(t, T)
        s = self.source.sample(r if int(k) % 2 == 0 else T - r)
        v = getattr(s, "velocity", np.zeros(3))
        return MasterSample(np.asarray(s.position), np.asarray(v) * (1 if int(k) % 2 == 0 else -1))


def source_duration(source) -> float:
    for name in ("total_duration", "duration"):
        if hasattr(source, name):
            return float(getattr(source, name))
    raise ConfigurationError("the master source needs a total_duration (or duration) [s]")


# -- sending ------------------------------------------------------------------------------------


class CommandSender:
    """Handshake, packing, sequence numbers, timestamps and sending of commands; reads feedback.
    Non-blocking: call ``send`` once per master tick and ``poll`` to read what came back.

    ``sock``: a UDP socket (made if None). ``address``: the robot's ``(host, port)``.
    ``faults``: an optional ``FaultInjector`` on the outgoing path.

    Sessions: until the robot's WELCOME arrives, ``send`` sends a HELLO (at most one per
    ``hello_interval_s``) instead of the command and returns False. Once it has a session, it
    sends commands in it, with ``enable`` forced off until the first feedback of the session
    (the robot only then drives from it, and it wants an enable rising edge). It starts a new
    handshake by itself when the WELCOME is not followed by feedback within
    ``handshake_timeout_s``, or when the feedback stops for ``resync_after_s`` (the robot
    restarted, the session was replaced, the clocks jumped): a master is never locked out.
    """

    def __init__(
        self,
        codec: Codec,
        address,
        *,
        faults: FaultInjector | None = None,
        sock=None,
        hello_interval_s: float = 0.02,
        handshake_timeout_s: float = 1.0,
        resync_after_s: float = 0.5,
        feedback_max_age_s: float = 1.0,
    ):
        self.codec = codec
        self.address = address
        self.faults = faults
        self.sock = sock or socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setblocking(False)
        self.hello_interval_ns = int(hello_interval_s * 1e9)
        self.handshake_timeout_ns = int(handshake_timeout_s * 1e9)
        self.resync_after_ns = int(resync_after_s * 1e9)
        self.feedback_max_age_ns = int(feedback_max_age_s * 1e9)
        self.session: int | None = None
        """The session id of the robot's WELCOME (None: not connected)."""
        self.confirmed = False
        """A feedback of this session arrived: the robot drives from it."""
        self.busy = False
        """The last WELCOME said another master session holds the robot."""
        self.sequence = 0
        self.commands = 0
        self.sent = 0
        self.send_errors = 0
        self.handshakes = 0
        self.resyncs = 0
        self.feedback_counts = new_counts()
        self.last_feedback: FeedbackPacket | None = None
        self.feedback_received = 0
        self.rtt_ns: list[int] = []
        self._hellos: dict[bytes, int] = {}  # outstanding nonce → HELLO time [ns]
        self._hello_seq = 0
        self._last_hello_ns: int | None = None
        self._session_ns = 0
        self._last_feedback_ns = 0
        self._window: SequenceWindow | None = None
        self._clock: ClockCheck | None = None

    # -- the handshake ---------------------------------------------------------------------------
    def _drop_session(self) -> None:
        self.session = None
        self.confirmed = False
        self._window = None
        self._clock = None

    def _maintain(self, now_ns: int) -> None:
        if self.session is None:
            return
        if not self.confirmed and now_ns - self._session_ns > self.handshake_timeout_ns:
            self._drop_session()
        elif self.confirmed and now_ns - self._last_feedback_ns > self.resync_after_ns:
            self.resyncs += 1
            self._drop_session()

    def _hello(self, now_ns: int) -> None:
        if (
            self._last_hello_ns is not None
            and now_ns - self._last_hello_ns < self.hello_interval_ns
        ):
            return
        self._hello_seq += 1
        nonce = os.urandom(NONCE_SIZE)
        self._hellos[nonce] = now_ns
        while len(self._hellos) > 16:
            self._hellos.pop(next(iter(self._hellos)))
        self._last_hello_ns = now_ns
        self._emit(self.codec.encode(HelloPacket(self._hello_seq, now_ns, nonce)), now_ns)

    def _welcome(self, w: WelcomePacket, now_ns: int) -> None:
        hello_ns = self._hellos.pop(w.nonce, None)
        if hello_ns is None or hello_ns != w.echo_master_time_ns or self.confirmed:
            self.feedback_counts[DropReason.UNKNOWN_SESSION] += 1  # a replay, or not needed
            return
        self._hellos.clear()
        self.session = w.session
        self.busy = w.busy
        self.confirmed = False
        self.sequence = 0
        self.handshakes += 1
        self._session_ns = now_ns
        self._window = SequenceWindow()
        # the WELCOME was made after our HELLO: θ (our clock − robot's) ≥ HELLO time − its stamp
        self._clock = ClockCheck(
            hello_ns - w.robot_time_ns, now_ns, max_age_ns=self.feedback_max_age_ns
        )

    # -- sending -----------------------------------------------------------------------------------
    def send(self, position, velocity=None, *, enable=True, clutch=False, now_ns=None) -> bool:
        """Send the master position [m] (and velocity [m/s]) with the enable/clutch buttons.
        Returns False when a HELLO went out instead (not connected yet)."""
        now_ns = time.monotonic_ns() if now_ns is None else now_ns
        self._maintain(now_ns)
        if self.session is None:
            self._hello(now_ns)
            return False
        self.sequence += 1
        self.commands += 1
        pkt = CommandPacket(
            self.sequence,
            now_ns,
            tuple(float(x) for x in position),
            (0.0, 0.0, 0.0) if velocity is None else tuple(float(x) for x in velocity),
            bool(enable) and self.confirmed,
            bool(clutch),
            velocity is not None,
            self.session,
        )
        self._emit(self.codec.encode(pkt), now_ns)
        return True

    def _emit(self, data: bytes, now_ns: int) -> None:
        if self.faults is None:
            self._sendto(data)
        else:
            self.faults.submit(data, now_ns * 1e-9)
            self.flush(now_ns)

    def flush(self, now_ns=None) -> None:
        """Release the datagrams the fault injector holds whose time has come."""
        if self.faults is not None:
            now_ns = time.monotonic_ns() if now_ns is None else now_ns
            for data in self.faults.due(now_ns * 1e-9):
                self._sendto(data)

    def _sendto(self, data: bytes) -> None:
        try:
            self.sock.sendto(data, self.address)
            self.sent += 1
        except OSError:
            self.send_errors += 1

    # -- receiving ---------------------------------------------------------------------------------
    def poll(self) -> FeedbackPacket | None:
        """Read every pending datagram (WELCOMEs and feedback); returns the newest valid feedback
        of the session (or None)."""
        newest = None
        while True:
            try:
                data = self.sock.recv(2048)
            except (BlockingIOError, InterruptedError):
                break
            except OSError:
                self.send_errors += 1
                break
            now = time.monotonic_ns()
            fb = self._receive(data, now)
            if fb is not None:
                newest = fb
        if newest is not None:
            self.last_feedback = newest
        return newest

    def _receive(self, data: bytes, now: int) -> FeedbackPacket | None:
        packet = self.codec.decode(data, _MASTER_SIDE)
        if isinstance(packet, DropReason):
            self.feedback_counts[packet] += 1
            return None
        if isinstance(packet, WelcomePacket):
            self._welcome(packet, now)
            return None
        if self.session is None:
            self.feedback_counts[DropReason.UNKNOWN_SESSION] += 1
            return None
        got = check_stream(packet, self.session, self._window, self._clock, now)
        if isinstance(got, DropReason):
            self.feedback_counts[got] += 1
            return None
        self.confirmed = True
        self._last_feedback_ns = now
        self.feedback_received += 1
        if packet.echo_sequence:
            self.rtt_ns.append(now - packet.echo_master_time_ns)
        return packet

    def drop_counts(self) -> dict[str, int]:
        return {r.value: n for r, n in self.feedback_counts.items()}

    def close(self) -> None:
        self.sock.close()


_MASTER_SIDE = frozenset((PacketType.FEEDBACK, PacketType.WELCOME))


# -- the streaming loop ---------------------------------------------------------------------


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
    source,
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
    record=None,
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
    after the end so delayed datagrams drain [s]. ``record``: write what was sent to this NPZ.
    """
    from trocar.teleop.protocol import DEFAULT_TAG_SIZE

    codec = Codec(key, DEFAULT_TAG_SIZE if tag_size is None else tag_size)
    duration_s = source_duration(source) if duration_s is None else float(duration_s)
    if not np.isfinite(duration_s):
        raise ConfigurationError("the source never ends: give duration_s")
    if not np.isfinite(duration_s) or duration_s <= 0:
        raise ConfigurationError(f"duration_s must be > 0, got {duration_s}")
    injector = FaultInjector(faults) if faults is not None and faults.active else None
    sender = CommandSender(codec, (host, int(port)), faults=injector)
    rk = RateKeeper(rate_hz, mode=rate_mode, capacity=int((duration_s + tail_s + 1) * rate_hz) + 10)
    p0 = source.sample(0.0)
    try:
        if wait_for_robot_s is not None:
            _wait_for_robot(sender, p0.position, rate_hz, wait_for_robot_s, host, port)
        n_rec = int(np.ceil((duration_s + tail_s) * rate_hz)) + 2
        rec_t = np.empty(n_rec)
        rec_p = np.empty((n_rec, 3))
        rec_v = np.empty((n_rec, 3))
        rec_enable = np.zeros(n_rec, dtype=bool)
        reenable_until = -1.0
        reenables = 0
        back_from_silence = False
        max_d = 0.0
        rk.reset()
        t0 = rk.next_deadline_s
        k = -1
        while True:
            tick = rk.wait()
            if tick - t0 >= duration_s + tail_s or k + 1 >= rec_t.size:
                break
            k += 1
            t = min(tick - t0, duration_s)
            s = source.sample(t)
            v = getattr(s, "velocity", None)
            silent = silence is not None and silence[0] <= t < silence[0] + silence[1]
            fb = sender.poll()
            if fb is not None:
                max_d = max(max_d, fb.trocar_distance)
                if (
                    auto_reenable
                    and fb.state is RobotState.HOLDING
                    and fb.fault is FaultCode.WATCHDOG
                    and t >= reenable_until + 0.1  # one handshake, then give it time to land
                    and not silent
                ):
                    reenable_until = t + reenable_s
                    reenables += 1
            if silence is not None and not back_from_silence and t >= silence[0] + silence[1]:
                back_from_silence = True  # coming back from the silence: re-enable
                reenable_until = t + reenable_s
                reenables += 1
            enable = t >= reenable_until
            rec_t[k] = t
            rec_p[k] = s.position
            rec_v[k] = np.zeros(3) if v is None else v
            rec_enable[k] = enable and not silent
            if silent:
                sender.flush()
                continue
            sender.send(s.position, v, enable=enable)
            if verbose and k % int(rate_hz) == 0 and sender.last_feedback is not None:
                f = sender.last_feedback
                print(
                    f"t={t:6.2f} s  state {f.state.name.lower():8s} D "
                    f"{f.trocar_distance * 1e3:7.3f} mm  tip {np.round(f.tip_in_base, 4)}"
                )
        if injector is not None:  # let the datagrams still held by the injector go out
            c = injector.config
            t_end = time.monotonic() + c.delay_s + c.jitter_s + c.reorder_delay_s + 0.01
            while injector.pending and time.monotonic() < t_end:
                sender.flush()
                time.sleep(0.5e-3)
        sender.poll()
    finally:
        sender.close()
    if record is not None:
        m = k + 1
        np.savez(record, t=rec_t[:m], position=rec_p[:m], velocity=rec_v[:m], enable=rec_enable[:m])
    rtt = np.asarray(sender.rtt_ns, float) * 1e-9
    return MasterStats(
        duration_s=duration_s,
        rate=rk.stats(),
        packets_sent=sender.sent,
        commands=sender.commands,
        faults=injector.counters() if injector else {},
        feedback_received=sender.feedback_received,
        feedback_dropped=sender.drop_counts(),
        rtt_median_s=float(np.median(rtt)) if rtt.size else float("nan"),
        rtt_p99_s=float(np.percentile(rtt, 99)) if rtt.size else float("nan"),
        reenables=reenables,
        last_state=sender.last_feedback.state.name.lower() if sender.last_feedback else "none",
        max_trocar_distance_m=max_d if sender.feedback_received else float("nan"),
        send_errors=sender.send_errors,
        handshakes=sender.handshakes,
        resyncs=sender.resyncs,
    )


def _wait_for_robot(sender: CommandSender, position, rate_hz, timeout_s, host, port) -> None:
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
