"""The teleoperation wire protocol (version 2): authenticated binary packets over UDP, in sessions.

Four packet types, little-endian, laid out with ``struct`` (layout, units, bounds and the
validation order are documented in ``docs/teleop_protocol.md``):

- ``HelloPacket`` (master → robot): asks for a session, carries a fresh random nonce.
- ``WelcomePacket`` (robot → master): the robot's answer: a fresh random session id, the echo of
  the nonce (so the master knows the answer is not a replay), whether another master holds the
  robot.
- ``CommandPacket`` (master → robot): the master's tip position [m] (optionally velocity [m/s]),
  enable / clutch / velocity-valid flags, in the session the robot gave.
- ``FeedbackPacket`` (robot → master): the echo of the last applied command, the measured tip [m],
  the trocar distance D [m], a trocar force [N] for force rendering, the robot state and a fault
  code.

Every packet is ``header ‖ payload ‖ tag``: ``tag`` is HMAC-SHA256 over ``header ‖ payload`` with a
pre-shared key, truncated to ``tag_size`` bytes (16 by default, as HMAC-SHA-256-128 of RFC 4868).
The header carries the session id, so a packet authenticated in one session is worthless in any
other.

``Codec`` frames and checks single datagrams; ``SequenceWindow`` and ``ClockCheck`` hold what a
stream of them needs (replay window, freshness); ``PacketValidator`` puts them together for one
session (the master reading feedback). The robot side, which handles several candidate sessions,
is ``trocar.teleop.session.SessionGate``.
"""

from __future__ import annotations

import enum
import hashlib
import hmac
import math
import os
import struct
from dataclasses import dataclass, field
from typing import NamedTuple

from trocar.errors import ConfigurationError, ProtocolError

MAGIC = b"TRCR"
"""First four bytes of every packet."""
VERSION = 2
"""Protocol version carried in every header; a receiver drops any other value (``bad_version``)."""

HEADER = struct.Struct("<4sBBHQQq")
"""magic (4s), version (u8), type (u8), reserved (u16, 0), session (u64), sequence (u64), sender
time [ns] (i64): 32 bytes."""
COMMAND_PAYLOAD = struct.Struct("<3d3dB7s")
"""position [m] (3 f64), velocity [m/s] (3 f64), flags (u8), 7 zero bytes: 56 bytes."""
FEEDBACK_PAYLOAD = struct.Struct("<Qq3d3dd3dBBH4s")
"""echo sequence (u64), echo master time [ns] (i64), measured tip [m] (3 f64), reference tip [m]
(3 f64), trocar distance D [m] (f64), trocar force [N] (3 f64), state (u8), fault (u8), reserved
(u16), 4 zero bytes: 104 bytes."""
HELLO_PAYLOAD = struct.Struct("<16s16s")
"""master nonce (16 random bytes), 16 zero bytes: 32 bytes (as large as the answer, so that a
HELLO never buys a larger reply)."""
WELCOME_PAYLOAD = struct.Struct("<16sqB7s")
"""echo of the master nonce (16s), echo of the HELLO's time [ns] (i64), flags (u8: bit 0 busy),
7 zero bytes: 32 bytes."""

DEFAULT_TAG_SIZE = 16
"""Bytes of the HMAC-SHA256 tag kept on the wire (128 bits)."""
MIN_TAG_SIZE = 16
MAX_TAG_SIZE = 32
MAX_DATAGRAM = 512
"""Datagrams longer than this are dropped as oversized before anything else is read [bytes]."""
MIN_KEY_SIZE = 16
"""Shortest pre-shared key accepted [bytes]."""
NONCE_SIZE = 16
"""Bytes of the HELLO nonce."""

