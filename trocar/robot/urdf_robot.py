"""Robots from a URDF: the serial chain from the base to the instrument's mounting frame.

``load_urdf_description(urdf, tool)`` reads a URDF with Pinocchio's parser and writes it as a
``UrdfRobotDescription``, in named steps:

1. read the file (``trocar.robot.urdf_file``): resolve ``package://``, remove the links asked for
   (``remove_links``: a gripper the instrument replaces), parse with Pinocchio;
2. extract the chain (``trocar.robot.urdf_chain.extract_chain``): lock every joint that is not on
   the path from the base to ``tool.mount_frame`` (fingers, other arms) at ``locked_joints`` or 0;
3. normalise the joint frames (``trocar.robot.urdf_chain.normalise_frames``): every joint axis on
   its local z (``RotZ``/``PZ`` joints, like DH), the last joint frame slid onto the instrument
   line (``trocar.instrument`` measures the instrument from its origin);
4. the bodies' inertias (the locked links merged in, the instrument's shaft added to the last)
   and the robot file's overrides (``joint_defaults``, ``joints.<name>``);
5. the limits, checked: ``<limit lower upper velocity effort>``, the viscous and Coulomb friction
   of ``<dynamics damping friction>``, rotor inertia 0 (URDF has no armature);
6. the description: one ``UrdfJoint`` per joint of the chain with its placement, its limits and
   the inertia of the body it carries as SYMORO parameters in its own frame — the same quantities
   as a modified-DH robot file, so ``Robot``, the laws, the instrument geometry, the scenario and
   both plants use it unchanged.

The URDF is read once; ``UrdfRobotDescription.build_model`` builds the Pinocchio model from the
description alone, and ``trocar.robot.mjcf.build_mjcf`` the MuJoCo model from the same description
(bodies, joints, inertias, armature, damping; no meshes). Both normalisations are checked in the
tests against the URDF read by Pinocchio and by MuJoCo's own URDF compiler. A robot file overrides
limits, friction, rotor inertia and inertial parameters (``docs/urdf_robots.md``). Inertias must
be physically consistent: inconsistent links are refused unless a repair is asked for, which is
then reported (link, change, measured change of A(q)).
"""

from __future__ import annotations

import math
import tomllib
import warnings
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from trocar import validate
from trocar.errors import ConfigurationError, InconsistentInertiaError, RobotFileError
from trocar.robot.description import JointKind, LinkInertia, RobotDescription, parse_robot_table
from trocar.robot.pinocchio_model import build_pinocchio_model
from trocar.robot.tool import Tool
from trocar.robot.urdf_chain import (
    LINE_TOLERANCE_M,
    NormalisedFrames,
    extract_chain,
    normalise_frames,
)
from trocar.robot.urdf_file import read_urdf_model, resolve_urdf_reference

if TYPE_CHECKING:
    from trocar.robot.inertia import RepairReport

__all__ = [
    "INERTIA_OVERRIDE_KEYS",
    "JOINT_OVERRIDE_KEYS",
    "LINE_TOLERANCE_M",
    "TipFrame",
    "UrdfJoint",
    "UrdfRobotDescription",
    "build_chain_model",
    "load_urdf_description",
    "load_urdf_robot_file",
    "parse_urdf_robot_dict",
    "repair_urdf_inertias",
    "resolve_urdf_reference",
]

JOINT_OVERRIDE_KEYS = ("q_min", "q_max", "qd_max", "tau_max", "IA", "FV", "FS")
"""What a robot file may override per joint: limits [m, rad; m/s, rad/s; N, N·m], rotor inertia
IA [kg·m², kg], viscous FV [N·m·s/rad, N·s/m] and Coulomb FS [N·m, N] friction."""

INERTIA_OVERRIDE_KEYS = ("XX", "XY", "XZ", "YY", "YZ", "ZZ", "MX", "MY", "MZ", "M")
"""What a robot file may also override per joint (not in ``[joint_defaults]``): the inertial
parameters of the body the joint carries, SYMORO's standard set in the joint's normalised frame
(z along the axis; inertia about the frame origin [kg·m²], first moments [kg·m], mass [kg]), the
locked links and, on the last joint, the instrument included. What ``trocar identify`` writes."""

