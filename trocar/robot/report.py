"""``trocar robot show``: the robot file as a human reads it, with its physical-consistency report.

Everything printed is computed here from the description: the modified-DH table, SYMORO's
parameters, the provenance notes, the consistency of each link (I_c principal moments, triangle
slack), the repair MuJoCo models are built from with its measured change of A(q), b and g, and
whether the published A(q) is positive definite at sample configurations.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from trocar.robot.description import INERTIA_KEYS, RobotDescription, dh_rows, load_description
from trocar.robot.inertia import (
    check_description,
    mass_matrix_definiteness,
    repair_inertias,
)


def _angle(x: float) -> str:
    """An angle [rad] as a multiple of pi where it is one."""
    for den in (1, 2, 3, 4, 6):
        k = x * den / math.pi
        if abs(k - round(k)) < 1e-12 and round(k) != 0:
            n = round(k)
            num = "pi" if abs(n) == 1 else f"{abs(n)}pi"
            sign = "-" if n < 0 else ""
            return f"{sign}{num}" + (f"/{den}" if den != 1 else "")
    return f"{x:.6g}"


def _table(header: list[str], rows: list[list[str]]) -> list[str]:
    widths = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(header)]
    out = ["  " + "  ".join(h.rjust(w) for h, w in zip(header, widths, strict=True))]
    for r in rows:
        out.append("  " + "  ".join(c.rjust(w) for c, w in zip(r, widths, strict=True)))
    return out


def dh_table_lines(description: RobotDescription) -> list[str]:
    """The modified-DH table with limits (q [m or rad], qd [m/s or rad/s], tau [N or N·m])."""
    joints, t = dh_rows(description)
    rows = []
    for k, j in enumerate(joints, start=1):
        theta = f"q{k}" if not j.is_prismatic else ""
        if j.theta != 0 or not theta:
            theta = (theta + ("+" if j.theta > 0 and theta else "") + _angle(j.theta)) or "0"
        r = f"q{k}" if j.is_prismatic else ""
        if j.r != 0 or not r:
            r = (r + ("+" if j.r > 0 and r else "") + f"{j.r:.6g}") or "0"
        rows.append(
            [
                f"{k} ({j.name})",
                j.type,
                str(j.sigma),
                _angle(j.alpha) if j.alpha else "0",
                f"{j.d:.6g}",
                theta,
                r,
                f"[{j.q_min:.4g}, {j.q_max:.4g}]",
                f"{j.qd_max:.4g}",
                f"{j.tau_max:.4g}",
            ]
        )
    rows.append(
        [
            t.name,
            "fixed",
            "-",
            _angle(t.alpha) if t.alpha else "0",
            f"{t.d:.6g}",
            _angle(t.theta) if t.theta else "0",
            f"{t.r:.6g}",
            "",
            "",
            "",
        ]
    )
    header = ["j", "type", "sigma", "alpha", "d", "theta", "r", "q range", "qd_max", "tau_max"]
    return _table(header, rows)


def parameter_lines(description: RobotDescription) -> list[str]:
    """SYMORO's standard parameters per link (inertia about the frame origin)."""
    rows = [
        [f"{k} ({j.name})"] + [f"{getattr(j.inertia, key):.6g}" for key in INERTIA_KEYS]
        for k, j in enumerate(description.joints, start=1)
    ]
    return _table(["link", *INERTIA_KEYS], rows)


