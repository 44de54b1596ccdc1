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

One concept per module: ``wire`` (layout, sizes, bounds, flags, codes), ``packets`` (the typed
records), ``drops`` (``DropReason``), ``auth`` (the key and the HMAC tag), ``packing`` (records ↔
payload values, with the field checks), ``codec`` (``Codec``: one datagram, framing and tag),
``replay`` (``SequenceWindow``), ``clock`` (``ClockCheck``, freshness), ``stream``
(``check_stream`` and ``PacketValidator``, which put the last two together for one session: the
master reading feedback). The robot side, which handles several candidate sessions, is
``trocar.teleop.session.SessionGate``. Every public name is importable from this package.
"""

from __future__ import annotations

from trocar.teleop.protocol.auth import Authenticator, check_key, load_key
from trocar.teleop.protocol.clock import ClockCheck
from trocar.teleop.protocol.codec import Codec
from trocar.teleop.protocol.drops import DropReason, new_counts
from trocar.teleop.protocol.packets import (
    CommandPacket,
    FeedbackPacket,
    HelloPacket,
    Packet,
    Vec3,
    WelcomePacket,
    sender_time_ns,
)
from trocar.teleop.protocol.replay import SequenceWindow
from trocar.teleop.protocol.stream import Accepted, PacketValidator, check_stream
from trocar.teleop.protocol.wire import (
    COMMAND_PAYLOAD,
    DEFAULT_TAG_SIZE,
    FEEDBACK_PAYLOAD,
    FLAG_CLUTCH,
    FLAG_ENABLE,
    FLAG_VELOCITY_VALID,
    HEADER,
    HELLO_PAYLOAD,
    KNOWN_COMMAND_FLAGS,
    MAGIC,
    MAX_DATAGRAM,
    MAX_FORCE_N,
    MAX_POSITION_M,
    MAX_SEQUENCE_JUMP,
    MAX_SPEED_M_S,
    MAX_TAG_SIZE,
    MIN_KEY_SIZE,
    MIN_TAG_SIZE,
    NONCE_SIZE,
    PAYLOADS,
    VERSION,
    WELCOME_BUSY,
    WELCOME_PAYLOAD,
    FaultCode,
    PacketType,
    RobotState,
)

__all__ = [
    "COMMAND_PAYLOAD",
    "DEFAULT_TAG_SIZE",
    "FEEDBACK_PAYLOAD",
    "FLAG_CLUTCH",
    "FLAG_ENABLE",
    "FLAG_VELOCITY_VALID",
    "HEADER",
    "HELLO_PAYLOAD",
    "KNOWN_COMMAND_FLAGS",
    "MAGIC",
    "MAX_DATAGRAM",
    "MAX_FORCE_N",
    "MAX_POSITION_M",
    "MAX_SEQUENCE_JUMP",
    "MAX_SPEED_M_S",
    "MAX_TAG_SIZE",
    "MIN_KEY_SIZE",
    "MIN_TAG_SIZE",
    "NONCE_SIZE",
    "PAYLOADS",
    "VERSION",
    "WELCOME_BUSY",
    "WELCOME_PAYLOAD",
    "Accepted",
    "Authenticator",
    "ClockCheck",
    "Codec",
    "CommandPacket",
    "DropReason",
    "FaultCode",
    "FeedbackPacket",
    "HelloPacket",
    "Packet",
    "PacketType",
    "PacketValidator",
    "RobotState",
    "SequenceWindow",
    "Vec3",
    "WelcomePacket",
    "check_key",
    "check_stream",
    "load_key",
    "new_counts",
    "sender_time_ns",
]