build_chain_model = build_pinocchio_model
"""The Pinocchio model of a description whose joints have a ``placement`` (one builder serves
the modified-DH and the URDF robots)."""


def _matrix_tuple(T: np.ndarray) -> tuple[tuple[float, ...], ...]:
    return tuple(tuple(float(x) for x in row) for row in np.asarray(T, dtype=float))


@dataclass(frozen=True)
class UrdfJoint(JointKind):
    """One joint of the chain (moving about / along its local z axis) and the body it carries.

    ``placement_rows``: 4×4 placement of this joint frame in the previous one at q = 0 [m].
    ``type``: ``"R"`` revolute or ``"P"`` prismatic. Limits ``q_min``/``q_max`` [rad, m],
    ``qd_max`` [rad/s, m/s], ``tau_max`` [N·m, N]. ``inertia``: SYMORO parameters of the body in
    this joint frame, with IA, FV, FS (``LinkInertia``). ``name``: the URDF joint's name.
    """

    name: str
    type: str
    placement_rows: tuple[tuple[float, ...], ...]
    q_min: float
    q_max: float
    qd_max: float
    tau_max: float
    inertia: LinkInertia
    notes: tuple[str, ...] = ()

    @property
    def placement(self) -> np.ndarray:
        """4×4 placement of this joint frame in the previous one at q = 0 [m]."""
        return np.array(self.placement_rows)


@dataclass(frozen=True)
class TipFrame:
    """The instrument tip as a fixed frame of the last joint (``placement`` 4×4, [m])."""

    name: str
    placement_rows: tuple[tuple[float, ...], ...]
    mount_rows: tuple[tuple[float, ...], ...] = ()
    """Placement of the mounting frame in the last joint frame (4×4) [m]."""
    notes: tuple[str, ...] = ()

    @property
    def placement(self) -> np.ndarray:
        return np.array(self.placement_rows)

    @property
    def mount_placement(self) -> np.ndarray:
        return np.array(self.mount_rows)


@dataclass(frozen=True)
class UrdfRobotDescription(RobotDescription):
    """A robot read from a URDF, with an instrument (``instrument``): immutable, hashable.

    The ``RobotDescription`` fields keep their meaning (``joints`` are ``UrdfJoint``, ``tool`` a
    ``TipFrame``); the rest is how it was built, so that ``with_tool`` can rebuild it:
    ``urdf`` (resolved path), ``urdf_reference`` (as written), ``instrument`` (``Tool``),
    ``remove_links``, ``locked_joints`` ((name, value) pairs), ``joint_defaults`` and
    ``joint_overrides`` (the robot file's changes).
    """

    urdf: str = ""
    urdf_reference: str = ""
    instrument: Tool | None = None
    remove_links: tuple[str, ...] = ()
    locked_joints: tuple[tuple[str, float], ...] = ()
    joint_defaults: tuple[tuple[str, float], ...] = ()
    joint_overrides: tuple[tuple[str, tuple[tuple[str, float], ...]], ...] = ()
    mount_frame: str = ""
    locked_names: tuple[str, ...] = field(default=())
    """The URDF joints that were locked (not on the chain to the mounting frame)."""

    def build_model(self) -> pin.Model:
        """The Pinocchio model of this description (``build_chain_model``)."""
        return build_chain_model(self)

    def with_tool(self, tool: Tool) -> UrdfRobotDescription:
        """The same robot with another instrument (rebuilt from the URDF)."""
        return load_urdf_description(
            self.urdf,
            tool,
            name=self.name,
            remove_links=self.remove_links,
            locked_joints=dict(self.locked_joints),
            joint_defaults=dict(self.joint_defaults),
            joint_overrides={k: dict(v) for k, v in self.joint_overrides},
            gravity=self.gravity,
            notes=self.notes,
            source=self.source,
            urdf_reference=self.urdf_reference,
        )


