"""Datagrams a hostile network or a buggy master would send: for the fuzz tests and the soak benchmark.

``HostileMaster`` plays a legitimate master (it holds the key, does the handshake, streams a slow
circle) and, between its commands, sends what the robot must survive: random bytes, bit flips,
truncations, wrong keys, other protocol versions, authenticated packets with absurd finite values
(±1e308, 1e155, subnormals, huge velocities), non-finite values under a valid tag, sequence
jumps (0, 2⁶⁴−1), clock jumps (±10 s, ±2⁶²), replays from this and from an earlier session, HELLO
floods and replayed HELLOs. ``FuzzSocket`` feeds it to the robot's loop in-process, in place of a
UDP socket, and reads the robot's replies (WELCOMEs and feedback) so the master can follow.

Every datagram is labelled with its kind (``sent`` counts them), so a test can check that the
robot's counters add up to what was sent.
"""

from __future__ import annotations

import collections
import os
import time
from collections.abc import Callable, Iterable
from typing import TYPE_CHECKING, NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from trocar.teleop.protocol import (
    COMMAND_PAYLOAD,
    FLAG_ENABLE,
    FLAG_VELOCITY_VALID,
    HEADER,
    MAGIC,
    MAX_SEQUENCE_JUMP,
    VERSION,
    Codec,
    CommandPacket,
    FaultCode,
    FeedbackPacket,
    HelloPacket,
    PacketType,
    RobotState,
    WelcomePacket,
)

if TYPE_CHECKING:
    from trocar.teleop.stats import SessionStats

_REENABLE_ON = frozenset((FaultCode.WATCHDOG, FaultCode.WORKSPACE, FaultCode.CONTROL))

ABSURD = (1e308, -1e308, 1e155, -1e155, 5e-324, -5e-324, 2.2e-308, 10.000001, -10.5, 9.99, 1e20)
"""Finite values a buggy master might put in a float field."""


def raw_command(
    codec: Codec,
    session: int,
    sequence: int,
    time_ns: int,
    values: Iterable[float],
    flags: int = FLAG_ENABLE,
    padding: bytes = bytes(7),
    version: int = VERSION,
    reserved: int = 0,
) -> bytes:
    """A command datagram with any field values (no checks), tagged with ``codec``'s key."""
    header = HEADER.pack(
        MAGIC,
        version,
        PacketType.COMMAND,
        reserved,
        session % 2**64,
        sequence % 2**64,
        int(np.clip(time_ns, -(2**63), 2**63 - 1)),
    )
    body = header + COMMAND_PAYLOAD.pack(*[float(v) for v in values], flags, padding)
    return body + codec.tag(body)


class Sent(NamedTuple):
    kind: str
    datagram: bytes


