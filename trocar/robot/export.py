"""``trocar robot export``: write the robot as MJCF (MuJoCo) and/or URDF, saying what was repaired."""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import TYPE_CHECKING

from trocar.robot.description import RobotDescription, load_description

if TYPE_CHECKING:
    from trocar.robot.mjcf import MjcfModel
    from trocar.robot.urdf import UrdfModel


def export_robot(
    name_or_path: str | Path | RobotDescription,
    mjcf: str | Path | None = None,
    urdf: str | Path | None = None,
) -> list[str]:
    """Write the MJCF and/or URDF files; returns the lines to print (files written and, when the
    published parameters were inconsistent, the repair they were built from and its measured
    change of A(q))."""
    from trocar.robot.robot import RepairedParametersWarning

    description = (
        name_or_path
        if isinstance(name_or_path, RobotDescription)
        else load_description(name_or_path)
    )
    lines: list[str] = []
    repair_shown = False
    for kind, target in (("MJCF", mjcf), ("URDF", urdf)):
        if target is None:
            continue
        built: MjcfModel | UrdfModel
        armature: tuple[float, ...] | None = None  # URDF only: it has no rotor inertia
        with warnings.catch_warnings():
            # the repair is reported in the returned lines, not as a bare warning
            warnings.simplefilter("ignore", RepairedParametersWarning)
            if kind == "MJCF":
                from trocar.robot.mjcf import build_mjcf

                built = build_mjcf(description)
            else:
                from trocar.robot.urdf import build_urdf

                built = build_urdf(description)
                armature = built.armature
        Path(target).write_text(built.xml, encoding="utf-8")
        params = "REPAIRED" if built.repair is not None else "published"
        lines.append(f"wrote {kind} {target} ({params} inertial parameters)")
        if armature is not None:
            lines.append(
                "  note: URDF has no rotor inertia; add IA = "
                f"{list(armature)} to the diagonal of A when you load it"
            )
        if built.repair is not None and not repair_shown:
            lines.append(
                "  the published inertial parameters are not physically consistent; the models "
                "are built from this repair:"
            )
            lines += ["  " + line for line in built.repair.summary().splitlines()]
            repair_shown = True
    return lines
