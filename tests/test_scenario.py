"""The reference scenario, scenario files, the start-configuration solver and the
reachability check on D2M2 (and on a 6-dof variant for the redundant case)."""

from __future__ import annotations

import copy
import json
import math
import tomllib
from dataclasses import replace

import numpy as np
import pytest

import trocar
from trocar.errors import ConfigurationError, UnreachablePathError
from trocar.paths import check_path_reachable, line_path, solve_start_configuration
from trocar.robot import load_robot, parse_robot_dict
from trocar.robot.description import resolve_robot_path
from trocar.scenario import Scenario, load_scenario, reference_scenario
from trocar.trocar_motion import BreathingTrocar, StepTrocar

Q_NOM = np.array([0.0, math.pi / 4, -math.pi / 2, 0.0, 0.0])


@pytest.fixture(scope="module")
def robot():
    return trocar.load_robot("d2m2")


@pytest.fixture(scope="module")
def scenario(robot):
    return reference_scenario(robot)


def _distance(robot, q, p_tr) -> float:
    """D computed independently: |(p − a) × u| for the line through a along unit u."""
    line = robot.instrument_line(q)
    return float(np.linalg.norm(np.cross(p_tr - line.origin_in_base, line.direction_in_base)))


def test_reference_scenario_is_spec_7(robot, scenario):
    np.testing.assert_allclose(scenario.q_nom, Q_NOM, atol=1e-15)
    np.testing.assert_allclose(scenario.p_tr, robot.tip_position(Q_NOM) + [0, 0, 0.12], atol=1e-15)
    np.testing.assert_allclose(scenario.p_tr, [0.60175, -0.03606, -0.285], atol=5e-6)
    assert _distance(robot, Q_NOM, scenario.p_tr) < 1e-12  # on the vertical instrument
    np.testing.assert_allclose(scenario.line_start, scenario.p_tr + [-0.06, 0, -0.12])
    np.testing.assert_allclose(scenario.circle_center, scenario.p_tr + [0, 0, -0.12])
    line, circle, helix = (scenario.path(n) for n in ("line", "circle", "helix"))
    assert line.duration == pytest.approx(1.89, abs=1e-12)
    np.testing.assert_allclose(line.direction, [0.8, 0, -0.6])
    assert line.length == 0.20 and line.timing.v_max == 0.16 and line.timing.a_max == 0.25
    assert circle.radius == 0.05 and circle.duration == 4.0 and circle.pitch == 0.0
    assert helix.radius == 0.05 and helix.pitch == 0.02 and helix.turns == 2 and helix.duration == 8
    assert all(p.hold == 0.5 for p in (line, circle, helix))
    json.dumps(scenario.describe())


def test_scenario_fields_are_overridable(robot, scenario):
    small = replace(scenario, circle_radius=0.03, hold=1.0)
    assert small.path("circle").radius == 0.03 and small.path("circle").hold == 1.0
    moved = scenario.with_trocar(scenario.p_tr + [0, 0.01, 0])
    np.testing.assert_allclose(moved.line_start, scenario.line_start + [0, 0.01, 0])
    with pytest.raises(ConfigurationError, match="radius"):
        replace(scenario, circle_radius=-0.05)
    with pytest.raises(ConfigurationError, match="unknown path"):
        scenario.path("spiral")


@pytest.mark.parametrize("name", ["line", "circle", "helix"])
def test_start_configuration_tip_on_target_and_through_trocar(robot, scenario, name):
    path = scenario.path(name)
    out = solve_start_configuration(
        robot, path.start, scenario.p_tr, scenario.q_nom, full_output=True
    )
    q = out.q
    assert np.linalg.norm(robot.tip_position(q) - path.start) < 1e-9
    assert _distance(robot, q, scenario.p_tr) < 1e-9
    assert out.tip_error < 1e-9 and out.trocar_distance < 1e-9
    assert np.all(q >= robot.q_min) and np.all(q <= robot.q_max)
    assert 0.0 < out.depth < robot.instrument_length
    # and it is not just q_nom: the tip moved to the path start
    assert np.linalg.norm(q - scenario.q_nom) > 0.05


