"""A serial chain packed into flat arrays, for the compiled kernels of ``trocar.fast``.

The kernels know nothing of DH tables: each joint j is a fixed placement ``(R0_j, p0_j)`` of its
frame in the parent frame (at q = 0), followed by a rotation (revolute) or a translation
(prismatic) of q_j about the local z axis. A modified-DH row is such a placement
(``trocar.robot.dh.joint_placement``); so is a URDF joint whose axis has been rotated onto z. The
link inertia is SYMORO's standard set in the joint frame (mass, first moments, inertia about the
frame origin), plus the rotor inertia IA added to the diagonal of A and the friction FV, FS.

This module is plain NumPy (no numba): packing happens once, outside the loop.

Layout of ``ChainParameters.rows`` (float64, shape (nq + 1, ROW)):

- joint rows ``0..nq-1``: ``[0]`` sigma (0 revolute, 1 prismatic), ``[1:10]`` R0 row-major,
  ``[10:13]`` p0 [m], ``[13]`` M [kg], ``[14:17]`` first moments (MX, MY, MZ) [kg·m],
  ``[17:26]`` inertia about the frame origin, row-major [kg·m²], ``[26]`` IA [kg·m² or kg],
  ``[27]`` FV, ``[28]`` FS;
- the last row (tool): ``[0:3]`` tip in the last joint frame [m], ``[3:6]`` gravity in the base
  frame [m/s²], ``[6:15]`` tool rotation in the last joint frame, row-major, ``[15:24]`` an
  orthonormal basis ``[a, b, u]`` of the last joint frame with ``u`` along the instrument
  (row-major 3×3, columns a, b, u; see ``trocar.instrument.instrument_basis_in_last_link``).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from trocar.errors import ConfigurationError
from trocar.robot.protocol import Robot

if TYPE_CHECKING:
    from trocar.robot.description import DHJoint, ToolFrame
    from trocar.robot.urdf_robot import TipFrame, UrdfJoint

ROW = 32
"""Number of float64 per row of the packed parameters."""

# Offsets inside a joint row.
SIGMA, R0, P0, MASS, FIRST, INERTIA, ARMATURE, FV, FS = 0, 1, 10, 13, 14, 17, 26, 27, 28
# Offsets inside the tool row.
TIP, GRAVITY, TOOL_R, BASIS = 0, 3, 6, 15


class ChainParameters(NamedTuple):
    """The robot as the kernels read it (built once by ``pack_robot``)."""

    rows: np.ndarray
    """(nq + 1, ROW) float64, C-contiguous; layout in the module docstring."""
    nq: int
    """Number of joints."""
    name: str
    """Robot name, for messages."""


def _instrument_basis(tip: np.ndarray) -> np.ndarray:
    """``[a, b, u]`` (3×3, columns) with ``u`` along ``tip``; same rule as
    ``trocar.instrument.instrument_basis_in_last_link`` (the frame axis most orthogonal to u)."""
    length = float(np.linalg.norm(tip))
    if not length > 0.0:
        raise ConfigurationError(
            "the tip coincides with the last joint frame's origin, so the instrument has no "
            "direction; give the tool a non-zero offset"
        )
    u = tip / length
    axis = np.eye(3)[int(np.argmin(np.abs(u)))]
    a = axis - (axis @ u) * u
    a /= np.linalg.norm(a)
    b = np.cross(u, a)
    return np.column_stack([a, b, u])


def pack_chain(
    placements: ArrayLike,
    sigma: ArrayLike,
    mass: ArrayLike,
    first_moment: ArrayLike,
    inertia_origin: ArrayLike,
    armature: ArrayLike,
    fv: ArrayLike,
    fs: ArrayLike,
    tool_placement: ArrayLike,
    gravity: ArrayLike,
    name: str = "chain",
) -> ChainParameters:
    """Pack a generic serial chain of z-axis joints.

    ``placements``: (nq, 4, 4) homogeneous placements of joint frame j in frame j-1 at q = 0 [m];
    ``sigma``: (nq,) 0 revolute / 1 prismatic; ``mass`` (nq,) [kg]; ``first_moment`` (nq, 3)
    [kg·m]; ``inertia_origin`` (nq, 3, 3) about the joint frame origin [kg·m²]; ``armature``,
    ``fv``, ``fs`` (nq,); ``tool_placement`` (4, 4) tool frame in the last joint frame [m];
    ``gravity`` (3,) in the base frame [m/s²].
    """
    T = np.asarray(placements, dtype=float)
    nq = T.shape[0]
    if T.shape != (nq, 4, 4) or nq < 1:
        raise ConfigurationError(f"placements must be (nq, 4, 4) with nq >= 1, got {T.shape}")
    sig = np.asarray(sigma)
    if sig.shape != (nq,) or not np.all((sig == 0) | (sig == 1)):
        raise ConfigurationError(f"sigma must be ({nq},) of 0 (revolute) or 1 (prismatic)")
    rows = np.zeros((nq + 1, ROW))
    for j in range(nq):
        R = T[j, :3, :3]
        if not np.allclose(R @ R.T, np.eye(3), atol=1e-12):
            raise ConfigurationError(f"placement of joint {j} is not a rotation")
        rows[j, SIGMA] = float(sig[j])
        rows[j, R0 : R0 + 9] = R.ravel()
        rows[j, P0 : P0 + 3] = T[j, :3, 3]
    rows[:nq, MASS] = np.asarray(mass, float)
    rows[:nq, FIRST : FIRST + 3] = np.asarray(first_moment, float).reshape(nq, 3)
    rows[:nq, INERTIA : INERTIA + 9] = np.asarray(inertia_origin, float).reshape(nq, 9)
    rows[:nq, ARMATURE] = np.asarray(armature, float)
    rows[:nq, FV] = np.asarray(fv, float)
    rows[:nq, FS] = np.asarray(fs, float)
    Tt = np.asarray(tool_placement, dtype=float)
    rows[nq, TIP : TIP + 3] = Tt[:3, 3]
    rows[nq, GRAVITY : GRAVITY + 3] = np.asarray(gravity, float)
    rows[nq, TOOL_R : TOOL_R + 9] = Tt[:3, :3].ravel()
    rows[nq, BASIS : BASIS + 9] = _instrument_basis(Tt[:3, 3]).ravel()
    if not np.all(np.isfinite(rows)):
        raise ConfigurationError(f"robot {name!r}: packed parameters are not finite")
    return ChainParameters(np.ascontiguousarray(rows), nq, name)


def pack_robot(robot: Robot) -> ChainParameters:
    """Pack a ``trocar.Robot`` for the kernels.

    Reads the description (the same source as the Pinocchio model): one placement per joint
    (``joint.placement``: the DH row with its constant offsets, or a URDF joint reduced onto z),
    the SYMORO inertias, IA, FV, FS, the tool placement and gravity.
    """
    desc = robot.description
    joints = desc.joints
    tool = desc.tool

    def placement(item: DHJoint | UrdfJoint | ToolFrame | TipFrame) -> np.ndarray:
        return np.asarray(item.placement, dtype=float)

    return pack_chain(
        placements=np.array([placement(j) for j in joints]),
        sigma=[1 if j.is_prismatic else 0 for j in joints],
        mass=[j.inertia.M for j in joints],
        first_moment=[j.inertia.first_moment for j in joints],
        inertia_origin=[j.inertia.inertia_origin for j in joints],
        armature=desc.armature,
        fv=desc.fv,
        fs=desc.fs,
        tool_placement=placement(tool),
        gravity=desc.gravity,
        name=desc.name,
    )
