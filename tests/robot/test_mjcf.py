"""The MJCF (MuJoCo) and URDF models against the Pinocchio model built from the SAME description.

MuJoCo computes A (mj_fullM, armature included), b + g (qfrc_bias), the tip site and its Jacobian
with its own algorithms; URDF is read back by Pinocchio's URDF parser, independent of
``build_pinocchio_model``.
"""

from __future__ import annotations

import dataclasses
import warnings

import mujoco
import numpy as np
import pinocchio as pin
import pytest

import trocar
from tests.robot.conftest import random_states
from trocar.errors import ConfigurationError, InconsistentInertiaError
from trocar.robot.mjcf import build_mjcf
from trocar.robot.robot import RepairedParametersWarning
from trocar.robot.urdf import build_urdf

TOL = 1e-9


def _compile(mjcf):
    model = mujoco.MjModel.from_xml_string(mjcf.xml)
    return model, mujoco.MjData(model)


def _compare_with_pinocchio(mjcf, description, n=8, seed=0):
    """Max differences MuJoCo − Pinocchio of A, b+g, tip, tip Jacobian, frame-5 origin, passive."""
    model, data = _compile(mjcf)
    robot = trocar.load_robot(description)
    tip = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, mjcf.tip_site)
    origin = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, mjcf.origin_site)
    assert tip >= 0 and origin >= 0
    worst = dict.fromkeys(("A", "bias", "tip", "jac", "origin", "passive"), 0.0)
    for q, qd in random_states(description, n, seed):
        data.qpos[:] = q
        data.qvel[:] = qd
        mujoco.mj_forward(model, data)
        A = np.zeros((model.nv, model.nv))
        mujoco.mj_fullM(model, data, A)
        jac = np.zeros((3, model.nv))
        mujoco.mj_jacSite(model, data, jac, None, tip)
        diffs = {
            "A": A - robot.mass_matrix(q),
            "bias": data.qfrc_bias - robot.nonlinear_effects(q, qd),
            "tip": data.site_xpos[tip] - robot.tip_position(q),
            "jac": jac - robot.tip_jacobian(q),
            "origin": data.site_xpos[origin] - robot.instrument_line(q).origin_in_base,
            "passive": data.qfrc_passive + description.fv * qd,
        }
        for k, v in diffs.items():
            worst[k] = max(worst[k], float(np.abs(v).max()))
    return worst


def test_d2m2_mjcf_is_built_from_the_reported_repair(d2m2):
    with pytest.warns(RepairedParametersWarning, match="REPAIRED"):
        mjcf = build_mjcf(d2m2)
    assert mjcf.repair is not None and mjcf.repair.changed
    assert "inertia repaired" in mjcf.xml  # the file says so too
    assert mjcf.joint_names == ("q1", "q2", "q3", "q4", "q5")
    model, _ = _compile(mjcf)
    assert model.nq == model.nv == model.nu == 5
    for joint, fixed in zip(d2m2.joints, mjcf.repair.description.joints, strict=True):
        assert joint.inertia.M == fixed.inertia.M
        assert f'mass="{joint.inertia.M!r}"' in mjcf.xml
    # (that MuJoCo refuses the published links is tested in test_inertia.py)


def test_mujoco_reproduces_pinocchio_on_the_repaired_d2m2(d2m2):
    with pytest.warns(RepairedParametersWarning):
        mjcf = build_mjcf(d2m2)
    worst = _compare_with_pinocchio(mjcf, mjcf.repair.description)
    for key, value in worst.items():
        assert value < TOL, f"{key}: MuJoCo vs Pinocchio differ by {value:.3g}"


def test_mujoco_reproduces_pinocchio_on_a_consistent_robot(box_d2m2, no_warnings):
    mjcf = build_mjcf(box_d2m2)
    assert mjcf.repair is None
    worst = _compare_with_pinocchio(mjcf, box_d2m2, seed=1)
    for key, value in worst.items():
        assert value < TOL, f"{key}: MuJoCo vs Pinocchio differ by {value:.3g}"


