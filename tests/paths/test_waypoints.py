"""Waypoint paths: derivatives, passing through the waypoints, the speed rule, and the CSV
loader's errors (each names the file, the line and the column)."""

from __future__ import annotations

import numpy as np
import pytest

from tests.paths.helpers import H, fd_check, waypoints_rest, waypoints_spline, write_csv
from trocar.errors import ConfigurationError
from trocar.paths import load_waypoints, waypoint_path


@pytest.mark.parametrize("make", [waypoints_rest, waypoints_spline])
def test_waypoint_derivatives_match_finite_differences(tmp_path, make):
    path = make(tmp_path)
    times = np.linspace(-0.1, path.total_duration + 0.1, 801)
    times = times[np.min(np.abs(times[:, None] - path.times), axis=1) > 10 * H]
    fd_check(path, times)


def test_waypoints_with_times_pass_through_them_at_rest(tmp_path):
    path = waypoints_rest(tmp_path)
    assert path.duration == 2.5 and path.name == "wp"
    for t, x in zip(path.times, path.points, strict=True):
        s = path.sample(t)
        np.testing.assert_allclose(s.position, x, atol=1e-15)
        assert np.all(np.abs(s.velocity) < 1e-14)


def test_waypoints_spline_passes_through_and_ends_at_rest(tmp_path):
    path = waypoints_spline(tmp_path)
    for t, x in zip(path.times, path.points, strict=True):
        np.testing.assert_allclose(path.sample(t).position, x, atol=1e-12)
    for t in (0.0, path.duration):
        s = path.sample(t)
        assert np.all(np.abs(s.velocity) < 1e-10) and np.all(np.abs(s.acceleration) < 1e-9)
    assert np.linalg.norm(path.sample(1.0).velocity) > 1e-3  # does not stop at the middle one


def test_waypoints_with_a_speed(tmp_path):
    f = write_csv(
        tmp_path, "# tip positions in m\nx, y, z\n\n0.5,0,-0.4\n0.6,0,-0.4\n0.6,0.05,-0.4\n"
    )
    path = waypoint_path(f, speed=0.05, offset=(0, 0, -0.01))
    np.testing.assert_allclose(path.times, [0, 1.875 * 0.1 / 0.05, 1.875 * 0.15 / 0.05])
    speed = np.linalg.norm(path.sample_many(np.linspace(0, path.duration, 5001)).velocity, axis=1)
    assert speed.max() == pytest.approx(0.05, rel=1e-6)
    np.testing.assert_allclose(path.start, [0.5, 0, -0.41])
    slow = waypoint_path(f, speed=0.05, a_max=0.01)
    assert slow.duration > path.duration


def _error(tmp_path, text, **kw):
    f = write_csv(tmp_path, text, name="bad_waypoints.csv")
    with pytest.raises(ConfigurationError) as info:
        waypoint_path(f, **kw)
    msg = str(info.value)
    assert "bad_waypoints.csv" in msg
    return msg


def test_csv_missing_column(tmp_path):
    msg = _error(tmp_path, "t,x,y\n0,1,2\n1,1,3\n")
    assert ":1:" in msg and "missing column" in msg and "'z'" in msg


def test_csv_unknown_column(tmp_path):
    msg = _error(tmp_path, "\n# comment\nt,x,y,z,w\n0,1,2,3,4\n")
    assert ":3:" in msg and "'w'" in msg


def test_csv_non_numeric_cell(tmp_path):
    msg = _error(tmp_path, "t,x,y,z\n0,1,2,3\n1,1,abc,3\n")
    assert ":3:" in msg and "column 'y'" in msg and "'abc'" in msg


def test_csv_nan_cell(tmp_path):
    msg = _error(tmp_path, "t,x,y,z\n0,1,2,3\n1,1,2,nan\n")
    assert ":3:" in msg and "column 'z'" in msg and "not finite" in msg


def test_csv_non_increasing_times(tmp_path):
    msg = _error(tmp_path, "t,x,y,z\n0,1,2,3\n1,1,2,3.1\n1,1,2,3.2\n")
    assert ":4:" in msg and "column 't'" in msg and "line 3" in msg


def test_csv_fewer_than_two_points(tmp_path):
    msg = _error(tmp_path, "t,x,y,z\n0,1,2,3\n")
    assert "at least 2 waypoints" in msg and "found 1" in msg


def test_csv_wrong_cell_count(tmp_path):
    msg = _error(tmp_path, "t,x,y,z\n0,1,2,3\n1,1,2\n")
    assert ":3:" in msg and "expected 4 cells" in msg


def test_csv_no_times_and_no_speed(tmp_path):
    assert "speed" in _error(tmp_path, "x,y,z\n0,0,0\n1,0,0\n")


def test_csv_times_and_a_speed(tmp_path):
    assert "'t' column" in _error(tmp_path, "t,x,y,z\n0,0,0,0\n1,1,0,0\n", speed=0.1)


def test_csv_repeated_point_without_times(tmp_path):
    msg = _error(tmp_path, "x,y,z\n0,0,0\n0,0,0\n", speed=0.1)
    assert ":3:" in msg and "repeats" in msg


def test_csv_missing_file(tmp_path):
    with pytest.raises(ConfigurationError, match="not found"):
        load_waypoints(tmp_path / "nope.csv")


def test_csv_bad_timing_name(tmp_path):
    f = write_csv(tmp_path, "t,x,y,z\n0,0,0,0\n1,1,0,0\n")
    with pytest.raises(ConfigurationError, match="'rest' or 'spline'"):
        waypoint_path(f, timing="cubic")
