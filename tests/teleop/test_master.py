"""Recorded master logs: read back, interpolated, refused when malformed."""

from __future__ import annotations

import numpy as np
import pytest

from trocar.errors import ConfigurationError
from trocar.teleop.master import RecordedMaster


def test_recorded_master_interpolates(tmp_path):
    t = np.linspace(0, 1, 11)
    p = np.stack([t, 2 * t, 0 * t], 1)
    f = tmp_path / "m.npz"
    np.savez(f, t=t + 5.0, position=p)
    m = RecordedMaster(f)
    assert m.total_duration == pytest.approx(1.0)
    s = m.sample(0.25)
    assert np.allclose(s.position, [0.25, 0.5, 0])
    assert np.allclose(s.velocity, [1, 2, 0])
    assert np.allclose(m.sample(9.0).position, p[-1])  # held at the end


def test_recorded_master_reads_a_sim_log_and_refuses_bad_files(tmp_path):
    t = np.linspace(0, 1, 5)
    f = tmp_path / "sim.npz"
    np.savez(f, t=t, x_d=np.zeros((5, 3)), xd_d=np.zeros((5, 3)))
    assert RecordedMaster(f).total_duration == 1.0
    g = tmp_path / "bad.npz"
    np.savez(g, t=t, position=np.zeros((4, 3)))
    with pytest.raises(ConfigurationError):
        RecordedMaster(g)
    with pytest.raises(ConfigurationError):
        RecordedMaster(tmp_path / "missing.npz")


def test_ping_pong_is_continuous_and_reverses_velocity():
    from trocar.teleop.master import MasterSample, PingPong

    class Ramp:
        total_duration = 2.0

        def sample(self, t):
            t = min(max(t, 0.0), 2.0)
            return MasterSample(np.array([t, 0.0, 0.0]), np.array([1.0, 0.0, 0.0]))

    pp = PingPong(Ramp())
    assert np.allclose(pp.sample(1.5).position, [1.5, 0, 0])
    assert np.allclose(pp.sample(2.5).position, [1.5, 0, 0])  # on the way back
    assert pp.sample(2.5).velocity[0] == -1.0
    assert np.allclose(pp.sample(4.25).position, [0.25, 0, 0])
    assert pp.total_duration == float("inf")
