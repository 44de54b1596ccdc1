"""The teleoperation wire protocol: versioned, authenticated binary packets over UDP.

Two packet types, both little-endian, laid out with ``struct`` (the layout, units and the
validation order are documented in ``docs/teleop_protocol.md``):

- ``CommandPacket`` (master → robot): the master's tip position [m] (optionally velocity [m/s]),
  enable / clutch / velocity-valid flags.
- ``FeedbackPacket`` (robot → master): the echo of the last applied command, the measured tip [m],
  the trocar distance D [m], a trocar force [N] for force rendering, the robot state and a fault
  code.

Every packet is ``header ‖ payload ‖ tag``: ``tag`` is HMAC-SHA256 over ``header ‖ payload`` with a
pre-shared key, truncated to ``tag_size`` bytes (16 by default, as HMAC-SHA-256-128 of RFC 4868).

``PacketValidator`` is what a receiving loop uses: ``accept(datagram, receive_time_ns)`` returns the
packet or ``None``, never raises, and counts every rejected datagram exactly once under one reason
(``DropReason``).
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
VERSION = 1
"""Protocol version carried in every header; a receiver drops any other value."""

HEADER = struct.Struct("<4sBBHQq")
"""magic (4s), version (u8), type (u8), reserved (u16, 0), sequence (u64), sender time [ns] (i64)."""
COMMAND_PAYLOAD = struct.Struct("<3d3dB7x")
"""position [m] (3 f64), velocity [m/s] (3 f64), flags (u8), 7 padding bytes."""
FEEDBACK_PAYLOAD = struct.Struct("<Qq3d3d d 3d BBH4x")
"""echo sequence (u64), echo master time [ns] (i64), measured tip [m] (3 f64), reference tip [m]
(3 f64), trocar distance D [m] (f64), trocar force [N] (3 f64), state (u8), fault (u8), reserved
(u16), 4 padding bytes."""

DEFAULT_TAG_SIZE = 16
"""Bytes of the HMAC-SHA256 tag kept on the wire (128 bits)."""
MIN_TAG_SIZE = 16
MAX_TAG_SIZE = 32
MAX_DATAGRAM = 512
"""Datagrams longer than this are dropped as oversized before anything else is read [bytes]."""
MIN_KEY_SIZE = 16
"""Shortest pre-shared key accepted [bytes]."""

FLAG_ENABLE = 0x01
FLAG_CLUTCH = 0x02
FLAG_VELOCITY_VALID = 0x04
_KNOWN_COMMAND_FLAGS = FLAG_ENABLE | FLAG_CLUTCH | FLAG_VELOCITY_VALID


class PacketType(enum.IntEnum):
    COMMAND = 1
    FEEDBACK = 2


class RobotState(enum.IntEnum):
    """What the robot side is doing, reported in every feedback packet."""

    WAITING = 0
    """Powered, holding its start posture, waiting for the master to enable."""
    RUNNING = 1
    """Following the master."""
    HOLDING = 2
    """Holding still (watchdog, master disabled); resumes on re-enable."""
    FAULT = 3
    """Stopped on a fault (see ``FaultCode``); needs a restart."""


class FaultCode(enum.IntEnum):
    NONE = 0
    WATCHDOG = 1
    """No valid command for longer than the watchdog timeout."""
    DISABLED = 2
    """The master cleared its enable bit."""
    CONTROL = 3
    """The control law or the plant failed (non-finite torque, divergence)."""
    WORKSPACE = 4
    """Reserved: the command left the workspace (commands are clamped, not faulted, in v1)."""


_PAYLOADS = {PacketType.COMMAND: COMMAND_PAYLOAD, PacketType.FEEDBACK: FEEDBACK_PAYLOAD}

Vec3 = tuple[float, float, float]


class CommandPacket(NamedTuple):
    """Master → robot. Positions are the master device's, in axes aligned with the robot base."""

    sequence: int
    """Strictly increasing per master session (u64)."""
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


