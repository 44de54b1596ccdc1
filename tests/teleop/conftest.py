"""In-process masters for the teleoperation tests: a handshake and commands against a
``SessionGate``, without sockets; a virtual clock for the robot's loop."""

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


class VirtualTime:
    """Stands in for the ``time`` module of the robot's loop and of the in-process masters: a
    clock [s] that moves only when something sleeps, so a session runs tick for tick the same on a
    loaded machine as on an idle one (every tick on its deadline, none skipped). It starts at
    1000 s: there ``deadline - now`` is exact, so sleeping it lands on the deadline exactly."""

    def __init__(self, start_s: float = 1000.0) -> None:
        self.now_s = start_s

    def perf_counter(self) -> float:
        return self.now_s

    def monotonic(self) -> float:
        return self.now_s

    def monotonic_ns(self) -> int:
        return int(round(self.now_s * 1e9))

    def sleep(self, delay_s: float) -> None:
        if delay_s > 0:
            self.now_s += delay_s


VIRTUAL_CLOCK_MODULES = ("rate", "loop", "commands", "feedback", "hostile", "sender", "master")
"""The ``trocar.teleop`` modules whose ``time`` the ``virtual_clock`` fixture replaces: the rate
keeper, the robot's loop and its steps that read the clock, the fuzzing master, the simulated
master's streaming."""


@pytest.fixture
def virtual_clock(monkeypatch) -> VirtualTime:
    """A ``VirtualTime`` in place of ``time`` in the robot's loop and the masters
    (``rate_mode="sleep"`` only: a spinning wait would never see it move). Give it to a
    ``FuzzSocket`` as its ``clock``."""
    import importlib

    clock = VirtualTime()
    for name in VIRTUAL_CLOCK_MODULES:
        monkeypatch.setattr(importlib.import_module(f"trocar.teleop.{name}"), "time", clock)
    return clock


@pytest.fixture
def gate():
    return SessionGate(Codec(KEY), max_age_ns=50 * MS, takeover_after_ns=30 * MS)
