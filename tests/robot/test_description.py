"""The robot file loader: the built-in D2M2 file, and every error case of a malformed file.

Each bad file is the text of the built-in ``d2m2.toml`` with one line changed, written to
``tmp_path``; each error must name the file, the link and the field.
"""

from __future__ import annotations

import dataclasses
import math
import re
import tomllib

import numpy as np
import pytest

import trocar
from trocar.errors import ConfigurationError, RobotFileError, TrocarError
from trocar.robot.description import (
    BUILTIN_DIR,
    load_description,
    parse_robot_dict,
)

D2M2_TEXT = (BUILTIN_DIR / "d2m2.toml").read_text(encoding="utf-8")

_HEADERS = {
    "[robot]": "robot",
    "[[joints]]": "joint",
    "[joints.limits]": "limits",
    "[joints.inertia]": "inertia",
    "[tool]": "tool",
}


def _split_blocks(text: str) -> list[tuple[tuple, list[str]]]:
    """The file as (block id, lines) with ids ("robot",), ("joint", k), ("limits", k),
    ("inertia", k), ("tool",) — k the 0-based joint index."""
    blocks: list[tuple[tuple, list[str]]] = [(("preamble",), [])]
    k = -1
    for line in text.splitlines(keepends=True):
        kind = _HEADERS.get(line.strip())
        if kind is not None:
            if kind == "joint":
                k += 1
            bid = (kind, k) if kind in ("joint", "limits", "inertia") else (kind,)
            blocks.append((bid, [line]))
        else:
            blocks[-1][1].append(line)
    return blocks


def edit(text: str, block: tuple, key: str, value: str | None) -> str:
    """Set ``key = value`` (raw TOML) in ``block``; ``value=None`` deletes the line. A key not in
    the block is added. Fails loudly if the block does not exist, so a test cannot pass on a no-op."""
    blocks = _split_blocks(text)
    ids = [b for b, _ in blocks]
    if block not in ids:
        raise KeyError(f"no block {block} in the file; blocks: {ids}")
    lines = blocks[ids.index(block)][1]
    pattern = re.compile(rf"^{re.escape(key)}\s*=")
    hits = [i for i, line in enumerate(lines) if pattern.match(line)]
    if value is None:
        if len(hits) != 1:
            raise KeyError(f"key {key!r} not (uniquely) in block {block}")
        del lines[hits[0]]
    elif hits:
        lines[hits[0]] = f"{key} = {value}\n"
    else:
        lines.insert(1, f"{key} = {value}\n")
    out = "".join("".join(ls) for _, ls in blocks)
    if out == text:
        raise AssertionError("edit changed nothing")
    return out


def write(tmp_path, text: str, name: str = "bad.toml"):
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def load_error(tmp_path, text: str) -> str:
    path = write(tmp_path, text)
    with pytest.raises(RobotFileError) as info:
        load_description(path)
    msg = str(info.value)
    assert str(path) in msg, f"the message does not name the file: {msg}"
    return msg


