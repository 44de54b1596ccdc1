"""Paths and timing laws: derivatives against finite differences, the reference numbers, rest at
both ends, argument validation, and the waypoint CSV loader's errors."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from trocar.errors import ConfigurationError
from trocar.paths import (
    MinimumJerkTiming,
    PathSample,
    TrapezoidalTiming,
    circle_path,
    helix_path,
    line_path,
    load_waypoints,
    waypoint_path,
)

P_TR = np.array([0.60174787, -0.03606245, -0.285])
H = 1e-5  # finite-difference step [s]


def _line():
    return line_path(P_TR + [-0.06, 0, -0.12], [0.8, 0, -0.6], 0.20, 0.16, 0.25)


def _circle():
    return circle_path(P_TR + [0, 0, -0.12], 0.05, 4.0)


def _helix():
    return helix_path(P_TR + [0, 0, -0.12], 0.05, 0.02, 2, 8.0)


def _csv(tmp_path, text, name="wp.csv"):
    f = tmp_path / name
    f.write_text(text)
    return f


def _waypoints_rest(tmp_path):
    f = _csv(tmp_path, "t,x,y,z\n0,0.5,0,-0.4\n1.0,0.55,0,-0.4\n2.5,0.55,0.05,-0.42\n")
    return waypoint_path(f)


def _waypoints_spline(tmp_path):
    f = _csv(tmp_path, "t,x,y,z\n0,0.5,0,-0.4\n1.0,0.55,0,-0.4\n2.5,0.55,0.05,-0.42\n")
    return waypoint_path(f, timing="spline")


def _fd_check(path, times):
    """Central differences of position and velocity against the analytic derivatives."""
    s = path.sample_many(times)
    sp, sm = path.sample_many(times + H), path.sample_many(times - H)
    v_fd = (sp.position - sm.position) / (2 * H)
    a_fd = (sp.velocity - sm.velocity) / (2 * H)
    assert np.max(np.abs(v_fd - s.velocity)) < 1e-7
    assert np.max(np.abs(a_fd - s.acceleration)) < 1e-6
    # and the check is not vacuous
    assert np.max(np.abs(s.velocity)) > 1e-2


@pytest.mark.parametrize("make", [_line, _circle, _helix])
def test_derivatives_match_finite_differences(make):
    path = make()
    times = np.linspace(0.0, path.total_duration + 0.3, 997) - 0.1
    if path.kind == "line":  # the trapezoid's acceleration jumps at 0, 0.64, 1.25, 1.89 s
        ta, T = path.timing.t_acc, path.duration
        switches = np.array([0.0, ta, T - ta, T])
        times = times[np.min(np.abs(times[:, None] - switches), axis=1) > 10 * H]
    else:  # minimum-jerk: the jerk jumps at 0 and T, the acceleration does not
        times = times[np.min(np.abs(times[:, None] - [0.0, path.duration]), axis=1) > 10 * H]
    _fd_check(path, times)


@pytest.mark.parametrize("make", [_waypoints_rest, _waypoints_spline])
def test_waypoint_derivatives_match_finite_differences(tmp_path, make):
    path = make(tmp_path)
    times = np.linspace(-0.1, path.total_duration + 0.1, 801)
    times = times[np.min(np.abs(times[:, None] - path.times), axis=1) > 10 * H]
    _fd_check(path, times)


def test_line_duration_and_peaks_are_the_spec_numbers():
    path = _line()
    assert path.duration == pytest.approx(0.2 / 0.16 + 0.16 / 0.25, abs=1e-12)
    assert path.duration == pytest.approx(1.89, abs=1e-12)
    assert not path.timing.triangular
    s = path.sample_many(np.linspace(0, path.duration, 20001))
    speed = np.linalg.norm(s.velocity, axis=1)
    acc = np.linalg.norm(s.acceleration, axis=1)
    assert speed.max() == pytest.approx(0.16, abs=1e-12)
    assert acc.max() == pytest.approx(0.25, abs=1e-12)
    assert np.linalg.norm(path.end - path.start) == pytest.approx(0.20, abs=1e-12)
    np.testing.assert_allclose((path.end - path.start) / 0.2, [0.8, 0, -0.6], atol=1e-12)
    assert path.hold == 0.5 and path.total_duration == pytest.approx(2.39)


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


def test_circle_radius_plane_and_closure():
    path = _circle()
    center = P_TR + [0, 0, -0.12]
    p = path.sample_many(np.linspace(0, path.duration, 2001)).position
    np.testing.assert_allclose(np.linalg.norm(p - center, axis=1), 0.05, atol=1e-14)
    np.testing.assert_allclose(p[:, 2], center[2], atol=1e-15)
    np.testing.assert_allclose(path.end, path.start, atol=1e-14)
    np.testing.assert_allclose(path.start, center + [0.05, 0, 0], atol=1e-15)
    # it really goes round: the point opposite the start is visited (half-way by symmetry)
    np.testing.assert_allclose(path.sample(2.0).position, center + [-0.05, 0, 0], atol=1e-14)
    assert path.duration == 4.0


def test_circle_in_a_tilted_plane_stays_in_it():
    n = np.array([0.0, 1.0, 1.0]) / math.sqrt(2)
    path = circle_path([0, 0, 0], 0.1, 2.0, normal=n, start_angle=0.3)
    p = path.sample_many(np.linspace(0, 2.0, 501)).position
    np.testing.assert_allclose(p @ n, 0.0, atol=1e-15)
    np.testing.assert_allclose(np.linalg.norm(p, axis=1), 0.1, atol=1e-15)


def test_helix_pitch_drop_and_radius():
    path = _helix()
    center = P_TR + [0, 0, -0.12]
    assert path.duration == 8.0 and path.drop == pytest.approx(0.04)
    p = path.sample_many(np.linspace(0, path.duration, 4001)).position
    np.testing.assert_allclose(np.linalg.norm(p[:, :2] - center[:2], axis=1), 0.05, atol=1e-14)
    assert np.all(np.diff(p[:, 2]) <= 1e-15)  # always descending (or at rest)
    # one turn after the start (half the time, by the symmetry of minimum jerk): 2 cm lower,
    # above the start point
    np.testing.assert_allclose(path.sample(4.0).position, path.start - [0, 0, 0.02], atol=1e-14)
    np.testing.assert_allclose(path.end, path.start - [0, 0, 0.04], atol=1e-14)
    np.testing.assert_allclose(path.start, center + [0.05, 0, 0], atol=1e-15)


@pytest.mark.parametrize("make", [_line, _circle, _helix])
def test_paths_start_and_end_at_rest(make):
    path = make()
    for t in (-1.0, 0.0, path.duration, path.duration + 0.25, path.total_duration, 100.0):
        s = path.sample(t)
        assert isinstance(s, PathSample)
        assert np.all(np.abs(s.velocity) < 1e-14), t
        if path.kind == "line" and t == 0.0:
            # the trapezoid's acceleration jumps at 0: reported right-continuous (a_max)
            np.testing.assert_allclose(s.acceleration, 0.25 * np.array([0.8, 0, -0.6]))
        else:
            assert np.all(np.abs(s.acceleration) < 1e-12), t
    np.testing.assert_array_equal(path.sample(-1.0).position, path.start)
    np.testing.assert_array_equal(path.sample(100.0).position, path.end)
    assert np.linalg.norm(path.sample(0.5 * path.duration).velocity) > 0.01


@pytest.mark.parametrize("make", [_line, _circle, _helix])
def test_sample_and_sample_many_agree_and_describe_is_json(make):
    path = make()
    t = np.array([-0.2, 0.1, 0.77, path.duration - 0.01, path.duration + 0.1])
    many = path.sample_many(t)
    assert many.position.shape == (5, 3)
    for i, ti in enumerate(t):
        one = path.sample(ti)
        for k in range(3):
            np.testing.assert_array_equal(one[k], many[k][i])
    d = json.loads(json.dumps(path.describe()))
    assert d["kind"] == path.kind and d["duration_s"] == path.duration


@pytest.mark.parametrize(
    "call, words",
    [
        (lambda: line_path([0, 0, 0], [1, 0, 0], -0.2, 0.16, 0.25), "length"),
        (lambda: line_path([0, 0, 0], [1, 0, 0], 0.2, 0.0, 0.25), "v_max"),
        (lambda: line_path([0, 0, 0], [1, 0, 0], 0.2, 0.16, -1), "a_max"),
        (lambda: line_path([0, 0, 0], [0, 0, 0], 0.2, 0.16, 0.25), "direction"),
        (lambda: line_path([0, 0, float("nan")], [1, 0, 0], 0.2, 0.16, 0.25), "start"),
        (lambda: line_path([0, 0], [1, 0, 0], 0.2, 0.16, 0.25), "start"),
        (lambda: circle_path([0, 0, 0], 0.0, 4.0), "radius"),
        (lambda: circle_path([0, 0, 0], 0.05, -4.0), "duration"),
        (lambda: circle_path([0, 0, 0], 0.05, 4.0, normal=[0, 0, 0]), "normal"),
        (lambda: helix_path([0, 0, 0], 0.05, -0.02, 2, 8), "pitch"),
        (lambda: helix_path([0, 0, 0], 0.05, 0.02, 0, 8), "turns"),
        (lambda: helix_path([0, 0, 0], 0.05, 0.02, 2, 8, hold=-1), "hold"),
        (lambda: _line().sample(float("inf")), "finite"),
    ],
)
def test_bad_path_arguments_raise_clear_errors(call, words):
    with pytest.raises(ConfigurationError, match=words):
        call()


# -- waypoints ---------------------------------------------------------------------------------
def test_waypoints_with_times_pass_through_them_at_rest(tmp_path):
    path = _waypoints_rest(tmp_path)
    assert path.duration == 2.5 and path.name == "wp"
    for t, x in zip(path.times, path.points, strict=True):
        s = path.sample(t)
        np.testing.assert_allclose(s.position, x, atol=1e-15)
        assert np.all(np.abs(s.velocity) < 1e-14)


def test_waypoints_spline_passes_through_and_ends_at_rest(tmp_path):
    path = _waypoints_spline(tmp_path)
    for t, x in zip(path.times, path.points, strict=True):
        np.testing.assert_allclose(path.sample(t).position, x, atol=1e-12)
    for t in (0.0, path.duration):
        s = path.sample(t)
        assert np.all(np.abs(s.velocity) < 1e-10) and np.all(np.abs(s.acceleration) < 1e-9)
    assert np.linalg.norm(path.sample(1.0).velocity) > 1e-3  # does not stop at the middle one


def test_waypoints_with_a_speed(tmp_path):
    f = _csv(tmp_path, "# tip positions in m\nx, y, z\n\n0.5,0,-0.4\n0.6,0,-0.4\n0.6,0.05,-0.4\n")
    path = waypoint_path(f, speed=0.05, offset=(0, 0, -0.01))
    np.testing.assert_allclose(path.times, [0, 1.875 * 0.1 / 0.05, 1.875 * 0.15 / 0.05])
    speed = np.linalg.norm(path.sample_many(np.linspace(0, path.duration, 5001)).velocity, axis=1)
    assert speed.max() == pytest.approx(0.05, rel=1e-6)
    np.testing.assert_allclose(path.start, [0.5, 0, -0.41])
    slow = waypoint_path(f, speed=0.05, a_max=0.01)
    assert slow.duration > path.duration


def _error(tmp_path, text, **kw):
    f = _csv(tmp_path, text, name="bad_waypoints.csv")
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
    f = _csv(tmp_path, "t,x,y,z\n0,0,0,0\n1,1,0,0\n")
    with pytest.raises(ConfigurationError, match="'rest' or 'spline'"):
        waypoint_path(f, timing="cubic")