def test_joint_parameters_actuators_and_options(box_d2m2, no_warnings):
    links = [
        dataclasses.replace(j.inertia, FS=0.3 * (k + 1)) for k, j in enumerate(box_d2m2.joints)
    ]
    desc = dataclasses.replace(
        box_d2m2.with_inertias(links, "test: Coulomb friction"), gravity=(0.1, -0.2, -9.7)
    )
    mjcf = build_mjcf(desc, timestep=0.001, integrator="implicitfast")
    model, _ = _compile(mjcf)
    np.testing.assert_array_equal(model.dof_armature, desc.armature)
    np.testing.assert_array_equal(model.dof_damping, desc.fv)
    np.testing.assert_array_equal(model.dof_frictionloss, desc.fs)
    np.testing.assert_array_equal(model.opt.gravity, desc.gravity)
    assert model.opt.timestep == 0.001
    assert model.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    assert model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_CONTACT
    assert not model.jnt_limited.any()
    np.testing.assert_array_equal(model.jnt_range, np.column_stack([desc.q_min, desc.q_max]))
    assert list(model.jnt_type) == [mujoco.mjtJoint.mjJNT_SLIDE] + [mujoco.mjtJoint.mjJNT_HINGE] * 4
    assert not model.actuator_ctrllimited.any()
    np.testing.assert_array_equal(model.actuator_gear[:, 0], 1.0)


def test_ctrl_is_the_joint_torque(box_d2m2, no_warnings):
    # q̈ of MuJoCo with ctrl = τ equals Pinocchio's ABA of τ − FV q̇ (FS = 0 here)
    mjcf = build_mjcf(box_d2m2)
    model, data = _compile(mjcf)
    robot = trocar.load_robot(box_d2m2)
    rng = np.random.default_rng(4)
    for q, qd in random_states(box_d2m2, 4, seed=2):
        tau = rng.uniform(-0.2, 0.2, 5) * box_d2m2.tau_max
        data.qpos[:], data.qvel[:], data.ctrl[:] = q, qd, tau
        mujoco.mj_forward(model, data)
        expected = robot.forward_dynamics(q, qd, tau, with_friction=True)
        np.testing.assert_allclose(data.qacc, expected, atol=1e-8, rtol=1e-9)


def test_bad_options_and_massless_links_raise(box_d2m2):
    with pytest.raises(ConfigurationError, match="integrator 'rk45' unknown"):
        build_mjcf(box_d2m2, integrator="rk45")
    with pytest.raises(ConfigurationError, match="timestep"):
        build_mjcf(box_d2m2, timestep=0.0)
    links = [j.inertia for j in box_d2m2.joints]
    links[2] = dataclasses.replace(links[2], M=0.0, MX=0.0, MY=0.0, MZ=0.0)
    with pytest.raises(InconsistentInertiaError, match=r"\['q3'\] have zero mass"):
        build_mjcf(box_d2m2.with_inertias(links, "test: massless link 3"))


# -- URDF --------------------------------------------------------------------------------------


def _urdf_vs_pinocchio(urdf, description, n=6, seed=3):
    model = pin.buildModelFromXML(urdf.xml)
    model.armature = np.array(urdf.armature)  # URDF has no rotor inertia
    data = model.createData()
    robot = trocar.load_robot(description)
    tip = model.getFrameId(urdf.tip_link)
    assert tip < len(model.frames)
    worst = 0.0
    for q, qd in random_states(description, n, seed):
        A = pin.crba(model, data, q)
        A = np.triu(A) + np.triu(A, 1).T
        pin.framesForwardKinematics(model, data, q)
        diffs = (
            A - robot.mass_matrix(q),
            pin.computeGeneralizedGravity(model, data, q) - robot.gravity(q),
            pin.nonLinearEffects(model, data, q, qd) - robot.nonlinear_effects(q, qd),
            data.oMf[tip].translation - robot.tip_position(q),
        )
        worst = max(worst, *(float(np.abs(d).max()) for d in diffs))
    np.testing.assert_array_equal(model.damping, description.fv)
    np.testing.assert_array_equal(model.lowerPositionLimit, description.q_min)
    np.testing.assert_array_equal(model.effortLimit, description.tau_max)
    return worst


def test_urdf_reads_back_as_the_same_model(box_d2m2, no_warnings):
    urdf = build_urdf(box_d2m2)
    assert urdf.repair is None
    assert _urdf_vs_pinocchio(urdf, box_d2m2) < TOL


def test_urdf_of_d2m2_uses_the_reported_repair(d2m2):
    with pytest.warns(RepairedParametersWarning, match="URDF cannot hold inconsistent"):
        urdf = build_urdf(d2m2)
    assert urdf.repair is not None and "inertia repaired" in urdf.xml
    assert "rotor inertias IA" in urdf.xml
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RepairedParametersWarning)
        assert _urdf_vs_pinocchio(urdf, urdf.repair.description) < TOL
