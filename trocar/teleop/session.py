"""The robot side of the handshake: which master session drives the robot, and which packets count.

``SessionGate.receive(datagram, address, rx_ns)`` is called for every datagram the robot reads. It
never raises. It answers a valid HELLO with a WELCOME that opens a *pending* session (a fresh
random 64-bit id), and passes on the commands of the *active* session that survive the sequence
window and the freshness check. A pending session becomes the active one with its first valid
command, and only when the active session has been silent (no accepted command) for
``takeover_after_ns``: a new master process takes over from one that stopped, never from one that
is still streaming. Everything else is dropped and counted once under its ``DropReason``.

What this buys (the threat model is in ``docs/teleop_protocol.md``):

- a command captured in one session is ``unknown_session`` in every other, including the
  sessions of a restarted server (the ids are random);
- a replayed HELLO opens a pending session that no one can use without the key: the live master
  is not disturbed;
- the clock offset of each session is bounded from below by its handshake: the session id is
  fresh, so every command of the session was made after the WELCOME was sent (``ClockCheck``);
- a session whose sequence numbers were spent, or whose master clock jumped, is replaced by a new
  handshake; nothing locks a master out beyond the takeover time.
"""

from __future__ import annotations

import os
from collections import OrderedDict
from dataclasses import dataclass, field
from typing import NamedTuple

from trocar.errors import ConfigurationError
from trocar.teleop.protocol import (
    Accepted,
    ClockCheck,
    Codec,
    CommandPacket,
    DropReason,
    HelloPacket,
    PacketType,
    SequenceWindow,
    WelcomePacket,
    check_stream,
    new_counts,
)

_ROBOT_SIDE = frozenset((PacketType.COMMAND, PacketType.HELLO))

Address = tuple[str, int]
"""A UDP peer: (host, port)."""


class GateResult(NamedTuple):
    """What one datagram gave."""

    command: Accepted[CommandPacket] | None = None
    """An accepted command of the active session."""
    reply: bytes | None = None
    """A WELCOME to send back to the datagram's address."""
    new_session: bool = False
    """This command opened a new active session (the safety chain must demand an enable edge)."""


@dataclass
class _Pending:
    session: int
    welcome_ns: int
    """Robot clock when the WELCOME was made [ns]."""


@dataclass
class _Active:
    session: int
    window: SequenceWindow
    clock: ClockCheck
    last_accept_ns: int
    address: Address | None = None
    feedback_sequence: int = 0