@pytest.mark.parametrize("name, n", [("line", None), ("circle", 200), ("helix", 300)])
def test_reference_paths_are_reachable_on_d2m2(robot, scenario, name, n):
    path = scenario.path(name)
    q0 = scenario.start_configuration(robot, path)
    report = check_path_reachable(robot, path, scenario.p_tr, q0, n)
    assert report.times[-1] == pytest.approx(path.total_duration)
    assert report.max_residual < 1e-9
    assert np.all(report.min_margin > 0.05)
    assert np.all(report.q_min_used >= robot.q_min) and np.all(report.q_max_used <= robot.q_max)
    # the solutions are really on the path and through the trocar
    for i in range(0, len(report.times), 37):
        x = path.sample(report.times[i]).position
        assert np.linalg.norm(robot.tip_position(report.q[i]) - x) < 1e-9
        assert _distance(robot, report.q[i], scenario.p_tr) < 1e-9
    lo, hi = report.depth_range
    assert 0 < lo <= hi < robot.instrument_length
    json.dumps(report.describe())


def test_unreachable_path_names_the_time(robot, scenario):
    path = line_path(scenario.line_start, [1, 0, 0], 1.0, 0.16, 0.25, name="far")
    q0 = scenario.start_configuration(robot, path)
    with pytest.raises(UnreachablePathError) as info:
        check_path_reachable(robot, path, scenario.p_tr, q0)
    err = info.value
    assert 0.0 < err.time < path.duration
    assert f"t = {err.time:.3f} s" in str(err) and "'far'" in str(err)
    np.testing.assert_allclose(err.tip_target, path.sample(err.time).position)
    assert err.reason in ("joint limit", "solver failed", "too far from the trocar")


def test_start_target_one_metre_away_is_unreachable(robot, scenario):
    with pytest.raises(UnreachablePathError, match="instrument length") as info:
        solve_start_configuration(robot, scenario.p_tr + [1, 0, 0], scenario.p_tr, Q_NOM)
    assert info.value.reason == "too far from the trocar"


def test_joint_limit_is_named_with_the_excess(robot, scenario):
    low = scenario.with_trocar(scenario.p_tr + [0, 0, -0.3])  # q1 would need -0.34 m
    with pytest.raises(UnreachablePathError, match=r"joint q1 .* lower limit -0.2500 m by") as info:
        low.start_configuration(robot, low.path("line"))
    assert info.value.reason == "joint limit" and info.value.joint == 0
    assert info.value.excess == pytest.approx(0.0928, abs=1e-3)


def test_trocar_beyond_the_tip_is_a_clear_error(robot, scenario):
    above = scenario.p_tr + [0.01, 0, 0.05]  # the tip target is above the trocar
    with pytest.raises(UnreachablePathError, match="trocar beyond the tip") as info:
        solve_start_configuration(robot, above, scenario.p_tr, Q_NOM)
    assert info.value.reason == "trocar beyond the tip"


def test_reachability_with_a_moving_trocar(robot, scenario):
    path = scenario.path("circle")
    motion = BreathingTrocar(scenario.p_tr) + StepTrocar(scenario.p_tr, (0.005, 0, 0), 2.0, 0.5)
    q0 = solve_start_configuration(robot, path.start, motion.position(0.0), Q_NOM)
    report = check_path_reachable(robot, path, motion, q0, 120)
    for i in range(0, 120, 17):
        assert _distance(robot, report.q[i], motion.position(report.times[i])) < 1e-9
    # against the fixed trocar the configurations differ: the trocar motion was used
    fixed = check_path_reachable(robot, path, scenario.p_tr, q0, 120)
    assert np.abs(report.q - fixed.q).max() > 1e-3


def _six_dof():
    """D2M2 on a carriage that slides along base −y: a redundant (nq = 6) robot."""
    data = tomllib.loads(resolve_robot_path("d2m2").read_text())
    slide = copy.deepcopy(data["joints"][0])
    slide.update(name="y", alpha="pi/2")
    data["joints"][0]["alpha"] = "-pi/2"
    data["joints"].insert(0, slide)
    data["robot"]["name"] = "d2m2-on-rail"
    return load_robot(parse_robot_dict(data, "test: d2m2 on a rail"))


