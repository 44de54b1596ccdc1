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

import socket
import time
from dataclasses import dataclass, field
from pathlib import Path as FilePath
from typing import NamedTuple

import numpy as np

from trocar.errors import ConfigurationError, TrocarError
from trocar.teleop.faults import FaultConfig, FaultInjector
from trocar.teleop.protocol import (
    Codec,
    CommandPacket,
    FaultCode,
    FeedbackPacket,
    PacketType,
    PacketValidator,
    RobotState,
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
    """Packs, numbers, timestamps and sends command packets; reads feedback. Non-blocking.

    ``sock``: a UDP socket (made if None). ``address``: the robot's ``(host, port)``.
    ``faults``: an optional ``FaultInjector`` on the outgoing path.
    """

    def __init__(self, codec: Codec, address, *, faults: FaultInjector | None = None, sock=None):
        self.codec = codec
        self.address = address
        self.faults = faults
        self.sock = sock or socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setblocking(False)
        self.sequence = 0
        self.sent = 0
        self.send_errors = 0
        self.feedback = PacketValidator(codec, expected=PacketType.FEEDBACK, max_age_ns=10**12)
        self.last_feedback: FeedbackPacket | None = None
        self.feedback_received = 0
        self.rtt_ns: list[int] = []

    def send(self, position, velocity=None, *, enable=True, clutch=False, now_ns=None) -> None:
        """Send the master position [m] (and velocity [m/s]) with the enable/clutch buttons."""
        now_ns = time.monotonic_ns() if now_ns is None else now_ns
        self.sequence += 1
        pkt = CommandPacket(
            self.sequence,
            now_ns,
            tuple(float(x) for x in position),
            (0.0, 0.0, 0.0) if velocity is None else tuple(float(x) for x in velocity),
            bool(enable),
            bool(clutch),
            velocity is not None,
        )
        data = self.codec.encode(pkt)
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

    def poll(self) -> FeedbackPacket | None:
        """Read every pending feedback datagram; returns the newest valid one (or None)."""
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
            acc = self.feedback.accept(data, now)
            if acc is not None:
                newest = acc.packet
                self.feedback_received += 1
                if newest.echo_sequence:
                    self.rtt_ns.append(now - newest.echo_master_time_ns)
        if newest is not None:
            self.last_feedback = newest
        return newest

    def close(self) -> None:
        self.sock.close()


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
            f"{self.max_trocar_distance_m * 1e3:.3f} mm, re-enables {self.reenables}"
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
        commands=sender.sequence,
        faults=injector.counters() if injector else {},
        feedback_received=sender.feedback_received,
        feedback_dropped=sender.feedback.drop_counts(),
        rtt_median_s=float(np.median(rtt)) if rtt.size else float("nan"),
        rtt_p99_s=float(np.percentile(rtt, 99)) if rtt.size else float("nan"),
        reenables=reenables,
        last_state=sender.last_feedback.state.name.lower() if sender.last_feedback else "none",
        max_trocar_distance_m=max_d if sender.feedback_received else float("nan"),
        send_errors=sender.send_errors,
    )


def _wait_for_robot(sender: CommandSender, position, rate_hz, timeout_s, host, port) -> None:
    """Send ``enable = 0`` commands until the robot answers; raise ``TeleopTimeoutError`` if not."""
    deadline = time.monotonic() + timeout_s
    period = 1.0 / rate_hz
    while time.monotonic() < deadline:
        sender.send(position, enable=False)
        if sender.poll() is not None:
            return
        time.sleep(max(period, 1e-3))
    raise TeleopTimeoutError(
        f"no feedback from the robot at {host}:{port} within {timeout_s:g} s: is `trocar serve` "
        "running on that port, with the same key (--key-file / $TROCAR_TELEOP_KEY)? "
        "Dropped feedback: "
        + str({k: v for k, v in sender.feedback.drop_counts().items() if v} or "none")
    )
