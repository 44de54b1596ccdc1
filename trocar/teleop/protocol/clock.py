"""The freshness check of one session: the clocks' offset bounded by the handshake, the age of
each packet beyond the fastest path seen."""

from __future__ import annotations

from dataclasses import dataclass

from trocar.teleop.protocol.drops import DropReason


@dataclass
class ClockCheck:
    """Freshness of one session's packets, with the two clocks' offset bounded by the handshake.

    ``d = receive_time − sender_time`` is the clock offset θ plus the packet's one-way delay, so
    ``d ≥ θ``. The handshake gives a lower bound of θ (``lower_ns``, valid at ``origin_ns`` on
    the receiver's clock; it loosens by ``drift_ppm`` of the elapsed time): a packet with
    ``d < lower − tolerance`` cannot come from a sender whose clock runs straight (``FUTURE``), and
    never moves the estimate. The estimate ``offset_ns`` is the smallest ``d`` accepted (relaxed
    upwards by ``drift_ppm``, never below the bound); a packet with ``d − offset > max_age_ns`` is
    ``STALE``: held up beyond the fastest path seen by more than ``max_age_ns``.
    """

    lower_ns: int
    """Lower bound of θ (receiver clock − sender clock) from the handshake [ns]."""
    origin_ns: int
    """Receiver time at which ``lower_ns`` held [ns]."""
    max_age_ns: int = 100_000_000
    tolerance_ns: int = 2_000_000
    """Slack of the ``FUTURE`` check (clock reading granularity) [ns]."""
    drift_ppm: float = 200.0
    offset_ns: int | None = None
    _last_rx_ns: int | None = None

    def bound(self, rx_ns: int) -> int:
        """The lower bound of θ at receiver time ``rx_ns`` [ns]."""
        return self.lower_ns - int(max(0, rx_ns - self.origin_ns) * self.drift_ppm * 1e-6)

    def check(self, sender_ns: int, rx_ns: int) -> tuple[DropReason | None, int, int]:
        """(reason or None, the offset estimate to commit, the excess delay [ns])."""
        d = rx_ns - sender_ns
        lower = self.bound(rx_ns)
        if d < lower - self.tolerance_ns:
            return DropReason.FUTURE, self.offset_ns or 0, 0
        offset = self.offset_ns
        if offset is not None and self._last_rx_ns is not None:
            offset += int(max(0, rx_ns - self._last_rx_ns) * self.drift_ppm * 1e-6)
        if offset is None or d < offset:
            offset = d
        offset = max(offset, lower)
        excess = max(0, d - offset)
        if excess > self.max_age_ns:
            return DropReason.STALE, offset, excess
        return None, offset, excess

    def commit(self, offset_ns: int, rx_ns: int) -> None:
        self.offset_ns = offset_ns
        self._last_rx_ns = rx_ns
