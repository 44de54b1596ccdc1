"""The default workspace of ``trocar serve``: reachable with the instrument through the trocar,
printed, and parsed from ``--workspace``."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from trocar.errors import ConfigurationError
from trocar.paths import solve_start_configuration
from trocar.robot import load_robot
from trocar.scenario import reference_scenario
from trocar.teleop.safety import Workspace, parse_workspace, scenario_workspace


def probe_points(ws: Workspace) -> list[np.ndarray]:
    lo, hi = ws.lower, ws.upper
    pts = [np.where(np.array(c, bool), hi, lo) for c in itertools.product([0, 1], repeat=3)]
    mid = (lo + hi) / 2
    for i in range(3):
        for v in (lo[i], hi[i]):
            p = mid.copy()
            p[i] = v
            pts.append(p)
    return pts + [mid]


@pytest.mark.parametrize("name", ["d2m2", "panda"])
def test_every_corner_of_the_default_workspace_is_reachable_through_the_trocar(name):
    robot = load_robot(name)
    scenario = reference_scenario(robot)
    ws = scenario_workspace(scenario)
    for p in probe_points(ws):
        q = solve_start_configuration(robot, p, scenario.p_tr, scenario.q_nom)
        assert np.allclose(robot.tip_position(q), p, atol=1e-9)
    # the paths themselves lie 2 cm inside it
    for path in ("line", "circle", "helix"):
        x = scenario.path(path).sample_many(np.linspace(0, 5, 50)).position
        assert all(ws.contains(p) for p in x)
        assert ws.distance_outside(x[0] + np.array([0.0, 0.0, 1.0])) > 0.5


def test_parse_workspace():
    scenario = reference_scenario(load_robot("d2m2"))
    assert parse_workspace("none") is None
    assert parse_workspace("auto", scenario).lower is not None
    s = parse_workspace("sphere:0.6,0,-0.4,0.1")
    assert s.radius == 0.1 and s.distance_outside(np.array([0.6, 0, -0.2])) == pytest.approx(0.1)
    b = parse_workspace("box:0,0,0,1,1,1")
    assert b.contains([0.5, 0.5, 0.5]) and not b.contains([1.5, 0.5, 0.5])
    with pytest.raises(ConfigurationError, match="--workspace"):
        parse_workspace("cube:1")
    with pytest.raises(ConfigurationError, match="--workspace"):
        parse_workspace("sphere:1,2")
