"""What the MJCF and URDF writers share: number text that reads back as the same float, text
safe in an XML comment, and the consistent parameters a model file must be built from.

Both formats describe real rigid bodies: MuJoCo refuses a physically inconsistent body and the
tools that read a URDF assume one. ``consistent_or_repaired`` therefore builds from the repaired
parameters when any link is inconsistent, and says so (a ``RepairedParametersWarning`` and the
``RepairReport``): never silently.
"""

from __future__ import annotations

import warnings
from collections.abc import Iterable

from trocar.robot.description import RobotDescription
from trocar.robot.inertia import RepairReport, check_description, repair_inertias

__all__ = ["comment_text", "consistent_or_repaired", "number_text", "vector_text"]


def number_text(x: float) -> str:
    """Shortest text that reads back as the same float (``"0"`` for zero)."""
    x = float(x)
    return "0" if x == 0.0 else repr(x)


def vector_text(v: Iterable[float]) -> str:
    """Numbers separated by spaces, each as ``number_text``."""
    return " ".join(number_text(x) for x in v)


def comment_text(text: str) -> str:
    """Text safe inside an XML comment (no ``--``)."""
    return str(text).replace("--", "- -")


def consistent_or_repaired(
    description: RobotDescription, epsilon: float, method: str, what: str, why: str
) -> tuple[RobotDescription, RepairReport | None]:
    """``(description, None)`` when every link is consistent, else the repaired description and
    its report, with a ``RepairedParametersWarning`` naming ``what`` is built and ``why``.
    ``epsilon`` [kg·m²] and ``method`` go to ``repair_inertias``; a URDF robot is repaired body by
    body (``repair_urdf_inertias``, its change of A(q) measured)."""
    if all(c.consistent for c in check_description(description)):
        return description, None
    from trocar.robot.robot import RepairedParametersWarning
    from trocar.robot.urdf_robot import UrdfRobotDescription, repair_urdf_inertias

    if isinstance(description, UrdfRobotDescription):  # per-body repair, measured there
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # warned below
            repair = repair_urdf_inertias(description, epsilon=epsilon)
    else:
        repair = repair_inertias(description, epsilon=epsilon, method=method)
    warnings.warn(
        f"{what} of robot {description.name!r} built from REPAIRED inertial parameters "
        f"({repair.description.modifications[-1]}); {why}",
        RepairedParametersWarning,
        stacklevel=3,
    )
    return repair.description, repair
