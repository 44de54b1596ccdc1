"""The start-configuration solver on random reachable targets, and its refusal of a target out of
the workspace. The reference scenario's starts, the joint-limit
and trocar-side errors and the redundant robot's minimum-norm answer are in tests/test_scenario.py.
"""

from __future__ import annotations

import numpy as np
import pytest

import trocar
from trocar.errors import UnreachablePathError
from trocar.paths import solve_start_configuration

TOL = 1e-12
"""``solve_start_configuration``'s default ``tol`` [m]: it stops once |r| < tol, and |r| bounds
both the tip error and D (the residual's two parts)."""


def _reachable_targets(robot, n, rng):
    """(target [m], trocar [m], guess [m, rad], q*) with tip(q*) = target and the trocar on q*'s
    instrument, q* in the inner 80 % of each joint's range, the guess 1 % of the range off."""
    span = robot.q_max - robot.q_min
    for _ in range(n):
        q_star = robot.q_min + span * rng.uniform(0.1, 0.9, robot.nq)
        line = robot.instrument_line(q_star)
        depth = rng.uniform(0.25, 0.85) * line.length
        p_tr = line.origin_in_base + depth * line.direction_in_base
        guess = q_star + 0.01 * span * rng.standard_normal(robot.nq)
        yield robot.tip_position(q_star), p_tr, guess, q_star


def _distance(robot, q, p_tr) -> float:
    """D computed independently: |(p − a) × u| for the line through a along unit u."""
    line = robot.instrument_line(q)
    return float(np.linalg.norm(np.cross(p_tr - line.origin_in_base, line.direction_in_base)))


@pytest.mark.parametrize("name", ["d2m2", "panda"])
def test_random_reachable_targets_are_reached_within_tolerance(name):
    robot = trocar.load_robot(name)
    rng = np.random.default_rng(1)
    same_root = 0
    for target, p_tr, guess, q_star in _reachable_targets(robot, 25, rng):
        out = solve_start_configuration(robot, target, p_tr, guess, full_output=True)
        assert np.linalg.norm(robot.tip_position(out.q) - target) < TOL
        assert _distance(robot, out.q, p_tr) < TOL
        assert out.tip_error < TOL and out.trocar_distance < TOL
        assert np.all(out.q >= robot.q_min) and np.all(out.q <= robot.q_max)
        assert 0.0 < out.depth < robot.instrument_length
        same_root += np.abs(out.q - q_star).max() < 1e-9
    if robot.nq == 5:  # isolated roots: from 1 % off, the solver comes back to q*
        assert same_root == 25
    else:  # a redundant robot has a family of answers; the solver moves toward the guess
        assert same_root == 0


def test_target_out_of_the_workspace_is_refused_with_the_residual():
    robot = trocar.load_robot("d2m2")
    p_tr = np.array([1.5, 0.0, -0.3])  # 1.5 m in front of the base: out of reach
    q_guess = np.array([0.0, np.pi / 4, -np.pi / 2, 0.0, 0.0])
    with pytest.raises(UnreachablePathError, match="the solver failed: residual") as info:
        solve_start_configuration(robot, p_tr + [0.0, 0.0, -0.1], p_tr, q_guess)
    err = info.value
    assert err.reason == "solver failed"
    assert err.residual > 1e-3 and f"{err.residual:.3e} m" in str(err)
    assert "out of the workspace" in str(err) and "(1.50000, 0.00000, -0.40000)" in str(err)