@dataclass
class SessionGate:
    """Sessions, handshake and per-session checks of the robot side.

    Times on the robot's monotonic clock [ns]. ``max_age_ns``: the stale threshold.
    ``takeover_after_ns``: silence of the active session after which a new one may take over
    (the watchdog timeout). ``handshake_timeout_ns``: a pending session expires when no valid
    command arrives this long after its WELCOME. ``max_pending``: pending sessions kept (the
    oldest is forgotten: a new master's handshake survives up to that many other HELLOs within its
    round trip). ``hello_memory``: HELLO nonces remembered, a repeated one is a
    ``duplicate``.
    """

    codec: Codec
    max_age_ns: int = 100_000_000
    takeover_after_ns: int = 30_000_000
    handshake_timeout_ns: int = 1_000_000_000
    future_tolerance_ns: int = 2_000_000
    window: int = 64
    drift_ppm: float = 200.0
    max_pending: int = 64
    hello_memory: int = 1024
    counts: dict[DropReason, int] = field(default_factory=new_counts)
    accepted: int = 0
    """Commands accepted."""
    hellos: int = 0
    """Valid, new HELLOs (each answered with a WELCOME)."""
    sessions_started: int = 0
    active: _Active | None = None
    v1_address: Address | None = None
    """Source of the latest protocol-version-1 datagram (an old master), for one warning."""

    def __post_init__(self) -> None:
        for name in ("max_age_ns", "takeover_after_ns", "handshake_timeout_ns"):
            if getattr(self, name) <= 0:
                raise ConfigurationError(f"{name} must be > 0, got {getattr(self, name)}")
        self._pending: OrderedDict[int, _Pending] = OrderedDict()
        self._nonces: OrderedDict[bytes, None] = OrderedDict()
        self._welcome_seq = 0

    # -- reading -------------------------------------------------------------------------------
    @property
    def dropped(self) -> int:
        return sum(self.counts.values())

    def drop_counts(self) -> dict[str, int]:
        return {r.value: n for r, n in self.counts.items()}

    @property
    def session(self) -> int | None:
        """The active session id (None before the first)."""
        return None if self.active is None else self.active.session

    def live(self, now_ns: int) -> bool:
        """Whether the active session accepted a command within the takeover time."""
        a = self.active
        return a is not None and now_ns - a.last_accept_ns < self.takeover_after_ns

    def discard(self, n: int = 1) -> None:
        """Count ``n`` datagrams discarded unread (queued before the robot was ready)."""
        self.counts[DropReason.BEFORE_READY] += n

    # -- the one entry point ---------------------------------------------------------------------
    def receive(self, datagram: bytes, address: Address, rx_ns: int) -> GateResult:
        """Handle one datagram read at ``rx_ns`` from ``address``. Never raises."""
        try:
            result = self._receive(datagram, address, rx_ns)
        except Exception:  # noqa: BLE001 — the receive loop must never see an exception
            result = DropReason.INTERNAL
        if isinstance(result, DropReason):
            self.counts[result] += 1
            return GateResult()
        return result

    def _receive(self, datagram: bytes, address: Address, rx_ns: int) -> GateResult | DropReason:
        packet = self.codec.decode(datagram, _ROBOT_SIDE)
        if isinstance(packet, DropReason):
            if packet is DropReason.BAD_VERSION and datagram[4:5] == b"\x01":
                self.v1_address = address  # an old master: the loop says so once
            return packet
        if isinstance(packet, HelloPacket):
            return self._hello(packet, rx_ns)
        assert isinstance(packet, CommandPacket)
        a = self.active
        if a is not None and packet.session == a.session:
            got = check_stream(packet, a.session, a.window, a.clock, rx_ns)
            if isinstance(got, DropReason):
                return got
            a.last_accept_ns = rx_ns
            a.address = address
            self.accepted += 1
            return GateResult(command=got)
        return self._first_command(packet, address, rx_ns)

    def _hello(self, hello: HelloPacket, rx_ns: int) -> GateResult | DropReason:
        if hello.nonce in self._nonces:
            return DropReason.DUPLICATE
        self._nonces[hello.nonce] = None
        while len(self._nonces) > self.hello_memory:
            self._nonces.popitem(last=False)
        session = 0
        while session == 0 or session in self._pending or session == self.session:
            session = int.from_bytes(os.urandom(8), "little")
        self._welcome_seq += 1
        self._pending[session] = _Pending(session, rx_ns)
        while len(self._pending) > self.max_pending:
            self._pending.popitem(last=False)
        self.hellos += 1
        welcome = WelcomePacket(
            session,
            self._welcome_seq,
            rx_ns,
            hello.nonce,
            hello.master_time_ns,
            busy=self.live(rx_ns),
        )
        return GateResult(reply=self.codec.encode(welcome))

    def _first_command(
        self, cmd: CommandPacket, address: Address, rx_ns: int
    ) -> GateResult | DropReason:
        pending = self._pending.get(cmd.session)
        if pending is None:
            return DropReason.UNKNOWN_SESSION
        if rx_ns - pending.welcome_ns > self.handshake_timeout_ns:
            del self._pending[cmd.session]
            return DropReason.UNKNOWN_SESSION
        if self.live(rx_ns):
            return DropReason.SESSION_BUSY
        # Every command of the session was made after its WELCOME: θ ≥ welcome time − its stamp.
        clock = ClockCheck(
            pending.welcome_ns - cmd.master_time_ns,
            pending.welcome_ns,
            self.max_age_ns,
            self.future_tolerance_ns,
            self.drift_ppm,
        )
        window = SequenceWindow(self.window)
        got = check_stream(cmd, cmd.session, window, clock, rx_ns)
        if isinstance(got, DropReason):
            return got
        del self._pending[cmd.session]
        self.active = _Active(cmd.session, window, clock, rx_ns, address)
        self.sessions_started += 1
        self.accepted += 1
        return GateResult(command=got, new_session=True)

    def counters(self) -> dict[str, int]:
        return {
            "hellos": self.hellos,
            "sessions_started": self.sessions_started,
            "pending_sessions": len(self._pending),
        }