class FeedbackPacket(NamedTuple):
    """Robot → master."""

    sequence: int
    """Robot's own feedback counter (u64)."""
    robot_time_ns: int
    """Robot's monotonic clock [ns]."""
    echo_sequence: int
    """Sequence of the last command the robot accepted (0 before any)."""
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


Packet = CommandPacket | FeedbackPacket


class DropReason(enum.Enum):
    """Why a datagram was dropped; ``PacketValidator.counts`` has one counter per reason."""

    TRUNCATED = "truncated"
    """Shorter than the header + tag or than its type's size."""
    OVERSIZED = "oversized"
    """Longer than ``MAX_DATAGRAM`` or than its type's size."""
    BAD_MAGIC = "bad_magic"
    BAD_VERSION = "bad_version"
    BAD_TYPE = "bad_type"
    """Unknown type, or a type this receiver does not expect (feedback sent to the robot)."""
    UNAUTHENTICATED = "unauthenticated"
    """HMAC tag wrong: wrong key, corrupted or forged packet."""
    MALFORMED = "malformed"
    """Authenticated but with reserved bits/fields set or a non-boolean field."""
    NON_FINITE = "non_finite"
    """NaN or infinity in a float field."""
    DUPLICATE = "duplicate"
    """A sequence number already accepted (replay or network duplication)."""
    OUT_OF_ORDER = "out_of_order"
    """Older than the newest accepted sequence (late reordering, or a replay past the window)."""
    STALE = "stale"
    """Delayed more than ``max_age_ns`` beyond the smallest delay seen so far."""
    INTERNAL = "internal"
    """An unexpected exception inside the validator (a bug; counted rather than raised)."""


def load_key(*, key_file: str | None = None, env_var: str | None = "TROCAR_TELEOP_KEY") -> bytes:
    """The pre-shared key from ``key_file`` (raw bytes, trailing newline stripped) or ``env_var``.

    Raises ``ConfigurationError`` when neither gives a key of at least ``MIN_KEY_SIZE`` bytes.
    """
    key: bytes | None = None
    if key_file:
        try:
            with open(key_file, "rb") as fh:
                key = fh.read().rstrip(b"\r\n")
        except OSError as exc:
            raise ConfigurationError(f"cannot read the key file {key_file!r}: {exc}") from exc
    elif env_var and os.environ.get(env_var):
        key = os.environ[env_var].encode()
    if key is None:
        raise ConfigurationError(
            f"no teleoperation key: give --key-file FILE or set ${env_var} "
            f"(for example: head -c 32 /dev/urandom | base64 > key.txt)"
        )
    check_key(key)
    return key


def check_key(key: bytes) -> bytes:
    if not isinstance(key, bytes | bytearray) or len(key) < MIN_KEY_SIZE:
        raise ConfigurationError(
            f"the teleoperation key must be at least {MIN_KEY_SIZE} bytes "
            f"(got {len(key) if isinstance(key, bytes | bytearray) else type(key).__name__})"
        )
    return bytes(key)


