"""Modified Denavit–Hartenberg (Khalil–Kleinfinger) transforms, in plain NumPy.

``T(j-1 -> j) = RotX(alpha) · TransX(d) · RotZ(theta) · TransZ(r)``. Used to place the joints of
the Pinocchio and MuJoCo models and, independently of both, as a reference forward kinematics.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

if TYPE_CHECKING:
    from trocar.robot.description import RobotDescription


def mdh_transform(alpha: float, d: float, theta: float, r: float) -> np.ndarray:
    """4×4 homogeneous transform of one modified-DH row (angles [rad], lengths [m])."""
    ca, sa = math.cos(alpha), math.sin(alpha)
    ct, st = math.cos(theta), math.sin(theta)
    return np.array(
        [
            [ct, -st, 0.0, d],
            [ca * st, ca * ct, -sa, -r * sa],
            [sa * st, sa * ct, ca, r * ca],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )


def joint_placement(alpha: float, d: float, theta0: float, r0: float) -> np.ndarray:
    """Placement of joint frame j in frame j-1 at q = 0: the DH row with the constant offsets.

    RotZ and TransZ commute, so ``RotX·TransX·RotZ(theta0 + q)·TransZ(r0)`` is this placement
    followed by a rotation (or, with ``r0 + q``, a translation) of q about the local z axis.
    """
    return mdh_transform(alpha, d, theta0, r0)


def forward_kinematics(description: RobotDescription, q: ArrayLike) -> list[np.ndarray]:
    """Frames 1..n and the tool frame in the base frame (list of 4×4), from the DH table alone."""
    from trocar.robot.description import dh_rows

    joints, tool = dh_rows(description)
    out = []
    T = np.eye(4)
    for joint, qj in zip(joints, np.asarray(q, dtype=float), strict=True):
        theta = joint.theta + (0.0 if joint.is_prismatic else qj)
        r = joint.r + (qj if joint.is_prismatic else 0.0)
        T = T @ mdh_transform(joint.alpha, joint.d, theta, r)
        out.append(T)
    out.append(T @ mdh_transform(tool.alpha, tool.d, tool.theta, tool.r))
    return out
