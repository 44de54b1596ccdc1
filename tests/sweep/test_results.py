"""Pareto front and best-row criterion; the RunConfig fields that sweeps add (σ scale, trocar
depth, per-link mismatch) change the run as documented."""

from __future__ import annotations

import numpy as np
import pytest

from trocar.experiment import RunConfig, run_experiment
from trocar.sweep.results import pareto_mask


def test_pareto_mask_against_brute_force():
    rng = np.random.default_rng(0)
    a = rng.integers(0, 6, 60).astype(float)
    b = rng.integers(0, 6, 60).astype(float)
    a[3] = np.nan
    mask = pareto_mask(a, b)
    for i in range(a.size):
        if not np.isfinite(a[i]):
            assert not mask[i]
            continue
        dominated = any(
            a[j] <= a[i] and b[j] <= b[i] and (a[j] < a[i] or b[j] < b[i])
            for j in range(a.size)
            if np.isfinite(a[j])
        )
        assert mask[i] == (not dominated), i


SHORT = dict(duration=0.03)


def _d_max(**kw) -> float:
    return run_experiment(RunConfig(**SHORT, **kw)).metrics.trocar_distance_max_m


def test_noise_sigma_scale_scales_the_noise():
    quiet = run_experiment(RunConfig(**SHORT, noise="noisy", noise_sigma_scale=0.0)).metrics
    base = run_experiment(RunConfig(**SHORT, noise="noisy")).metrics
    loud = run_experiment(RunConfig(**SHORT, noise="noisy", noise_sigma_scale=4.0)).metrics
    assert quiet.torque_increment_rms[0] < base.torque_increment_rms[0]
    assert base.torque_increment_rms[0] < loud.torque_increment_rms[0]
    with pytest.raises(ValueError, match="noise_sigma_scale"):
        RunConfig(noise_sigma_scale=-1.0)


def test_trocar_depth_raises_the_trocar_and_keeps_the_path():
    a = run_experiment(RunConfig(**SHORT))
    b = run_experiment(RunConfig(**SHORT, trocar_depth=0.02))
    np.testing.assert_allclose(b.log.x_d, a.log.x_d, atol=1e-12)
    np.testing.assert_allclose(b.log.p_tr[0] - a.log.p_tr[0], [0.0, 0.0, 0.02], atol=1e-12)


def test_per_link_mass_scale_is_a_tuple_and_changes_the_plant():
    c = RunConfig(mass_scale=[1.0, 1.0, 1.5, 1.0, 1.0])
    assert c.mass_scale == (1.0, 1.0, 1.5, 1.0, 1.0)
    assert "m1x1x1.5x1x1" in c.label
    assert _d_max(mass_scale=(1.0, 1.0, 1.5, 1.0, 1.0)) != _d_max()
    with pytest.raises(ValueError, match="mass_scale"):
        RunConfig(mass_scale=(1.0, -1.0))
