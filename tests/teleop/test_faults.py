"""Fault injector: seeded loss, delay, duplication and reordering do what they say."""

from __future__ import annotations

import pytest

from trocar.errors import ConfigurationError
from trocar.teleop.faults import FaultConfig, FaultInjector


def run(config, n=2000, period=1e-3):
    inj = FaultInjector(config)
    out = []
    for k in range(n):
        inj.submit(k.to_bytes(4, "little"), k * period)
        out += [(k * period, int.from_bytes(d, "little")) for d in inj.due(k * period)]
    out += [(1e9, int.from_bytes(d, "little")) for d in inj.due(1e9)]
    return inj, out


def test_no_faults_is_transparent():
    inj, out = run(FaultConfig(), n=100)
    assert [s for _, s in out] == list(range(100))
    assert not FaultConfig().active


def test_loss_is_seeded_and_near_its_rate():
    inj, out = run(FaultConfig(loss=0.2, seed=3))
    inj2, out2 = run(FaultConfig(loss=0.2, seed=3))
    assert out == out2
    assert 0.15 < inj.lost / inj.submitted < 0.25
    assert len(out) == inj.submitted - inj.lost


def test_fixed_delay():
    _, out = run(FaultConfig(delay_s=0.05), n=200)
    for t, s in out[:-1]:
        if t < 1e9:
            assert t == pytest.approx(s * 1e-3 + 0.05, abs=1.01e-3)
    assert out[0][1] == 0


def test_duplication_and_reordering():
    inj, out = run(FaultConfig(duplicate=0.1, reorder=0.1, seed=1))
    seqs = [s for _, s in out]
    assert len(seqs) == 2000 + inj.duplicated
    assert inj.duplicated > 100 and inj.reordered > 100
    assert any(b < a for a, b in zip(seqs, seqs[1:], strict=False))


def test_bad_config_raises():
    with pytest.raises(ConfigurationError):
        FaultConfig(loss=1.5)
    with pytest.raises(ConfigurationError):
        FaultConfig(delay_s=-1)
