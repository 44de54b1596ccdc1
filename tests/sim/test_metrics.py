"""Metrics on a hand-built log with known values."""

from __future__ import annotations

import math

import numpy as np
import pytest

from trocar.errors import ConfigurationError
from trocar.sim import Log, compute_metrics, format_metrics


def test_metrics_known_values():
    n, nq = 4, 2
    log = Log.allocate(n, nq, {"control_dt_s": 1e-3})
    log.t[:] = np.arange(n) * 1e-3
    log.e[:] = [0.0, 3e-3, 4e-3, 0.0]  # RMS = sqrt((9+16)/4) mm = 2.5 mm
    log.D[:] = [1e-3, 1e-3, -0.0, 1e-3]  # RMS = sqrt(3/4) mm
    log.tau[:] = [[1.0, -2.0], [2.0, -2.0], [0.0, 5.0], [1.0, -6.0]]
    # increments joint 1: 1, -2, 1 -> RMS sqrt(6/3); joint 2: 0, 7, -11 -> sqrt(170/3)
    log.n_saturated[:] = [0, 2, 0, 1]
    log.compute_time_s[:] = [1e-6, 2e-6, 3e-6, 100e-6]
    m = compute_metrics(log)
    assert m.n_samples == 4
    assert m.duration_s == pytest.approx(4e-3)
    assert m.tracking_error_max_m == pytest.approx(4e-3)
    assert m.tracking_error_rms_m == pytest.approx(2.5e-3)
    assert m.trocar_distance_max_m == pytest.approx(1e-3)
    assert m.trocar_distance_rms_m == pytest.approx(math.sqrt(0.75) * 1e-3)
    assert m.peak_torque == pytest.approx((2.0, 6.0))
    assert m.torque_increment_rms == pytest.approx((math.sqrt(2.0), math.sqrt(170 / 3)))
    assert m.saturation_count == 3
    assert m.saturated_ticks == 2
    assert m.compute_time_median_s == pytest.approx(2.5e-6)
    assert m.compute_time_p99_s == pytest.approx(np.percentile([1, 2, 3, 100], 99) * 1e-6)
    d = m.as_dict()
    assert d["peak_torque"] == [2.0, 6.0] and isinstance(d["saturation_count"], int)
    text = format_metrics(m, joint_names=["a", "b"], title="T")
    assert "4.0000 / 2.5000 mm" in text
    assert "2.5 / " in text  # median compute time in µs
    assert text.splitlines()[0] == "T" and "\nb " in text


def test_empty_log_refused():
    with pytest.raises(ConfigurationError, match="empty"):
        compute_metrics(Log.allocate(0, 5))