MAX_POSITION_M = 10.0
"""Largest |component| of a position on the wire [m]; beyond it a packet is ``out_of_range``."""
MAX_SPEED_M_S = 10.0
"""Largest |component| of a command velocity [m/s]; beyond it a packet is ``out_of_range``."""
MAX_FORCE_N = 1e6
"""Largest |component| of a feedback force [N]."""
MAX_SEQUENCE_JUMP = 2**32
"""Largest step of the sequence number over the newest accepted one (and largest first sequence
of a session); beyond it a packet is ``sequence_jump``: 50 days of commands at 1 kHz, so that no
single packet can exhaust the 64-bit sequence space."""

FLAG_ENABLE = 0x01
FLAG_CLUTCH = 0x02
FLAG_VELOCITY_VALID = 0x04
_KNOWN_COMMAND_FLAGS = FLAG_ENABLE | FLAG_CLUTCH | FLAG_VELOCITY_VALID
WELCOME_BUSY = 0x01
"""WELCOME flag: another master session holds the robot; this one takes over once it falls
silent for the takeover time."""


class PacketType(enum.IntEnum):
    COMMAND = 1
    FEEDBACK = 2
    HELLO = 3
    WELCOME = 4


class RobotState(enum.IntEnum):
    """What the robot side is doing, reported in every feedback packet."""

    WAITING = 0
    """Powered, holding its start posture, waiting for the master to enable."""
    RUNNING = 1
    """Following the master."""
    HOLDING = 2
    """Holding still (watchdog, master disabled, clutch, workspace, control); resumes on re-enable."""
    FAULT = 3
    """Stopped for good (the simulated plant diverged, the backend failed); needs a restart."""


class FaultCode(enum.IntEnum):
    NONE = 0
    WATCHDOG = 1
    """No valid command for longer than the watchdog timeout."""
    DISABLED = 2
    """The master cleared its enable bit."""
    CONTROL = 3
    """The control law failed (raised, non-finite torque, torque beyond the limits): safe hold."""
    WORKSPACE = 4
    """A command's target lay beyond the workspace and its margin: hold until re-enabled."""


_PAYLOADS = {
    PacketType.COMMAND: COMMAND_PAYLOAD,
    PacketType.FEEDBACK: FEEDBACK_PAYLOAD,
    PacketType.HELLO: HELLO_PAYLOAD,
    PacketType.WELCOME: WELCOME_PAYLOAD,
}

Vec3 = tuple[float, float, float]


class CommandPacket(NamedTuple):
    """Master → robot. Positions are the master device's, in axes aligned with the robot base."""

    sequence: int
    """Strictly increasing within the session, from 1 (u64)."""
    master_time_ns: int
    """Master's monotonic clock when the packet was made [ns]; only differences are used."""
    position_in_base: Vec3
    """Master handle position, mapped to robot-base axes (before scaling and clutch) [m]."""
    velocity_in_base: Vec3 = (0.0, 0.0, 0.0)
    """Master handle velocity [m/s]; meaningful only when ``velocity_valid``."""
    enable: bool = True
    """Deadman / enable: the robot moves only while set; a rising edge (re)engages."""
    clutch: bool = False
    """While set the robot holds and the master may be repositioned; on release re-anchors."""
    velocity_valid: bool = False
    """``velocity_in_base`` is filled in."""
    session: int = 0
    """The session id the robot's WELCOME gave (u64, non-zero)."""


class FeedbackPacket(NamedTuple):
    """Robot → master."""

    sequence: int
    """Robot's feedback counter within the session, from 1 (u64)."""
    robot_time_ns: int
    """Robot's monotonic clock when the packet was made [ns]."""
    echo_sequence: int
    """Sequence of the last command the robot accepted in this session (0 before any)."""
    echo_master_time_ns: int
    """``master_time_ns`` of that command: the master gets the round trip from it [ns]."""
    tip_in_base: Vec3
    """Measured tip position [m]."""
    reference_in_base: Vec3
    """Smoothed tip reference given to the control law [m]."""
    trocar_distance: float
    """D, trocar point to the instrument line [m]."""
    trocar_force_in_base: Vec3
    """Virtual lateral force of the instrument on the abdominal wall, k_wall · (p_l − x_Tr) [N]."""
    state: RobotState = RobotState.RUNNING
    fault: FaultCode = FaultCode.NONE
    session: int = 0
    """The session this feedback belongs to (u64, non-zero)."""


