"""Line, circle and helix: derivatives against finite differences, the reference numbers, rest at
both ends, sampling one or many instants, argument validation."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from tests.paths.helpers import P_TR, H, circle, fd_check, helix, line
from trocar.errors import ConfigurationError
from trocar.paths import PathSample, circle_path, helix_path, line_path


@pytest.mark.parametrize("make", [line, circle, helix])
def test_derivatives_match_finite_differences(make):
    path = make()
    times = np.linspace(0.0, path.total_duration + 0.3, 997) - 0.1
    if path.kind == "line":  # the trapezoid's acceleration jumps at 0, 0.64, 1.25, 1.89 s
        ta, T = path.timing.t_acc, path.duration
        switches = np.array([0.0, ta, T - ta, T])
        times = times[np.min(np.abs(times[:, None] - switches), axis=1) > 10 * H]
    else:  # minimum-jerk: the jerk jumps at 0 and T, the acceleration does not
        times = times[np.min(np.abs(times[:, None] - [0.0, path.duration]), axis=1) > 10 * H]
    fd_check(path, times)


def test_line_duration_and_peaks_are_the_spec_numbers():
    path = line()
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


def test_circle_radius_plane_and_closure():
    path = circle()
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
    path = helix()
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


@pytest.mark.parametrize("make", [line, circle, helix])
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


@pytest.mark.parametrize("make", [line, circle, helix])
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
        (lambda: line().sample(float("inf")), "finite"),
    ],
)
def test_bad_path_arguments_raise_clear_errors(call, words):
    with pytest.raises(ConfigurationError, match=words):
        call()