# (block, key, raw TOML value or None to delete, fragments the message must contain)
J = ("joint", 1)
CASES = {
    # unknown keys, at every level
    "unknown key robot": (("robot",), "colour", '"red"', ["[robot]", "unknown", "colour"]),
    "unknown key joint": (("joint", 2), "offset", "0.0", ["joints[2] (q3)", "unknown", "offset"]),
    "unknown key limits": (("limits", 0), "q_mid", "0.0", ["joints[0] (q1).limits", "q_mid"]),
    "unknown key inertia": (("inertia", 1), "ZZZ", "1.0", ["joints[1] (q2).inertia", "ZZZ"]),
    "unknown key tool": (("tool",), "D6", "0.0", ["[tool]", "unknown", "D6"]),
    # missing keys, at every level
    "missing key robot": (("robot",), "name", None, ["[robot]", "missing", "name"]),
    "missing key joint": (("joint", 3), "alpha", None, ["joints[3] (q4)", "missing", "alpha"]),
    "missing key limits": (("limits", 0), "q_max", None, ["joints[0] (q1).limits", "q_max"]),
    "missing key inertia": (("inertia", 4), "MZ", None, ["joints[4] (q5).inertia", "MZ"]),
    "missing key tool": (("tool",), "r", None, ["[tool]", "missing", "'r'"]),
    # wrong types
    "string for number inertia": (
        ("inertia", 1),
        "M",
        '"7.726"',
        ["joints[1] (q2).inertia.M", "number", "str"],
    ),
    "string for number limits": (
        ("limits", 2),
        "tau_max",
        '"80"',
        ["joints[2] (q3).limits.tau_max", "number"],
    ),
    "bool for number dh": (("joint", 2), "d", "true", ["joints[2] (q3).d", "number", "bool"]),
    "bool for number limits": (
        ("limits", 3),
        "qd_max",
        "false",
        ["joints[3] (q4).limits.qd_max", "bool"],
    ),
    "bool for angle": (("joint", 3), "alpha", "true", ["joints[3] (q4).alpha", "bool"]),
    "string for number tool": (("tool",), "r", '"-0.405"', ["[tool].r", "number"]),
    "number for name": (("joint", 1), "name", "2", ["joints[1]", ".name", "string"]),
    "number for robot name": (("robot",), "name", "2", ["[robot].name", "string"]),
    "gravity not a vector": (("robot",), "gravity", '"down"', ["[robot].gravity", "3 numbers"]),
    "gravity wrong length": (("robot",), "gravity", "[0.0, -9.81]", ["[robot].gravity"]),
    "notes not strings": (("joint", 0), "notes", "3", ["joints[0] (q1).notes", "string"]),
    "sigma a list": (("joint", 1), "sigma", "[0]", ["joints[1] (q2).sigma"]),
    # non-finite numbers (TOML has nan and inf)
    "nan inertia": (("inertia", 3), "MZ", "nan", ["joints[3] (q4).inertia.MZ", "finite"]),
    "inf dh": (("joint", 2), "r", "inf", ["joints[2] (q3).r", "finite"]),
    "-inf limit": (("limits", 1), "q_min", "-inf", ["joints[1] (q2).limits.q_min", "finite"]),
    "nan angle": (("joint", 4), "theta", "nan", ["joints[4] (q5).theta", "finite"]),
    "nan gravity": (("robot",), "gravity", "[0.0, 0.0, nan]", ["[robot].gravity[2]", "finite"]),
    "inf tool": (("tool",), "d", "inf", ["[tool].d", "finite"]),
    # negative physical parameters
    "negative mass": (("inertia", 2), "M", "-1.654", ["joints[2] (q3).inertia.M", ">= 0", "mass"]),
    "negative IA": (("inertia", 0), "IA", "-4.0", ["joints[0] (q1).inertia.IA", ">= 0"]),
    "negative FV": (("inertia", 1), "FV", "-0.9", ["joints[1] (q2).inertia.FV", ">= 0"]),
    "negative FS": (("inertia", 4), "FS", "-0.1", ["joints[4] (q5).inertia.FS", ">= 0"]),
    "zero qd_max": (("limits", 4), "qd_max", "0.0", ["joints[4] (q5).limits.qd_max", "> 0"]),
    "negative tau_max": (("limits", 0), "tau_max", "-1.0", ["joints[0] (q1).limits.tau_max"]),
    # joint type and sigma
    "type Q": (("joint", 1), "type", '"Q"', ["joints[1] (q2).type", "'P'", "'R'", "'Q'"]),
    "type lowercase": (("joint", 2), "type", '"r"', ["joints[2] (q3).type", "'r'"]),
    "type number": (("joint", 2), "type", "0", ["joints[2] (q3).type"]),
    "sigma contradicts P": (("joint", 0), "sigma", "0", ["joints[0] (q1).sigma", "contradicts"]),
    "sigma contradicts R": (("joint", 3), "sigma", "1", ["joints[3] (q4).sigma", "contradicts"]),
    "sigma not 0 or 1": (("joint", 3), "sigma", "2", ["joints[3] (q4).sigma", "0", "1"]),
    "sigma bool": (("joint", 0), "sigma", "true", ["joints[0] (q1).sigma"]),
    "duplicate joint name": (("joint", 1), "name", '"q1"', ["joints[1] (q1).name", "duplicate"]),
    # limits
    "q_min equal q_max": (("limits", 2), "q_min", "2.6", ["joints[2] (q3).limits", "q_min", "<"]),
    "q_min above q_max": (("limits", 0), "q_min", "0.3", ["joints[0] (q1).limits", "q_max"]),
    # instrument
    "zero-length instrument": (("tool",), "r", "0.0", ["[tool]", "zero length"]),
    # angle expressions
    "bad angle word": (("joint", 3), "alpha", '"pie/2"', ["joints[3] (q4).alpha", "'pie/2'"]),
    "bad angle double slash": (("joint", 4), "theta", '"pi/2/2"', ["joints[4] (q5).theta"]),
    "angle division by zero": (("joint", 2), "theta", '"pi/0"', ["joints[2] (q3).theta", "zero"]),
    "bad tool angle": (("tool",), "alpha", '"minus pi/2"', ["[tool].alpha", "angle"]),
    "degrees not accepted": (("joint", 3), "alpha", '"90deg"', ["joints[3] (q4).alpha"]),
}


