"""Build a Pinocchio model from a robot description (modified DH + SYMORO parameters).

Each joint j is a revolute (RZ) or prismatic (PZ) Pinocchio joint placed at the DH frame j with
the constant offsets (``trocar.robot.dh.joint_placement``); the link inertia is attached in that
frame; ``model.armature`` holds the rotor inertias IA (Pinocchio's CRBA and ABA add them to the
diagonal of A); the tool is an OP frame on the last joint. Pinocchio applies no joint friction:
``trocar.robot.Robot.friction`` provides it.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from trocar.errors import InconsistentInertiaError, RobotFileError
from trocar.robot.description import LinkInertia, RobotDescription
from trocar.robot.dh import joint_placement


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
    return pin.SE3(np.ascontiguousarray(T[:3, :3]), np.ascontiguousarray(T[:3, 3]))


def build_pinocchio_model(description: RobotDescription) -> pin.Model:
    """A ``pin.Model`` with joints ``description.joints`` and an OP frame named after the tool."""
    link_frames = [f"link_{joint.name}" for joint in description.joints]
    if description.tool.name in link_frames + ["universe"]:
        raise RobotFileError(
            f"{description.source}: [tool].name: {description.tool.name!r} is already the name of "
            f"a frame of the model ({['universe'] + link_frames}); choose another tool name"
        )
    model = pin.Model()
    model.name = description.name
    parent = 0
    prev_frame = 0
    for joint in description.joints:
        placement = _se3(joint_placement(joint.alpha, joint.d, joint.theta, joint.r))
        jmodel = pin.JointModelPZ() if joint.is_prismatic else pin.JointModelRZ()
        jid = model.addJoint(
            parent,
            jmodel,
            placement,
            joint.name,
            np.array([joint.tau_max]),
            np.array([joint.qd_max]),
            np.array([joint.q_min]),
            np.array([joint.q_max]),
        )
        link = joint.inertia
        inertia = link_inertia(link)
        model.appendBodyToJoint(jid, inertia, pin.SE3.Identity())
        prev_frame = model.addFrame(
            pin.Frame(
                f"link_{joint.name}", jid, prev_frame, pin.SE3.Identity(), pin.FrameType.BODY
            ),
            False,
        )
        parent = jid
    tool = description.tool
    last_body = model.getFrameId(f"link_{description.joints[-1].name}")
    model.addFrame(
        pin.Frame(
            tool.name,
            parent,
            last_body,
            _se3(joint_placement(tool.alpha, tool.d, tool.theta, tool.r)),
            pin.FrameType.OP_FRAME,
        ),
        False,
    )
    model.armature = description.armature
    model.gravity = pin.Motion(np.array(description.gravity), np.zeros(3))
    return model
