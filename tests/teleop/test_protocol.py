"""Wire protocol (version 2): round trips, layout, authentication, bounds, the replay window, the
freshness check, key files, and fuzzing of the decoder."""

from __future__ import annotations

import math
import struct

import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from trocar.errors import ConfigurationError, ProtocolError
from trocar.teleop.hostile import raw_command
from trocar.teleop.protocol import (
    HEADER,
    MAX_DATAGRAM,
    MAX_SEQUENCE_JUMP,
    ClockCheck,
    Codec,
    CommandPacket,
    DropReason,
    FaultCode,
    FeedbackPacket,
    HelloPacket,
    PacketType,
    PacketValidator,
    RobotState,
    SequenceWindow,
    WelcomePacket,
    load_key,
)

from .conftest import KEY, MS

OTHER_KEY = b"fedcba9876543210-other-key"
SESSION = 0x1122334455667788


def command(seq=1, t_ns=10 * MS, **kw):
    base = dict(
        position_in_base=(0.6, -0.03, -0.4),
        velocity_in_base=(0.01, 0.0, -0.02),
        enable=True,
        clutch=False,
        velocity_valid=True,
        session=SESSION,
    )
    base.update(kw)
    return CommandPacket(seq, t_ns, **base)


def feedback(seq=3):
    return FeedbackPacket(
        seq,
        123 * MS,
        7,
        99 * MS,
        (0.1, 0.2, 0.3),
        (0.1, 0.2, 0.31),
        1.5e-3,
        (0.0, -1.0, 2.0),
        RobotState.HOLDING,
        FaultCode.WATCHDOG,
        SESSION,
    )


def feedback_validator(codec, **kw):
    return PacketValidator(codec, SESSION, clock_lower_ns=0, clock_origin_ns=0, **kw)


@pytest.mark.parametrize("tag_size", [16, 32])
def test_command_round_trip(tag_size):
    codec = Codec(KEY, tag_size)
    pkt = command(clutch=True)
    data = codec.encode(pkt)
    assert len(data) == codec.size(PacketType.COMMAND)
    assert codec.decode(data) == pkt
    assert codec.decode(data, PacketType.COMMAND) == pkt


def test_feedback_hello_welcome_round_trip():
    codec = Codec(KEY)
    out = codec.decode(codec.encode(feedback()), PacketType.FEEDBACK)
    assert out == feedback() and out.state is RobotState.HOLDING
    hello = HelloPacket(4, 77, bytes(range(16)))
    assert codec.decode(codec.encode(hello)) == hello
    welcome = WelcomePacket(SESSION, 2, 88, bytes(range(16)), 77, busy=True)
    assert codec.decode(codec.encode(welcome)) == welcome


def test_layout_is_little_endian_and_documented_sizes():
    codec = Codec(KEY)
    data = codec.encode(command(seq=0x0102030405060708))
    assert data[:4] == b"TRCR" and data[4] == 2 and data[5] == PacketType.COMMAND
    assert data[8:16] == SESSION.to_bytes(8, "little")
    assert data[16:24] == bytes([8, 7, 6, 5, 4, 3, 2, 1])
    assert struct.unpack_from("<d", data, HEADER.size)[0] == 0.6
    assert HEADER.size == 32
    assert codec.size(PacketType.COMMAND) == 32 + 56 + 16
    assert codec.size(PacketType.FEEDBACK) == 32 + 104 + 16
    # a HELLO is as large as its WELCOME: the handshake amplifies nothing
    assert codec.size(PacketType.HELLO) == codec.size(PacketType.WELCOME) == 32 + 32 + 16


def test_wrong_key_is_rejected_and_counted():
    data = Codec(OTHER_KEY).encode(feedback())
    v = feedback_validator(Codec(KEY))
    assert v.accept(data, 0) is None
    assert v.counts[DropReason.UNAUTHENTICATED] == 1
    assert v.dropped == 1 and v.accepted == 0


def test_encode_refuses_what_the_receiver_would_drop():
    codec = Codec(KEY)
    with pytest.raises(ProtocolError, match="finite"):
        codec.encode(command(position_in_base=(math.nan, 0.0, 0.0)))
    with pytest.raises(ProtocolError, match="within"):
        codec.encode(command(position_in_base=(1e155, 0.0, 0.0)))
    with pytest.raises(ProtocolError, match="sequence"):
        codec.encode(command(seq=0))
    with pytest.raises(ProtocolError, match="connect first"):
        codec.encode(command(session=0))
    with pytest.raises(ConfigurationError):
        Codec(b"short")
    with pytest.raises(ConfigurationError):
        Codec(KEY, tag_size=8)


