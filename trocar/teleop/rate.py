"""A rate keeper for fixed-rate loops (1 kHz control, 1 kHz master streaming).

Three ways to wait for the next tick (``mode``):

- ``"sleep"``: ``time.sleep`` until the deadline. Cheap, but the kernel's wake-up is late: on the
  2-core development machine 5–15 % of 1 kHz ticks were late by more than 0.5 ms.
- ``"spin"``: busy-wait on ``time.perf_counter``. Punctual (late by 0.5 ms almost never), but it
  burns a whole core, which two processes on a 2-core machine cannot both afford.
- ``"hybrid"`` (default): sleep until ``deadline − spin_margin_s``, then spin. Most of the period is
  spent sleeping; the spin absorbs the sleep's usual overshoot.

Deadlines are absolute (``t0 + k·period``), so jitter does not accumulate into drift.
**Catch-up policy:** a tick that starts late is counted (``late_ticks`` when later than
``late_threshold_s``) and the loop runs it at once; if whole periods were missed, those ticks are
skipped (counted in ``skipped_ticks``) and the next deadline is the first one still in the future —
the loop never bursts to catch up. Late ticks are logged on ``trocar.teleop.rate``, at most once
per second.
"""

from __future__ import annotations

import logging
import time
from typing import NamedTuple

import numpy as np

from trocar.errors import ConfigurationError
from trocar.validate import number

logger = logging.getLogger(__name__)

MODES = ("hybrid", "spin", "sleep")


class RateStats(NamedTuple):
    """Timing of a loop run by a ``RateKeeper``. Periods are between consecutive tick starts."""

    ticks: int
    """Ticks released."""
    period_s: float
    """Nominal period [s]."""
    period_median_s: float
    period_p99_s: float
    period_max_s: float
    period_error_p99_s: float
    """99th percentile of |period − nominal| [s]."""
    lateness_p99_s: float
    """99th percentile of (tick start − its deadline) [s]."""
    lateness_max_s: float
    late_ticks: int
    """Ticks that started more than ``late_threshold_s`` after their deadline (deadline misses)."""
    skipped_ticks: int
    """Whole periods skipped by the catch-up policy."""
    late_fraction: float
    """``late_ticks / ticks`` [-]."""

    def summary(self) -> str:
        ms = 1e3
        return (
            f"{self.ticks} ticks at {1 / self.period_s:.0f} Hz: period median "
            f"{self.period_median_s * ms:.3f} ms, p99 {self.period_p99_s * ms:.3f} ms, max "
            f"{self.period_max_s * ms:.3f} ms; |period error| p99 {self.period_error_p99_s * ms:.3f} "
            f"ms; deadline misses {self.late_ticks} ({100 * self.late_fraction:.2f} %), "
            f"skipped {self.skipped_ticks}; lateness p99 {self.lateness_p99_s * ms:.3f} ms, "
            f"max {self.lateness_max_s * ms:.3f} ms"
        )


