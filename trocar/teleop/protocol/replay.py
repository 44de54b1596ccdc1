"""The anti-replay window of one session: duplicates, reordering and sequence jumps."""

from __future__ import annotations

from dataclasses import dataclass

from trocar.errors import ConfigurationError
from trocar.teleop.protocol.drops import DropReason
from trocar.teleop.protocol.wire import MAX_SEQUENCE_JUMP


@dataclass
class SequenceWindow:
    """The anti-replay window of one session (as IPsec's): the newest accepted sequence and a
    bitmap of the ``window`` sequences below it. ``check`` says what a sequence would be;
    ``commit`` records it once the packet passed every other check."""

    window: int = 64
    newest: int | None = None
    _seen: int = 0  # bit i set: newest - i was accepted

    def __post_init__(self) -> None:
        if not 1 <= self.window <= 4096:
            raise ConfigurationError(f"window must be in [1, 4096], got {self.window}")

    def check(self, seq: int) -> DropReason | None:
        newest = self.newest
        if newest is None:
            return DropReason.SEQUENCE_JUMP if seq > MAX_SEQUENCE_JUMP else None
        if seq <= newest:
            back = newest - seq
            if back < self.window and (self._seen >> back) & 1:
                return DropReason.DUPLICATE
            return DropReason.OUT_OF_ORDER
        if seq - newest > MAX_SEQUENCE_JUMP:
            return DropReason.SEQUENCE_JUMP
        return None

    def commit(self, seq: int) -> None:
        newest = self.newest
        if newest is None:
            self._seen = 1
        else:
            shift = seq - newest
            mask = (1 << self.window) - 1
            self._seen = ((self._seen << shift) | 1) & mask if shift < self.window else 1
        self.newest = seq
