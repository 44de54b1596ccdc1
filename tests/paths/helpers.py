"""Paths shared by the path tests: the reference scenario's line, circle and helix, waypoint
files, and the finite-difference check of a path's derivatives."""

from __future__ import annotations

import numpy as np

from trocar.paths import circle_path, helix_path, line_path, waypoint_path

P_TR = np.array([0.60174787, -0.03606245, -0.285])
H = 1e-5  # finite-difference step [s]


def line():
    return line_path(P_TR + [-0.06, 0, -0.12], [0.8, 0, -0.6], 0.20, 0.16, 0.25)


def circle():
    return circle_path(P_TR + [0, 0, -0.12], 0.05, 4.0)


def helix():
    return helix_path(P_TR + [0, 0, -0.12], 0.05, 0.02, 2, 8.0)


def write_csv(tmp_path, text, name="wp.csv"):
    f = tmp_path / name
    f.write_text(text)
    return f


def waypoints_rest(tmp_path):
    f = write_csv(tmp_path, "t,x,y,z\n0,0.5,0,-0.4\n1.0,0.55,0,-0.4\n2.5,0.55,0.05,-0.42\n")
    return waypoint_path(f)


def waypoints_spline(tmp_path):
    f = write_csv(tmp_path, "t,x,y,z\n0,0.5,0,-0.4\n1.0,0.55,0,-0.4\n2.5,0.55,0.05,-0.42\n")
    return waypoint_path(f, timing="spline")


def fd_check(path, times):
    """Central differences of position and velocity against the analytic derivatives."""
    s = path.sample_many(times)
    sp, sm = path.sample_many(times + H), path.sample_many(times - H)
    v_fd = (sp.position - sm.position) / (2 * H)
    a_fd = (sp.velocity - sm.velocity) / (2 * H)
    assert np.max(np.abs(v_fd - s.velocity)) < 1e-7
    assert np.max(np.abs(a_fd - s.acceleration)) < 1e-6
    # and the check is not vacuous
    assert np.max(np.abs(s.velocity)) > 1e-2
