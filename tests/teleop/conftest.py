"""In-process masters for the teleoperation tests: a handshake and commands against a
``SessionGate``, without sockets."""

from __future__ import annotations

import os

import pytest

from trocar.teleop.protocol import Codec, CommandPacket, HelloPacket, PacketType, WelcomePacket
from trocar.teleop.session import SessionGate

KEY = b"0123456789abcdef-test-key"
MS = 1_000_000


class GateMaster:
    """A master process talking to ``gate``; its clock is ``clock_offset_ns`` behind the robot's."""

    def __init__(self, gate: SessionGate, clock_offset_ns: int = 5_000 * MS, key: bytes = KEY):
        self.gate = gate
        self.codec = Codec(key)
        self.offset = clock_offset_ns
        self.session = None
        self.sequence = 0
        self.sent: list[bytes] = []
        self.address = ("127.0.0.1", 40000 + (id(self) % 1000))

    def master_time(self, robot_ns: int) -> int:
        return robot_ns - self.offset

    def hello(self, robot_ns: int, delay_ns: int = 0):
        nonce = os.urandom(16)
        data = self.codec.encode(HelloPacket(1, self.master_time(robot_ns - delay_ns), nonce))
        res = self.gate.receive(data, self.address, robot_ns)
        assert res.reply is not None, "no WELCOME"
        w = self.codec.decode(res.reply, PacketType.WELCOME)
        assert isinstance(w, WelcomePacket) and w.nonce == nonce
        self.session = w.session
        self.sequence = 0
        return w, data

    def command(
        self,
        robot_ns: int,
        p=(0.0, 0.0, 0.0),
        *,
        enable=True,
        delay_ns=0,
        seq=None,
        time_jump_ns=0,
        **kw,
    ):
        """Make a command at robot time ``robot_ns − delay_ns`` and deliver it at ``robot_ns``."""
        if seq is None:
            self.sequence += 1
            seq = self.sequence
        pkt = CommandPacket(
            seq,
            self.master_time(robot_ns - delay_ns) + time_jump_ns,
            tuple(float(x) for x in p),
            enable=enable,
            session=self.session,
            **kw,
        )
        data = self.codec.encode(pkt)
        self.sent.append(data)
        return self.gate.receive(data, self.address, robot_ns), data


@pytest.fixture
def gate():
    return SessionGate(Codec(KEY), max_age_ns=50 * MS, takeover_after_ns=30 * MS)