# -- load_urdf_description and its steps --------------------------------------------------------
def load_urdf_description(
    urdf: str | Path,
    tool: Tool,
    *,
    name: str | None = None,
    remove_links: Iterable[str] = (),
    locked_joints: Mapping[str, float] | None = None,
    joint_defaults: Mapping[str, Any] | None = None,
    joint_overrides: Mapping[str, Mapping[str, Any]] | None = None,
    gravity: ArrayLike = (0.0, 0.0, -9.81),
    notes: Iterable[str] = (),
    source: str | None = None,
    urdf_reference: str | None = None,
    relative_to: Path | None = None,
) -> UrdfRobotDescription:
    """Read ``urdf`` (path or ``package://`` reference) with the instrument ``tool``.

    ``remove_links``: links removed with everything below them before the model is built.
    ``locked_joints``: {URDF joint: value [rad, m]} for the joints locked off the chain (others
    at 0). ``joint_defaults`` ({key: value}) then ``joint_overrides`` ({joint: {key: value}}),
    keys in ``JOINT_OVERRIDE_KEYS``, change what the URDF says. ``gravity`` [m/s²] in the base
    frame. Errors (``RobotFileError``) name the file, the frame or the field.
    """
    if not isinstance(tool, Tool):
        raise ConfigurationError(
            f"tool must be a trocar.robot.tool.Tool (mount_frame, axis, length), got {tool!r}"
        )
    path = resolve_urdf_reference(urdf, relative_to)
    where = str(source or path)
    remove_links = tuple(remove_links)
    full = read_urdf_model(path, remove_links)
    chain = extract_chain(full, tool, locked_joints or {}, where, path)
    joint_defaults = dict(joint_defaults or {})
    joint_overrides = {k: dict(v) for k, v in (joint_overrides or {}).items()}
    _check_override_tables(chain.names, tool, joint_defaults, joint_overrides, where)
    frames = normalise_frames(chain.model, tool, where, path)
    inertias = _body_inertias(chain.model, tool, frames)
    joints = tuple(
        _urdf_joint(chain.model, k, frames, inertias[k], joint_defaults, joint_overrides, where)
        for k in range(chain.model.njoints - 1)
    )
    g = validate.vector(
        gravity, f"{where}: gravity", "[m/s²] in the base frame", error=RobotFileError
    )
    return UrdfRobotDescription(
        name=name or full.name or path.stem,
        joints=joints,
        tool=_tip_frame(tool, frames, chain.names, where),
        gravity=(float(g[0]), float(g[1]), float(g[2])),
        notes=tuple(notes),
        source=where,
        urdf=str(path),
        urdf_reference=str(urdf) if urdf_reference is None else urdf_reference,
        instrument=tool,
        remove_links=remove_links,
        locked_joints=tuple(sorted((k, float(v)) for k, v in chain.locked_joints.items())),
        joint_defaults=tuple(sorted((k, v) for k, v in joint_defaults.items() if k != "notes")),
        joint_overrides=tuple(
            sorted(
                (jn, tuple(sorted((k, v) for k, v in t.items() if k != "notes")))
                for jn, t in joint_overrides.items()
            )
        ),
        mount_frame=tool.mount_frame,
        locked_names=chain.locked_names,
    )


def _check_override_tables(
    chain_names: list[str], tool: Tool, joint_defaults: dict, joint_overrides: dict, where: str
) -> None:
    """Every overridden joint is on the chain; every key is one that can be overridden."""
    for jn in joint_overrides:
        if jn not in chain_names:
            raise RobotFileError(
                f"{where}: [joints.{jn}]: not a joint of the chain to {tool.mount_frame!r}; "
                f"chain joints: {chain_names}"
            )
    allowed: tuple[str, ...] = (*JOINT_OVERRIDE_KEYS, "notes")
    validate.table(joint_defaults, f"{where}: [joint_defaults]", (), allowed, error=RobotFileError)
    if set(joint_defaults) & {"q_min", "q_max"}:
        raise RobotFileError(f"{where}: [joint_defaults]: give q_min/q_max per joint")
    for jn, table in joint_overrides.items():
        allowed = (*JOINT_OVERRIDE_KEYS, *INERTIA_OVERRIDE_KEYS, "notes")
        validate.table(table, f"{where}: [joints.{jn}]", (), allowed, error=RobotFileError)


def _body_inertias(model: pin.Model, tool: Tool, frames: NormalisedFrames) -> list[pin.Inertia]:
    """The spatial inertia of the body each joint carries (locked links merged in by the reduced
    model), in the URDF joint frame; the instrument's shaft added to the last body."""
    inertias = [model.inertias[jid] for jid in range(1, model.njoints)]
    if tool.mass > 0:
        m, com, ic = tool.rod_inertia_in_mount()
        inertias[-1] = inertias[-1] + frames.mount_in_last.act(pin.Inertia(m, com, ic))
    return inertias