class HelloPacket(NamedTuple):
    """Master → robot: asks for a session."""

    sequence: int
    """Master's HELLO counter, from 1 (u64)."""
    master_time_ns: int
    """Master's monotonic clock when the HELLO was made [ns]."""
    nonce: bytes
    """16 fresh random bytes; the WELCOME echoes them."""


class WelcomePacket(NamedTuple):
    """Robot → master: a new session."""

    session: int
    """The new session id: 64 random bits, never 0."""
    sequence: int
    """Robot's WELCOME counter (u64, from 1)."""
    robot_time_ns: int
    """Robot's monotonic clock when the WELCOME was made [ns]."""
    nonce: bytes
    """The HELLO's nonce."""
    echo_master_time_ns: int
    """The HELLO's ``master_time_ns`` [ns]."""
    busy: bool = False
    """Another master session holds the robot (see ``WELCOME_BUSY``)."""


Packet = CommandPacket | FeedbackPacket | HelloPacket | WelcomePacket


class DropReason(enum.Enum):
    """Why a datagram was dropped; every drop is counted once, under the first check it fails."""

    OVERSIZED = "oversized"
    """Longer than ``MAX_DATAGRAM`` or than its type's size."""
    TRUNCATED = "truncated"
    """Shorter than the header + tag or than its type's size."""
    BAD_MAGIC = "bad_magic"
    BAD_VERSION = "bad_version"
    """Another protocol version (a version-1 master among them)."""
    BAD_TYPE = "bad_type"
    """Unknown type, or a type this receiver does not expect (feedback sent to the robot)."""
    UNAUTHENTICATED = "unauthenticated"
    """HMAC tag wrong: wrong key, corrupted or forged packet."""
    MALFORMED = "malformed"
    """Authenticated but a reserved field, padding byte or unknown flag bit is not 0, a
    state/fault code is unknown, the sequence is 0, or the session field breaks its type's rule."""
    NON_FINITE = "non_finite"
    """NaN or infinity in a float field."""
    OUT_OF_RANGE = "out_of_range"
    """A finite value beyond the protocol's bounds (``MAX_POSITION_M``, ``MAX_SPEED_M_S``,
    ``MAX_FORCE_N``; a trocar distance below 0)."""
    UNKNOWN_SESSION = "unknown_session"
    """A session id this receiver did not give, or whose handshake expired."""
    SESSION_BUSY = "session_busy"
    """The first commands of a new session while another master session is still live."""
    SEQUENCE_JUMP = "sequence_jump"
    """A sequence more than ``MAX_SEQUENCE_JUMP`` beyond the newest accepted one."""
    DUPLICATE = "duplicate"
    """A sequence already accepted in this session, within the window (replay or duplication)."""
    OUT_OF_ORDER = "out_of_order"
    """Older than the newest accepted sequence and not a known duplicate."""
    FUTURE = "future"
    """Stamped later than the handshake allows: the sender's clock jumped forward, or a bug."""
    STALE = "stale"
    """Delayed more than ``max_age_ns`` beyond the fastest path seen in the session."""
    BEFORE_READY = "before_ready"
    """Queued on the socket before the robot side was ready; discarded unread."""
    INTERNAL = "internal"
    """An unexpected exception inside the validator (a bug; counted rather than raised)."""


def new_counts() -> dict[DropReason, int]:
    """One zero counter per drop reason."""
    return {r: 0 for r in DropReason}


def _is_text_key(data: bytes) -> bool:
    """Printable ASCII (a base64 or hex key, a passphrase) with one trailing newline."""
    body = data[:-2] if data.endswith(b"\r\n") else data[:-1] if data.endswith(b"\n") else None
    return body is not None and all(0x20 <= b < 0x7F for b in body)


