"""A network fault injector for the master → robot path: delay, jitter, loss, duplication, reordering.

It sits between the master's encoder and its socket: ``submit(datagram, now_s)`` schedules the
datagram (or drops it), ``due(now_s)`` returns those whose release time has come, in release
order. Seeded, so a faulty session is reproducible from the command line.
"""

from __future__ import annotations

import heapq
import itertools
from dataclasses import dataclass, field

import numpy as np

from trocar.errors import ConfigurationError
from trocar.validate import number


@dataclass(frozen=True)
class FaultConfig:
    """What to inject. Probabilities are per datagram, independent, in [0, 1]."""

    delay_s: float = 0.0
    """Fixed one-way delay added to every datagram [s]."""
    jitter_s: float = 0.0
    """Extra delay drawn uniformly in [0, jitter_s] per datagram [s] (reorders when > period)."""
    loss: float = 0.0
    """Probability that a datagram is dropped."""
    duplicate: float = 0.0
    """Probability that a datagram is sent twice (the copy with its own delay draw)."""
    reorder: float = 0.0
    """Probability that a datagram is held back ``reorder_delay_s`` more, so later ones overtake it."""
    reorder_delay_s: float = 3e-3
    """Extra hold of a reordered datagram [s]."""
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("delay_s", "jitter_s", "reorder_delay_s"):
            v = getattr(self, name)
            number(v, f"{name} [s]", nonnegative=True)
        for name in ("loss", "duplicate", "reorder"):
            v = getattr(self, name)
            if not 0.0 <= v <= 1.0:
                raise ConfigurationError(f"{name} must be a probability in [0, 1], got {v}")

    @property
    def active(self) -> bool:
        return any((self.delay_s, self.jitter_s, self.loss, self.duplicate, self.reorder))


@dataclass
class FaultInjector:
    """Schedules datagrams according to ``config``; counters say what it did."""

    config: FaultConfig = field(default_factory=FaultConfig)
    submitted: int = 0
    lost: int = 0
    duplicated: int = 0
    reordered: int = 0
    delivered: int = 0

    def __post_init__(self) -> None:
        self._rng = np.random.default_rng(self.config.seed)
        self._queue: list[tuple[float, int, bytes]] = []
        self._tie = itertools.count()

    def _delay(self) -> float:
        c = self.config
        d = c.delay_s
        if c.jitter_s > 0:
            d += c.jitter_s * self._rng.random()
        return d

    def submit(self, datagram: bytes, now_s: float) -> None:
        """Schedule ``datagram`` sent at ``now_s`` [s] (any monotonic clock, same as ``due``)."""
        c = self.config
        self.submitted += 1
        if c.loss > 0 and self._rng.random() < c.loss:
            self.lost += 1
            return
        copies = 1
        if c.duplicate > 0 and self._rng.random() < c.duplicate:
            copies = 2
            self.duplicated += 1
        for _ in range(copies):
            t = now_s + self._delay()
            if c.reorder > 0 and self._rng.random() < c.reorder:
                t += c.reorder_delay_s
                self.reordered += 1
            heapq.heappush(self._queue, (t, next(self._tie), datagram))

    def due(self, now_s: float) -> list[bytes]:
        """Datagrams whose release time is ≤ ``now_s``, earliest first."""
        out = []
        q = self._queue
        while q and q[0][0] <= now_s:
            out.append(heapq.heappop(q)[2])
        self.delivered += len(out)
        return out

    @property
    def pending(self) -> int:
        """Datagrams scheduled but not yet released."""
        return len(self._queue)

    def counters(self) -> dict[str, int]:
        return {
            "submitted": self.submitted,
            "lost": self.lost,
            "duplicated": self.duplicated,
            "reordered": self.reordered,
            "delivered": self.delivered,
            "pending": self.pending,
        }