@pytest.mark.parametrize("case", list(CASES), ids=list(CASES))
def test_error_names_file_link_and_field(tmp_path, case):
    block, key, value, fragments = CASES[case]
    msg = load_error(tmp_path, edit(D2M2_TEXT, block, key, value))
    for frag in fragments:
        assert frag in msg, f"{case}: {frag!r} not in {msg!r}"


def test_error_is_a_trocar_error(tmp_path):
    path = write(tmp_path, edit(D2M2_TEXT, ("inertia", 1), "M", "-1.0"))
    with pytest.raises(TrocarError):
        trocar.load_robot(path)


def test_unedited_copy_loads_like_the_builtin(tmp_path):
    """The baseline of every error case: the copied text itself is valid."""
    copy = load_description(write(tmp_path, D2M2_TEXT, "copy.toml"))
    builtin = load_description("d2m2")
    assert dataclasses.replace(copy, source=builtin.source) == builtin


@pytest.mark.parametrize(
    "mangle",
    [
        lambda t: t.replace("[tool]", "[tool"),
        lambda t: t.replace('name = "q3"', 'name = "q3'),
        lambda t: t.replace("M = 6.123", "M = "),
        lambda t: t + "\n[tool]\nalpha = 0.0\n",  # a table defined twice
    ],
    ids=["unclosed header", "unclosed string", "missing value", "duplicate table"],
)
def test_malformed_toml(tmp_path, mangle):
    msg = load_error(tmp_path, mangle(D2M2_TEXT))
    assert "not valid TOML" in msg
    assert "line" in msg  # tomllib says where


def test_not_utf8(tmp_path):
    path = tmp_path / "latin1.toml"
    path.write_bytes(D2M2_TEXT.replace("d2m2", "d2m2 \xe9").encode("latin-1"))
    with pytest.raises(RobotFileError, match="not valid TOML"):
        load_description(path)


def test_nonexistent_file_and_name(tmp_path):
    missing = tmp_path / "nope.toml"
    with pytest.raises(RobotFileError) as info:
        load_description(missing)
    assert str(missing) in str(info.value) and "no such robot file" in str(info.value)
    with pytest.raises(RobotFileError) as info:
        trocar.load_robot("d3m3")
    assert "d3m3" in str(info.value) and "d2m2" in str(info.value)  # lists the built-in robots


def test_missing_top_level_tables_and_empty_chain():
    data = tomllib.loads(D2M2_TEXT)
    del data["tool"]
    with pytest.raises(RobotFileError, match=r"mem\.toml: missing key\(s\) \['tool'\]"):
        parse_robot_dict(data, source="mem.toml")
    data = tomllib.loads(D2M2_TEXT)
    data["joints"] = []
    with pytest.raises(RobotFileError, match=r"mem\.toml: \[\[joints\]\]: expected at least one"):
        parse_robot_dict(data, source="mem.toml")
    data = tomllib.loads(D2M2_TEXT)
    data["joints"][2]["inertia"] = 1.0
    with pytest.raises(RobotFileError, match=r"joints\[2\] \(q3\)\.inertia: expected a table"):
        parse_robot_dict(data, source="mem.toml")


def test_angle_expressions_are_read(tmp_path):
    text = edit(D2M2_TEXT, ("joint", 2), "theta", '"2*pi/3"')
    text = edit(text, ("joint", 3), "alpha", '"-0.5pi"')
    text = edit(text, ("joint", 4), "theta", "-1.25")
    d = load_description(write(tmp_path, text))
    assert d.joints[2].theta == pytest.approx(2 * math.pi / 3, abs=1e-15)
    assert d.joints[3].alpha == pytest.approx(-math.pi / 2, abs=1e-15)
    assert d.joints[4].theta == -1.25