class Codec:
    """Encodes packets and checks their framing and tag. Stateless apart from the key.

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
        """The datagram for ``packet``; raises ``ProtocolError`` for non-finite or out-of-range fields."""
        try:
            if isinstance(packet, CommandPacket):
                _check_finite(packet.position_in_base, "position_in_base")
                _check_finite(packet.velocity_in_base, "velocity_in_base")
                flags = (
                    (FLAG_ENABLE if packet.enable else 0)
                    | (FLAG_CLUTCH if packet.clutch else 0)
                    | (FLAG_VELOCITY_VALID if packet.velocity_valid else 0)
                )
                header = HEADER.pack(
                    MAGIC, VERSION, PacketType.COMMAND, 0, packet.sequence, packet.master_time_ns
                )
                payload = COMMAND_PAYLOAD.pack(
                    *packet.position_in_base, *packet.velocity_in_base, flags
                )
            elif isinstance(packet, FeedbackPacket):
                _check_finite(packet.tip_in_base, "tip_in_base")
                _check_finite(packet.reference_in_base, "reference_in_base")
                _check_finite((packet.trocar_distance,), "trocar_distance")
                _check_finite(packet.trocar_force_in_base, "trocar_force_in_base")
                header = HEADER.pack(
                    MAGIC, VERSION, PacketType.FEEDBACK, 0, packet.sequence, packet.robot_time_ns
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
                )
            else:
                raise ProtocolError(f"cannot encode a {type(packet).__name__}")
        except struct.error as exc:
            raise ProtocolError(f"cannot encode {packet!r}: {exc}") from exc
        body = header + payload
        return body + self.tag(body)

    # -- decoding (the receiving side: never raises, returns a reason) -------------------------
    def decode(self, datagram: bytes, expected: PacketType | None = None) -> Packet | DropReason:
        """The packet in ``datagram``, or the ``DropReason`` it fails on. Never raises.

        Checks, in this order: length bounds, magic, version, type (and ``expected``), exact length
        for the type, the HMAC tag, reserved fields, finiteness. Sequence and age are checked by
        ``PacketValidator``, which holds the state they need.
        """
        try:
            return self._decode(datagram, expected)
        except Exception:  # noqa: BLE001 — the receive loop must never see an exception
            return DropReason.INTERNAL

    def _decode(self, datagram: bytes, expected: PacketType | None) -> Packet | DropReason:
        n = len(datagram)
        if n > MAX_DATAGRAM:
            return DropReason.OVERSIZED
        if n < HEADER.size + self.tag_size:
            return DropReason.TRUNCATED
        magic, version, ptype, reserved, sequence, time_ns = HEADER.unpack_from(datagram, 0)
        if magic != MAGIC:
            return DropReason.BAD_MAGIC
        if version != VERSION:
            return DropReason.BAD_VERSION
        if ptype not in _PAYLOADS or (expected is not None and ptype != expected):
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
        if reserved != 0:
            return DropReason.MALFORMED
        if ptype is PacketType.COMMAND:
            v = COMMAND_PAYLOAD.unpack_from(datagram, HEADER.size)
            flags = v[6]
            if flags & ~_KNOWN_COMMAND_FLAGS:
                return DropReason.MALFORMED
            if not all(math.isfinite(x) for x in v[:6]):
                return DropReason.NON_FINITE
            return CommandPacket(
                sequence,
                time_ns,
                (v[0], v[1], v[2]),
                (v[3], v[4], v[5]),
                bool(flags & FLAG_ENABLE),
                bool(flags & FLAG_CLUTCH),
                bool(flags & FLAG_VELOCITY_VALID),
            )
        v = FEEDBACK_PAYLOAD.unpack_from(datagram, HEADER.size)
        state, fault, reserved2 = v[12], v[13], v[14]
        if reserved2 != 0 or state not in _STATES or fault not in _FAULTS:
            return DropReason.MALFORMED
        if not all(math.isfinite(x) for x in v[2:12]):
            return DropReason.NON_FINITE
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
        )


_STATES = frozenset(int(s) for s in RobotState)
_FAULTS = frozenset(int(f) for f in FaultCode)


def _check_finite(values, name: str) -> None:
    if not all(math.isfinite(float(x)) for x in values):
        raise ProtocolError(f"{name} must be finite, got {tuple(values)}")


class Accepted(NamedTuple):
    """A packet that passed every check, with what the receiver measured about it."""

    packet: Packet
    receive_time_ns: int
    """Receiver's monotonic clock when the datagram was read [ns]."""
    excess_delay_ns: int
    """Delay beyond the smallest delay seen so far (≥ 0) [ns]; see ``PacketValidator``."""


