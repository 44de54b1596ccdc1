"""URDF robots: loading errors, the built-in Panda's geometry, and its models checked against
independent ones — Pinocchio's URDF parser on the unreduced URDF (kinematics), MuJoCo's own URDF
compiler (A, b, g, with and without locked joints), and the MJCF that trocar writes (A, b, g)."""

from __future__ import annotations

import warnings
from pathlib import Path

import mujoco
import numpy as np
import pinocchio as pin
import pytest

import trocar
from trocar.errors import ConfigurationError, InconsistentInertiaError, RobotFileError
from trocar.robot.mjcf import build_mjcf
from trocar.robot.robot import RepairedParametersWarning
from trocar.robot.tool import Tool
from trocar.robot.urdf_file import urdf_xml
from trocar.robot.urdf_robot import load_urdf_description, resolve_urdf_reference

PANDA_REF = "package://example-robot-data/robots/panda_description/urdf/panda.urdf"
READY = np.array([0.0, -np.pi / 4, 0.0, -3 * np.pi / 4, 0.0, np.pi / 2, np.pi / 4])


@pytest.fixture(scope="module")
def panda_urdf() -> Path:
    return resolve_urdf_reference(PANDA_REF)


@pytest.fixture(scope="module")
def panda():
    return trocar.load_robot("panda")


def _states(robot, n, seed):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        yield rng.uniform(robot.q_min, robot.q_max), rng.uniform(-robot.qd_max, robot.qd_max)


def _mujoco_from_urdf(xml: str):
    """MuJoCo's URDF compiler on ``xml`` (fixed links fused, inertias taken as they are)."""
    i = xml.index(">", xml.index("<robot")) + 1
    opts = (
        '<mujoco><compiler fusestatic="true" discardvisual="true" balanceinertia="false"/></mujoco>'
    )
    model = mujoco.MjModel.from_xml_string(xml[:i] + opts + xml[i:])
    return model, mujoco.MjData(model)


def _mj_dynamics(model, data, q, qd):
    """(A, b, g) from MuJoCo at (q, qd) for all its dofs."""
    data.qpos[:] = q
    data.qvel[:] = 0.0
    mujoco.mj_forward(model, data)
    g = data.qfrc_bias.copy()
    data.qvel[:] = qd
    mujoco.mj_forward(model, data)
    A = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, A)
    return A, data.qfrc_bias - g, g


# -- loading errors -------------------------------------------------------------------------------
def test_missing_urdf_file_is_named(tmp_path):
    missing = tmp_path / "nope.urdf"
    with pytest.raises(RobotFileError, match="nope.urdf: no such URDF file"):
        trocar.load_robot(missing, tool=Tool("panda_link8"))


def test_urdf_without_tool_says_how_to_give_one(panda_urdf):
    with pytest.raises(ConfigurationError, match=r"tool=Tool\(mount_frame"):
        trocar.load_robot(panda_urdf)


def test_unknown_package_names_the_package():
    with pytest.raises(RobotFileError, match="package 'no-such-pkg' not found"):
        trocar.load_robot("package://no-such-pkg/robot.urdf", tool=Tool("link"))


def test_no_such_mount_frame_names_frame_and_file(panda_urdf):
    with pytest.raises(RobotFileError, match=r"mount_frame: no frame 'panda_flange' in panda.urdf"):
        trocar.load_robot(panda_urdf, tool=Tool("panda_flange"))


@pytest.mark.parametrize("length", [0.0, -0.1, float("nan")])
def test_zero_length_instrument_is_refused(length):
    with pytest.raises(ConfigurationError, match="tool length must be > 0"):
        Tool("panda_link8", length=length)


@pytest.mark.parametrize("axis", [(0, 0, 0), (0, 0, float("inf")), (1, 0)])
def test_bad_axis_is_refused(axis):
    with pytest.raises(ConfigurationError, match="tool axis"):
        Tool("panda_link8", axis=axis)


def test_instrument_line_off_the_last_axis_is_refused_with_the_distance(panda_urdf):
    with pytest.raises(RobotFileError, match=r"passes 20 mm from the axis of the last joint"):
        trocar.load_robot(panda_urdf, tool=Tool("panda_link8", offset=(0.02, 0.0, 0.0)))


def test_mount_on_the_base_is_refused(panda_urdf):
    with pytest.raises(RobotFileError, match="fixed to the base"):
        trocar.load_robot(panda_urdf, tool=Tool("panda_link0"))