def _urdf_joint(
    model: pin.Model,
    k: int,
    frames: NormalisedFrames,
    inertia: pin.Inertia,
    joint_defaults: dict,
    joint_overrides: dict,
    where: str,
) -> UrdfJoint:
    """Joint ``k`` (0-based) of the chain in its normalised frame, with the URDF's limits and
    friction, then the robot file's overrides, checked."""
    jid = k + 1
    jn = model.names[jid]
    changes = frames.changes
    prev = changes[k - 1] if k > 0 else pin.SE3.Identity()
    placement = prev.inverse() * model.jointPlacements[jid] * changes[k]
    values = {
        "q_min": float(model.lowerPositionLimit[k]),
        "q_max": float(model.upperPositionLimit[k]),
        "qd_max": float(model.velocityLimit[k]),
        "tau_max": float(model.effortLimit[k]),
        "IA": 0.0,
        "FV": float(np.array(model.damping, dtype=float)[k]),
        "FS": float(np.array(model.friction, dtype=float)[k]),
    }
    sources = dict.fromkeys(values, "URDF")
    sources["IA"] = "default 0 (URDF has no armature)"
    tables = (("joint_defaults", joint_defaults), (f"joints.{jn}", joint_overrides.get(jn, {})))
    notes, inertial = _apply_overrides(values, sources, tables, where)
    _check_limits(values, sources, f"{where}: joint {jn!r}", jn)
    link, inertial_notes = _body_link(changes[k].actInv(inertia), values, inertial, jn, where)
    notes += inertial_notes
    notes.append("from URDF: " + ", ".join(f"{key} {sources[key]}" for key in JOINT_OVERRIDE_KEYS))
    return UrdfJoint(
        name=jn,
        type=frames.kinds[k],
        placement_rows=_matrix_tuple(placement.homogeneous),
        q_min=values["q_min"],
        q_max=values["q_max"],
        qd_max=values["qd_max"],
        tau_max=values["tau_max"],
        inertia=link,
        notes=tuple(notes),
    )


def _apply_overrides(
    values: dict[str, float],
    sources: dict[str, str],
    tables: Iterable[tuple[str, Mapping[str, Any]]],
    where: str,
) -> tuple[list[str], dict[str, float]]:
    """Write the robot file's values over the URDF's (``values`` and ``sources`` in place); the
    notes and the inertial parameters it gives."""
    notes: list[str] = []
    inertial: dict[str, float] = {}
    for label, table in tables:
        for key, value in table.items():
            if key == "notes":
                notes += [value] if isinstance(value, str) else list(value)
                continue
            checked = validate.number(value, f"{where}: [{label}].{key}", error=RobotFileError)
            if key in INERTIA_OVERRIDE_KEYS:
                inertial[key] = checked
                continue
            values[key] = checked
            sources[key] = f"robot file [{label}]"
    return notes, inertial


def _check_limits(values: dict, sources: dict, jw: str, jn: str) -> None:
    """Finite position limits with q_min < q_max; finite positive velocity and torque limits;
    rotor inertia and friction >= 0. URDFs write "no limit" as 0 or huge numbers: refused."""
    for key in ("q_min", "q_max"):
        if not math.isfinite(values[key]) or abs(values[key]) > 1e6:
            raise RobotFileError(
                f"{jw}: {key}: the URDF gives no finite position limit; give it in the robot "
                f"file under [joints.{jn}]"
            )
    if not values["q_min"] < values["q_max"]:
        raise RobotFileError(f"{jw}: q_min ({values['q_min']}) must be < q_max ({values['q_max']})")
    for key in ("qd_max", "tau_max"):
        if not (math.isfinite(values[key]) and 0 < values[key] < 1e9):
            raise RobotFileError(
                f"{jw}: {key} = {values[key]!r} (from {sources[key]}) must be finite and > 0; "
                f"give it in the robot file under [joints.{jn}]"
            )
    for key in ("IA", "FV", "FS"):
        validate.number(values[key], f"{jw}: {key}", nonnegative=True, error=RobotFileError)