class HostileMaster:
    """A legitimate master interleaved with hostile traffic. ``hostile_per_tick`` hostile
    datagrams per call of ``datagrams``; ``rng`` seeds everything."""

    def __init__(
        self,
        key: bytes,
        start_position: ArrayLike,
        *,
        seed: int = 0,
        hostile_per_tick: int = 40,
        radius_m: float = 0.01,
        period_s: float = 2.0,
        kinds: Iterable[str] | None = None,
    ):
        self.codec = Codec(key)
        self.wrong = Codec(b"a-wrong-key-0123456789")
        self.rng = np.random.default_rng(seed)
        self.p0 = np.asarray(start_position, float)
        self.hostile_per_tick = int(hostile_per_tick)
        self.radius = radius_m
        self.omega = 2 * np.pi / period_s
        self.session: int | None = None
        self.old_session_datagrams: list[bytes] = []
        self.sequence = 0
        self.enable_after = 5  # commands with enable off first: the robot wants a rising edge
        self.history: collections.deque = collections.deque(maxlen=256)
        self.hellos: dict[bytes, int] = {}
        self.sent: collections.Counter[str] = collections.Counter()
        self.welcomes = 0
        self.reenables = 0
        self.feedback = 0
        self.feedback_in_session = 0
        self.last_feedback: FeedbackPacket | None = None
        self.kinds = list(kinds or HOSTILE_KINDS)
        self.captured_hellos: list[bytes] = []
        self._welcome_ns: int | None = None
        self.rehellos = 0
        self.t = 0.0

    # -- the robot's replies ---------------------------------------------------------------------
    def on_reply(self, datagram: bytes) -> None:
        pkt = self.codec.decode(datagram, frozenset((PacketType.WELCOME, PacketType.FEEDBACK)))
        if isinstance(pkt, WelcomePacket) and pkt.nonce in self.hellos and self.session is None:
            self.session = pkt.session
            self.sequence = 0
            self.welcomes += 1
            self._welcome_ns = time.monotonic_ns()
            self.feedback_in_session = 0
        elif isinstance(pkt, FeedbackPacket):
            self.feedback += 1
            self.feedback_in_session += 1
            self.last_feedback = pkt
            held = pkt.state is RobotState.HOLDING and pkt.fault in _REENABLE_ON
            if held and self.sequence > self.enable_after + 20:
                self.enable_after = self.sequence + 3  # re-enable: off for 3 commands, then on
                self.reenables += 1

    # -- what goes out ---------------------------------------------------------------------------
    def _legit(self, now_ns: int) -> Sent:
        if (
            self.session is not None
            and not self.feedback_in_session
            and self._welcome_ns is not None  # (set with the session)
            and now_ns - self._welcome_ns > 200_000_000
        ):
            self.session = None  # no feedback 0.2 s after the WELCOME: ask again (as CommandSender)
            self.rehellos += 1
        if self.session is None:
            nonce = os.urandom(16)
            self.hellos[nonce] = now_ns
            data = self.codec.encode(HelloPacket(len(self.hellos), now_ns, nonce))
            return Sent("hello", data)
        self.sequence += 1
        a = self.omega * self.t
        p = self.p0 + self.radius * np.array([np.cos(a) - 1.0, np.sin(a), 0.0])
        v = self.radius * self.omega * np.array([-np.sin(a), np.cos(a), 0.0])
        pkt = CommandPacket(
            self.sequence,
            now_ns,
            tuple(p),
            tuple(v),
            self.sequence > self.enable_after,
            False,
            True,
            self.session,
        )
        data = self.codec.encode(pkt)
        self.history.append(data)
        return Sent("legit", data)

    def datagrams(self, now_ns: int, dt_s: float = 1e-3) -> list[Sent]:
        """This tick's datagrams: the legitimate command (or HELLO) and the hostile ones, shuffled."""
        self.t += dt_s
        out = [self._legit(now_ns)]
        for _ in range(self.hostile_per_tick):
            kind = self.kinds[int(self.rng.integers(len(self.kinds)))]
            out.append(Sent(kind, getattr(self, "_" + kind)(now_ns)))
        order = self.rng.permutation(len(out))
        # the legitimate command goes first: a hostile one must not be able to shadow it
        # by sequence (it would need the key), but the order of the rest is random
        return [out[0]] + [out[i] for i in order if i != 0]

    def _values(self) -> list[float]:
        r = self.rng
        vals = list(r.uniform(-0.5, 0.5, 6))
        for i in r.choice(6, size=int(r.integers(1, 4)), replace=False):
            vals[i] = float(r.choice(ABSURD))
        return vals

    def _session_or_random(self) -> int:
        return self.session if self.session is not None else int(self.rng.integers(1, 2**63))

    # one method per hostile kind ------------------------------------------------------------------
    def _random_bytes(self, now_ns: int) -> bytes:
        return self.rng.bytes(int(self.rng.integers(0, 600)))

    def _bit_flip(self, now_ns: int) -> bytes:
        if not self.history:
            return self._random_bytes(now_ns)
        b = bytearray(self.history[-1])
        for _ in range(int(self.rng.integers(1, 4))):
            i = int(self.rng.integers(len(b)))
            b[i] ^= int(self.rng.integers(1, 256))
        return bytes(b)

    def _truncated(self, now_ns: int) -> bytes:
        if not self.history:
            return b"TRCR"
        d = self.history[-1]
        n = int(self.rng.integers(0, len(d)))
        return (
            d[:n] if self.rng.random() < 0.5 else d + self.rng.bytes(int(self.rng.integers(1, 64)))
        )

    def _wrong_key(self, now_ns: int) -> bytes:
        s = self._session_or_random()
        return raw_command(self.wrong, s, self.sequence + 1, now_ns, self._values())

    def _old_version(self, now_ns: int) -> bytes:
        s = self._session_or_random()
        return raw_command(self.codec, s, self.sequence + 1, now_ns, [0.0] * 6, version=1)

    def _absurd_values(self, now_ns: int) -> bytes:
        # authenticated, in the live session, next sequence: only the bounds stop it
        s = self._session_or_random()
        self.sequence += 1
        flags = FLAG_ENABLE | (FLAG_VELOCITY_VALID if self.rng.random() < 0.5 else 0)
        return raw_command(self.codec, s, self.sequence, now_ns, self._values(), flags)

    def _non_finite(self, now_ns: int) -> bytes:
        s = self._session_or_random()
        self.sequence += 1
        vals = list(self.rng.uniform(-0.1, 0.1, 6))
        vals[int(self.rng.integers(6))] = float(self.rng.choice([np.nan, np.inf, -np.inf]))
        return raw_command(self.codec, s, self.sequence, now_ns, vals)

    def _bad_fields(self, now_ns: int) -> bytes:
        s = self._session_or_random()
        choice = int(self.rng.integers(4))
        vals = [0.0] * 6
        if choice == 0:
            return raw_command(self.codec, s, self.sequence + 1, now_ns, vals, flags=0x80)
        if choice == 1:
            return raw_command(self.codec, s, self.sequence + 1, now_ns, vals, padding=b"\x01" * 7)
        if choice == 2:
            return raw_command(self.codec, s, self.sequence + 1, now_ns, vals, reserved=7)
        return raw_command(self.codec, s, 0, now_ns, vals)  # sequence 0

    def _sequence_jump(self, now_ns: int) -> bytes:
        s = self._session_or_random()
        seq = int(self.rng.choice([2**64 - 1, 2**63, self.sequence + MAX_SEQUENCE_JUMP + 1]))
        return raw_command(self.codec, s, seq, now_ns, [0.0] * 6)

    def _clock_jump(self, now_ns: int) -> bytes:
        s = self._session_or_random()
        self.sequence += 1
        jump = int(self.rng.choice([10**10, -(10**10), 2**62, -(2**62), 10**9, -(10**9)]))
        p = self.p0 + self.rng.uniform(-0.005, 0.005, 3)
        return raw_command(self.codec, s, self.sequence, now_ns + jump, [*p, 0.0, 0.0, 0.0])

    def _replay(self, now_ns: int) -> bytes:
        if self.old_session_datagrams and self.rng.random() < 0.5:
            return self.old_session_datagrams[
                int(self.rng.integers(len(self.old_session_datagrams)))
            ]
        if not self.history:
            return self._random_bytes(now_ns)
        return self.history[int(self.rng.integers(len(self.history)))]

    def _foreign_session(self, now_ns: int) -> bytes:
        s = int(self.rng.integers(1, 2**63))
        return raw_command(self.codec, s, 1, now_ns, [0.0] * 6)

    def _hello_flood(self, now_ns: int) -> bytes:
        # fresh HELLOs need the key: a second master gone wrong, not a network attacker
        nonce = self.rng.bytes(16)
        if self.hellos and self.rng.random() < 0.5:
            nonce = next(iter(self.hellos))  # a replayed HELLO
        return self.codec.encode(HelloPacket(1, now_ns, nonce))

    def _hello_replay(self, now_ns: int) -> bytes:
        # what a network attacker can do: replay HELLOs captured in earlier sessions
        if not self.captured_hellos:
            self.captured_hellos = [
                self.codec.encode(HelloPacket(1, 0, self.rng.bytes(16))) for _ in range(20_000)
            ]
        return self.captured_hellos[int(self.rng.integers(len(self.captured_hellos)))]


