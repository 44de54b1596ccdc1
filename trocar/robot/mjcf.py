"""Build an MJCF model (MuJoCo) from a robot description.

One nested body per link, placed by ``joint.placement``: the modified-DH row with its constant
offsets (``trocar.robot.dh.joint_placement``) for a DH robot file, the normalised joint placement
for a URDF robot (``trocar.robot.urdf_robot``: the chain to the instrument, locked links merged,
every joint axis turned onto local z), with a slide (P) or hinge (R) joint about its local z axis:
the MuJoCo generalized coordinates are exactly the robot file's q (q1 in [m], the others in [rad]).
Per joint ``armature = IA``, ``damping = FV``, ``frictionloss = FS``; per body
``<inertial pos=c mass=M fullinertia=I_c>``. Contacts are disabled, gravity is the description's,
joint ranges are recorded but not enforced (``limited="false"``: the simulator detects limit
violations itself), and one motor per joint (gear 1, no control range) makes ``data.ctrl`` the
joint torque [N, N·m].

MuJoCo refuses physically inconsistent bodies, so when any link is inconsistent the model is built
from the repaired parameters (``trocar.robot.inertia.repair_inertias``), the report is in
``MjcfModel.repair`` and a ``RepairedParametersWarning`` is issued: never silently.

MuJoCo's damping is a passive force (``qfrc_passive = −FV q̇``), not part of ``qfrc_bias`` (= b + g);
``frictionloss`` is a dry-friction constraint force (``qfrc_constraint``).
"""

from __future__ import annotations

import math
from typing import NamedTuple
from xml.sax.saxutils import quoteattr

import numpy as np

from trocar.errors import ConfigurationError, InconsistentInertiaError
from trocar.robot.description import RobotDescription
from trocar.robot.inertia import RepairReport, inertia_about_com
from trocar.robot.writer import comment_text, consistent_or_repaired
from trocar.robot.writer import number_text as _f
from trocar.robot.writer import vector_text as _vec
from trocar.validate import number

INTEGRATORS: tuple[str, ...] = ("Euler", "RK4", "implicit", "implicitfast")


class MjcfModel(NamedTuple):
    """An MJCF document and what it was built from."""

    xml: str
    """The MJCF text (load with ``mujoco.MjModel.from_xml_string``)."""
    repair: RepairReport | None
    """The inertia repair the bodies were built from, or None when the published parameters were
    consistent and used as they are."""
    joint_names: tuple[str, ...]
    """MuJoCo joint (and actuator) names, in the order of ``description.joints``."""
    tip_site: str
    """Site at the tool frame (the instrument tip)."""
    origin_site: str = ""
    """Site at the origin of the last joint frame (where the instrument line starts)."""


