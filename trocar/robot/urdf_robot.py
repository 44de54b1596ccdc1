"""Robots from a URDF: the serial chain from the base to the instrument's mounting frame.

``load_urdf_description(urdf, tool)`` reads a URDF with Pinocchio's parser, removes the links
asked for (``remove_links``: a gripper the instrument replaces), locks every joint that is not
on the path from the base to ``tool.mount_frame`` (fingers, other arms; ``pin.buildReducedModel``
at ``locked_joints`` or 0) and writes the result as a ``UrdfRobotDescription``: one
``UrdfJoint`` per joint of the chain with its placement, its limits and the inertia of the body it
carries (the locked links merged in), as SYMORO parameters in its own frame — the same quantities
as a modified-DH robot file, so ``Robot``, the laws, the instrument geometry, the scenario and both
plants use it unchanged. The URDF is read once; ``UrdfRobotDescription.build_model`` builds the
Pinocchio model from the description alone, and ``trocar.robot.mjcf.build_mjcf`` the MuJoCo model
from the same description (bodies, joints, inertias, armature, damping; no meshes).

Two normalisations keep the conventions of the DH robots (checked in the tests against the
URDF read by Pinocchio and by MuJoCo's own URDF compiler):

- every joint frame is turned so that the joint axis is its local z axis (``RotZ``/``PZ`` joints,
  like DH), the inertias and child placements re-expressed accordingly;
- the last joint frame is slid along its own axis (which changes nothing physically) so that its
  origin lies on the instrument line: ``trocar.instrument`` measures the instrument from the last
  joint frame's origin towards the tip. When the instrument runs along the last joint axis (the
  Panda's flange z axis) the origin is the instrument's base point and ``instrument_length`` is
  the tool's length. An instrument line that does not meet the last joint axis is refused with the
  distance between them (the instrument geometry would need an origin off the joint frame).

Joint and torque limits come from the URDF (``<limit lower upper velocity effort>``), the viscous
and Coulomb friction from ``<dynamics damping friction>``, the rotor inertia is 0 (URDF has no
armature); a robot file overrides any of them (``docs/urdf_robots.md``). Inertias must be
physically consistent: inconsistent links are refused unless a repair is asked for, which is then
reported (link, change, measured change of A(q)).

``package://NAME/path`` references are resolved in the ``cmeel.prefix/share`` folder of the Python
environment (where ``example-robot-data`` installs its robots) and in ``ROS_PACKAGE_PATH``.
"""

from __future__ import annotations

import math
import os
import sys
import tomllib
import warnings
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from trocar.errors import ConfigurationError, InconsistentInertiaError, RobotFileError
from trocar.robot.description import (
    LinkInertia,
    RobotDescription,
    _check_keys,
    _notes,
    _number,
)
from trocar.robot.tool import Tool

