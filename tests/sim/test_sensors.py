"""Encoder model: quantization, noise statistics, determinism, finite difference, filter."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import signal

import trocar
from trocar.errors import ConfigurationError
from trocar.sim import IdealSensor, Sensor
from trocar.sim.sensors import PRISMATIC_QUANTIZATION, REVOLUTE_QUANTIZATION

T = 1e-3


@pytest.fixture(scope="module")
def robot():
    return trocar.load_robot("d2m2")


def test_defaults_follow_the_joint_types(robot):
    s = Sensor(robot)
    assert s.quantization[0] == PRISMATIC_QUANTIZATION == 1e-6
    assert np.all(s.quantization[1:] == 2 * math.pi / 2**16)
    np.testing.assert_array_equal(s.sigma, [1e-5, 1e-4, 1e-4, 1e-4, 1e-4])


def test_quantization_rounds_to_the_nearest_count(robot):
    s = Sensor(robot, sigma=0.0)
    s.reset(T)
    rng = np.random.default_rng(1)
    for _ in range(200):
        q = rng.uniform(-1, 1, 5)
        qm = s.measure(q, np.zeros(5)).q
        counts = qm / s.quantization
        np.testing.assert_allclose(counts, np.round(counts), atol=1e-6)
        assert np.all(np.abs(qm - q) <= 0.5 * s.quantization * (1 + 1e-9))
    # a value just above half a count rounds up, just below rounds down
    q = np.array([0.51e-6, 0.49 * REVOLUTE_QUANTIZATION, 0, 0, 0])
    qm = s.measure(q, np.zeros(5)).q
    assert qm[0] == pytest.approx(1e-6) and qm[1] == 0.0


def test_noise_statistics(robot):
    n = 20000
    s = Sensor(robot, quantization=0.0, seed=3)
    s.reset(T)
    q0 = np.array([0.01, 0.2, -0.3, 0.4, -0.5])
    err = np.array([s.measure(q0, np.zeros(5)).q - q0 for _ in range(n)])
    sigma = s.sigma
    assert np.all(np.abs(err.mean(axis=0)) < 4 * sigma / math.sqrt(n))
    np.testing.assert_allclose(err.std(axis=0), sigma, rtol=0.03)
    # joints independent
    c = np.corrcoef(err.T)
    assert np.max(np.abs(c - np.eye(5))) < 0.05


def test_noise_plus_quantization_variance(robot):
    """σ_total² = σ² + Δ²/12 when the noise spreads over several counts (revolute: σ = 1e-4 rad
    = 1.04 counts)."""
    n = 40000
    s = Sensor(robot, seed=5)
    s.reset(T)
    q0 = np.array([0.0, 0.123456, 0, 0, 0])
    err = np.array([s.measure(q0, np.zeros(5)).q[1] - q0[1] for _ in range(n)])
    expect = math.sqrt(1e-4**2 + REVOLUTE_QUANTIZATION**2 / 12)
    assert err.std() == pytest.approx(expect, rel=0.03)


def test_seeded_and_deterministic(robot):
    def sequence(seed):
        s = Sensor(robot, seed=seed, filter_cutoff_hz=50.0)
        s.reset(T)
        out = []
        for k in range(50):
            q = np.full(5, 0.001 * k)
            out.append(np.concatenate(s.measure(q, np.zeros(5))))
        return np.array(out), s

    a, s = sequence(7)
    b, _ = sequence(7)
    c, _ = sequence(8)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    # reset re-seeds and clears the filter: the same sequence again
    s.reset(T)
    again = np.array(
        [np.concatenate(s.measure(np.full(5, 0.001 * k), np.zeros(5))) for k in range(50)]
    )
    np.testing.assert_array_equal(a, again)


def test_finite_difference_velocity(robot):
    s = Sensor(robot, quantization=0.0, sigma=0.0)
    slope = np.array([0.1, -0.5, 1.0, 2.0, -3.0])
    s.reset(T, qd0=slope)
    for k in range(20):
        m = s.measure(0.2 + slope * k * T, np.zeros(5))
        np.testing.assert_allclose(m.qd, slope, rtol=1e-9, atol=1e-9)


def test_first_tick_velocity_is_the_initial_condition(robot):
    s = Sensor(robot)
    s.reset(T)
    assert np.all(s.measure(np.full(5, 0.3), np.ones(5)).qd == 0.0)


def _amplitude_gain(sensor, f, cutoff_periods=2000):
    """Steady-state gain of the measured velocity for a sinusoidal position at f [Hz]."""
    sensor.reset(T)
    w = 2 * math.pi * f
    n = cutoff_periods
    t = np.arange(n) * T
    out = np.array([sensor.measure(np.full(5, math.sin(w * tk)), np.zeros(5)).qd[1] for tk in t])
    tail = slice(n // 2, n)
    # least-squares fit of a sinusoid at f to the second half
    X = np.column_stack([np.sin(w * t[tail]), np.cos(w * t[tail])])
    coef, *_ = np.linalg.lstsq(X, out[tail], rcond=None)
    return float(np.hypot(*coef)) / w  # true velocity amplitude is w


@pytest.mark.parametrize("kind", ["butterworth2", "first-order"])
@pytest.mark.parametrize("f", [5.0, 50.0, 200.0])
def test_filter_attenuation_matches_scipy_design(robot, kind, f):
    fc = 50.0
    s = Sensor(robot, quantization=0.0, sigma=0.0, filter_cutoff_hz=fc, filter=kind)
    gain = _amplitude_gain(s, f)
    # independent reference: scipy's digital Butterworth (bilinear, pre-warped) times the finite
    # difference's own response |(1 − e^{−jωT})/T| / ω
    b, a = signal.butter(2 if kind == "butterworth2" else 1, fc, fs=1 / T)
    _, h = signal.freqz(b, a, worN=[f], fs=1 / T)
    w = 2 * math.pi * f
    fd = abs((1 - np.exp(-1j * w * T)) / T) / w
    assert gain == pytest.approx(abs(h[0]) * fd, rel=2e-3)
    if f == fc:
        assert abs(h[0]) == pytest.approx(1 / math.sqrt(2), rel=1e-6)


def test_filter_reduces_velocity_noise(robot):
    def std(cutoff):
        s = Sensor(robot, seed=2, filter_cutoff_hz=cutoff)
        s.reset(T)
        v = np.array([s.measure(np.zeros(5), np.zeros(5)).qd[2] for _ in range(5000)])
        return v[100:].std()

    raw, filt = std(None), std(50.0)
    # white position noise σ through the finite difference: σ·√2/T (quantization adds a little)
    assert raw == pytest.approx(math.sqrt(2) * 1e-4 / T, rel=0.1)
    assert filt < 0.3 * raw


def test_ideal_sensor_passes_truth():
    s = IdealSensor()
    s.reset(T)
    q, qd = np.arange(5.0), -np.arange(5.0)
    m = s.measure(q, qd)
    assert np.array_equal(m.q, q) and np.array_equal(m.qd, qd)
    m.q[0] = 9
    assert q[0] == 0  # a copy


def test_bad_options(robot):
    with pytest.raises(ConfigurationError, match="sigma"):
        Sensor(robot, sigma=-1.0)
    with pytest.raises(ConfigurationError, match="filter"):
        Sensor(robot, filter="kalman")
    with pytest.raises(ConfigurationError, match="Nyquist"):
        Sensor(robot, filter_cutoff_hz=600.0).reset(T)
    with pytest.raises(ConfigurationError, match="reset"):
        Sensor(robot).measure(np.zeros(5), np.zeros(5))
