"""The robot side of the handshake (``SessionGate``): sessions, hand-over, replay across
sessions, sequence exhaustion, clock jumps and the offset that a packet from the future cannot
poison."""

from __future__ import annotations

from trocar.teleop.protocol import Codec, DropReason, HelloPacket
from trocar.teleop.session import SessionGate

from .conftest import KEY, MS, GateMaster

T0 = 10_000 * MS  # robot clock at the start of each test [ns]


def test_handshake_then_commands(gate):
    m = GateMaster(gate)
    w, _ = m.hello(T0)
    assert not w.busy and gate.session is None  # pending until the first command
    res, _ = m.command(T0 + 1 * MS)
    assert res.command is not None and res.new_session
    assert gate.session == w.session
    res, _ = m.command(T0 + 2 * MS)
    assert res.command is not None and not res.new_session
    assert gate.accepted == 2 and gate.sessions_started == 1


def test_a_command_before_any_handshake_is_unknown(gate):
    m = GateMaster(gate)
    m.session = 12345
    res, _ = m.command(T0)
    assert res.command is None and gate.counts[DropReason.UNKNOWN_SESSION] == 1


def test_replay_across_sessions_is_rejected():
    """A stream captured in one session (even from a server that then restarted) is
    ``unknown_session`` in any other."""
    g1 = SessionGate(Codec(KEY))
    m = GateMaster(g1)
    m.hello(T0)
    captured = [m.command(T0 + k * MS)[1] for k in range(1, 20)]
    g2 = SessionGate(Codec(KEY))  # the restarted server
    m2 = GateMaster(g2)
    m2.hello(T0 + 100 * MS)
    m2.command(T0 + 101 * MS)
    for k, data in enumerate(captured):
        assert g2.receive(data, ("10.0.0.9", 1), T0 + (102 + k) * MS).command is None
    assert g2.counts[DropReason.UNKNOWN_SESSION] == len(captured)
    assert g2.accepted == 1


def test_a_replayed_hello_cannot_disturb_the_live_master(gate):
    m = GateMaster(gate)
    _, hello = m.hello(T0)
    m.command(T0 + 1 * MS)
    # the same HELLO again: a duplicate, no WELCOME
    assert gate.receive(hello, ("10.0.0.9", 1), T0 + 2 * MS).reply is None
    assert gate.counts[DropReason.DUPLICATE] == 1
    # a flood of fresh-looking HELLOs (each would need the key: say a buggy second master)
    intruder = GateMaster(gate)
    for k in range(10):
        intruder.hello(T0 + (3 + k) * MS)
    for k in range(20):
        res, _ = m.command(T0 + (20 + k) * MS)
        assert res.command is not None  # the live master keeps the robot
    assert gate.counts[DropReason.UNKNOWN_SESSION] == 0


def test_a_second_master_waits_until_the_first_falls_silent(gate):
    a, b = GateMaster(gate), GateMaster(gate)
    a.hello(T0)
    a.command(T0 + 1 * MS)
    w, _ = b.hello(T0 + 5 * MS)
    assert w.busy
    res, _ = b.command(T0 + 6 * MS)
    assert res.command is None and gate.counts[DropReason.SESSION_BUSY] == 1
    a.command(T0 + 10 * MS)
    # a stops; 30 ms of silence later b takes over
    res, _ = b.command(T0 + 41 * MS)
    assert res.command is not None and res.new_session and gate.session == w.session
    res, _ = a.command(T0 + 42 * MS)  # the old master, back: its session is over
    assert res.command is None and gate.counts[DropReason.UNKNOWN_SESSION] == 1