@dataclass
class PacketValidator:
    """Stateful check of a stream of datagrams from one sender: framing, tag, sequence, age.

    ``accept`` never raises: it returns ``Accepted`` or ``None``, and counts every rejected
    datagram exactly once in ``counts[reason]``.

    **Sequence.** The newest accepted sequence and a bitmap of the ``window`` sequences below it are
    kept (as in IPsec's anti-replay window): a sequence seen before is a ``DUPLICATE``; an older,
    unseen one is ``OUT_OF_ORDER`` (dropped too: teleoperation wants the latest command, a late
    one would move the robot backwards).

    **Age.** The two clocks differ by an unknown offset, so the age of a packet cannot be read
    directly. The validator keeps ``offset_ns`` = the smallest ``receive_time − sender_time`` seen
    (= clock offset + the smallest one-way delay) and calls a packet ``STALE`` when its own
    ``receive_time − sender_time`` exceeds that by more than ``max_age_ns``. A constant delay is
    thus invisible (it cannot be told from a clock offset without a synchronisation handshake);
    what is caught is a packet held up beyond the best path by more than ``max_age_ns``. To follow a
    clock drift, the minimum relaxes upwards by ``drift_ppm`` of the elapsed receive time.
    """

    codec: Codec
    expected: PacketType = PacketType.COMMAND
    max_age_ns: int = 100_000_000
    """Largest excess delay accepted [ns] (default 100 ms)."""
    window: int = 64
    """Sequences below the newest remembered for duplicate detection."""
    drift_ppm: float = 200.0
    """Clock drift allowed between sender and receiver [µs/s]."""
    counts: dict[DropReason, int] = field(default_factory=lambda: {r: 0 for r in DropReason})
    accepted: int = 0
    newest_sequence: int | None = None
    offset_ns: int | None = None
    _seen: int = 0  # bit i set: newest_sequence - i was accepted
    _last_receive_ns: int | None = None

    def __post_init__(self) -> None:
        if self.max_age_ns <= 0:
            raise ConfigurationError(f"max_age_ns must be > 0, got {self.max_age_ns}")
        if not 1 <= self.window <= 4096:
            raise ConfigurationError(f"window must be in [1, 4096], got {self.window}")

    @property
    def dropped(self) -> int:
        return sum(self.counts.values())

    def drop_counts(self) -> dict[str, int]:
        """``{reason: count}`` with string keys, for printing and JSON."""
        return {r.value: n for r, n in self.counts.items()}

    def accept(self, datagram: bytes, receive_time_ns: int) -> Accepted | None:
        try:
            result = self._accept(datagram, receive_time_ns)
        except Exception:  # noqa: BLE001 — never raise in the receive loop
            result = DropReason.INTERNAL
        if isinstance(result, DropReason):
            self.counts[result] += 1
            return None
        self.accepted += 1
        return result

    def _accept(self, datagram: bytes, receive_time_ns: int) -> Accepted | DropReason:
        packet = self.codec.decode(datagram, self.expected)
        if isinstance(packet, DropReason):
            return packet
        seq = packet.sequence
        # -- sequence -----------------------------------------------------------------------
        newest = self.newest_sequence
        if newest is not None and seq <= newest:
            back = newest - seq
            if back < self.window and (self._seen >> back) & 1:
                return DropReason.DUPLICATE
            return DropReason.OUT_OF_ORDER
        # -- age ----------------------------------------------------------------------------
        sender_ns = (
            packet.master_time_ns if isinstance(packet, CommandPacket) else packet.robot_time_ns
        )
        delay_ns = receive_time_ns - sender_ns  # clock offset + one-way delay
        offset = self.offset_ns
        if offset is not None and self._last_receive_ns is not None:
            elapsed = max(0, receive_time_ns - self._last_receive_ns)
            offset += int(elapsed * self.drift_ppm * 1e-6)
        if offset is None or delay_ns < offset:
            offset = delay_ns
        excess = delay_ns - offset
        self.offset_ns = offset
        self._last_receive_ns = receive_time_ns
        if excess > self.max_age_ns:
            return DropReason.STALE
        # -- accepted: advance the window -----------------------------------------------------
        if newest is None:
            self._seen = 1
        else:
            shift = seq - newest
            self._seen = (
                ((self._seen << shift) | 1) & ((1 << self.window) - 1) if shift < self.window else 1
            )
        self.newest_sequence = seq
        return Accepted(packet, receive_time_ns, excess)