def load_key(*, key_file: str | None = None, env_var: str | None = "TROCAR_TELEOP_KEY") -> bytes:
    """The pre-shared key from ``key_file`` or ``env_var``.

    A key file that is printable ASCII text ending in one newline (``base64 > key.txt``) loses that
    newline; any other file (raw random bytes) is used byte for byte, so a binary key ending in
    0x0A keeps it. The variable's value is used as UTF-8 bytes. Raises ``ConfigurationError``
    when neither gives a key of at least ``MIN_KEY_SIZE`` bytes.
    """
    key: bytes | None = None
    if key_file:
        try:
            with open(key_file, "rb") as fh:
                key = fh.read()
        except OSError as exc:
            raise ConfigurationError(f"cannot read the key file {key_file!r}: {exc}") from exc
        if _is_text_key(key):
            key = key.rstrip(b"\r\n")
    elif env_var and os.environ.get(env_var):
        key = os.environ[env_var].encode()
    if key is None:
        raise ConfigurationError(
            f"no teleoperation key: give --key-file FILE or set ${env_var} "
            f"(for example: head -c 32 /dev/urandom | base64 > key.txt)"
        )
    return check_key(key)


def check_key(key: bytes) -> bytes:
    if not isinstance(key, bytes | bytearray) or len(key) < MIN_KEY_SIZE:
        raise ConfigurationError(
            f"the teleoperation key must be at least {MIN_KEY_SIZE} bytes "
            f"(got {len(key) if isinstance(key, bytes | bytearray) else type(key).__name__})"
        )
    return bytes(key)


def _zero(n: int) -> bytes:
    return bytes(n)