def test_d6_can_be_overridden(tmp_path):
    d = load_description(write(tmp_path, edit(D2M2_TEXT, ("tool",), "d", "0.01")))
    assert d.tool.d == 0.01
    robot = trocar.load_robot(d)
    assert robot.instrument_length == pytest.approx(math.hypot(0.01, 0.405), abs=1e-15)


# -- the built-in D2M2 file ------------------------------------------------------------------

# The paper's Fig. 5: every parameter not listed is 0.
FIG5 = {
    1: dict(M=17.122, IA=4, FV=1, FS=0),
    2: dict(M=7.726, ZZ=0.359, MX=1.684, IA=0.015, FV=0.9, FS=0),
    3: dict(M=1.654, ZZ=0.0232, MY=0.109, IA=0.012, FV=0.5, FS=0),
    4: dict(M=6.123, XX=0.726, YY=0.726, ZZ=0.0117, MX=0, MY=-0.075, MZ=-2.109, IA=0.0025,
            FV=0.05, FS=0),
    5: dict(M=0.3, XX=0.018, YY=0, ZZ=0.0187, MX=0, MY=-0.075, MZ=0, IA=0.0025, FV=0.05, FS=0),
}  # fmt: skip
# The paper's Fig. 4: (type, sigma, alpha, d, theta offset, r offset)
FIG4 = [
    ("P", 1, 0.0, 0.0, 0.0, 0.0),
    ("R", 0, 0.0, 0.0, 0.0, 0.0),
    ("R", 0, 0.0, 0.4, math.pi / 2, 0.0),
    ("R", 0, math.pi / 2, 0.0, math.pi / 2, 0.451),
    ("R", 0, -math.pi / 2, 0.0, -math.pi / 2, 0.0),
]


def test_builtin_d2m2_loads():
    d = load_description("d2m2")
    assert d.name == "d2m2"
    assert d.source.endswith("d2m2.toml")
    assert d.nq == 5
    assert d.modifications == ()
    assert d.gravity == (0.0, 0.0, -9.81)
    assert "d2m2" in trocar.robot.builtin_robots()


def test_d2m2_dh_table_is_fig4():
    d = load_description("d2m2")
    for j, (jtype, sigma, alpha, dd, theta, r) in zip(d.joints, FIG4, strict=True):
        assert (j.type, j.sigma, j.is_prismatic) == (jtype, sigma, jtype == "P")
        assert (j.alpha, j.d, j.theta, j.r) == pytest.approx((alpha, dd, theta, r), abs=1e-15)
    t = d.tool
    assert (t.alpha, t.d, t.theta, t.r) == pytest.approx((-math.pi / 2, 0.0, 0.0, -0.405))


def test_d2m2_parameters_are_fig5():
    d = load_description("d2m2")
    for k, joint in enumerate(d.joints, start=1):
        for key in trocar.robot.description.INERTIA_KEYS:
            assert getattr(joint.inertia, key) == FIG5[k].get(key, 0.0), f"link {k} {key}"
    # spot checks of the published values
    assert d.joints[0].inertia.M == 17.122
    assert d.joints[3].inertia.ZZ == 0.0117
    assert d.tool.d == 0.0
    np.testing.assert_array_equal(d.armature, [4, 0.015, 0.012, 0.0025, 0.0025])
    np.testing.assert_array_equal(d.fv, [1, 0.9, 0.5, 0.05, 0.05])
    np.testing.assert_array_equal(d.fs, np.zeros(5))


