"""The receive step of a tick: read what is pending on the socket, through the ``SessionGate``.

Every datagram goes through the gate (handshake, sessions, replay window, freshness), which never
raises and counts every drop; HELLOs are answered; the active session's accepted commands are
fed, in order, to the safety chain. At most ``max_datagrams`` are read per tick, so that a flood
cannot stall the loop.
"""

from __future__ import annotations

import time
from collections.abc import Callable

from trocar.teleop.protocol import Accepted, CommandPacket
from trocar.teleop.safety import TeleopSafety
from trocar.teleop.session import Address, SessionGate
from trocar.teleop.sockets import DatagramSocket


class CommandReader:
    """Reads the socket once per tick; remembers the last accepted command of the active session."""

    def __init__(
        self, sock: DatagramSocket, gate: SessionGate, safety: TeleopSafety, max_datagrams: int
    ) -> None:
        self.sock, self.gate, self.safety = sock, gate, safety
        self.max_datagrams = max_datagrams
        self.received = 0
        """Datagrams read (not those discarded before the first tick)."""
        self.last: Accepted[CommandPacket] | None = None
        """The last accepted command of the active session."""
        self.new_session = False
        """The last ``receive`` opened a new active session."""
        self._v1_reported = False
        self.mono = time.monotonic_ns

    def receive(self, t_robot: float) -> Accepted[CommandPacket] | None:
        """Read what is pending; returns the newest accepted command of this tick (or None)."""
        newest = None
        self.new_session = False
        gate, safety = self.gate, self.safety
        for _ in range(self.max_datagrams):
            try:
                data, addr = self.sock.recvfrom(2048)
            except (BlockingIOError, InterruptedError):
                break
            except OSError:  # e.g. ICMP errors surfacing on the socket
                break
            self.received += 1
            res = gate.receive(data, addr, self.mono())
            if res.reply is not None:
                self._reply(res.reply, addr)
            if res.command is None:
                continue
            if res.new_session:
                safety.new_session()
                self.new_session = True
            safety.on_command(res.command.packet, t_robot)
            newest = res.command
        if newest is not None:
            self.last = newest
        return newest

    def _reply(self, reply: bytes, addr: Address) -> None:
        try:
            self.sock.sendto(reply, addr)
        except OSError:
            pass

    def report_v1(self, announce: Callable[[str], None] | None) -> None:
        """Say once (through ``announce``) that a protocol-version-1 master was heard."""
        if not self._v1_reported and self.gate.v1_address is not None and announce:
            self._v1_reported = True
            announce(
                "trocar serve: dropped a protocol-version-1 datagram from "
                f"{_address(self.gate.v1_address)}: this robot speaks version 2 (HELLO/WELCOME "
                "handshake); update the master"
            )


def _address(address: Address) -> str:
    try:
        return f"{address[0]}:{address[1]}"
    except (TypeError, IndexError):
        return str(address)