class Codec:
    """Encodes packets and checks their framing, tag and field bounds. Stateless apart from the key.

    ``key``: the pre-shared key (≥ 16 bytes). ``tag_size``: HMAC bytes kept on the wire [16, 32];
    both sides must agree (it is not carried in the packet).
    """

    def __init__(self, key: bytes, tag_size: int = DEFAULT_TAG_SIZE) -> None:
        self._key = check_key(key)
        if not MIN_TAG_SIZE <= int(tag_size) <= MAX_TAG_SIZE:
            raise ConfigurationError(
                f"tag_size must be in [{MIN_TAG_SIZE}, {MAX_TAG_SIZE}] bytes, got {tag_size}"
            )
        self.tag_size = int(tag_size)
        self._mac = hmac.new(self._key, digestmod=hashlib.sha256)

    def size(self, packet_type: PacketType) -> int:
        """Datagram length of a packet of this type [bytes]."""
        return HEADER.size + _PAYLOADS[packet_type].size + self.tag_size

    def tag(self, body: bytes) -> bytes:
        mac = self._mac.copy()
        mac.update(body)
        return mac.digest()[: self.tag_size]

    # -- encoding (the sender side: bad values are programming errors, so they raise) ---------
    def encode(self, packet: Packet) -> bytes:
        """The datagram for ``packet``; raises ``ProtocolError`` for a field the receiver would
        refuse (non-finite, beyond the bounds, sequence 0, a bad session)."""
        try:
            header, payload = self._pack(packet)
        except struct.error as exc:
            raise ProtocolError(f"cannot encode {packet!r}: {exc}") from exc
        body = header + payload
        return body + self.tag(body)

    def _pack(self, packet: Packet) -> tuple[bytes, bytes]:
        if isinstance(packet, CommandPacket):
            _check_sequence(packet.sequence)
            _check_session(packet.session)
            _check_bounded(packet.position_in_base, MAX_POSITION_M, "position_in_base")
            _check_bounded(packet.velocity_in_base, MAX_SPEED_M_S, "velocity_in_base")
            flags = (
                (FLAG_ENABLE if packet.enable else 0)
                | (FLAG_CLUTCH if packet.clutch else 0)
                | (FLAG_VELOCITY_VALID if packet.velocity_valid else 0)
            )
            header = HEADER.pack(
                MAGIC,
                VERSION,
                PacketType.COMMAND,
                0,
                packet.session,
                packet.sequence,
                packet.master_time_ns,
            )
            payload = COMMAND_PAYLOAD.pack(
                *packet.position_in_base, *packet.velocity_in_base, flags, _zero(7)
            )
            return header, payload
        if isinstance(packet, FeedbackPacket):
            _check_sequence(packet.sequence)
            _check_session(packet.session)
            _check_bounded(packet.tip_in_base, MAX_POSITION_M, "tip_in_base")
            _check_bounded(packet.reference_in_base, MAX_POSITION_M, "reference_in_base")
            _check_bounded((packet.trocar_distance,), MAX_POSITION_M, "trocar_distance")
            _check_bounded(packet.trocar_force_in_base, MAX_FORCE_N, "trocar_force_in_base")
            header = HEADER.pack(
                MAGIC,
                VERSION,
                PacketType.FEEDBACK,
                0,
                packet.session,
                packet.sequence,
                packet.robot_time_ns,
            )
            payload = FEEDBACK_PAYLOAD.pack(
                packet.echo_sequence,
                packet.echo_master_time_ns,
                *packet.tip_in_base,
                *packet.reference_in_base,
                packet.trocar_distance,
                *packet.trocar_force_in_base,
                int(packet.state),
                int(packet.fault),
                0,
                _zero(4),
            )
            return header, payload
        if isinstance(packet, HelloPacket):
            _check_sequence(packet.sequence)
            _check_nonce(packet.nonce)
            header = HEADER.pack(
                MAGIC, VERSION, PacketType.HELLO, 0, 0, packet.sequence, packet.master_time_ns
            )
            return header, HELLO_PAYLOAD.pack(packet.nonce, _zero(16))
        if isinstance(packet, WelcomePacket):
            _check_sequence(packet.sequence)
            _check_session(packet.session)
            _check_nonce(packet.nonce)
            header = HEADER.pack(
                MAGIC,
                VERSION,
                PacketType.WELCOME,
                0,
                packet.session,
                packet.sequence,
                packet.robot_time_ns,
            )
            flags = WELCOME_BUSY if packet.busy else 0
            payload = WELCOME_PAYLOAD.pack(
                packet.nonce, packet.echo_master_time_ns, flags, _zero(7)
            )
            return header, payload
        raise ProtocolError(f"cannot encode a {type(packet).__name__}")

    # -- decoding (the receiving side: never raises, returns a reason) -------------------------
    def decode(
        self, datagram: bytes, expected: PacketType | frozenset | None = None
    ) -> Packet | DropReason:
        """The packet in ``datagram``, or the ``DropReason`` it fails on. Never raises.

        Checks, in this order: length bounds, magic, version, type (one of ``expected``), exact
        length for the type, the HMAC tag, reserved fields / padding / flags / sequence 0 / session
        rule, finiteness, bounds. Session, sequence window and age are checked by the stateful
        receivers, which hold the state they need.
        """
        try:
            return self._decode(datagram, expected)
        except Exception:  # noqa: BLE001 — the receive loop must never see an exception
            return DropReason.INTERNAL

    def _decode(self, datagram: bytes, expected) -> Packet | DropReason:
        n = len(datagram)
        if n > MAX_DATAGRAM:
            return DropReason.OVERSIZED
        if n < HEADER.size + self.tag_size:
            return DropReason.TRUNCATED
        magic, version, ptype, reserved, session, sequence, time_ns = HEADER.unpack_from(
            datagram, 0
        )
        if magic != MAGIC:
            return DropReason.BAD_MAGIC
        if version != VERSION:
            return DropReason.BAD_VERSION
        if isinstance(expected, PacketType):
            expected = frozenset((expected,))
        if ptype not in _PAYLOADS or (expected is not None and ptype not in expected):
            return DropReason.BAD_TYPE
        ptype = PacketType(ptype)
        size = self.size(ptype)
        if n < size:
            return DropReason.TRUNCATED
        if n > size:
            return DropReason.OVERSIZED
        body = datagram[: size - self.tag_size]
        if not hmac.compare_digest(self.tag(body), datagram[size - self.tag_size :]):
            return DropReason.UNAUTHENTICATED
        if reserved != 0 or sequence == 0 or (session == 0) != (ptype is PacketType.HELLO):
            return DropReason.MALFORMED
        v = _PAYLOADS[ptype].unpack_from(datagram, HEADER.size)
        if ptype is PacketType.COMMAND:
            return _command(session, sequence, time_ns, v)
        if ptype is PacketType.FEEDBACK:
            return _feedback(session, sequence, time_ns, v)
        if ptype is PacketType.HELLO:
            if any(v[1]):
                return DropReason.MALFORMED
            return HelloPacket(sequence, time_ns, v[0])
        if v[2] & ~WELCOME_BUSY or any(v[3]):
            return DropReason.MALFORMED
        return WelcomePacket(session, sequence, time_ns, v[0], v[1], bool(v[2] & WELCOME_BUSY))