def _body_link(
    inertia: pin.Inertia, values: dict, inertial: dict, jn: str, where: str
) -> tuple[LinkInertia, list[str]]:
    """The SYMORO parameters of the body (the URDF's, or all ten from the robot file) with IA,
    FV, FS, and the notes that say where they came from."""
    p = inertia.toDynamicParameters()
    link = LinkInertia(
        M=p[0], MX=p[1], MY=p[2], MZ=p[3], XX=p[4], XY=p[5], YY=p[6], XZ=p[7], YZ=p[8],
        ZZ=p[9], IA=values["IA"], FV=values["FV"], FS=values["FS"],
    )  # fmt: skip
    notes = []
    if inertial:
        missing = sorted(set(INERTIA_OVERRIDE_KEYS) - set(inertial))
        if missing:
            raise RobotFileError(
                f"{where}: [joints.{jn}]: the inertial parameters are overridden together or "
                f"not at all; missing {missing} (give all of {list(INERTIA_OVERRIDE_KEYS)})"
            )
        validate.number(
            inertial["M"], f"{where}: [joints.{jn}].M [kg]", positive=True, error=RobotFileError
        )
        link = replace(link, **inertial)
        notes.append(
            f"inertial parameters {', '.join(sorted(inertial))} from the robot file "
            f"[joints.{jn}] (the URDF's replaced)"
        )
    if link.M <= 0:
        raise RobotFileError(
            f"{where}: joint {jn!r}: the body it carries has zero mass; MuJoCo needs a positive "
            "mass on every moving body (give the link an <inertial> in the URDF)"
        )
    return link, notes


def _tip_frame(
    tool: Tool, frames: NormalisedFrames, chain_names: list[str], where: str
) -> TipFrame:
    """The instrument tip and the mounting frame in the (normalised) last joint frame."""
    if tool.name in chain_names or tool.name == tool.mount_frame:
        raise RobotFileError(
            f"{where}: [tool].name {tool.name!r} is already the name of a joint or of the mounting "
            "frame; choose another tool name"
        )
    mount_new = frames.changes[-1].inverse() * frames.mount_in_last
    tip_new = mount_new * pin.SE3(np.eye(3), tool.tip_in_mount)
    return TipFrame(
        name=tool.name,
        placement_rows=_matrix_tuple(tip_new.homogeneous),
        mount_rows=_matrix_tuple(mount_new.homogeneous),
        notes=(f"instrument: {tool.describe()}",),
    )


def check_urdf_consistency(
    description: UrdfRobotDescription, repair: bool, epsilon: float
) -> tuple[RobotDescription, RepairReport | None]:
    """``(description, report)``: the description as it is when every body is consistent;
    ``InconsistentInertiaError`` naming the bodies when not and ``repair`` is False; else the
    reported repair (``repair_urdf_inertias``)."""
    from trocar.robot.inertia import check_description

    bad = [c for c in check_description(description) if not c.consistent]
    if not bad:
        return description, None
    if not repair:
        raise InconsistentInertiaError(
            f"{description.source}: inconsistent inertial parameters in the URDF "
            f"{description.urdf}:\n  "
            + "\n  ".join(c.describe() for c in bad)
            + "\nMuJoCo refuses such bodies; fix the URDF or load with repair=True (nearest "
            "consistent inertia per body, reported)"
        )
    report = repair_urdf_inertias(description, epsilon)
    return report.description, report


def repair_urdf_inertias(description: UrdfRobotDescription, epsilon: float = 1e-5) -> RepairReport:
    """The nearest consistent inertia of every inconsistent body (``method="nearest"``, masses and
    centres of mass kept), with the change of A(q) measured on 100 configurations within the
    joint limits (``RepairReport.mass_matrix_change``); a ``RepairedParametersWarning`` says so."""
    from trocar.robot.inertia import repair_inertias, sample_configurations
    from trocar.robot.robot import RepairedParametersWarning

    report = repair_inertias(description, epsilon, method="nearest", measure_samples=0)
    if not report.changed:
        return report
    m0, m1 = build_chain_model(description), build_chain_model(report.description)
    d0, d1 = m0.createData(), m1.createData()
    worst = 0.0
    for q in sample_configurations(description, 100, seed=0):
        A0, A1 = pin.crba(m0, d0, q), pin.crba(m1, d1, q)
        A0, A1 = np.triu(A0) + np.triu(A0, 1).T, np.triu(A1) + np.triu(A1, 1).T
        worst = max(worst, float(np.linalg.norm(A1 - A0, 2) / np.linalg.norm(A0, 2)))
    report = replace(report, mass_matrix_change=worst)
    warnings.warn(
        f"URDF robot {description.name!r} built from REPAIRED inertias "
        f"({report.description.modifications[-1]}); max ‖ΔA‖₂/‖A‖₂ = {worst:.3%}",
        RepairedParametersWarning,
        stacklevel=3,
    )
    return report