def _quat(R: np.ndarray) -> np.ndarray:
    """Unit quaternion (w, x, y, z) of a rotation matrix (Shepperd's method)."""
    m = np.asarray(R, dtype=float)
    tr = m[0, 0] + m[1, 1] + m[2, 2]
    if tr > 0:
        s = 2.0 * math.sqrt(tr + 1.0)
        q = [0.25 * s, (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s]
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
        q = [(m[2, 1] - m[1, 2]) / s, 0.25 * s, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s]
    elif m[1, 1] > m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2])
        q = [(m[0, 2] - m[2, 0]) / s, (m[0, 1] + m[1, 0]) / s, 0.25 * s, (m[1, 2] + m[2, 1]) / s]
    else:
        s = 2.0 * math.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1])
        q = [(m[1, 0] - m[0, 1]) / s, (m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, 0.25 * s]
    quat = np.array(q)
    quat /= np.linalg.norm(quat)
    return quat if quat[0] >= 0 else -quat


def _pose(T: np.ndarray) -> str:
    return f'pos="{_vec(T[:3, 3])}" quat="{_vec(_quat(T[:3, :3]))}"'


def build_mjcf(
    description: RobotDescription,
    *,
    timestep: float = 0.0005,
    epsilon: float = 1e-5,
    integrator: str = "RK4",
    repair_method: str = "mass-matrix",
) -> MjcfModel:
    """The MJCF model of ``description`` (see the module docstring).

    ``timestep`` [s] MuJoCo's integration step; ``integrator`` one of ``INTEGRATORS``;
    ``epsilon`` [kg·m²] and ``repair_method`` are passed to ``repair_inertias`` when a link is
    inconsistent (then a ``RepairedParametersWarning`` is issued and ``.repair`` is set).
    """
    timestep = number(timestep, "MJCF timestep [s]", positive=True)
    if integrator not in INTEGRATORS:
        raise ConfigurationError(
            f"MJCF integrator {integrator!r} unknown; choose one of {list(INTEGRATORS)}"
        )
    massless = [j.name for j in description.joints if j.inertia.M <= 0]
    if massless:
        raise InconsistentInertiaError(
            f"{description.source}: link(s) {massless} have zero mass; MuJoCo needs a positive "
            "mass and inertia on every moving body: give them a (small) mass in the robot file"
        )
    why = "MuJoCo refuses inconsistent bodies"
    description, repair = consistent_or_repaired(description, epsilon, repair_method, "MJCF", why)
    lines = _header_lines(description, timestep, integrator) + _body_lines(description)
    lines += ["  </worldbody>", "  <actuator>"]
    for joint in description.joints:
        jn = quoteattr(joint.name)
        lines.append(f'    <motor name={jn} joint={jn} gear="1" ctrllimited="false"/>')
    lines += ["  </actuator>", "</mujoco>", ""]
    joint_names = tuple(j.name for j in description.joints)
    origin_site = f"{description.joints[-1].name}_origin"
    return MjcfModel("\n".join(lines), repair, joint_names, description.tool.name, origin_site)


def _header_lines(description: RobotDescription, timestep: float, integrator: str) -> list[str]:
    """From ``<mujoco>`` to ``<worldbody>``: provenance, compiler, options (gravity, no contact)."""
    lines = [
        f"<mujoco model={quoteattr(description.name)}>",
        "  <!-- generated by trocar.robot.mjcf.build_mjcf from " + comment_text(description.source),
    ]
    for mod in description.modifications:
        lines.append("       modified: " + comment_text(mod))
    lines[-1] += " -->"
    return lines + [
        '  <compiler angle="radian" inertiafromgeom="false" autolimits="false"/>',
        f'  <option timestep="{_f(timestep)}" integrator="{integrator}" '
        f'gravity="{_vec(description.gravity)}">',
        '    <flag contact="disable"/>',
        "  </option>",
        "  <worldbody>",
    ]


def _body_lines(description: RobotDescription) -> list[str]:
    """One nested body per link with its joint and inertial, the tip and origin sites inside the
    last one."""
    lines = []
    indent = "    "
    for joint in description.joints:
        T = joint.placement  # DH row with its offsets, or the URDF joint's normalised placement
        link = joint.inertia
        ic = inertia_about_com(link)
        ic = 0.5 * (ic + ic.T)
        kind = "slide" if joint.is_prismatic else "hinge"
        lines += [
            f"{indent}<body name={quoteattr('link_' + joint.name)} {_pose(T)}>",
            f'{indent}  <joint name={quoteattr(joint.name)} type="{kind}" axis="0 0 1" '
            f'armature="{_f(link.IA)}" damping="{_f(link.FV)}" frictionloss="{_f(link.FS)}" '
            f'range="{_f(joint.q_min)} {_f(joint.q_max)}" limited="false"/>',
            f'{indent}  <inertial pos="{_vec(link.com)}" mass="{_f(link.M)}" '
            f'fullinertia="{_vec([ic[0, 0], ic[1, 1], ic[2, 2], ic[0, 1], ic[0, 2], ic[1, 2]])}"/>',
            f'{indent}  <geom type="sphere" size="0.02" contype="0" conaffinity="0" '
            'rgba="0.6 0.6 0.7 1"/>',
        ]
        indent += "  "
    tool = description.tool
    T_tool = tool.placement
    lines += [
        f'{indent}<site name={quoteattr(tool.name)} {_pose(T_tool)} size="0.005"/>',
        f'{indent}<site name={quoteattr(description.joints[-1].name + "_origin")} pos="0 0 0" '
        'size="0.005"/>',
        f'{indent}<geom type="capsule" fromto="0 0 0 {_vec(T_tool[:3, 3])}" size="0.004" '
        'contype="0" conaffinity="0" rgba="0.8 0.8 0.8 1"/>',
    ]
    for _ in description.joints:
        indent = indent[:-2]
        lines.append(f"{indent}</body>")
    return lines