def _command(session, sequence, time_ns, v) -> CommandPacket | DropReason:
    flags = v[6]
    if flags & ~_KNOWN_COMMAND_FLAGS or any(v[7]):
        return DropReason.MALFORMED
    if not all(math.isfinite(x) for x in v[:6]):
        return DropReason.NON_FINITE
    if any(abs(x) > MAX_POSITION_M for x in v[:3]) or any(abs(x) > MAX_SPEED_M_S for x in v[3:6]):
        return DropReason.OUT_OF_RANGE
    return CommandPacket(
        sequence,
        time_ns,
        (v[0], v[1], v[2]),
        (v[3], v[4], v[5]),
        bool(flags & FLAG_ENABLE),
        bool(flags & FLAG_CLUTCH),
        bool(flags & FLAG_VELOCITY_VALID),
        session,
    )


def _feedback(session, sequence, time_ns, v) -> FeedbackPacket | DropReason:
    state, fault, reserved2 = v[12], v[13], v[14]
    if reserved2 != 0 or any(v[15]) or state not in _STATES or fault not in _FAULTS:
        return DropReason.MALFORMED
    if not all(math.isfinite(x) for x in v[2:12]):
        return DropReason.NON_FINITE
    if (
        any(abs(x) > MAX_POSITION_M for x in v[2:9])
        or v[8] < 0
        or any(abs(x) > MAX_FORCE_N for x in v[9:12])
    ):
        return DropReason.OUT_OF_RANGE
    return FeedbackPacket(
        sequence,
        time_ns,
        v[0],
        v[1],
        (v[2], v[3], v[4]),
        (v[5], v[6], v[7]),
        v[8],
        (v[9], v[10], v[11]),
        RobotState(state),
        FaultCode(fault),
        session,
    )


_STATES = frozenset(int(s) for s in RobotState)
_FAULTS = frozenset(int(f) for f in FaultCode)


def _check_bounded(values, bound: float, name: str) -> None:
    if not all(math.isfinite(float(x)) for x in values):
        raise ProtocolError(f"{name} must be finite, got {tuple(values)}")
    if any(abs(float(x)) > bound for x in values):
        raise ProtocolError(f"{name} must lie within ±{bound:g} per component, got {tuple(values)}")


def _check_sequence(sequence: int) -> None:
    if not 1 <= int(sequence) < 2**64:
        raise ProtocolError(f"sequence must be in [1, 2**64), got {sequence}")


def _check_session(session: int) -> None:
    if not 1 <= int(session) < 2**64:
        raise ProtocolError(
            f"session must be the non-zero id of a WELCOME (connect first), got {session}"
        )


def _check_nonce(nonce: bytes) -> None:
    if not isinstance(nonce, bytes) or len(nonce) != NONCE_SIZE:
        raise ProtocolError(f"nonce must be {NONCE_SIZE} bytes, got {nonce!r}")