# -- robot files that point at a URDF ---------------------------------------------------------
_URDF_KEYS = {"file"}, {"remove_links", "locked_joints", "notes"}
_TOOL_KEYS = {"mount_frame", "length"}, {"axis", "offset", "mass", "name", "notes"}


def parse_urdf_robot_dict(data: dict, source: str = "<memory>") -> UrdfRobotDescription:
    """Validate a robot file with a ``[urdf]`` table (format: ``docs/urdf_robots.md``) and build
    its description. Errors name the file, the table and the key."""
    validate.table(
        data, source, {"robot", "urdf", "tool"}, {"joint_defaults", "joints"}, error=RobotFileError
    )
    name, gravity, notes = parse_robot_table(data["robot"], f"{source}: [robot]")
    urdf = validate.table(data["urdf"], f"{source}: [urdf]", *_URDF_KEYS, error=RobotFileError)
    if not isinstance(urdf["file"], str):
        raise RobotFileError(f"{source}: [urdf].file: expected a path or a package:// reference")
    remove = urdf.get("remove_links", [])
    if not isinstance(remove, list) or not all(isinstance(x, str) for x in remove):
        raise RobotFileError(f"{source}: [urdf].remove_links: expected a list of link names")
    locked = urdf.get("locked_joints", {})
    if not isinstance(locked, dict):
        raise RobotFileError(f"{source}: [urdf].locked_joints: expected a table joint = value")
    notes += validate.notes(urdf.get("notes", []), f"{source}: [urdf].notes", error=RobotFileError)
    tool, tool_notes = _parse_tool_table(data["tool"], f"{source}: [tool]")
    defaults = data.get("joint_defaults", {})
    if not isinstance(defaults, dict):
        raise RobotFileError(f"{source}: [joint_defaults]: expected a table")
    overrides = data.get("joints", {})
    if not isinstance(overrides, dict) or not all(isinstance(v, dict) for v in overrides.values()):
        raise RobotFileError(f"{source}: [joints]: expected tables [joints.<URDF joint name>]")
    return load_urdf_description(
        urdf["file"],
        tool,
        name=name,
        remove_links=remove,
        locked_joints=locked,
        joint_defaults=defaults,
        joint_overrides=overrides,
        gravity=gravity,
        notes=notes + tool_notes,
        source=source,
        urdf_reference=urdf["file"],
        relative_to=Path(source).parent if source != "<memory>" else None,
    )


def _parse_tool_table(table: Any, where: str) -> tuple[Tool, tuple[str, ...]]:
    """``[tool]``: the instrument (``Tool``) and its notes."""
    t = validate.table(table, where, *_TOOL_KEYS, error=RobotFileError)
    try:
        tool = Tool(
            mount_frame=t["mount_frame"],
            axis=t.get("axis", (0.0, 0.0, 1.0)),
            length=t["length"],
            offset=t.get("offset", (0.0, 0.0, 0.0)),
            mass=t.get("mass", 0.0),
            name=t.get("name", "tip"),
        )
    except ConfigurationError as exc:
        raise RobotFileError(f"{where}: {exc}") from None
    notes = validate.notes(t.get("notes", []), f"{where}.notes", error=RobotFileError)
    return tool, tuple(f"tool: {n}" for n in notes)


def load_urdf_robot_file(path: Path) -> UrdfRobotDescription:
    """Read a robot file (TOML) with a ``[urdf]`` table."""
    try:
        data = tomllib.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise RobotFileError(f"{path}: cannot read the robot file: {exc}") from exc
    return parse_urdf_robot_dict(data, source=str(path))