def test_redundant_robot_minimum_norm_start(scenario):
    r6 = _six_dof()
    guess = np.r_[0.05, Q_NOM]
    np.testing.assert_allclose(
        r6.tip_position(np.r_[0.0, Q_NOM]),
        trocar.load_robot("d2m2").tip_position(Q_NOM),
        atol=1e-15,
    )
    target = scenario.line_start
    q = solve_start_configuration(r6, target, scenario.p_tr, guess)
    assert np.linalg.norm(r6.tip_position(q) - target) < 1e-9
    assert _distance(r6, q, scenario.p_tr) < 1e-9
    # minimum distance to the guess on the solution set: q_guess − q has no null-space part
    from trocar.paths import _residual  # the solver's own Jacobian, checked below

    _, J, _ = _residual(r6, q, target, scenario.p_tr)
    N = np.eye(6) - np.linalg.pinv(J) @ J
    assert np.linalg.norm(N @ (guess - q)) < 1e-6
    assert np.linalg.norm(q - guess) > 0.05  # it did move
    report = check_path_reachable(r6, scenario.path("line"), scenario.p_tr, q, 80)
    assert report.max_residual < 1e-9


def test_solver_jacobian_matches_finite_differences(robot, scenario):
    from trocar.paths import _residual

    q = Q_NOM + np.array([0.01, 0.1, -0.2, 0.15, -0.1])
    x = scenario.line_start
    r0, J, _ = _residual(robot, q, x, scenario.p_tr)
    # the trocar rows use the basis B frozen at q: differentiate with the same B
    from trocar.instrument import trocar_geometry
    from trocar.paths import _perp_basis

    B = _perp_basis(trocar_geometry(robot, q, scenario.p_tr).direction_in_base)
    h = 1e-7
    J_fd = np.empty_like(J)
    for k in range(robot.nq):
        dq = np.zeros(robot.nq)
        dq[k] = h
        rows = []
        for s in (1, -1):
            qq = q + s * dq
            g = trocar_geometry(robot, qq, scenario.p_tr)
            rows.append(np.r_[robot.tip_position(qq) - x, B.T @ g.error_in_base])
        J_fd[:, k] = (rows[0] - rows[1]) / (2 * h)
    assert np.abs(r0[3:]).max() > 1e-3  # off the trocar, so the test is not trivial
    # tip rows; trocar rows: d(Bᵀe) = −Bᵀ(dp_a + depth·du) = −Bᵀ J_l dq exactly, on or off the
    # trocar, because the link point at p_l moves by dp_a + depth·du
    np.testing.assert_allclose(J, J_fd, atol=1e-7)


# -- scenario files -------------------------------------------------------------------------
SCENARIO_TOML = """
[scenario]
name = "shifted"
q_nom = [0.0, "pi/4", "-pi/2", 0.0, 0.0]
hold = 0.25
[trocar]
relative_to = "base"
position = [0.6, -0.03, -0.28]
[trocar.motion]
kind = "breathing"
amplitude = 0.003
[line]
relative_to = "tip"
start = [0.0, 0.0, -0.01]
length = 0.05
[circle]
radius = 0.02
start_angle = "pi/2"
"""


def test_load_scenario_places_paths_relative_to_tip_and_trocar(tmp_path, robot):
    f = tmp_path / "s.toml"
    f.write_text(SCENARIO_TOML)
    s = load_scenario(f, robot)
    np.testing.assert_allclose(s.p_tr, [0.6, -0.03, -0.28])
    np.testing.assert_allclose(s.line_start, robot.tip_position(Q_NOM) + [0, 0, -0.01], atol=1e-15)
    assert s.line_length == 0.05 and s.line_v_max == 0.16  # default kept
    assert s.circle_start_angle == pytest.approx(math.pi / 2)
    np.testing.assert_allclose(s.circle_center, s.p_tr + [0, 0, -0.12])
    assert s.hold == 0.25 and s.name == "shifted" and s.source == str(f)
    assert s.trocar().describe()["kind"] == "breathing"
    assert s.trocar().amplitude == 0.003


