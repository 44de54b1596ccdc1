"""The four packets of protocol version 2 as typed records, the fields in their units."""

from __future__ import annotations

from typing import NamedTuple

from trocar.teleop.protocol.wire import FaultCode, RobotState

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


def sender_time_ns(packet: Packet) -> int:
    """The sender's clock stamp of ``packet`` [ns] (the master's or the robot's)."""
    if isinstance(packet, CommandPacket | HelloPacket):
        return packet.master_time_ns
    return packet.robot_time_ns
