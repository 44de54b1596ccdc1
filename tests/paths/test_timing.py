"""Timing laws: the trapezoid's triangular case, the minimum-jerk law's peaks and ends."""

from __future__ import annotations

import math

import numpy as np
import pytest

from trocar.paths import MinimumJerkTiming, TrapezoidalTiming


def test_trapezoid_becomes_triangular_when_too_short():
    law = TrapezoidalTiming(0.05, 0.16, 0.25)  # 0.05 < 0.16²/0.25 = 0.1024
    assert law.triangular
    assert law.duration == pytest.approx(2 * math.sqrt(0.05 / 0.25), abs=1e-12)
    s = law(np.linspace(0, law.duration, 10001))
    assert s.sd.max() == pytest.approx(math.sqrt(0.05 * 0.25), rel=1e-6)
    assert s.sd.max() < 0.16
    assert s.s[-1] == pytest.approx(0.05, abs=1e-15)


def test_minimum_jerk_law_peaks_and_ends():
    law = MinimumJerkTiming(2.0, 3.0)
    t = np.linspace(0, 2.0, 20001)
    s = law(t)
    assert s.s[0] == 0 and s.s[-1] == pytest.approx(3.0, abs=1e-14)
    assert s.sd.max() == pytest.approx(1.875 * 3.0 / 2.0, rel=1e-8)
    assert np.abs(s.sdd).max() == pytest.approx(law.peak_acceleration, rel=1e-6)
    for k in (1, 2):
        assert abs(s[k][0]) < 1e-15 and abs(s[k][-1]) < 1e-12