class RateKeeper:
    """Releases a loop at ``frequency_hz``: call ``wait()`` at the end of each iteration.

    ``mode``: ``"hybrid"``, ``"spin"`` or ``"sleep"`` (module docstring). ``spin_margin_s``: in
    hybrid mode, how long before the deadline the sleep ends [s]. ``late_threshold_s``: lateness
    that counts as a deadline miss [s] (default half a period). ``capacity``: ticks whose timing is
    kept for the statistics (preallocated; later ticks still count misses).
    """

    def __init__(
        self,
        frequency_hz: float,
        *,
        mode: str = "hybrid",
        spin_margin_s: float = 0.3e-3,
        late_threshold_s: float | None = None,
        capacity: int = 2_000_000,
        name: str = "loop",
    ) -> None:
        frequency_hz = number(frequency_hz, "frequency_hz", positive=True)
        if mode not in MODES:
            raise ConfigurationError(f"mode must be one of {MODES}, got {mode!r}")
        number(spin_margin_s, "spin_margin_s [s]", nonnegative=True)
        self.period_s = 1.0 / float(frequency_hz)
        self.mode = mode
        self.spin_margin_s = float(spin_margin_s)
        self.late_threshold_s = (
            0.5 * self.period_s if late_threshold_s is None else float(late_threshold_s)
        )
        self.name = name
        self._starts = np.empty(int(capacity))
        self._lateness = np.empty(int(capacity))
        self.reset()

    def reset(self) -> None:
        """Start counting again; the first deadline is one period from now."""
        self.ticks = 0
        self.late_ticks = 0
        self.skipped_ticks = 0
        now = time.perf_counter()
        self._next = now + self.period_s
        self._last_log = -np.inf
        self._n = 0
        self.last_lateness_s = 0.0
        """How late the current tick started after its deadline [s]."""
        self.tick_start_s = now
        """``perf_counter`` time at which the current tick was released [s]."""

    @property
    def next_deadline_s(self) -> float:
        """``perf_counter`` time of the next deadline [s]."""
        return self._next

    def remaining_s(self) -> float:
        """Time left before the next deadline [s] (negative when already late)."""
        return self._next - time.perf_counter()

    def wait(self) -> float:
        """Block until the next tick and return its start time (``perf_counter``) [s]."""
        deadline = self._next
        if self.mode != "spin":
            delay = deadline - time.perf_counter()
            if self.mode == "hybrid":
                delay -= self.spin_margin_s
            if delay > 0:
                time.sleep(delay)
        now = time.perf_counter()
        while now < deadline:
            now = time.perf_counter()
        lateness = now - deadline
        self.ticks += 1
        if lateness > self.late_threshold_s:
            self.late_ticks += 1
            if now - self._last_log > 1.0:
                self._last_log = now
                logger.warning(
                    "%s: tick %d late by %.3f ms (%d late so far)",
                    self.name,
                    self.ticks,
                    lateness * 1e3,
                    self.late_ticks,
                )
        # catch-up policy: skip whole missed periods, never burst
        nxt = deadline + self.period_s
        if nxt <= now:
            missed = int((now - nxt) // self.period_s) + 1
            self.skipped_ticks += missed
            nxt += missed * self.period_s
        self._next = nxt
        if self._n < self._starts.size:
            self._starts[self._n] = now
            self._lateness[self._n] = lateness
            self._n += 1
        self.tick_start_s = now
        self.last_lateness_s = lateness
        return now

    def stats(self) -> RateStats:
        """Statistics over the kept ticks (the first period is measured from the second tick)."""
        n = self._n
        periods = np.diff(self._starts[:n])
        lateness = self._lateness[:n]
        if periods.size == 0:
            periods = np.array([self.period_s])
        if lateness.size == 0:
            lateness = np.zeros(1)
        err = np.abs(periods - self.period_s)
        return RateStats(
            ticks=self.ticks,
            period_s=self.period_s,
            period_median_s=float(np.median(periods)),
            period_p99_s=float(np.percentile(periods, 99)),
            period_max_s=float(periods.max()),
            period_error_p99_s=float(np.percentile(err, 99)),
            lateness_p99_s=float(np.percentile(lateness, 99)),
            lateness_max_s=float(lateness.max()),
            late_ticks=self.late_ticks,
            skipped_ticks=self.skipped_ticks,
            late_fraction=self.late_ticks / max(self.ticks, 1),
        )


def pin_to_cpu(cpu: int) -> None:
    """Pin the calling process to CPU core ``cpu`` (Linux): a 1 kHz loop then does not share its
    core with the other side of a loopback session. Clear errors where it cannot be done."""
    import os

    from trocar.errors import ConfigurationError

    if not hasattr(os, "sched_setaffinity"):
        raise ConfigurationError("--cpu needs os.sched_setaffinity (Linux)")
    available = sorted(os.sched_getaffinity(0))
    if cpu not in available:
        raise ConfigurationError(f"--cpu {cpu}: not one of this process's CPUs {available}")
    os.sched_setaffinity(0, {cpu})