def _write_robot_file(tmp_path, tool_table: str, extra: str = "") -> Path:
    text = f"""
[robot]
name = "p"
[urdf]
file = "{PANDA_REF}"
remove_links = ["panda_hand"]
[tool]
{tool_table}
{extra}
"""
    path = tmp_path / "p.toml"
    path.write_text(text)
    return path


def test_robot_file_errors_name_file_table_and_key(tmp_path):
    path = _write_robot_file(tmp_path, 'mount_frame = "panda_link8"\nlength = 0.0')
    with pytest.raises(RobotFileError, match=r"p.toml: \[tool\]: tool length must be > 0"):
        trocar.load_robot(path)
    path = _write_robot_file(tmp_path, 'mount_frame = "panda_link8"\nlength = 0.3\nlenght = 1')
    with pytest.raises(RobotFileError, match=r"p.toml: \[tool\]: unknown key\(s\) \['lenght'\]"):
        trocar.load_robot(path)
    path = _write_robot_file(tmp_path, 'mount_frame = "nowhere"\nlength = 0.3')
    with pytest.raises(RobotFileError, match=r"p.toml: \[tool\].mount_frame: no frame 'nowhere'"):
        trocar.load_robot(path)
    extra = "[joints.panda_finger_joint1]\ntau_max = 3.0"
    path = _write_robot_file(tmp_path, 'mount_frame = "panda_link8"\nlength = 0.3', extra)
    with pytest.raises(RobotFileError, match=r"\[joints.panda_finger_joint1\]: not a joint of the"):
        trocar.load_robot(path)
    extra = "[joints.panda_joint2]\ntau = 3.0"
    path = _write_robot_file(tmp_path, 'mount_frame = "panda_link8"\nlength = 0.3', extra)
    with pytest.raises(
        RobotFileError, match=r"\[joints.panda_joint2\]: unknown key\(s\) \['tau'\]"
    ):
        trocar.load_robot(path)


def test_remove_links_must_exist(panda_urdf):
    with pytest.raises(RobotFileError, match="remove_links: no link 'panda_gripper'"):
        load_urdf_description(panda_urdf, Tool("panda_link8"), remove_links=["panda_gripper"])


def test_dh_robot_refuses_a_tool():
    with pytest.raises(ConfigurationError, match="tool= applies to URDF robots"):
        trocar.load_robot("d2m2", tool=Tool("x"))


# -- the built-in Panda -----------------------------------------------------------------------
def test_builtin_panda_geometry(panda, panda_urdf):
    assert panda.nq == 7 and panda.name == "panda"
    assert panda.last_joint_id == 7
    # the instrument runs along joint 7's axis from the flange: the line starts at the flange
    np.testing.assert_allclose(panda.tip_in_last_link, [0.0, 0.0, 0.30], atol=1e-15)
    assert panda.instrument_length == pytest.approx(0.30, abs=1e-15)
    # limits from the URDF; armature and friction from the robot file
    np.testing.assert_array_equal(panda.tau_max, [87, 87, 87, 87, 12, 12, 12])
    np.testing.assert_array_equal(panda.qd_max, [2.175] * 4 + [2.61] * 3)
    assert panda.q_min[3] == -3.0718 and panda.q_max[5] == 3.7525
    np.testing.assert_array_equal(panda.model.armature, [0.1] * 7)
    np.testing.assert_array_equal(panda.description.fv, [1.0] * 7)
    # against Pinocchio's parser on the whole URDF (hand and fingers there, at q = 0)
    full = pin.buildModelFromUrdf(str(panda_urdf))
    data = full.createData()
    flange = full.getFrameId("panda_link8")
    for q, _ in [(READY, None), *_states(panda, 5, 3)]:
        pin.framesForwardKinematics(full, data, np.concatenate([q, [0.0, 0.0]]))
        oMf = data.oMf[flange]
        tip = oMf.translation + 0.30 * oMf.rotation[:, 2]
        np.testing.assert_allclose(panda.tip_position(q), tip, atol=1e-12)
        line = panda.instrument_line(q)
        np.testing.assert_allclose(line.origin_in_base, oMf.translation, atol=1e-12)
        np.testing.assert_allclose(line.direction_in_base, oMf.rotation[:, 2], atol=1e-12)
        J = pin.computeFrameJacobian(
            full, data, np.concatenate([q, [0.0, 0.0]]), flange, pin.LOCAL_WORLD_ALIGNED
        )
        J_tip = J[:3, :7] + np.cross(J[3:, :7].T, tip - oMf.translation).T
        np.testing.assert_allclose(panda.tip_jacobian(q), J_tip, atol=1e-12)
    # ready pose: the flange points down, the tip 0.30 m below it
    np.testing.assert_allclose(panda.tip_position(READY), [0.30689, 0.0, 0.29028], atol=1e-5)


