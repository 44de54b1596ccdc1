"""Wire protocol: round trips, authentication, sequence/age checks, and fuzzing of the decoder."""

from __future__ import annotations

import math
import struct

import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from trocar.errors import ConfigurationError, ProtocolError
from trocar.teleop.protocol import (
    HEADER,
    MAX_DATAGRAM,
    Codec,
    CommandPacket,
    DropReason,
    FaultCode,
    FeedbackPacket,
    PacketType,
    PacketValidator,
    RobotState,
    load_key,
)

KEY = b"0123456789abcdef-test-key"
OTHER_KEY = b"fedcba9876543210-other-key"
MS = 1_000_000


def command(seq=1, t_ns=10 * MS, **kw):
    base = dict(
        position_in_base=(0.6, -0.03, -0.4),
        velocity_in_base=(0.01, 0.0, -0.02),
        enable=True,
        clutch=False,
        velocity_valid=True,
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
    )


@pytest.mark.parametrize("tag_size", [16, 32])
def test_command_round_trip(tag_size):
    codec = Codec(KEY, tag_size)
    pkt = command(clutch=True)
    data = codec.encode(pkt)
    assert len(data) == codec.size(PacketType.COMMAND)
    assert codec.decode(data) == pkt
    assert codec.decode(data, PacketType.COMMAND) == pkt


def test_feedback_round_trip():
    codec = Codec(KEY)
    pkt = feedback()
    out = codec.decode(codec.encode(pkt), PacketType.FEEDBACK)
    assert out == pkt
    assert out.state is RobotState.HOLDING and out.fault is FaultCode.WATCHDOG


def test_layout_is_little_endian_and_documented_sizes():
    codec = Codec(KEY)
    data = codec.encode(command(seq=0x0102030405060708))
    assert data[:4] == b"TRCR" and data[4] == 1 and data[5] == PacketType.COMMAND
    assert data[8:16] == bytes([8, 7, 6, 5, 4, 3, 2, 1])
    assert struct.unpack_from("<d", data, HEADER.size)[0] == 0.6
    assert HEADER.size == 24
    assert codec.size(PacketType.COMMAND) == 24 + 56 + 16
    assert codec.size(PacketType.FEEDBACK) == 24 + 104 + 16


def test_wrong_key_is_rejected_and_counted():
    data = Codec(OTHER_KEY).encode(command())
    v = PacketValidator(Codec(KEY))
    assert v.accept(data, 0) is None
    assert v.counts[DropReason.UNAUTHENTICATED] == 1
    assert v.dropped == 1 and v.accepted == 0


def test_encode_refuses_non_finite_and_short_keys():
    with pytest.raises(ProtocolError):
        Codec(KEY).encode(command(position_in_base=(math.nan, 0.0, 0.0)))
    with pytest.raises(ConfigurationError):
        Codec(b"short")
    with pytest.raises(ConfigurationError):
        Codec(KEY, tag_size=8)


def test_non_finite_authenticated_packet_is_counted():
    codec = Codec(KEY)
    body = bytearray(codec.encode(command())[: -codec.tag_size])
    struct.pack_into("<d", body, HEADER.size + 8, math.inf)
    data = bytes(body) + codec.tag(bytes(body))
    v = PacketValidator(codec)
    assert v.accept(data, 0) is None
    assert v.counts[DropReason.NON_FINITE] == 1


def test_feedback_sent_to_the_robot_is_a_bad_type():
    codec = Codec(KEY)
    v = PacketValidator(codec, expected=PacketType.COMMAND)
    assert v.accept(codec.encode(feedback()), 0) is None
    assert v.counts[DropReason.BAD_TYPE] == 1


def test_duplicate_replay_and_out_of_order_are_counted():
    codec = Codec(KEY)
    v = PacketValidator(codec)
    p = [codec.encode(command(seq=s, t_ns=s * MS)) for s in range(1, 6)]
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


def test_replay_beyond_the_window_is_still_dropped():
    codec = Codec(KEY)
    v = PacketValidator(codec, window=4)
    first = codec.encode(command(seq=1, t_ns=1 * MS))
    assert v.accept(first, 1 * MS)
    assert v.accept(codec.encode(command(seq=100, t_ns=2 * MS)), 2 * MS)
    assert v.accept(first, 3 * MS) is None
    assert v.counts[DropReason.OUT_OF_ORDER] == 1