HOSTILE_KINDS = (
    "random_bytes",
    "bit_flip",
    "truncated",
    "wrong_key",
    "old_version",
    "absurd_values",
    "non_finite",
    "bad_fields",
    "sequence_jump",
    "clock_jump",
    "replay",
    "foreign_session",
    "hello_flood",
    "hello_replay",
)


class FuzzSocket:
    """Stands in for the robot's UDP socket: each ``recvfrom`` returns the next datagram of the
    current tick from ``master``; a tick's datagrams are made when the previous tick's are spent.
    ``sendto`` hands the robot's replies to the master. Stops after ``total`` datagrams (then
    sets ``done``)."""

    ADDRESS = ("127.0.0.1", 40001)

    def __init__(
        self, master: HostileMaster, total: int, *, clock: Callable[[], int] = time.monotonic_ns
    ):
        self.master = master
        self.total = int(total)
        self.clock = clock
        self.count = 0
        self._tick: list[Sent] = []
        self._armed = False
        self._served_this_tick = False
        self.done = False
        self.replies = 0

    def arm(self) -> None:
        """Start producing (before, ``recvfrom`` is empty: the robot's warm-up drain)."""
        self._armed = True

    def recvfrom(self, n: int) -> tuple[bytes, tuple[str, int]]:
        if not self._armed or self.done:
            raise BlockingIOError
        if not self._tick:
            if self._served_this_tick:
                self._served_this_tick = False
                raise BlockingIOError  # end of this tick's batch
            self._tick = self.master.datagrams(self.clock())
            self._served_this_tick = True
        sent = self._tick.pop(0)
        self.master.sent[sent.kind] += 1
        self.count += 1
        if self.count >= self.total:
            self.done = True
        return sent.datagram, self.ADDRESS

    def sendto(self, data: bytes, address: object) -> int:
        self.replies += 1
        self.master.on_reply(data)
        return len(data)

    def getsockname(self) -> tuple[str, int]:
        return ("127.0.0.1", 0)

    def close(self) -> None:
        pass