def test_joint_7_only_rolls_the_instrument(panda):
    """Joint 7's axis is the instrument line: it moves neither the tip nor the line."""
    q = READY.copy()
    J = panda.tip_jacobian(q)
    assert np.linalg.norm(J[:, 6]) < 1e-12
    assert np.linalg.norm(J[:, 1]) > 0.1  # and the Jacobian is not trivially zero


def test_panda_inertias_are_consistent_and_tool_mass_is_added(panda, panda_urdf):
    assert all(c.consistent for c in panda.consistency())
    no_rod = load_urdf_description(
        panda_urdf, Tool("panda_link8", length=0.3), remove_links=["panda_hand"]
    )
    m_rod = panda.description.joints[-1].inertia.M - no_rod.joints[-1].inertia.M
    assert m_rod == pytest.approx(0.3, abs=1e-12)
    # the rod's centre of mass is half-way along the instrument, 0.15 m from the flange
    mz = panda.description.joints[-1].inertia.MZ - no_rod.joints[-1].inertia.MZ
    assert mz == pytest.approx(0.3 * 0.15, abs=1e-12)


def test_robot_file_overrides_limits_and_friction(tmp_path):
    extra = (
        "[joint_defaults]\nFV = 0.5\nIA = 0.2\n"
        "[joints.panda_joint4]\nq_max = -0.2\ntau_max = 50.0\nFV = 2.0\nnotes = 'tested'"
    )
    path = _write_robot_file(tmp_path, 'mount_frame = "panda_link8"\nlength = 0.25', extra)
    robot = trocar.load_robot(path)
    assert robot.q_max[3] == -0.2 and robot.tau_max[3] == 50.0 and robot.tau_max[2] == 87.0
    np.testing.assert_array_equal(robot.description.fv, [0.5, 0.5, 0.5, 2.0, 0.5, 0.5, 0.5])
    np.testing.assert_array_equal(robot.model.armature, [0.2] * 7)
    assert robot.instrument_length == pytest.approx(0.25)
    assert "tested" in robot.description.joints[3].notes


def test_with_tool_rebuilds_the_instrument(panda):
    other = trocar.load_robot("panda", tool=Tool("panda_link8", length=0.2, name="tip2"))
    assert other.instrument_length == pytest.approx(0.2)
    np.testing.assert_allclose(
        other.tip_position(READY) - panda.tip_position(READY), [0.0, 0.0, 0.1], atol=1e-12
    )


def test_scaled_panda_scales_gravity_exactly(panda):
    heavy = panda.scaled(1.2, 1.2)
    for q, _ in _states(panda, 3, 5):
        np.testing.assert_allclose(heavy.gravity(q), 1.2 * panda.gravity(q), rtol=1e-12, atol=1e-12)
    assert "scaled" in heavy.description.modifications[-1]


# -- dynamics against independent engines -------------------------------------------------------
def test_mujoco_urdf_compiler_agrees_with_the_reduced_model(panda_urdf):
    """Hand removed, massless instrument: the same physical system as MuJoCo's own URDF import."""
    desc = load_urdf_description(
        panda_urdf, Tool("panda_link8", length=0.3), remove_links=["panda_hand"]
    )
    robot = trocar.load_robot(desc)
    xml, _ = urdf_xml(panda_urdf, ("panda_hand",))
    model, data = _mujoco_from_urdf(xml)
    assert model.nv == 7
    for q, qd in _states(robot, 8, 11):
        A, b, g = _mj_dynamics(model, data, q, qd)
        np.testing.assert_allclose(
            A, robot.mass_matrix(q) - np.diag(robot.model.armature), atol=1e-10
        )
        np.testing.assert_allclose(g, robot.gravity(q), atol=1e-10)
        np.testing.assert_allclose(b, robot.coriolis_centrifugal(q, qd), atol=1e-10)