@pytest.mark.parametrize(
    ("values", "flags", "padding", "seq", "reason"),
    [
        ((math.inf, 0, 0, 0, 0, 0), 1, bytes(7), 1, DropReason.NON_FINITE),
        ((1e155, 0, 0, 0, 0, 0), 1, bytes(7), 1, DropReason.OUT_OF_RANGE),
        ((0, 0, 0, 1e300, 0, 0), 5, bytes(7), 1, DropReason.OUT_OF_RANGE),
        ((10.0000001, 0, 0, 0, 0, 0), 1, bytes(7), 1, DropReason.OUT_OF_RANGE),
        ((5e-324, 0, 0, 0, 0, 0), 1, bytes(7), 1, None),  # subnormal: finite and in bounds
        ((0, 0, 0, 0, 0, 0), 0x08, bytes(7), 1, DropReason.MALFORMED),  # unknown flag
        ((0, 0, 0, 0, 0, 0), 1, b"\x00" * 6 + b"\x01", 1, DropReason.MALFORMED),  # padding
        ((0, 0, 0, 0, 0, 0), 1, bytes(7), 0, DropReason.MALFORMED),  # sequences start at 1
    ],
)
def test_authenticated_bad_fields(values, flags, padding, seq, reason):
    codec = Codec(KEY)
    data = raw_command(codec, SESSION, seq, 0, values, flags, padding)
    got = codec.decode(data, PacketType.COMMAND)
    if reason is None:
        assert isinstance(got, CommandPacket)
    else:
        assert got is reason


def test_session_rules_and_wrong_direction():
    codec = Codec(KEY)
    assert codec.decode(raw_command(codec, 0, 1, 0, [0.0] * 6)) is DropReason.MALFORMED
    assert codec.decode(raw_command(codec, 1, 1, 0, [0.0] * 6, version=1)) is (
        DropReason.BAD_VERSION
    )
    assert codec.decode(codec.encode(feedback()), PacketType.COMMAND) is DropReason.BAD_TYPE


def test_replay_window_semantics():
    """63 below the newest accepted are remembered (``duplicate``); 64 and more below are
    ``out_of_order``, as the protocol document says."""
    w = SequenceWindow(64)
    for s in range(1, 101):
        w.commit(s)
    assert w.check(100 - 63) is DropReason.DUPLICATE
    assert w.check(100 - 64) is DropReason.OUT_OF_ORDER
    assert w.check(100) is DropReason.DUPLICATE
    assert w.check(101) is None
    assert w.check(100 + MAX_SEQUENCE_JUMP) is None
    assert w.check(101 + MAX_SEQUENCE_JUMP) is DropReason.SEQUENCE_JUMP
    assert SequenceWindow().check(2**64 - 1) is DropReason.SEQUENCE_JUMP


def test_duplicate_replay_and_out_of_order_are_counted():
    codec = Codec(KEY)
    v = feedback_validator(codec)
    p = [codec.encode(feedback(seq=s)._replace(robot_time_ns=s * MS)) for s in range(1, 6)]
    rx = 1000 * MS
    assert v.accept(p[0], rx + 1 * MS) is not None
    assert v.accept(p[2], rx + 3 * MS) is not None  # seq 2 skipped (lost, or late)
    assert v.accept(p[2], rx + 3 * MS) is None  # network duplicate
    assert v.accept(p[1], rx + 3 * MS) is None  # seq 2 arrives late: older than newest
    assert v.accept(p[0], rx + 9 * MS) is None  # replay of an old, accepted packet
    assert v.accept(p[4], rx + 5 * MS) is not None
    assert v.counts[DropReason.DUPLICATE] == 2
    assert v.counts[DropReason.OUT_OF_ORDER] == 1
    assert v.accepted == 3 and v.newest_sequence == 5


def test_clock_check_stale_future_and_the_bound():
    """Clocks differ by 5 s; the handshake says θ ≥ 5 s − 1 ms. A constant 2 ms delay passes, a
    packet held 60 ms more is stale, one stamped 10 s ahead is ``future`` and moves nothing."""
    theta = 5_000 * MS
    c = ClockCheck(theta - 1 * MS, 0, max_age_ns=50 * MS, drift_ppm=0.0)

    def send(t, delay):
        reason, offset, excess = c.check(t, t + theta + delay)
        if reason is None:
            c.commit(offset, t + theta + delay)
        return reason, excess

    assert send(1 * MS, 2 * MS) == (None, 0)
    assert c.offset_ns == theta + 2 * MS
    assert send(2 * MS, 62 * MS)[0] is DropReason.STALE
    assert send(3 * MS, -10_000 * MS)[0] is DropReason.FUTURE
    assert c.offset_ns == theta + 2 * MS  # not poisoned
    assert send(4 * MS, 12 * MS) == (None, 10 * MS)


