"""Build a Pinocchio model from a robot description (modified DH or URDF, SYMORO parameters).

Each joint j is a revolute (RZ) or prismatic (PZ) Pinocchio joint placed by
``joint.placement`` (for a DH robot the frame j with the constant offsets,
``trocar.robot.dh.joint_placement``; for a URDF robot the normalised joint frame of
``trocar.robot.urdf_robot``); the link inertia is attached in that frame; ``model.armature`` holds the rotor inertias IA (Pinocchio's CRBA and ABA add them to the
diagonal of A); the tool is an OP frame on the last joint. Pinocchio applies no joint friction:
``trocar.robot.Robot.friction`` provides it.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from trocar.errors import InconsistentInertiaError, RobotFileError
from trocar.robot.description import LinkInertia, RobotDescription


def link_inertia(link: LinkInertia) -> pin.Inertia:
    """Pinocchio spatial inertia from SYMORO parameters, consistent or not.

    ``Inertia.FromDynamicParameters`` takes exactly SYMORO's standard set (mass, first moments,
    inertia about the frame origin) and, unlike the ``Inertia(m, c, I_c)`` constructor, does not
    refuse a non-positive I_c: the published D2M2 parameters can be used as they are.

    A massless link must have zero first moments (a spatial inertia with m = 0 and m·c ≠ 0 has no
    Pinocchio representation): ``InconsistentInertiaError`` rather than dropping them silently.
    """
    if link.M <= 0.0:
        if np.any(link.first_moment != 0.0):
            raise InconsistentInertiaError(
                f"massless link with first moments (MX, MY, MZ) = {tuple(link.first_moment)} kg·m: "
                "give the link a mass M > 0 or set its first moments to 0"
            )
        return pin.Inertia(0.0, np.zeros(3), link.inertia_origin)
    pi = np.array(
        [link.M, link.MX, link.MY, link.MZ, link.XX, link.XY, link.YY, link.XZ, link.YZ, link.ZZ]
    )
    return pin.Inertia.FromDynamicParameters(pi)


def _se3(T: np.ndarray) -> pin.SE3:
    T = np.asarray(T, dtype=float)
    return pin.SE3(np.ascontiguousarray(T[:3, :3]), np.ascontiguousarray(T[:3, 3]))


def build_pinocchio_model(description: RobotDescription) -> pin.Model:
    """A ``pin.Model`` of a description whose joints have a ``placement`` (4×4, the modified-DH
    row with its offsets or a URDF joint's normalised placement) and move about / along their
    local z: RZ/PZ joints, one BODY frame ``link_<joint>`` per joint, the bodies' inertias,
    armature = IA, the tip as an OP frame named ``description.tool.name`` (and, for URDF robots,
    the mounting frame)."""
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
    mount_rows = getattr(tool, "mount_rows", ())  # a URDF robot's mounting frame (TipFrame)
    if mount and mount_rows and not model.existFrame(mount):
        model.addFrame(
            pin.Frame(
                mount, parent, prev_frame, _se3(np.array(mount_rows)), pin.FrameType.OP_FRAME
            ),
            False,
        )
    if model.existFrame(tool.name):
        raise RobotFileError(
            f"{description.source}: [tool].name: {tool.name!r} is already the name of a frame of "
            f"the model ({[f.name for f in model.frames]}); choose another tool name"
        )
    model.addFrame(
        pin.Frame(tool.name, parent, prev_frame, _se3(tool.placement), pin.FrameType.OP_FRAME),
        False,
    )
    model.armature = description.armature
    model.gravity = pin.Motion(np.array(description.gravity), np.zeros(3))
    return model