# -- stream state --------------------------------------------------------------------------------


@dataclass
class SequenceWindow:
    """The anti-replay window of one session (as IPsec's): the newest accepted sequence and a
    bitmap of the ``window`` sequences below it. ``check`` says what a sequence would be;
    ``commit`` records it once the packet passed every other check."""

    window: int = 64
    newest: int | None = None
    _seen: int = 0  # bit i set: newest - i was accepted

    def __post_init__(self) -> None:
        if not 1 <= self.window <= 4096:
            raise ConfigurationError(f"window must be in [1, 4096], got {self.window}")

    def check(self, seq: int) -> DropReason | None:
        newest = self.newest
        if newest is None:
            return DropReason.SEQUENCE_JUMP if seq > MAX_SEQUENCE_JUMP else None
        if seq <= newest:
            back = newest - seq
            if back < self.window and (self._seen >> back) & 1:
                return DropReason.DUPLICATE
            return DropReason.OUT_OF_ORDER
        if seq - newest > MAX_SEQUENCE_JUMP:
            return DropReason.SEQUENCE_JUMP
        return None

    def commit(self, seq: int) -> None:
        newest = self.newest
        if newest is None:
            self._seen = 1
        else:
            shift = seq - newest
            mask = (1 << self.window) - 1
            self._seen = ((self._seen << shift) | 1) & mask if shift < self.window else 1
        self.newest = seq


@dataclass
class ClockCheck:
    """Freshness of one session's packets, with the two clocks' offset bounded by the handshake.

    ``d = receive_time − sender_time`` is the clock offset θ plus the packet's one-way delay, so
    ``d ≥ θ``. The handshake gives a lower bound of θ (``lower_ns``, valid at ``origin_ns`` on
    the receiver's clock; it loosens by ``drift_ppm`` of the elapsed time): a packet with
    ``d < lower − tolerance`` cannot come from a sender whose clock runs straight (``FUTURE``), and
    never moves the estimate. The estimate ``offset_ns`` is the smallest ``d`` accepted (relaxed
    upwards by ``drift_ppm``, never below the bound); a packet with ``d − offset > max_age_ns`` is
    ``STALE``: held up beyond the fastest path seen by more than ``max_age_ns``.
    """

    lower_ns: int
    """Lower bound of θ (receiver clock − sender clock) from the handshake [ns]."""
    origin_ns: int
    """Receiver time at which ``lower_ns`` held [ns]."""
    max_age_ns: int = 100_000_000
    tolerance_ns: int = 2_000_000
    """Slack of the ``FUTURE`` check (clock reading granularity) [ns]."""
    drift_ppm: float = 200.0
    offset_ns: int | None = None
    _last_rx_ns: int | None = None

    def bound(self, rx_ns: int) -> int:
        """The lower bound of θ at receiver time ``rx_ns`` [ns]."""
        return self.lower_ns - int(max(0, rx_ns - self.origin_ns) * self.drift_ppm * 1e-6)

    def check(self, sender_ns: int, rx_ns: int) -> tuple[DropReason | None, int, int]:
        """(reason or None, the offset estimate to commit, the excess delay [ns])."""
        d = rx_ns - sender_ns
        lower = self.bound(rx_ns)
        if d < lower - self.tolerance_ns:
            return DropReason.FUTURE, self.offset_ns or 0, 0
        offset = self.offset_ns
        if offset is not None and self._last_rx_ns is not None:
            offset += int(max(0, rx_ns - self._last_rx_ns) * self.drift_ppm * 1e-6)
        if offset is None or d < offset:
            offset = d
        offset = max(offset, lower)
        excess = max(0, d - offset)
        if excess > self.max_age_ns:
            return DropReason.STALE, offset, excess
        return None, offset, excess

    def commit(self, offset_ns: int, rx_ns: int) -> None:
        self.offset_ns = offset_ns
        self._last_rx_ns = rx_ns