def test_drift_allowance_relaxes_the_minimum():
    c = ClockCheck(-(10**12), 0, max_age_ns=1 * MS, drift_ppm=1000.0)
    c.commit(c.check(0, 0)[1], 0)
    # 10 s later the receiver's clock runs 5 ms ahead: within the 1000 ppm allowance (10 ms)
    reason, offset, excess = c.check(10_000 * MS, 10_005 * MS)
    assert reason is None


def test_load_key_text_and_binary(tmp_path, monkeypatch):
    f = tmp_path / "key.txt"
    f.write_bytes(KEY + b"\n")
    assert load_key(key_file=str(f)) == KEY  # a text key loses its newline
    binary = bytes(range(200, 216)) + b"\n"  # a binary key ending in 0x0A keeps it
    g = tmp_path / "key.bin"
    g.write_bytes(binary)
    assert load_key(key_file=str(g)) == binary
    monkeypatch.setenv("TROCAR_TELEOP_KEY", KEY.decode())
    assert load_key() == KEY
    monkeypatch.delenv("TROCAR_TELEOP_KEY")
    with pytest.raises(ConfigurationError, match="key"):
        load_key()
    with pytest.raises(ConfigurationError):
        load_key(key_file=str(tmp_path / "missing"))


# -- fuzzing ----------------------------------------------------------------------------------


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=MAX_DATAGRAM + 64))
def test_fuzz_arbitrary_bytes_never_raise_and_are_counted(data):
    v = feedback_validator(Codec(KEY))
    result = v.accept(data, 0)
    assert result is None  # a random datagram never carries a valid tag
    assert v.dropped == 1 and v.counts[DropReason.INTERNAL] == 0


@settings(max_examples=300, deadline=None)
@given(
    st.lists(
        st.tuples(st.integers(0, 151), st.integers(1, 255)),
        min_size=0,
        max_size=4,
        unique_by=lambda t: t[0],
    ),
    st.integers(-8, 8),
)
def test_fuzz_mutated_valid_packets(flips, length_change):
    assume(flips or length_change)
    codec = Codec(KEY)
    good = bytearray(codec.encode(feedback(seq=7)))
    for pos, mask in flips:
        good[pos] ^= mask
    data = bytes(good)
    if length_change > 0:
        data += bytes(length_change)
    elif length_change < 0:
        data = data[:length_change]
    v = feedback_validator(codec)
    assert v.accept(data, 0) is None  # any change of any byte or of the length: dropped once
    assert v.dropped == 1 and v.counts[DropReason.INTERNAL] == 0


@settings(max_examples=200, deadline=None)
@given(
    st.integers(1, 2**64 - 1),
    st.integers(1, 2**64 - 1),
    st.integers(-(2**63), 2**63 - 1),
    st.tuples(*[st.floats(-10.0, 10.0)] * 3),
    st.booleans(),
    st.booleans(),
)
def test_fuzz_round_trip_any_valid_command(session, seq, t_ns, pos, enable, clutch):
    codec = Codec(KEY)
    pkt = CommandPacket(seq, t_ns, pos, (0.0, 0.0, 0.0), enable, clutch, False, session)
    assert codec.decode(codec.encode(pkt)) == pkt


@settings(max_examples=100, deadline=None)
@given(st.lists(st.integers(1, 40), min_size=1, max_size=60))
def test_fuzz_sequence_stream_counts_add_up(seqs):
    """Any order of (possibly repeated) sequences: accepted + dropped = received, and the
    accepted sequences are strictly increasing."""
    codec = Codec(KEY)
    v = feedback_validator(codec)
    got = []
    for i, s in enumerate(seqs):
        r = v.accept(codec.encode(feedback(seq=s)._replace(robot_time_ns=s * MS)), (1000 + i) * MS)
        if r is not None:
            got.append(r.packet.sequence)
    assert v.accepted + v.dropped == len(seqs)
    assert got == sorted(set(got))
    assert v.counts[DropReason.DUPLICATE] + v.counts[DropReason.OUT_OF_ORDER] == len(seqs) - len(
        got
    )
