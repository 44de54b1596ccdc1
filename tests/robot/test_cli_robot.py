"""``trocar robot show|export`` through ``trocar.cli.main``: content of the output, files that load."""

from __future__ import annotations

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from trocar.cli import main

SMALL_ROBOT = """
[robot]
name = "two-link"
notes = "A test arm: two solid rods, consistent by construction."

[[joints]]
name = "shoulder"
type = "R"
alpha = 0.0
d = 0.0
theta = 0.0
r = 0.0
[joints.limits]
q_min = -3.0
q_max = 3.0
qd_max = 2.0
tau_max = 10.0
[joints.inertia]
XX = 0.001
XY = 0.0
XZ = 0.0
YY = 0.0343
YZ = 0.0
ZZ = 0.0343
MX = 0.1
MY = 0.0
MZ = 0.0
M = 1.0
IA = 0.01
FV = 0.1
FS = 0.0

[[joints]]
name = "elbow"
type = "R"
alpha = 0.0
d = 0.2
theta = 0.0
r = 0.0
[joints.limits]
q_min = -3.0
q_max = 3.0
qd_max = 2.0
tau_max = 5.0
[joints.inertia]
XX = 0.0005
XY = 0.0
XZ = 0.0
YY = 0.0172
YZ = 0.0
ZZ = 0.0172
MX = 0.05
MY = 0.0
MZ = 0.0
M = 0.5
IA = 0.0
FV = 0.0
FS = 0.0

[tool]
alpha = 0.0
d = 0.2
theta = 0.0
r = 0.0
"""


def test_show_d2m2_reports_tables_consistency_and_repairs(capsys):
    assert main(["robot", "show", "d2m2", "--samples", "20"]) == 0
    out = capsys.readouterr().out
    assert "Modified DH table" in out
    assert "q4+pi/2" in out and "0.451" in out and "-0.405" in out  # Fig. 4 rows
    assert "17.122" in out and "-2.109" in out  # Fig. 5 parameters
    assert "ZZ4 twice" in out and "D6" in out  # provenance notes
    assert "link 2 (q2): INCONSISTENT" in out
    assert "triangle inequality broken by 0.3751" in out
    assert "5 of 5 links inconsistent" in out
    assert "positive definite at every sample" in out
    assert "mass-matrix (default)" in out and "nearest:" in out
    assert out.count("max ‖ΔA‖₂/‖A‖₂") == 2


def test_show_a_consistent_robot_file(tmp_path, capsys):
    path = tmp_path / "two_link.toml"
    path.write_text(SMALL_ROBOT)
    assert main(["robot", "show", str(path), "--samples", "10"]) == 0
    out = capsys.readouterr().out
    assert "robot 'two-link'" in out and "two solid rods" in out
    assert "every link is physically consistent" in out
    assert "INCONSISTENT" not in out and "Repairs" not in out


def test_show_unknown_robot_is_a_clear_error(capsys):
    assert main(["robot", "show", "no_such_robot"]) == 1
    err = capsys.readouterr().err
    assert "no_such_robot" in err and "built-in robots" in err and "d2m2" in err


def test_show_bad_robot_file_names_the_field(tmp_path, capsys):
    path = tmp_path / "bad.toml"
    path.write_text(SMALL_ROBOT.replace("M = 0.5", "M = -0.5"))
    assert main(["robot", "show", str(path)]) == 1
    err = capsys.readouterr().err
    assert "joints[1] (elbow).inertia.M" in err and "must be >= 0" in err


def test_export_d2m2_writes_loadable_models_and_reports_the_repair(tmp_path, capsys):
    mjcf, urdf = tmp_path / "d2m2.xml", tmp_path / "d2m2.urdf"
    assert main(["robot", "export", "d2m2", "--mjcf", str(mjcf), "--urdf", str(urdf)]) == 0
    out = capsys.readouterr().out
    assert f"wrote MJCF {mjcf} (REPAIRED inertial parameters)" in out
    assert f"wrote URDF {urdf} (REPAIRED inertial parameters)" in out
    assert "not physically consistent" in out and "max ‖ΔA‖₂/‖A‖₂" in out
    assert out.count("repair [mass-matrix]") == 1  # said once, for both files
    model = mujoco.MjModel.from_xml_path(str(mjcf))
    assert model.nq == 5 and model.nu == 5
    np.testing.assert_allclose(model.body_mass[1:], [17.122, 7.726, 1.654, 6.123, 0.3])
    pmodel = pin.buildModelFromUrdf(str(urdf))
    assert pmodel.nq == 5 and pmodel.existFrame("tip")


def test_export_a_consistent_robot_uses_published_parameters(tmp_path, capsys):
    path = tmp_path / "two_link.toml"
    path.write_text(SMALL_ROBOT)
    out_file = tmp_path / "two.xml"
    assert main(["robot", "export", str(path), "--mjcf", str(out_file)]) == 0
    out = capsys.readouterr().out
    assert "(published inertial parameters)" in out and "REPAIRED" not in out
    model = mujoco.MjModel.from_xml_path(str(out_file))
    np.testing.assert_allclose(model.dof_armature, [0.01, 0.0])


def test_export_without_a_target_is_an_error(capsys):
    assert main(["robot", "export", "d2m2"]) == 1
    assert "--mjcf FILE and/or --urdf FILE" in capsys.readouterr().err


def test_robot_show_works_for_a_urdf_robot(capsys):
    import importlib.util
    import sys
    from pathlib import Path

    if not any((Path(p) / "cmeel.prefix/share/example-robot-data").exists() for p in sys.path):
        if importlib.util.find_spec("example_robot_data") is None:
            pytest.skip("example-robot-data is not installed (pip install 'trocar[robots]')")
    assert main(["robot", "show", "panda", "--samples", "20"]) == 0
    out = capsys.readouterr().out
    assert "Joint placements at q = 0" in out and "panda_joint7" in out
    assert "every link is physically consistent" in out
