"""``CommandSender``: the master's end of the link, the part a real haptic-device bridge reuses
(``docs/teleop_protocol.md``, "Plugging in a real haptic device").

It does the handshake (and any later re-handshake), the packing, sequence numbers and timestamps
of the commands, and reads and checks the robot's feedback. The master's clock is
``time.monotonic_ns``.
"""

from __future__ import annotations

import os
import socket
import time
from collections.abc import Iterable
from typing import cast

from trocar.teleop.faults import FaultInjector
from trocar.teleop.protocol import (
    NONCE_SIZE,
    ClockCheck,
    Codec,
    CommandPacket,
    DropReason,
    FeedbackPacket,
    HelloPacket,
    PacketType,
    SequenceWindow,
    Vec3,
    WelcomePacket,
    check_stream,
    new_counts,
)

_MASTER_SIDE = frozenset((PacketType.FEEDBACK, PacketType.WELCOME))
"""What the master expects to receive."""


class CommandSender:
    """Handshake, packing, sequence numbers, timestamps and sending of commands; reads feedback.
    Non-blocking: call ``send`` once per master tick and ``poll`` to read what came back.

    ``sock``: a UDP socket (made if None). ``address``: the robot's ``(host, port)``.
    ``faults``: an optional ``FaultInjector`` on the outgoing path.

    Sessions: until the robot's WELCOME arrives, ``send`` sends a HELLO (at most one per
    ``hello_interval_s``) instead of the command and returns False. Once it has a session, it
    sends commands in it, with ``enable`` forced off until the first feedback of the session
    (the robot only then drives from it, and it wants an enable rising edge). It starts a new
    handshake by itself when the WELCOME is not followed by feedback within
    ``handshake_timeout_s``, or when the feedback stops for ``resync_after_s`` (the robot
    restarted, the session was replaced, the clocks jumped): a master is never locked out.
    """

    def __init__(
        self,
        codec: Codec,
        address: tuple[str, int],
        *,
        faults: FaultInjector | None = None,
        sock: socket.socket | None = None,
        hello_interval_s: float = 0.02,
        handshake_timeout_s: float = 1.0,
        resync_after_s: float = 0.5,
        feedback_max_age_s: float = 1.0,
    ):
        self.codec = codec
        self.address = address
        self.faults = faults
        self.sock = sock or socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setblocking(False)
        self.hello_interval_ns = int(hello_interval_s * 1e9)
        self.handshake_timeout_ns = int(handshake_timeout_s * 1e9)
        self.resync_after_ns = int(resync_after_s * 1e9)
        self.feedback_max_age_ns = int(feedback_max_age_s * 1e9)
        self.session: int | None = None
        """The session id of the robot's WELCOME (None: not connected)."""
        self.confirmed = False
        """A feedback of this session arrived: the robot drives from it."""
        self.busy = False
        """The last WELCOME said another master session holds the robot."""
        self.sequence = 0
        self.commands = 0
        self.sent = 0
        self.send_errors = 0
        self.handshakes = 0
        self.resyncs = 0
        self.feedback_counts = new_counts()
        self.last_feedback: FeedbackPacket | None = None
        self.feedback_received = 0
        self.rtt_ns: list[int] = []
        self._hellos: dict[bytes, int] = {}  # outstanding nonce → HELLO time [ns]
        self._hello_seq = 0
        self._last_hello_ns: int | None = None
        self._session_ns = 0
        self._last_feedback_ns = 0
        self._window: SequenceWindow | None = None
        self._clock: ClockCheck | None = None

    # -- the handshake ---------------------------------------------------------------------------
    def _drop_session(self) -> None:
        self.session = None
        self.confirmed = False
        self._window = None
        self._clock = None

    def _maintain(self, now_ns: int) -> None:
        if self.session is None:
            return
        if not self.confirmed and now_ns - self._session_ns > self.handshake_timeout_ns:
            self._drop_session()
        elif self.confirmed and now_ns - self._last_feedback_ns > self.resync_after_ns:
            self.resyncs += 1
            self._drop_session()

    def _hello(self, now_ns: int) -> None:
        if (
            self._last_hello_ns is not None
            and now_ns - self._last_hello_ns < self.hello_interval_ns
        ):
            return
        self._hello_seq += 1
        nonce = os.urandom(NONCE_SIZE)
        self._hellos[nonce] = now_ns
        while len(self._hellos) > 16:
            self._hellos.pop(next(iter(self._hellos)))
        self._last_hello_ns = now_ns
        self._emit(self.codec.encode(HelloPacket(self._hello_seq, now_ns, nonce)), now_ns)

    def _welcome(self, w: WelcomePacket, now_ns: int) -> None:
        hello_ns = self._hellos.pop(w.nonce, None)
        if hello_ns is None or hello_ns != w.echo_master_time_ns or self.confirmed:
            self.feedback_counts[DropReason.UNKNOWN_SESSION] += 1  # a replay, or not needed
            return
        self._hellos.clear()
        self.session = w.session
        self.busy = w.busy
        self.confirmed = False
        self.sequence = 0
        self.handshakes += 1
        self._session_ns = now_ns
        self._window = SequenceWindow()
        # the WELCOME was made after our HELLO: θ (our clock − robot's) ≥ HELLO time − its stamp
        self._clock = ClockCheck(
            hello_ns - w.robot_time_ns, now_ns, max_age_ns=self.feedback_max_age_ns
        )

    # -- sending -----------------------------------------------------------------------------------
    def send(
        self,
        position: Iterable[float],
        velocity: Iterable[float] | None = None,
        *,
        enable: bool = True,
        clutch: bool = False,
        now_ns: int | None = None,
    ) -> bool:
        """Send the master position [m] (and velocity [m/s]) with the enable/clutch buttons.
        Returns False when a HELLO went out instead (not connected yet)."""
        now_ns = time.monotonic_ns() if now_ns is None else now_ns
        self._maintain(now_ns)
        if self.session is None:
            self._hello(now_ns)
            return False
        self.sequence += 1
        self.commands += 1
        pkt = CommandPacket(
            self.sequence,
            now_ns,
            cast(Vec3, tuple(float(x) for x in position)),  # 3 values: the wire packs 3
            (0.0, 0.0, 0.0) if velocity is None else cast(Vec3, tuple(float(x) for x in velocity)),
            bool(enable) and self.confirmed,
            bool(clutch),
            velocity is not None,
            self.session,
        )
        self._emit(self.codec.encode(pkt), now_ns)
        return True

    def _emit(self, data: bytes, now_ns: int) -> None:
        if self.faults is None:
            self._sendto(data)
        else:
            self.faults.submit(data, now_ns * 1e-9)
            self.flush(now_ns)

    def flush(self, now_ns: int | None = None) -> None:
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

    # -- receiving ---------------------------------------------------------------------------------
    def poll(self) -> FeedbackPacket | None:
        """Read every pending datagram (WELCOMEs and feedback); returns the newest valid feedback
        of the session (or None)."""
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
            fb = self._receive(data, now)
            if fb is not None:
                newest = fb
        if newest is not None:
            self.last_feedback = newest
        return newest

    def _receive(self, data: bytes, now: int) -> FeedbackPacket | None:
        packet = self.codec.decode(data, _MASTER_SIDE)
        if isinstance(packet, DropReason):
            self.feedback_counts[packet] += 1
            return None
        if isinstance(packet, WelcomePacket):
            self._welcome(packet, now)
            return None
        if self.session is None or self._window is None or self._clock is None:
            self.feedback_counts[DropReason.UNKNOWN_SESSION] += 1  # (all three go together)
            return None
        if not isinstance(packet, FeedbackPacket):  # decode lets FEEDBACK and WELCOME through
            return None
        got = check_stream(packet, self.session, self._window, self._clock, now)
        if isinstance(got, DropReason):
            self.feedback_counts[got] += 1
            return None
        self.confirmed = True
        self._last_feedback_ns = now
        self.feedback_received += 1
        if packet.echo_sequence:
            self.rtt_ns.append(now - packet.echo_master_time_ns)
        return packet

    def drop_counts(self) -> dict[str, int]:
        return {r.value: n for r, n in self.feedback_counts.items()}

    def close(self) -> None:
        self.sock.close()