def test_locked_fingers_agree_with_mujoco_on_the_whole_urdf(panda_urdf):
    """Fingers locked at 0 by pin.buildReducedModel = MuJoCo's full URDF restricted to the arm at
    finger position and velocity 0 (principal submatrix of A, subvectors of b and g)."""
    robot = trocar.load_robot(panda_urdf, tool=Tool("panda_link8", length=0.3))
    assert set(robot.description.locked_names) == {"panda_finger_joint1", "panda_finger_joint2"}
    xml, _ = urdf_xml(panda_urdf, ())
    model, data = _mujoco_from_urdf(xml)
    assert model.nv == 9
    for q, qd in _states(robot, 6, 12):
        A, b, g = _mj_dynamics(model, data, np.r_[q, 0, 0], np.r_[qd, 0, 0])
        np.testing.assert_allclose(A[:7, :7], robot.mass_matrix(q), atol=1e-10)
        np.testing.assert_allclose(g[:7], robot.gravity(q), atol=1e-10)
        np.testing.assert_allclose(b[:7], robot.coriolis_centrifugal(q, qd), atol=1e-10)


def test_trocar_mjcf_agrees_with_pinocchio_on_the_panda(panda, no_warnings):
    mjcf = build_mjcf(panda.description)
    assert mjcf.repair is None  # consistent: built as it is
    model = mujoco.MjModel.from_xml_string(mjcf.xml)
    data = mujoco.MjData(model)
    tip = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, mjcf.tip_site)
    for q, qd in _states(panda, 10, 7):
        A, b, g = _mj_dynamics(model, data, q, qd)
        np.testing.assert_allclose(A, panda.mass_matrix(q), atol=1e-8)
        np.testing.assert_allclose(b, panda.coriolis_centrifugal(q, qd), atol=1e-8)
        np.testing.assert_allclose(g, panda.gravity(q), atol=1e-8)
        np.testing.assert_allclose(data.site_xpos[tip], panda.tip_position(q), atol=1e-12)
        np.testing.assert_allclose(data.qfrc_passive, -panda.description.fv * qd, atol=1e-12)


def test_mujoco_plant_takes_the_urdf_robot(panda):
    from trocar.sim.mujoco_plant import MujocoPlant
    from trocar.sim.pinocchio_plant import PinocchioPlant

    plants = [MujocoPlant(panda, dt=1e-4), PinocchioPlant(panda, dt=1e-4)]
    tau = panda.gravity(READY) + 0.5
    for plant in plants:
        plant.reset(READY)
        plant.step(tau, 0.05)
    (q_mj, qd_mj), (q_pin, qd_pin) = plants[0].state(), plants[1].state()
    assert np.abs(qd_pin).max() > 0.05  # it moved
    np.testing.assert_allclose(q_mj, q_pin, atol=1e-9)
    np.testing.assert_allclose(qd_mj, qd_pin, atol=1e-8)
    np.testing.assert_allclose(plants[0].tip_position(), panda.tip_position(q_mj), atol=1e-12)
    assert plants[0].describe()["robot"] == "panda"


# -- inconsistent URDF inertias ---------------------------------------------------------------
def _bad_urdf(tmp_path, panda_urdf) -> Path:
    text = panda_urdf.read_text()
    # link 6: break the triangle inequality (ixx far above iyy + izz)
    text = text.replace('ixx="0.001964"', 'ixx="0.05"', 1)
    path = tmp_path / "bad.urdf"
    path.write_text(text)
    return path


def test_inconsistent_urdf_is_refused_then_repaired_and_reported(tmp_path, panda_urdf):
    bad = _bad_urdf(tmp_path, panda_urdf)
    tool = Tool("panda_link8", length=0.3)
    with pytest.raises(InconsistentInertiaError, match=r"panda_joint6"):
        trocar.load_robot(bad, tool=tool)
    with pytest.warns(RepairedParametersWarning, match="REPAIRED"):
        robot = trocar.load_robot(load_urdf_description(bad, tool), repair=True)
    assert robot.is_repaired and all(c.consistent for c in robot.consistency())
    assert [r.name for r in robot.repair.links] == ["panda_joint6"]
    assert 0 < robot.repair.mass_matrix_change < 0.5
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        mujoco.MjModel.from_xml_string(build_mjcf(robot.description).xml)  # MuJoCo accepts it