def placement_table_lines(description: RobotDescription) -> list[str]:
    """Joint placements (translation, RPY) and limits, for robots not described by DH rows."""
    import pinocchio as pin

    rows = []
    for k, j in enumerate(description.joints, start=1):
        T = np.asarray(j.placement, dtype=float)
        rpy = pin.rpy.matrixToRpy(T[:3, :3])
        rows.append(
            [
                f"{k} ({j.name})",
                j.type,
                " ".join(f"{v:+.4f}" for v in T[:3, 3]),
                " ".join(f"{v:+.4f}" for v in rpy),
                f"[{j.q_min:.4g}, {j.q_max:.4g}]",
                f"{j.qd_max:.4g}",
                f"{j.tau_max:.4g}",
            ]
        )
    tool = description.tool
    T = np.asarray(getattr(tool, "placement", np.eye(4)), dtype=float)
    rows.append(
        [
            tool.name,
            "fixed",
            " ".join(f"{v:+.4f}" for v in T[:3, 3]),
            " ".join(f"{v:+.4f}" for v in pin.rpy.matrixToRpy(T[:3, :3])),
            "",
            "",
            "",
        ]
    )
    header = ["joint", "type", "xyz [m]", "rpy [rad]", "q range", "qd max", "tau max"]
    return _table(header, rows)


def robot_report(name_or_path: str | Path | RobotDescription, samples: int = 200) -> str:
    """The full text of ``trocar robot show`` (``samples`` configurations measure the repair's
    change of A(q), b and g, and the definiteness of the published A(q))."""
    description = (
        name_or_path
        if isinstance(name_or_path, RobotDescription)
        else load_description(name_or_path)
    )
    out = [f"robot {description.name!r} from {description.source}", ""]
    if all(hasattr(j, "theta") for j in description.joints):
        out.append(
            "Modified DH table (Khalil-Kleinfinger): T = RotX(alpha) TransX(d) RotZ(theta) "
            "TransZ(r); lengths [m], angles [rad]"
        )
        out += dh_table_lines(description)
    else:
        out.append(
            "Joint placements at q = 0 (each joint moves about / along its local z axis): "
            "translation [m] and roll-pitch-yaw [rad] in the previous joint frame"
        )
        out += placement_table_lines(description)
    out.append(f"gravity: {list(description.gravity)} m/s²")
    out += ["", "SYMORO standard parameters, frame j (XX..ZZ about the frame ORIGIN) [SI]:"]
    out += parameter_lines(description)
    notes = list(description.notes)
    for j in description.joints:
        notes += [f"{j.name}: {n}" for n in j.notes]
    notes += [f"{description.tool.name}: {n}" for n in description.tool.notes]
    if notes:
        out += ["", "Provenance notes:"] + [f"  - {n}" for n in notes]
    if description.modifications:
        out += ["", "Modified after loading:"] + [f"  - {m}" for m in description.modifications]

    checks = check_description(description)
    bad = [c for c in checks if not c.consistent]
    out += ["", "Physical consistency (I_c = inertia about the centre of mass):"]
    for c in checks:
        slack = "" if c.triangle_slack < 0 else f"; triangle slack {c.triangle_slack:+.4g} kg·m²"
        out.append("  " + c.describe() + slack)
    if bad:
        out.append(
            f"  => {len(bad)} of {len(checks)} links inconsistent (margin = min(smallest moment, "
            "triangle slack), must be > 0): "
            + ", ".join(f"link {c.link} ({c.name}) by {abs(c.margin):.4g} kg·m²" for c in bad)
        )
    else:
        out.append("  => every link is physically consistent")

    definite = mass_matrix_definiteness(description, samples=samples)
    verdict = (
        "positive definite at every sample"
        if definite.not_positive_definite == 0
        else f"NOT positive definite at {definite.not_positive_definite} samples"
    )
    out += [
        "",
        f"A(q) of the {'published' if not description.modifications else 'given'} parameters "
        f"(rotor inertias included), {samples} configurations within the joint limits: {verdict}; "
        f"smallest eigenvalue {definite.min_eigenvalue:.4g} at q = "
        + "["
        + ", ".join(f"{v:.3f}" for v in definite.q_at_min)
        + "]",
    ]
    if bad:
        out += ["", "Repairs (MuJoCo and URDF models are built from the default one):"]
        for method in ("mass-matrix", "nearest"):
            report = repair_inertias(description, method=method, measure_samples=samples)
            tag = " (default)" if method == "mass-matrix" else ""
            out.append(f"  {method}{tag}:")
            out += ["    " + line for line in report.summary().splitlines()]
    return "\n".join(out)
