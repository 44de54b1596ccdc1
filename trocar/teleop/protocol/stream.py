"""A session's stream of packets from one sender: the session, sequence and freshness checks on
top of the ``Codec``'s (``check_stream``), and ``PacketValidator``, which counts every drop."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Generic, NamedTuple, TypeVar

from trocar.errors import ConfigurationError
from trocar.teleop.protocol.clock import ClockCheck
from trocar.teleop.protocol.codec import Codec
from trocar.teleop.protocol.drops import DropReason, new_counts
from trocar.teleop.protocol.packets import Packet, sender_time_ns
from trocar.teleop.protocol.replay import SequenceWindow
from trocar.teleop.protocol.wire import PacketType

P = TypeVar("P", bound=Packet)


class Accepted(NamedTuple, Generic[P]):
    """A packet that passed every check, with what the receiver measured about it."""

    packet: P
    receive_time_ns: int
    """Receiver's monotonic clock when the datagram was read [ns]."""
    excess_delay_ns: int
    """Delay beyond the fastest path seen in the session (≥ 0) [ns]; see ``ClockCheck``."""
    age_bound_ns: int = 0
    """Upper bound of the packet's true age from the handshake: ``d − lower bound`` [ns]. It
    includes the handshake's return path, so it is an over-estimate by up to one round trip."""


@dataclass
class PacketValidator:
    """Stateful check of one session's stream from one sender: framing, tag, session, sequence, age.

    ``accept`` never raises: it returns ``Accepted`` or ``None``, and counts every rejected
    datagram exactly once in ``counts[reason]``. ``session``: the only session id accepted.
    ``clock_lower_ns`` / ``clock_origin_ns``: the handshake's bound of the clock offset (see
    ``ClockCheck``). Used by the master for the robot's feedback; the robot side uses
    ``trocar.teleop.session.SessionGate``, which runs one of these checks per session.
    """

    codec: Codec
    session: int
    clock_lower_ns: int
    clock_origin_ns: int
    expected: PacketType = PacketType.FEEDBACK
    max_age_ns: int = 100_000_000
    """Largest excess delay accepted [ns] (default 100 ms)."""
    window: int = 64
    """Sequences below the newest remembered for duplicate detection."""
    drift_ppm: float = 200.0
    """Clock drift allowed between sender and receiver [µs/s]."""
    counts: dict[DropReason, int] = field(default_factory=new_counts)
    accepted: int = 0

    def __post_init__(self) -> None:
        if self.max_age_ns <= 0:
            raise ConfigurationError(f"max_age_ns must be > 0, got {self.max_age_ns}")
        self.sequence = SequenceWindow(self.window)
        self.clock = ClockCheck(
            self.clock_lower_ns, self.clock_origin_ns, self.max_age_ns, drift_ppm=self.drift_ppm
        )

    @property
    def newest_sequence(self) -> int | None:
        return self.sequence.newest

    @property
    def dropped(self) -> int:
        return sum(self.counts.values())

    def drop_counts(self) -> dict[str, int]:
        """``{reason: count}`` with string keys, for printing and JSON."""
        return {r.value: n for r, n in self.counts.items()}

    def accept(self, datagram: bytes, receive_time_ns: int) -> Accepted | None:
        try:
            packet = self.codec.decode(datagram, self.expected)
            result = (
                packet
                if isinstance(packet, DropReason)
                else check_stream(packet, self.session, self.sequence, self.clock, receive_time_ns)
            )
        except Exception:  # noqa: BLE001 — never raise in the receive loop
            result = DropReason.INTERNAL
        if isinstance(result, DropReason):
            self.counts[result] += 1
            return None
        self.accepted += 1
        return result


def check_stream(
    packet: P, session: int, window: SequenceWindow, clock: ClockCheck, rx_ns: int
) -> Accepted[P] | DropReason:
    """The session, sequence and freshness checks of one decoded packet; commits on success."""
    if getattr(packet, "session", None) != session:
        return DropReason.UNKNOWN_SESSION
    seq = packet.sequence
    reason = window.check(seq)
    if reason is not None:
        return reason
    sent = sender_time_ns(packet)
    reason, offset, excess = clock.check(sent, rx_ns)
    if reason is DropReason.STALE:
        clock.commit(offset, rx_ns)  # the estimate still follows the drift
    if reason is not None:
        return reason
    clock.commit(offset, rx_ns)
    window.commit(seq)
    return Accepted(packet, rx_ns, excess, max(0, rx_ns - sent - clock.bound(rx_ns)))