class Accepted(NamedTuple):
    """A packet that passed every check, with what the receiver measured about it."""

    packet: Packet
    receive_time_ns: int
    """Receiver's monotonic clock when the datagram was read [ns]."""
    excess_delay_ns: int
    """Delay beyond the fastest path seen in the session (≥ 0) [ns]; see ``ClockCheck``."""
    age_bound_ns: int = 0
    """Upper bound of the packet's true age from the handshake: ``d − lower bound`` [ns]. It
    includes the handshake's return path, so it is an over-estimate by up to one round trip."""


def sender_time_ns(packet: Packet) -> int:
    if isinstance(packet, CommandPacket | HelloPacket):
        return packet.master_time_ns
    return packet.robot_time_ns


@dataclass
class PacketValidator:
    """Stateful check of one session's stream from one sender: framing, tag, session, sequence, age.

    ``accept`` never raises: it returns ``Accepted`` or ``None``, and counts every rejected
    datagram exactly once in ``counts[reason]``. ``session``: the only session id accepted.
    ``clock_lower_ns`` / ``clock_origin_ns``: the handshake's bound of the clock offset (see
    ``ClockCheck``). Used by the master for the robot's feedback; the robot side uses
    ``trocar.teleop.session.SessionGate``, which runs one of these checks per session.
    """

    codec: Codec
    session: int
    clock_lower_ns: int
    clock_origin_ns: int
    expected: PacketType = PacketType.FEEDBACK
    max_age_ns: int = 100_000_000
    """Largest excess delay accepted [ns] (default 100 ms)."""
    window: int = 64
    """Sequences below the newest remembered for duplicate detection."""
    drift_ppm: float = 200.0
    """Clock drift allowed between sender and receiver [µs/s]."""
    counts: dict[DropReason, int] = field(default_factory=new_counts)
    accepted: int = 0

    def __post_init__(self) -> None:
        if self.max_age_ns <= 0:
            raise ConfigurationError(f"max_age_ns must be > 0, got {self.max_age_ns}")
        self.sequence = SequenceWindow(self.window)
        self.clock = ClockCheck(
            self.clock_lower_ns, self.clock_origin_ns, self.max_age_ns, drift_ppm=self.drift_ppm
        )

    @property
    def newest_sequence(self) -> int | None:
        return self.sequence.newest

    @property
    def dropped(self) -> int:
        return sum(self.counts.values())

    def drop_counts(self) -> dict[str, int]:
        """``{reason: count}`` with string keys, for printing and JSON."""
        return {r.value: n for r, n in self.counts.items()}

    def accept(self, datagram: bytes, receive_time_ns: int) -> Accepted | None:
        try:
            packet = self.codec.decode(datagram, self.expected)
            result = (
                packet
                if isinstance(packet, DropReason)
                else check_stream(packet, self.session, self.sequence, self.clock, receive_time_ns)
            )
        except Exception:  # noqa: BLE001 — never raise in the receive loop
            result = DropReason.INTERNAL
        if isinstance(result, DropReason):
            self.counts[result] += 1
            return None
        self.accepted += 1
        return result


def check_stream(
    packet: Packet, session: int, window: SequenceWindow, clock: ClockCheck, rx_ns: int
) -> Accepted | DropReason:
    """The session, sequence and freshness checks of one decoded packet; commits on success."""
    if getattr(packet, "session", None) != session:
        return DropReason.UNKNOWN_SESSION
    seq = packet.sequence
    reason = window.check(seq)
    if reason is not None:
        return reason
    sent = sender_time_ns(packet)
    reason, offset, excess = clock.check(sent, rx_ns)
    if reason is DropReason.STALE:
        clock.commit(offset, rx_ns)  # the estimate still follows the drift
    if reason is not None:
        return reason
    clock.commit(offset, rx_ns)
    window.commit(seq)
    return Accepted(packet, rx_ns, excess, max(0, rx_ns - sent - clock.bound(rx_ns)))