def test_builtin_file_matches_the_dataclass_defaults(robot, scenario):
    default = Scenario(q_nom=Q_NOM, p_tr=scenario.p_tr)
    for field in (
        "line_start_from_trocar",
        "circle_center_from_trocar",
        "helix_center_from_trocar",
    ):
        np.testing.assert_allclose(getattr(default, field), getattr(scenario, field))
    for field in ("line_length", "line_v_max", "circle_period", "helix_pitch", "helix_duration"):
        assert getattr(default, field) == getattr(scenario, field)


@pytest.mark.parametrize(
    "edit, words",
    [
        (lambda t: t.replace('name = "shifted"', 'name = "shifted"\nrobot = "panda"'), "panda"),
        (lambda t: t.replace('[0.0, "pi/4", "-pi/2", 0.0, 0.0]', "[0.0, 0.1]"), "2 values"),
        (lambda t: t.replace("length = 0.05", "length = -0.05"), "length"),
        (lambda t: t.replace("length = 0.05", "lenght = 0.05"), "lenght"),
        (lambda t: t.replace('relative_to = "tip"', 'relative_to = "elbow"'), "elbow"),
        (lambda t: t.replace('kind = "breathing"', 'kind = "wobble"'), "wobble"),
        (lambda t: t.replace('"pi/2"', '"half pi"'), "half pi"),
        (lambda t: t.replace('start_angle = "pi/2"', 'start_angle = "pi/0"'), "divides by zero"),
        (lambda t: t + "\n[helx]\n", "helx"),
        (lambda t: t.replace("[trocar]", "[trocar]\nx = 1"), "x"),
    ],
)
def test_scenario_file_errors_name_the_file_and_key(tmp_path, robot, edit, words):
    f = tmp_path / "bad_scenario.toml"
    f.write_text(edit(SCENARIO_TOML))
    with pytest.raises(ConfigurationError) as info:
        load_scenario(f, robot)
    assert "bad_scenario.toml" in str(info.value) and words in str(info.value)


def test_no_builtin_scenario_for_another_robot():
    with pytest.raises(ConfigurationError, match="no built-in scenario"):
        reference_scenario(_six_dof())


def test_scenario_path_from_csv_relative_to_trocar(tmp_path, scenario):
    f = tmp_path / "wp.csv"
    f.write_text("t,x,y,z\n0,0,0,-0.1\n1,0.01,0,-0.1\n")
    p = scenario.path(str(f), relative_to="trocar")
    np.testing.assert_allclose(p.start, scenario.p_tr + [0, 0, -0.1])
    assert p.hold == scenario.hold
    np.testing.assert_allclose(scenario.path(f).start, [0, 0, -0.1])


def test_a_scenario_files_trocar_motion_is_what_runs_and_what_the_log_says(tmp_path, monkeypatch):
    """A built-in scenario with a [trocar.motion] table: run_experiment used the configuration's
    preset (fixed) while the log's scenario record said the file's motion."""
    import trocar.scenario as sc_mod
    from trocar.experiment import RunConfig, run_experiment

    src = (sc_mod.BUILTIN_SCENARIO_DIR / "d2m2.toml").read_text()
    assert "[trocar.motion]" not in src
    d = tmp_path / "scenarios"
    d.mkdir()
    (d / "d2m2.toml").write_text(
        src + '\n[trocar.motion]\nkind = "breathing"\namplitude = 0.004\nfrequency = 0.5\n'
    )
    monkeypatch.setattr(sc_mod, "BUILTIN_SCENARIO_DIR", d)
    run = run_experiment(RunConfig(path="circle", duration=1.0))
    log = run.log
    assert np.ptp(log.p_tr[:, 2]) > 1e-3  # the trocar moved: the file's breathing ran
    assert log.metadata["scenario"]["trocar_motion"]["kind"] != "fixed"
    assert log.metadata["trocar"] == log.metadata["scenario"]["trocar_motion"]
    # an explicit preset overrides the file's motion, and the record says so
    run = run_experiment(RunConfig(path="circle", duration=0.2, trocar_motion="step"))
    assert run.log.metadata["scenario"]["trocar_motion"]["kind"] == "fixed"  # the record: none
    assert "breathing" not in str(run.log.metadata["scenario"])
    assert run.log.metadata["trocar"]["kind"] == "step"  # what ran
