"""Rate keeper: deadlines, the catch-up policy and the statistics, on a fake clock (no timing
assertions on the real one: the machine is shared)."""

from __future__ import annotations

import pytest

from trocar.errors import ConfigurationError
from trocar.teleop import rate as rate_mod
from trocar.teleop.rate import RateKeeper


class FakeClock:
    """perf_counter/sleep with a scripted sleep overshoot; spinning advances 1 µs per read."""

    def __init__(self, overshoot_s=0.0):
        self.t = 100.0
        self.overshoot_s = overshoot_s
        self.sleeps = []

    def perf_counter(self):
        self.t += 1e-6
        return self.t

    def sleep(self, s):
        self.sleeps.append(s)
        self.t += s + self.overshoot_s


@pytest.fixture
def clock(monkeypatch):
    c = FakeClock()
    monkeypatch.setattr(rate_mod, "time", c)
    return c


def test_bad_options_raise():
    with pytest.raises(ConfigurationError):
        RateKeeper(0)
    with pytest.raises(ConfigurationError):
        RateKeeper(1000, mode="yield")
    with pytest.raises(ConfigurationError):
        RateKeeper(1000, spin_margin_s=-1)


@pytest.mark.parametrize("mode", ["hybrid", "spin", "sleep"])
def test_ticks_follow_absolute_deadlines(clock, mode):
    rk = RateKeeper(1000, mode=mode, capacity=100)
    t0 = rk.next_deadline_s
    for k in range(50):
        start = rk.wait()
        assert start >= t0 + k * 1e-3
        assert start - (t0 + k * 1e-3) < 1e-5  # no drift accumulates
    s = rk.stats()
    assert s.ticks == 50 and s.late_ticks == 0 and s.skipped_ticks == 0
    assert s.period_median_s == pytest.approx(1e-3, abs=1e-5)
    if mode == "spin":
        assert clock.sleeps == []
    if mode == "hybrid":
        assert all(d <= 1e-3 - 0.3e-3 + 1e-6 for d in clock.sleeps)


def test_late_tick_is_counted_and_missed_ticks_are_skipped_not_burst(clock):
    rk = RateKeeper(1000, mode="spin", capacity=100)
    rk.wait()
    clock.t += 3.6e-3  # the loop body overran by 3.6 periods
    start = rk.wait()
    assert rk.late_ticks == 1
    assert rk.skipped_ticks == 2  # deadlines +3 ms and +4 ms passed during the overrun
    assert rk.next_deadline_s > start  # the next deadline is in the future: no burst
    assert rk.next_deadline_s - start <= 1e-3
    t_before = clock.t
    rk.wait()
    assert clock.t - t_before > 0.3e-3  # it waited instead of releasing at once


def test_sleep_overshoot_counts_as_late(monkeypatch):
    clock = FakeClock(overshoot_s=0.8e-3)
    monkeypatch.setattr(rate_mod, "time", clock)
    rk = RateKeeper(1000, mode="sleep", capacity=100)
    for _ in range(10):
        rk.wait()
    s = rk.stats()
    assert s.late_ticks == 10 and s.late_fraction == 1.0
    assert s.lateness_max_s > 0.5e-3
    assert "deadline misses 10" in s.summary()


def test_hybrid_absorbs_the_same_overshoot_when_the_margin_covers_it(monkeypatch):
    clock = FakeClock(overshoot_s=0.2e-3)
    monkeypatch.setattr(rate_mod, "time", clock)
    rk = RateKeeper(1000, mode="hybrid", spin_margin_s=0.3e-3, capacity=100)
    for _ in range(10):
        rk.wait()
    assert rk.stats().late_ticks == 0
