"""The robot's feedback to the master: every few ticks, to the active session's address only.

The feedback carries the echo of the last accepted command (the master's round trip), the tip
[m], the smoothed reference [m], the trocar distance D [m], the virtual wall force [N] for force
rendering, the robot state and the fault code. Sending never raises: a socket error or a value
beyond the wire's bounds skips that one packet.
"""

from __future__ import annotations

import time
from typing import TYPE_CHECKING, cast

import numpy as np

from trocar.robot.protocol import Robot
from trocar.teleop.protocol import (
    Accepted,
    CommandPacket,
    FaultCode,
    FeedbackPacket,
    RobotState,
    Vec3,
)
from trocar.teleop.session import Address, SessionGate, _Active
from trocar.teleop.sockets import DatagramSocket

if TYPE_CHECKING:
    from trocar.teleop.safety import TeleopSafety


def trocar_force(kin: Robot, q: np.ndarray, p_tr: np.ndarray, k_wall: float) -> np.ndarray:
    """Virtual lateral force of the instrument on the abdominal wall, k_wall · (p_l − p_tr) [N]:
    ``p_l`` the point of the instrument line nearest the trocar point ``p_tr`` [m]."""
    line = kin.instrument_line(q)
    u = line.direction_in_base
    p_l = line.origin_in_base + float((p_tr - line.origin_in_base) @ u) * u
    return k_wall * (p_l - p_tr)


class FeedbackSender:
    """Sends feedback every ``every`` ticks to the address of the active session's last accepted
    command. ``k_wall``: stiffness of the virtual abdominal wall [N/m]."""

    def __init__(
        self,
        gate: SessionGate,
        sock: DatagramSocket,
        safety: TeleopSafety,
        kin: Robot,
        p_tr: np.ndarray,
        *,
        every: int,
        k_wall: float,
    ):
        self.gate, self.sock, self.safety, self.kin = gate, sock, safety, kin
        self.p_tr = p_tr
        self.every = every
        self.k_wall = k_wall
        self.sequence = 0
        """Feedback counter of the active session (restarts at each new session)."""
        self.sent = 0
        """Feedback packets handed to the socket, over all sessions."""
        self.mono = time.monotonic_ns

    def new_session(self) -> None:
        self.sequence = 0

    def due(self, k: int) -> _Active | None:
        """The active session when tick ``k`` sends feedback (else None)."""
        active = self.gate.active
        if active is None or active.address is None or k % self.every:
            return None
        return active

    def send(
        self,
        active: _Active,
        q_measured: np.ndarray,
        reference_in_base: np.ndarray,
        tip_in_base: np.ndarray,
        distance: float,
        last: Accepted[CommandPacket] | None,
    ) -> None:
        """The feedback of this tick to the ``active`` session (``due``). ``last``: its last
        accepted command (``Accepted``) or None; ``tip_in_base`` [m], ``distance`` D [m]."""
        force = trocar_force(self.kin, q_measured, self.p_tr, self.k_wall)
        self.sequence += 1
        pkt = FeedbackPacket(
            self.sequence,
            self.mono(),
            last.packet.sequence if last else 0,
            last.packet.master_time_ns if last else 0,
            cast(Vec3, tuple(float(v) for v in tip_in_base)),  # 3-vectors (the wire packs 3)
            cast(Vec3, tuple(float(v) for v in reference_in_base)),
            float(distance),
            cast(Vec3, tuple(float(v) for v in force)),
            self.safety.state,
            self.safety.fault,
            active.session,
        )
        try:
            self.sock.sendto(self.gate.codec.encode(pkt), cast(Address, active.address))  # (due)
            self.sent += 1
        except Exception:  # noqa: BLE001 — OSError, or a value beyond the wire's bounds: skip it
            pass


def send_fault(gate: SessionGate, sock: DatagramSocket, safety: TeleopSafety) -> None:
    """Best effort on the way out: tell the active session that the robot stopped (state
    ``fault``), with the last smoothed reference as the tip."""
    x = cast(Vec3, tuple(float(np.clip(v, -10.0, 10.0)) for v in safety.smoother.x))
    active = gate.active
    if active is None or active.address is None:  # no master to tell
        return
    pkt = FeedbackPacket(
        2**63,
        time.monotonic_ns(),
        0,
        0,
        x,
        x,
        0.0,
        (0.0, 0.0, 0.0),
        RobotState.FAULT,
        FaultCode.CONTROL,
        active.session,
    )
    try:
        sock.sendto(gate.codec.encode(pkt), active.address)
    except Exception:  # noqa: BLE001 — best effort on the way out
        pass