def test_stale_uses_the_clock_offset_estimate():
    """Clocks differ by 5 s; a constant 2 ms delay passes, a packet held 60 ms more is stale."""
    codec = Codec(KEY)
    v = PacketValidator(codec, max_age_ns=50 * MS, drift_ppm=0.0)
    offset = 5_000 * MS
    for s in range(1, 4):
        t = s * MS
        assert v.accept(codec.encode(command(seq=s, t_ns=t)), t + offset + 2 * MS) is not None
    assert v.offset_ns == offset + 2 * MS
    late = codec.encode(command(seq=4, t_ns=4 * MS))
    assert v.accept(late, 4 * MS + offset + 62 * MS) is None
    assert v.counts[DropReason.STALE] == 1
    ok = codec.encode(command(seq=5, t_ns=5 * MS))
    got = v.accept(ok, 5 * MS + offset + 12 * MS)
    assert got is not None and got.excess_delay_ns == 10 * MS


def test_drift_allowance_relaxes_the_minimum():
    codec = Codec(KEY)
    v = PacketValidator(codec, max_age_ns=1 * MS, drift_ppm=1000.0)
    assert v.accept(codec.encode(command(seq=1, t_ns=0)), 0)
    # 10 s later the receiver's clock runs 5 ms ahead: within the 1000 ppm allowance (10 ms)
    assert v.accept(codec.encode(command(seq=2, t_ns=10_000 * MS)), 10_005 * MS)
    assert v.counts[DropReason.STALE] == 0


def test_load_key(tmp_path, monkeypatch):
    f = tmp_path / "key"
    f.write_bytes(KEY + b"\n")
    assert load_key(key_file=str(f)) == KEY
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
    v = PacketValidator(Codec(KEY))
    result = v.accept(data, 0)
    assert result is None  # a random datagram never carries a valid tag
    assert v.dropped == 1 and v.counts[DropReason.INTERNAL] == 0


@settings(max_examples=300, deadline=None)
@given(
    st.lists(
        st.tuples(st.integers(0, 95), st.integers(1, 255)),
        min_size=0,
        max_size=4,
        unique_by=lambda t: t[0],
    ),
    st.integers(-8, 8),
)
def test_fuzz_mutated_valid_packets(flips, length_change):
    assume(flips or length_change)
    codec = Codec(KEY)
    good = bytearray(codec.encode(command(seq=7)))
    for pos, mask in flips:
        good[pos] ^= mask
    data = bytes(good)
    if length_change > 0:
        data += bytes(length_change)
    elif length_change < 0:
        data = data[:length_change]
    v = PacketValidator(codec)
    result = v.accept(data, 0)
    # any change of any byte or of the length breaks the packet: dropped, counted exactly once
    assert result is None
    assert v.dropped == 1 and v.counts[DropReason.INTERNAL] == 0


@settings(max_examples=200, deadline=None)
@given(
    st.integers(0, 2**64 - 1),
    st.integers(-(2**63), 2**63 - 1),
    st.tuples(*[st.floats(allow_nan=False, allow_infinity=False)] * 3),
    st.booleans(),
    st.booleans(),
)
def test_fuzz_round_trip_any_valid_command(seq, t_ns, pos, enable, clutch):
    codec = Codec(KEY)
    pkt = CommandPacket(seq, t_ns, pos, (0.0, 0.0, 0.0), enable, clutch, False)
    assert codec.decode(codec.encode(pkt)) == pkt


@settings(max_examples=100, deadline=None)
@given(st.lists(st.integers(1, 40), min_size=1, max_size=60))
def test_fuzz_sequence_stream_counts_add_up(seqs):
    """Any order of (possibly repeated) sequences: accepted + dropped = received, and the
    accepted sequences are strictly increasing."""
    codec = Codec(KEY)
    v = PacketValidator(codec)
    got = []
    for i, s in enumerate(seqs):
        r = v.accept(codec.encode(command(seq=s, t_ns=s * MS)), (1000 + i) * MS)
        if r is not None:
            got.append(r.packet.sequence)
    assert v.accepted + v.dropped == len(seqs)
    assert got == sorted(set(got))
    assert v.counts[DropReason.DUPLICATE] + v.counts[DropReason.OUT_OF_ORDER] == len(seqs) - len(
        got
    )