def test_d2m2_records_its_ambiguities():
    d = load_description("d2m2")
    tool_notes = " ".join(d.tool.notes)
    assert "D6" in tool_notes and "D6 = 0" in tool_notes
    zz4 = " ".join(d.joints[3].notes)
    assert "ZZ4" in zz4 and "0.0117" in zz4 and "0.0009" in zz4
    robot_notes = " ".join(d.notes)
    assert "limits" in robot_notes and "NOT in the paper" in robot_notes
    assert "M1 = 17.122" in robot_notes and "rotor inertia" in robot_notes
    assert "not physically consistent" in robot_notes
    for joint in d.joints:  # every chosen limit says it was chosen
        assert "Not from the paper" in " ".join(joint.notes), joint.name
    # and the limits are plausible: nominal posture inside them
    q_nom = np.array([0.0, math.pi / 4, -math.pi / 2, 0.0, 0.0])
    assert np.all(d.q_min < q_nom) and np.all(q_nom < d.q_max)
    assert np.all(d.qd_max > 0) and np.all(d.tau_max > 0)
    # the vertical axis must be able to hold the robot: 32.925 kg * 9.81
    total_mass = sum(j.inertia.M for j in d.joints)
    assert total_mass == pytest.approx(32.925, abs=1e-9)
    assert d.tau_max[0] > total_mass * 9.81


def test_description_is_immutable():
    d = load_description("d2m2")
    with pytest.raises(dataclasses.FrozenInstanceError):
        d.name = "other"
    with pytest.raises(dataclasses.FrozenInstanceError):
        d.joints[0].inertia.M = 1.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        d.joints[1].alpha = 1.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        d.tool.r = 0.0
    with pytest.raises(TypeError):
        d.joints[0] = d.joints[1]  # a tuple
    d.q_min[0] = 99.0  # a fresh array each time: the description does not change
    d.armature[:] = 0.0
    assert d.q_min[0] == -0.25 and d.armature[0] == 4.0


def test_scaled_description():
    d = load_description("d2m2")
    s = d.scaled(mass_scale=2.0, inertia_scale=3.0)
    for a, b in zip(d.joints, s.joints, strict=True):
        ia, ib = a.inertia, b.inertia
        assert ib.M == 2 * ia.M
        assert (ib.MX, ib.MY, ib.MZ) == (2 * ia.MX, 2 * ia.MY, 2 * ia.MZ)
        np.testing.assert_allclose(ib.com, ia.com, rtol=1e-15)  # centre of mass kept
        np.testing.assert_allclose(ib.inertia_origin, 3 * ia.inertia_origin, rtol=1e-15)
        assert (ib.IA, ib.FV, ib.FS) == (ia.IA, ia.FV, ia.FS)
        assert (b.alpha, b.d, b.theta, b.r, b.q_max) == (a.alpha, a.d, a.theta, a.r, a.q_max)
    assert len(s.modifications) == 1 and "scaled" in s.modifications[0]
    assert d.modifications == () and d.joints[1].inertia.M == 7.726  # original unchanged
    # per link
    factors = [1.0, 1.1, 1.2, 1.3, 1.4]
    p = d.scaled(mass_scale=factors)
    assert [j.inertia.M for j in p.joints] == pytest.approx(
        [f * j.inertia.M for f, j in zip(factors, d.joints, strict=True)]
    )
    assert p.joints[2].inertia.ZZ == d.joints[2].inertia.ZZ
    # scaling twice is recorded twice
    assert len(p.scaled(inertia_scale=0.5).modifications) == 2


@pytest.mark.parametrize(
    "kwargs",
    [
        dict(mass_scale=0.0),
        dict(mass_scale=-1.0),
        dict(inertia_scale=float("nan")),
        dict(inertia_scale=float("inf")),
        dict(mass_scale=[1.0, 1.0]),
        dict(mass_scale=[[1.0] * 5]),
    ],
)
def test_scaled_refuses_bad_factors(kwargs):
    with pytest.raises(ConfigurationError):
        load_description("d2m2").scaled(**kwargs)


def test_scaled_robot_scales_the_link_dynamics():
    """A(q) − diag(IA) and g(q) are linear in the inertial parameters: scaling every mass and
    inertia by s scales them by s exactly, while the rotor inertias stay."""
    robot = trocar.load_robot("d2m2")
    s = robot.scaled(1.5, 1.5)
    assert s.description.modifications and robot.description.modifications == ()
    q = np.array([0.05, 0.3, -1.0, 0.4, -0.7])
    ia = np.diag(robot.description.armature)
    np.testing.assert_allclose(s.mass_matrix(q) - ia, 1.5 * (robot.mass_matrix(q) - ia), atol=1e-12)
    np.testing.assert_allclose(s.gravity(q), 1.5 * robot.gravity(q), atol=1e-11)
    np.testing.assert_array_equal(s.tip_position(q), robot.tip_position(q))
