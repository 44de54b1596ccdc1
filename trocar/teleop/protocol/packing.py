"""Packing: a packet record to its header and payload bytes, and payload values back to a record.

The sender side raises ``ProtocolError`` on a field the receiver would refuse (a programming
error); the receiver side never raises, it returns the ``DropReason`` of the first field check
that fails: reserved bytes, padding and unknown flag bits (``malformed``), then finiteness
(``non_finite``), then the protocol's bounds (``out_of_range``).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any

from trocar.errors import ProtocolError
from trocar.teleop.protocol.drops import DropReason
from trocar.teleop.protocol.packets import (
    CommandPacket,
    FeedbackPacket,
    HelloPacket,
    Packet,
    WelcomePacket,
)
from trocar.teleop.protocol.wire import (
    COMMAND_PAYLOAD,
    FAULT_CODES,
    FEEDBACK_PAYLOAD,
    FLAG_CLUTCH,
    FLAG_ENABLE,
    FLAG_VELOCITY_VALID,
    HEADER,
    HELLO_PAYLOAD,
    KNOWN_COMMAND_FLAGS,
    MAGIC,
    MAX_FORCE_N,
    MAX_POSITION_M,
    MAX_SPEED_M_S,
    NONCE_SIZE,
    STATE_CODES,
    VERSION,
    WELCOME_BUSY,
    WELCOME_PAYLOAD,
    FaultCode,
    PacketType,
    RobotState,
)

# -- the sender side: record → bytes -------------------------------------------------------------


def pack(packet: Packet) -> tuple[bytes, bytes]:
    """``(header, payload)`` of ``packet``; ``ProtocolError`` for a field the receiver would
    refuse (non-finite, beyond the bounds, sequence 0, a bad session or nonce)."""
    for cls, packer in _PACKERS:
        if isinstance(packet, cls):
            return packer(packet)
    raise ProtocolError(f"cannot encode a {type(packet).__name__}")


def _header(ptype: PacketType, session: int, sequence: int, time_ns: int) -> bytes:
    return HEADER.pack(MAGIC, VERSION, ptype, 0, session, sequence, time_ns)


def _pack_command(packet: CommandPacket) -> tuple[bytes, bytes]:
    _check_sequence(packet.sequence)
    _check_session(packet.session)
    _check_bounded(packet.position_in_base, MAX_POSITION_M, "position_in_base")
    _check_bounded(packet.velocity_in_base, MAX_SPEED_M_S, "velocity_in_base")
    flags = (
        (FLAG_ENABLE if packet.enable else 0)
        | (FLAG_CLUTCH if packet.clutch else 0)
        | (FLAG_VELOCITY_VALID if packet.velocity_valid else 0)
    )
    header = _header(PacketType.COMMAND, packet.session, packet.sequence, packet.master_time_ns)
    payload = COMMAND_PAYLOAD.pack(
        *packet.position_in_base, *packet.velocity_in_base, flags, bytes(7)
    )
    return header, payload


def _pack_feedback(packet: FeedbackPacket) -> tuple[bytes, bytes]:
    _check_sequence(packet.sequence)
    _check_session(packet.session)
    _check_bounded(packet.tip_in_base, MAX_POSITION_M, "tip_in_base")
    _check_bounded(packet.reference_in_base, MAX_POSITION_M, "reference_in_base")
    _check_bounded((packet.trocar_distance,), MAX_POSITION_M, "trocar_distance")
    _check_bounded(packet.trocar_force_in_base, MAX_FORCE_N, "trocar_force_in_base")
    header = _header(PacketType.FEEDBACK, packet.session, packet.sequence, packet.robot_time_ns)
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
        bytes(4),
    )
    return header, payload


def _pack_hello(packet: HelloPacket) -> tuple[bytes, bytes]:
    _check_sequence(packet.sequence)
    _check_nonce(packet.nonce)
    header = _header(PacketType.HELLO, 0, packet.sequence, packet.master_time_ns)
    return header, HELLO_PAYLOAD.pack(packet.nonce, bytes(16))


def _pack_welcome(packet: WelcomePacket) -> tuple[bytes, bytes]:
    _check_sequence(packet.sequence)
    _check_session(packet.session)
    _check_nonce(packet.nonce)
    header = _header(PacketType.WELCOME, packet.session, packet.sequence, packet.robot_time_ns)
    flags = WELCOME_BUSY if packet.busy else 0
    payload = WELCOME_PAYLOAD.pack(packet.nonce, packet.echo_master_time_ns, flags, bytes(7))
    return header, payload


_PACKERS: tuple[tuple[type, Callable[..., tuple[bytes, bytes]]], ...] = (
    (CommandPacket, _pack_command),
    (FeedbackPacket, _pack_feedback),
    (HelloPacket, _pack_hello),
    (WelcomePacket, _pack_welcome),
)


def _check_bounded(values: Sequence[float], bound: float, name: str) -> None:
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


# -- the receiver side: payload values → record (never raises) -----------------------------------


def unpack(
    ptype: PacketType, session: int, sequence: int, time_ns: int, v: tuple[Any, ...]
) -> Packet | DropReason:
    """The record of an authenticated packet of type ``ptype`` from its header fields and its
    unpacked payload values ``v``, or the ``DropReason`` of the first field check it fails."""
    return _UNPACKERS[ptype](session, sequence, time_ns, v)


def _unpack_command(
    session: int, sequence: int, time_ns: int, v: tuple[Any, ...]
) -> CommandPacket | DropReason:
    flags = v[6]
    if flags & ~KNOWN_COMMAND_FLAGS or any(v[7]):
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


def _unpack_feedback(
    session: int, sequence: int, time_ns: int, v: tuple[Any, ...]
) -> FeedbackPacket | DropReason:
    state, fault, reserved2 = v[12], v[13], v[14]
    if reserved2 != 0 or any(v[15]) or state not in STATE_CODES or fault not in FAULT_CODES:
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


def _unpack_hello(
    session: int, sequence: int, time_ns: int, v: tuple[Any, ...]
) -> HelloPacket | DropReason:
    if any(v[1]):
        return DropReason.MALFORMED
    return HelloPacket(sequence, time_ns, v[0])


def _unpack_welcome(
    session: int, sequence: int, time_ns: int, v: tuple[Any, ...]
) -> WelcomePacket | DropReason:
    if v[2] & ~WELCOME_BUSY or any(v[3]):
        return DropReason.MALFORMED
    return WelcomePacket(session, sequence, time_ns, v[0], v[1], bool(v[2] & WELCOME_BUSY))


_UNPACKERS = {
    PacketType.COMMAND: _unpack_command,
    PacketType.FEEDBACK: _unpack_feedback,
    PacketType.HELLO: _unpack_hello,
    PacketType.WELCOME: _unpack_welcome,
}