ATTACKER_KINDS = (
    "random_bytes",
    "bit_flip",
    "truncated",
    "wrong_key",
    "old_version",
    "replay",
    "foreign_session",
    "hello_replay",
)
"""The hostile kinds a network attacker can send without the key (the rest are a buggy master's
authenticated packets)."""


def fuzz_serve(
    key: bytes,
    n_datagrams: int,
    log_path: str | os.PathLike | None,
    *,
    kinds: Iterable[str] = HOSTILE_KINDS,
    seed: int = 0,
    robot: str = "d2m2",
    hostile_per_tick: int = 49,
    law_impl: str = "auto",
) -> tuple[SessionStats, HostileMaster, FuzzSocket]:
    """Run ``trocar.teleop.server.serve`` in-process on the compiled plant with a ``FuzzSocket``
    until ``n_datagrams`` datagrams were read (one legitimate command per tick and
    ``hostile_per_tick`` hostile ones). Returns ``(stats, master, sock)``; the log is at
    ``log_path`` (and its ``.teleop.npz`` sidecar)."""
    from trocar.robot import load_robot
    from trocar.run_config import served_config
    from trocar.scenario import reference_scenario
    from trocar.teleop.server import serve

    rob = load_robot(robot)
    scenario = reference_scenario(rob)
    q0 = scenario.start_configuration(rob, scenario.path("circle"))
    master = HostileMaster(
        key, rob.tip_position(q0), seed=seed, hostile_per_tick=hostile_per_tick, kinds=kinds
    )
    sock = FuzzSocket(master, n_datagrams)

    class _Done:
        reason = "fuzz done"

        def is_set(self) -> bool:
            return sock.done

    ticks = n_datagrams / (1 + hostile_per_tick)
    stats = serve(
        key=key,
        config=served_config(robot=robot),
        sock=sock,
        duration_s=10.0 * ticks * 1e-3 + 10.0,
        start_path="circle",
        rate_mode="sleep",
        law_impl=law_impl,
        log_path=log_path,
        ready=sock.arm,
        announce=None,
        stop=_Done(),
    )
    return stats, master, sock
