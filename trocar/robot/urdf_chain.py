"""The serial chain of a URDF from the base to the instrument's mounting frame, normalised.

``extract_chain`` locks every joint that is not on the path from the base to the mounting frame
(fingers, other arms; ``pin.buildReducedModel`` at ``locked_joints`` or 0). ``normalise_frames``
then gives the two normalisations that keep the conventions of the modified-DH robots:

- every joint frame is turned so that the joint axis is its local z axis (``RotZ``/``PZ`` joints,
  like DH), the inertias and child placements re-expressed accordingly;
- the last joint frame is slid along its own axis (which changes nothing physically) so that its
  origin lies on the instrument line: ``trocar.instrument`` measures the instrument from the last
  joint frame's origin towards the tip. An instrument line that does not meet the last joint axis
  is refused with the distance between them.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import NamedTuple

import numpy as np
import pinocchio as pin

from trocar.errors import RobotFileError
from trocar.robot.tool import Tool
from trocar.validate import number

__all__ = ["LINE_TOLERANCE_M", "Chain", "NormalisedFrames", "extract_chain", "normalise_frames"]

LINE_TOLERANCE_M = 1e-6
"""How far the instrument line may pass from the last joint axis and still be taken as meeting
it [m]."""


class Chain(NamedTuple):
    """The chain to the mounting frame as a Pinocchio model (joints 1..n in order)."""

    model: pin.Model
    """The reduced model: only the joints of the chain move; the others are locked."""
    locked_names: tuple[str, ...]
    """The URDF joints that were locked (not on the chain to the mounting frame)."""
    locked_joints: dict[str, float]
    """{joint: value [rad, m]} as asked for (the other locked joints at 0)."""

    @property
    def names(self) -> list[str]:
        """The chain's joint names, base to mounting frame."""
        return [self.model.names[i] for i in range(1, self.model.njoints)]


class NormalisedFrames(NamedTuple):
    """How each URDF joint frame is changed to the trocar convention (see the module docstring)."""

    kinds: list[str]
    """``"R"`` or ``"P"`` per joint."""
    changes: list[pin.SE3]
    """Per joint: the new joint frame in the URDF joint frame (a rotation taking z onto the
    axis; on the last joint, also the slide onto the instrument line) [m]."""
    mount_in_last: pin.SE3
    """The mounting frame in the URDF's last joint frame [m]."""


def extract_chain(
    full: pin.Model, tool: Tool, locked_joints: Mapping[str, float], where: str, path: Path
) -> Chain:
    """The chain from the base to ``tool.mount_frame`` with every other joint locked."""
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
    locked_joints = dict(locked_joints)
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
        q_lock[full.idx_qs[jid]] = number(
            value, f"{where}: locked_joints.{jn}", error=RobotFileError
        )
    model = pin.buildReducedModel(full, lock_ids, q_lock) if lock_ids else full
    return Chain(model, tuple(full.names[j] for j in lock_ids), locked_joints)


_AXES = {
    "JointModelRX": ("R", (1.0, 0.0, 0.0)),
    "JointModelRY": ("R", (0.0, 1.0, 0.0)),
    "JointModelRZ": ("R", (0.0, 0.0, 1.0)),
    "JointModelPX": ("P", (1.0, 0.0, 0.0)),
    "JointModelPY": ("P", (0.0, 1.0, 0.0)),
    "JointModelPZ": ("P", (0.0, 0.0, 1.0)),
}


def _joint_axis(jmodel: pin.JointModel, where: str) -> tuple[str, np.ndarray]:
    kind = jmodel.shortname()
    if kind in _AXES:
        t, a = _AXES[kind]
        return t, np.array(a)
    if kind in ("JointModelRevoluteUnaligned", "JointModelPrismaticUnaligned"):
        axis = np.array(jmodel.axis, dtype=float)
        return ("R" if "Revolute" in kind else "P"), axis / np.linalg.norm(axis)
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


def normalise_frames(model: pin.Model, tool: Tool, where: str, path: Path) -> NormalisedFrames:
    """Every joint axis turned onto local z; the last joint frame slid onto the instrument line."""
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
    if kinds[-1] == "R":
        s = _line_on_axis(
            R_last.T @ base_point, R_last.T @ direction, f"{where}: [tool]", model.names[n]
        )
        changes[-1] = pin.SE3(R_last, s * (R_last @ np.array([0.0, 0.0, 1.0])))
    else:
        changes[-1] = pin.SE3(R_last, base_point)
    return NormalisedFrames(kinds, changes, mount_in_last)