def test_a_new_master_process_takes_over_with_fresh_sequences(gate):
    """The hand-over: the first master spent its sequence space (2⁶⁴ − 1) and stopped; a new
    process, sequences from 1, takes the robot."""
    a = GateMaster(gate)
    a.hello(T0)
    a.command(T0 + 1 * MS)
    res, _ = a.command(T0 + 2 * MS, seq=2**64 - 1)
    assert res.command is None and gate.counts[DropReason.SEQUENCE_JUMP] == 1
    res, _ = a.command(T0 + 3 * MS)  # the jump did not lock the first master out either
    assert res.command is not None
    b = GateMaster(gate)
    b.hello(T0 + 50 * MS)
    res, _ = b.command(T0 + 51 * MS)
    assert res.command is not None and res.new_session and res.command.packet.sequence == 1


def test_a_packet_from_the_future_cannot_poison_the_offset(gate):
    m = GateMaster(gate)
    m.hello(T0)
    m.command(T0 + 1 * MS)
    res, _ = m.command(T0 + 2 * MS, time_jump_ns=10_000 * MS)  # stamped 10 s ahead
    assert res.command is None and gate.counts[DropReason.FUTURE] == 1
    for k in range(3, 50):
        res, _ = m.command(T0 + k * MS)
        assert res.command is not None, f"locked out at command {k}"
    assert gate.counts[DropReason.STALE] == 0


def test_master_clock_jumps_forward_and_backward(gate):
    """A master whose clock jumps forward sends ``future`` packets, backward ``stale`` ones: the
    robot ignores them (and holds, by the watchdog); a new handshake restores control."""
    m = GateMaster(gate)
    m.hello(T0)
    m.command(T0 + 1 * MS)
    m.offset -= 2_000 * MS  # forward jump of the master clock by 2 s
    res, _ = m.command(T0 + 2 * MS)
    assert res.command is None and gate.counts[DropReason.FUTURE] == 1
    m.hello(T0 + 3 * MS)  # the master resyncs (trocar master does this by itself)
    res, _ = m.command(T0 + 40 * MS)
    assert res.command is not None and res.new_session
    m.offset += 5_000 * MS  # backward jump by 5 s
    res, _ = m.command(T0 + 41 * MS)
    assert res.command is None and gate.counts[DropReason.STALE] == 1
    m.hello(T0 + 42 * MS)
    res, _ = m.command(T0 + 80 * MS)
    assert res.command is not None and res.new_session


def test_old_queued_commands_cannot_start_a_session(gate):
    """A HELLO answered, then its first command arrives after the handshake timeout (the
    robot stalled, or the datagram sat in a queue): refused; the master asks again."""
    m = GateMaster(gate)
    m.hello(T0)
    res, _ = m.command(T0 + 1_500 * MS, delay_ns=1_499 * MS)
    assert res.command is None and gate.counts[DropReason.UNKNOWN_SESSION] == 1
    m.hello(T0 + 1_600 * MS)
    res, _ = m.command(T0 + 1_601 * MS)
    assert res.command is not None


def test_the_clock_bound_sees_a_delay_the_offset_cannot(gate):
    """The age bound from the handshake includes the whole delay: 40 ms of constant one-way
    delay is invisible to the offset (excess 0) but not to ``age_bound_ns``."""
    m = GateMaster(gate)
    m.hello(T0)
    res, _ = m.command(T0 + 41 * MS, delay_ns=40 * MS)
    acc = res.command
    assert acc.excess_delay_ns == 0
    assert acc.age_bound_ns >= 40 * MS


def test_v1_datagrams_are_refused_and_remembered(gate):
    from trocar.teleop.hostile import raw_command

    data = raw_command(Codec(KEY), 1, 1, 0, [0.0] * 6, version=1)
    assert gate.receive(data, ("127.0.0.1", 5), T0).command is None
    assert gate.counts[DropReason.BAD_VERSION] == 1 and gate.v1_address == ("127.0.0.1", 5)


def test_garbage_never_raises_and_is_counted(gate):
    for data in (
        b"",
        b"TRCR",
        bytes(80),
        b"\xff" * 600,
        Codec(KEY).encode(HelloPacket(1, 0, bytes(16)))[:-1],
    ):
        assert gate.receive(data, None, T0).command is None
    assert gate.counts[DropReason.INTERNAL] == 0 and gate.dropped == 5
