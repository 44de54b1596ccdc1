"""The wire layout of protocol version 2: magic, version, the ``struct`` layouts, sizes, bounds,
flag bits and the codes carried on the wire (``docs/teleop_protocol.md`` is the reference)."""

from __future__ import annotations

import enum
import struct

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
KNOWN_COMMAND_FLAGS = FLAG_ENABLE | FLAG_CLUTCH | FLAG_VELOCITY_VALID
"""Every command flag bit this version defines; any other set bit is ``malformed``."""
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


PAYLOADS = {
    PacketType.COMMAND: COMMAND_PAYLOAD,
    PacketType.FEEDBACK: FEEDBACK_PAYLOAD,
    PacketType.HELLO: HELLO_PAYLOAD,
    PacketType.WELCOME: WELCOME_PAYLOAD,
}
"""The payload layout of each packet type."""

STATE_CODES = frozenset(int(s) for s in RobotState)
"""The ``RobotState`` values a feedback packet may carry."""
FAULT_CODES = frozenset(int(f) for f in FaultCode)
"""The ``FaultCode`` values a feedback packet may carry."""