__all__ = [
    "TipFrame",
    "UrdfJoint",
    "UrdfRobotDescription",
    "build_chain_model",
    "load_urdf_description",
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

LINE_TOLERANCE_M = 1e-6
"""How far the instrument line may pass from the last joint axis and still be taken as meeting
it [m]."""


def _matrix_tuple(T: np.ndarray) -> tuple[tuple[float, ...], ...]:
    return tuple(tuple(float(x) for x in row) for row in np.asarray(T, dtype=float))


def _se3(T) -> pin.SE3:
    T = np.asarray(T, dtype=float)
    return pin.SE3(np.ascontiguousarray(T[:3, :3]), np.ascontiguousarray(T[:3, 3]))


@dataclass(frozen=True)
class UrdfJoint:
    """One joint of the chain (moving about / along its local z axis) and the body it carries.

    ``placement_rows``: 4×4 placement of this joint frame in the previous one at q = 0 [m].
    ``type``: ``"R"`` revolute or ``"P"`` prismatic. Limits ``q_min``/``q_max`` [rad, m],
    ``qd_max`` [rad/s, m/s], ``tau_max`` [N·m, N]. ``inertia``: SYMORO parameters of the body in
    this joint frame, with IA, FV, FS (``LinkInertia``). ``urdf_name``: the URDF joint's name.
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

    @property
    def sigma(self) -> int:
        """SYMORO's sigma: 0 revolute, 1 prismatic."""
        return 1 if self.type == "P" else 0

    @property
    def is_prismatic(self) -> bool:
        return self.type == "P"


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


# -- building the models ----------------------------------------------------------------------
def build_chain_model(description) -> pin.Model:
    """A ``pin.Model`` from a description whose joints have ``placement`` (4×4) and move about /
    along their local z: RZ/PZ joints, the bodies' inertias, armature = IA, the tip as an OP frame
    named ``description.tool.name`` (and, for URDF robots, the mounting frame)."""
    from trocar.robot.pinocchio_model import link_inertia

    model = pin.Model()
    model.name = description.name
    parent = 0
    prev_frame = 0
    for joint in description.joints:
        jmodel = pin.JointModelPZ() if joint.is_prismatic else pin.JointModelRZ()
        jid = model.addJoint(
            parent,
            jmodel,
            _se3(joint.placement),
            joint.name,
            np.array([joint.tau_max]),
            np.array([joint.qd_max]),
            np.array([joint.q_min]),
            np.array([joint.q_max]),
        )
        model.appendBodyToJoint(jid, link_inertia(joint.inertia), pin.SE3.Identity())
        prev_frame = model.addFrame(
            pin.Frame(
                f"link_{joint.name}", jid, prev_frame, pin.SE3.Identity(), pin.FrameType.BODY
            ),
            False,
        )
        parent = jid
    tool = description.tool
    mount = getattr(description, "mount_frame", "")
    if mount and getattr(tool, "mount_rows", ()):
        if not model.existFrame(mount):
            model.addFrame(
                pin.Frame(
                    mount, parent, prev_frame, _se3(tool.mount_placement), pin.FrameType.OP_FRAME
                ),
                False,
            )
    if model.existFrame(tool.name):
        raise RobotFileError(
            f"{description.source}: [tool].name: {tool.name!r} is already the name of a frame of "
            "the model; choose another tool name"
        )
    model.addFrame(
        pin.Frame(tool.name, parent, prev_frame, _se3(tool.placement), pin.FrameType.OP_FRAME),
        False,
    )
    model.armature = description.armature
    model.gravity = pin.Motion(np.array(description.gravity), np.zeros(3))
    return model


# -- URDF files -------------------------------------------------------------------------------
def _package_roots() -> list[Path]:
    roots = []
    for entry in sys.path:
        p = Path(entry or ".") / "cmeel.prefix" / "share"
        if p.is_dir():
            roots.append(p)
    for entry in os.environ.get("ROS_PACKAGE_PATH", "").split(os.pathsep):
        if entry:
            roots.append(Path(entry))
    return roots


def resolve_urdf_reference(reference: str | Path, relative_to: Path | None = None) -> Path:
    """The file a URDF reference names: ``package://NAME/path`` (see the module docstring), an
    absolute path, or a path relative to ``relative_to`` (the robot file's folder)."""
    text = str(reference)
    if text.startswith("package://"):
        rest = text[len("package://") :]
        package, _, sub = rest.partition("/")
        tried = []
        for root in _package_roots():
            candidate = root / package / sub
            tried.append(str(candidate))
            if candidate.is_file():
                return candidate
        hint = (
            "install it with `pip install example-robot-data`"
            if package == "example-robot-data"
            else f"install the package that ships {package!r} or add its parent to ROS_PACKAGE_PATH"
        )
        raise RobotFileError(
            f"{text}: package {package!r} not found (looked in {tried or 'no package folder'}); "
            + hint
        )
    path = Path(text)
    if not path.is_absolute() and relative_to is not None:
        path = relative_to / path
    if not path.is_file():
        raise RobotFileError(f"{path}: no such URDF file")
    return path


def _urdf_xml(path: Path, remove_links: tuple[str, ...]) -> tuple[str, list[str]]:
    """The URDF text without ``remove_links`` (and everything below them), without visuals and
    collisions (meshes play no part in the dynamics), and the names of its links."""
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise RobotFileError(f"{path}: not a valid URDF (XML error: {exc})") from exc
    except OSError as exc:
        raise RobotFileError(f"{path}: cannot read the URDF: {exc}") from exc
    if root.tag != "robot":
        raise RobotFileError(f"{path}: not a URDF: the root element is <{root.tag}>, not <robot>")
    links = [e.get("name") for e in root.findall("link")]
    joints = root.findall("joint")
    children: dict[str, list[tuple[ET.Element, str]]] = {}
    for j in joints:
        parent, child = j.find("parent"), j.find("child")
        if parent is not None and child is not None:
            children.setdefault(parent.get("link"), []).append((j, child.get("link")))
    doomed_links: set[str] = set()
    doomed_joints: list[ET.Element] = []
    for name in remove_links:
        if name not in links:
            raise RobotFileError(
                f"{path}: remove_links: no link {name!r} in the URDF; links: {links}"
            )
        stack = [name]
        while stack:
            link = stack.pop()
            doomed_links.add(link)
            for j, child in children.get(link, []):
                doomed_joints.append(j)
                stack.append(child)
    for j in joints:
        child = j.find("child")
        if child is not None and child.get("link") in doomed_links and j not in doomed_joints:
            doomed_joints.append(j)
    for e in list(root):
        if (e.tag == "link" and e.get("name") in doomed_links) or e in doomed_joints:
            root.remove(e)
    for link in root.findall("link"):
        for tag in ("visual", "collision"):
            for e in link.findall(tag):
                link.remove(e)
    kept = [n for n in links if n not in doomed_links]
    return ET.tostring(root, encoding="unicode"), kept


_AXES = {
    "JointModelRX": ("R", (1.0, 0.0, 0.0)),
    "JointModelRY": ("R", (0.0, 1.0, 0.0)),
    "JointModelRZ": ("R", (0.0, 0.0, 1.0)),
    "JointModelPX": ("P", (1.0, 0.0, 0.0)),
    "JointModelPY": ("P", (0.0, 1.0, 0.0)),
    "JointModelPZ": ("P", (0.0, 0.0, 1.0)),
}


def _joint_axis(jmodel, where: str) -> tuple[str, np.ndarray]:
    kind = jmodel.shortname()
    if kind in _AXES:
        t, a = _AXES[kind]
        return t, np.array(a)
    if kind in ("JointModelRevoluteUnaligned", "JointModelPrismaticUnaligned"):
        a = np.array(jmodel.axis, dtype=float)
        return ("R" if "Revolute" in kind else "P"), a / np.linalg.norm(a)
    raise RobotFileError(
        f"{where}: joint type {kind} is not supported (trocar takes revolute and prismatic joints "
        "with limits; a URDF 'continuous' joint needs type 'revolute' and a <limit>)"
    )


def _rotation_z_to(a: np.ndarray) -> np.ndarray:
    """A rotation matrix whose third column is the unit vector ``a``."""
    z = np.array([0.0, 0.0, 1.0])
    c = float(z @ a)
    if c > 1.0 - 1e-12:
        return np.eye(3)
    if c < -1.0 + 1e-12:
        return np.diag([1.0, -1.0, -1.0])
    v = np.cross(z, a)
    s = np.linalg.norm(v)
    k = v / s
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + s * K + (1 - c) * K @ K


def _line_on_axis(p0: np.ndarray, d: np.ndarray, where: str, joint: str) -> float:
    """Where (z [m]) the line ``p0 + t d`` meets the z axis; an error when it does not."""
    b = float(d[2])
    if abs(b) > 1.0 - 1e-12:  # parallel to the axis: it must be the axis
        dist = float(np.hypot(p0[0], p0[1]))
        s = float(p0[2])
    else:
        dd, e = float(d @ p0), float(p0[2])
        denom = 1.0 - b * b
        t = (b * e - dd) / denom
        s = (e - b * dd) / denom
        dist = float(np.linalg.norm(p0 + t * d - np.array([0.0, 0.0, s])))
    if dist > LINE_TOLERANCE_M:
        raise RobotFileError(
            f"{where}: the instrument line (offset, axis) passes {dist * 1e3:.4g} mm from the axis "
            f"of the last joint {joint!r}; trocar measures the instrument from a point of that "
            "axis (trocar.instrument): mount the instrument so that its line meets the axis "
            "(for example along the flange z axis, offset 0)"
        )
    return s


def load_urdf_description(
    urdf: str | Path,
    tool: Tool,
    *,
    name: str | None = None,
    remove_links=(),
    locked_joints: dict | None = None,
    joint_defaults: dict | None = None,
    joint_overrides: dict | None = None,
    gravity=(0.0, 0.0, -9.81),
    notes=(),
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
    reference = str(urdf) if urdf_reference is None else urdf_reference
    path = resolve_urdf_reference(urdf, relative_to)
    where = str(source or path)
    remove_links = tuple(remove_links)
    xml, links = _urdf_xml(path, remove_links)
    try:
        full = pin.buildModelFromXML(xml)
    except (RuntimeError, ValueError) as exc:
        raise RobotFileError(f"{path}: Pinocchio cannot read this URDF: {exc}") from exc
    if full.nq != full.nv:
        bad = [
            full.names[i] for i in range(1, full.njoints) if full.joints[i].nq != full.joints[i].nv
        ]
        raise RobotFileError(
            f"{path}: joint(s) {bad} have nq != nv (continuous or spherical); trocar takes revolute "
            "and prismatic joints with limits"
        )
    if not full.existFrame(tool.mount_frame):
        names = sorted({f.name for f in full.frames if f.name != "universe"})
        raise RobotFileError(
            f"{where}: [tool].mount_frame: no frame {tool.mount_frame!r} in {path.name} "
            f"(links and joints: {names})"
        )
    mount_full = full.frames[full.getFrameId(tool.mount_frame)]
    chain_ids = [j for j in full.supports[mount_full.parentJoint] if j != 0]
    if not chain_ids:
        raise RobotFileError(
            f"{where}: [tool].mount_frame {tool.mount_frame!r} is fixed to the base: no joint "
            "moves the instrument"
        )
    locked_joints = dict(locked_joints or {})
    all_names = [full.names[i] for i in range(1, full.njoints)]
    for jn in locked_joints:
        if jn not in all_names:
            raise RobotFileError(f"{where}: locked_joints: no joint {jn!r}; joints: {all_names}")
        if full.getJointId(jn) in chain_ids:
            raise RobotFileError(
                f"{where}: locked_joints: {jn!r} is on the chain to {tool.mount_frame!r}; only "
                "joints off the chain can be locked"
            )
    q_lock = pin.neutral(full)
    lock_ids = [j for j in range(1, full.njoints) if j not in chain_ids]
    for jn, value in locked_joints.items():
        jid = full.getJointId(jn)
        q_lock[full.idx_qs[jid]] = _number(value, f"{where}: locked_joints.{jn}")
    model = pin.buildReducedModel(full, lock_ids, q_lock) if lock_ids else full
    locked_names = tuple(full.names[j] for j in lock_ids)

    joint_defaults = dict(joint_defaults or {})
    joint_overrides = {k: dict(v) for k, v in (joint_overrides or {}).items()}
    chain_names = [model.names[i] for i in range(1, model.njoints)]
    for jn in joint_overrides:
        if jn not in chain_names:
            raise RobotFileError(
                f"{where}: [joints.{jn}]: not a joint of the chain to {tool.mount_frame!r}; "
                f"chain joints: {chain_names}"
            )
    for label, table in [("joint_defaults", joint_defaults)] + [
        (f"joints.{k}", v) for k, v in joint_overrides.items()
    ]:
        allowed = set(JOINT_OVERRIDE_KEYS) | {"notes"}
        if label != "joint_defaults":
            allowed |= set(INERTIA_OVERRIDE_KEYS)
        unknown = set(table) - allowed
        if unknown:
            raise RobotFileError(
                f"{where}: [{label}]: unknown key(s) {sorted(unknown)}; allowed: "
                f"{sorted(allowed - {'notes'})}"
            )
        if label == "joint_defaults" and set(table) & {"q_min", "q_max"}:
            raise RobotFileError(f"{where}: [joint_defaults]: give q_min/q_max per joint")

    # Normalise every joint frame: axis along local z; the last one slid onto the instrument line.
    n = model.njoints - 1
    kinds, changes = [], []
    for jid in range(1, n + 1):
        jtype, axis = _joint_axis(model.joints[jid], f"{path}: joint {model.names[jid]!r}")
        kinds.append(jtype)
        changes.append(pin.SE3(_rotation_z_to(axis), np.zeros(3)))
        if model.parents[jid] != jid - 1:
            raise RobotFileError(f"{path}: the chain to {tool.mount_frame!r} is not serial")
    mount = model.frames[model.getFrameId(tool.mount_frame)]
    R_last = changes[-1].rotation
    mount_in_last = mount.placement  # mounting frame in the (URDF) last joint frame
    base_point = mount_in_last.act(np.array(tool.offset))
    direction = mount_in_last.rotation @ np.array(tool.axis)
    last_name = model.names[n]
    if kinds[-1] == "R":
        s = _line_on_axis(
            R_last.T @ base_point, R_last.T @ direction, f"{where}: [tool]", last_name
        )
        changes[-1] = pin.SE3(R_last, s * (R_last @ np.array([0.0, 0.0, 1.0])))
    else:
        changes[-1] = pin.SE3(R_last, base_point)

    inertias = [model.inertias[jid] for jid in range(1, n + 1)]
    if tool.mass > 0:
        m, com, ic = tool.rod_inertia_in_mount()
        inertias[-1] = inertias[-1] + mount_in_last.act(pin.Inertia(m, com, ic))

    urdf_damping = np.array(model.damping, dtype=float)
    urdf_friction = np.array(model.friction, dtype=float)
    joints = []
    for k, jid in enumerate(range(1, n + 1)):
        jn = model.names[jid]
        jw = f"{where}: joint {jn!r}"
        prev = changes[k - 1] if k > 0 else pin.SE3.Identity()
        placement = prev.inverse() * model.jointPlacements[jid] * changes[k]
        inertia = changes[k].actInv(inertias[k])
        p = inertia.toDynamicParameters()
        values = {
            "q_min": float(model.lowerPositionLimit[k]),
            "q_max": float(model.upperPositionLimit[k]),
            "qd_max": float(model.velocityLimit[k]),
            "tau_max": float(model.effortLimit[k]),
            "IA": 0.0,
            "FV": float(urdf_damping[k]),
            "FS": float(urdf_friction[k]),
        }
        sources = dict.fromkeys(values, "URDF")
        sources["IA"] = "default 0 (URDF has no armature)"
        jnotes: list[str] = []
        inertial: dict[str, float] = {}
        for label, table in (
            ("joint_defaults", joint_defaults),
            (f"joints.{jn}", joint_overrides.get(jn, {})),
        ):
            for key, value in table.items():
                if key == "notes":
                    jnotes += [value] if isinstance(value, str) else list(value)
                    continue
                if key in INERTIA_OVERRIDE_KEYS:
                    inertial[key] = _number(value, f"{where}: [{label}].{key}")
                    continue
                values[key] = _number(value, f"{where}: [{label}].{key}")
                sources[key] = f"robot file [{label}]"
        for key in ("q_min", "q_max"):
            if not math.isfinite(values[key]) or abs(values[key]) > 1e6:
                raise RobotFileError(
                    f"{jw}: {key}: the URDF gives no finite position limit; give it in the robot "
                    f"file under [joints.{jn}]"
                )
        if not values["q_min"] < values["q_max"]:
            raise RobotFileError(
                f"{jw}: q_min ({values['q_min']}) must be < q_max ({values['q_max']})"
            )
        for key in ("qd_max", "tau_max"):
            if not (math.isfinite(values[key]) and 0 < values[key] < 1e9):
                raise RobotFileError(
                    f"{jw}: {key} = {values[key]!r} (from {sources[key]}) must be finite and > 0; "
                    f"give it in the robot file under [joints.{jn}]"
                )
        for key in ("IA", "FV", "FS"):
            if values[key] < 0:
                raise RobotFileError(f"{jw}: {key} must be >= 0, got {values[key]}")
        link = LinkInertia(
            M=p[0], MX=p[1], MY=p[2], MZ=p[3], XX=p[4], XY=p[5], YY=p[6], XZ=p[7], YZ=p[8],
            ZZ=p[9], IA=values["IA"], FV=values["FV"], FS=values["FS"],
        )  # fmt: skip
        if inertial:
            missing = sorted(set(INERTIA_OVERRIDE_KEYS) - set(inertial))
            if missing:
                raise RobotFileError(
                    f"{where}: [joints.{jn}]: the inertial parameters are overridden together or "
                    f"not at all; missing {missing} (give all of {list(INERTIA_OVERRIDE_KEYS)})"
                )
            if inertial["M"] <= 0:
                raise RobotFileError(
                    f"{where}: [joints.{jn}].M must be > 0 kg, got {inertial['M']}"
                )
            link = replace(link, **inertial)
            jnotes.append(
                f"inertial parameters {', '.join(sorted(inertial))} from the robot file "
                f"[joints.{jn}] (the URDF's replaced)"
            )
        if link.M <= 0:
            raise RobotFileError(
                f"{jw}: the body it carries has zero mass; MuJoCo needs a positive mass on every "
                "moving body (give the link an <inertial> in the URDF)"
            )
        jnotes.append("from URDF: " + ", ".join(f"{k} {sources[k]}" for k in JOINT_OVERRIDE_KEYS))
        joints.append(
            UrdfJoint(
                name=jn,
                type=kinds[k],
                placement_rows=_matrix_tuple(placement.homogeneous),
                q_min=values["q_min"],
                q_max=values["q_max"],
                qd_max=values["qd_max"],
                tau_max=values["tau_max"],
                inertia=link,
                notes=tuple(jnotes),
            )
        )
    last_change_inv = changes[-1].inverse()
    mount_new = last_change_inv * mount_in_last
    tip_new = mount_new * pin.SE3(np.eye(3), tool.tip_in_mount)
    tip = TipFrame(
        name=tool.name,
        placement_rows=_matrix_tuple(tip_new.homogeneous),
        mount_rows=_matrix_tuple(mount_new.homogeneous),
        notes=(f"instrument: {tool.describe()}",),
    )
    if tool.name in chain_names or tool.name == tool.mount_frame:
        raise RobotFileError(
            f"{where}: [tool].name {tool.name!r} is already the name of a joint or of the mounting "
            "frame; choose another tool name"
        )
    g = tuple(float(x) for x in gravity)
    if len(g) != 3 or not all(math.isfinite(x) for x in g):
        raise RobotFileError(f"{where}: gravity must be 3 finite numbers [m/s²], got {gravity!r}")
    description = UrdfRobotDescription(
        name=name or full.name or path.stem,
        joints=tuple(joints),
        tool=tip,
        gravity=g,
        notes=tuple(notes),
        source=where,
        urdf=str(path),
        urdf_reference=reference,
        instrument=tool,
        remove_links=remove_links,
        locked_joints=tuple(sorted((k, float(v)) for k, v in locked_joints.items())),
        joint_defaults=tuple(sorted((k, v) for k, v in joint_defaults.items() if k != "notes")),
        joint_overrides=tuple(
            sorted(
                (jn, tuple(sorted((k, v) for k, v in t.items() if k != "notes")))
                for jn, t in joint_overrides.items()
            )
        ),
        mount_frame=tool.mount_frame,
        locked_names=locked_names,
    )
    return description


def check_urdf_consistency(description: UrdfRobotDescription, repair: bool, epsilon: float):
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


def repair_urdf_inertias(description: UrdfRobotDescription, epsilon: float = 1e-5):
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
_ROBOT_KEYS = {"name"}, {"gravity", "notes", "description"}
_URDF_KEYS = {"file"}, {"remove_links", "locked_joints", "notes"}
_TOOL_KEYS = {"mount_frame", "length"}, {"axis", "offset", "mass", "name", "notes"}


def _table(data: Any, where: str, keys: tuple[set[str], set[str]]) -> dict:
    return _check_keys(data, where, *keys)


def parse_urdf_robot_dict(data: dict, source: str = "<memory>") -> UrdfRobotDescription:
    """Validate a robot file with a ``[urdf]`` table (format: ``docs/urdf_robots.md``) and build
    its description. Errors name the file, the table and the key."""
    allowed = {"robot", "urdf", "tool", "joint_defaults", "joints"}
    unknown = set(data) - allowed
    if unknown:
        raise RobotFileError(
            f"{source}: unknown table(s) {sorted(unknown)}; allowed: {sorted(allowed)}"
        )
    for key in ("robot", "urdf", "tool"):
        if key not in data:
            raise RobotFileError(f"{source}: missing table [{key}]")
    rob = _table(data["robot"], f"{source}: [robot]", _ROBOT_KEYS)
    if not isinstance(rob["name"], str) or not rob["name"]:
        raise RobotFileError(f"{source}: [robot].name: expected a non-empty string")
    notes = _notes(rob.get("notes", []), f"{source}: [robot].notes")
    if "description" in rob:
        notes = (str(rob["description"]),) + notes
    gravity = rob.get("gravity", [0.0, 0.0, -9.81])
    if not isinstance(gravity, list) or len(gravity) != 3:
        raise RobotFileError(f"{source}: [robot].gravity: expected 3 numbers [m/s²]")
    gravity = tuple(_number(g, f"{source}: [robot].gravity[{i}]") for i, g in enumerate(gravity))

    urdf = _table(data["urdf"], f"{source}: [urdf]", _URDF_KEYS)
    if not isinstance(urdf["file"], str):
        raise RobotFileError(f"{source}: [urdf].file: expected a path or a package:// reference")
    remove = urdf.get("remove_links", [])
    if not isinstance(remove, list) or not all(isinstance(x, str) for x in remove):
        raise RobotFileError(f"{source}: [urdf].remove_links: expected a list of link names")
    locked = urdf.get("locked_joints", {})
    if not isinstance(locked, dict):
        raise RobotFileError(f"{source}: [urdf].locked_joints: expected a table joint = value")
    notes += _notes(urdf.get("notes", []), f"{source}: [urdf].notes")

    t = _table(data["tool"], f"{source}: [tool]", _TOOL_KEYS)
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
        raise RobotFileError(f"{source}: [tool]: {exc}") from None
    notes += tuple(f"tool: {n}" for n in _notes(t.get("notes", []), f"{source}: [tool].notes"))

    defaults = data.get("joint_defaults", {})
    if not isinstance(defaults, dict):
        raise RobotFileError(f"{source}: [joint_defaults]: expected a table")
    overrides = data.get("joints", {})
    if not isinstance(overrides, dict) or not all(isinstance(v, dict) for v in overrides.values()):
        raise RobotFileError(f"{source}: [joints]: expected tables [joints.<URDF joint name>]")
    return load_urdf_description(
        urdf["file"],
        tool,
        name=rob["name"],
        remove_links=remove,
        locked_joints=locked,
        joint_defaults=defaults,
        joint_overrides=overrides,
        gravity=gravity,
        notes=notes,
        source=source,
        urdf_reference=urdf["file"],
        relative_to=Path(source).parent if source != "<memory>" else None,
    )


def load_urdf_robot_file(path: Path) -> UrdfRobotDescription:
    """Read a robot file (TOML) with a ``[urdf]`` table."""
    try:
        data = tomllib.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise RobotFileError(f"{path}: cannot read the robot file: {exc}") from exc
    return parse_urdf_robot_dict(data, source=str(path))
