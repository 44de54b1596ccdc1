"""A straight surgical instrument mounted on a frame of a URDF robot.

The instrument is the segment that starts at ``offset`` (a point of the mounting frame) and runs
along the unit direction ``axis`` (in the mounting frame) for ``length``: the tip is at
``offset + length · axis``. It is what the trocar geometry of ``trocar.instrument`` calls the
instrument line. ``mass`` optionally adds the instrument shaft to the last link as a uniform thin
rod on that segment (0 by default: the instrument is massless).

All lengths in [m], the mass in [kg]; vectors are in the mounting frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from trocar.errors import ConfigurationError
from trocar.validate import number, string, vector

__all__ = ["Tool"]


def _triple(value: object, what: str) -> tuple[float, float, float]:
    x, y, z = vector(value, f"tool {what}")
    return (float(x), float(y), float(z))


@dataclass(frozen=True)
class Tool:
    """A straight instrument: where it is mounted, which way it points, how long it is.

    ``mount_frame``: name of a frame of the URDF (a link or a joint), e.g. ``"panda_link8"``.
    ``axis``: direction of the instrument in the mounting frame [-]; normalised here (a zero or
    non-finite axis is refused). ``length``: from the base point to the tip [m], > 0.
    ``offset``: the instrument's base point in the mounting frame [m] (default: its origin).
    ``mass``: mass of the instrument shaft [kg] (a uniform thin rod along the segment), >= 0.
    ``name``: name of the tip frame added to the model (default ``"tip"``).
    """

    mount_frame: str
    axis: tuple[float, float, float] = (0.0, 0.0, 1.0)
    length: float = 0.30
    offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    mass: float = 0.0
    name: str = "tip"

    def __post_init__(self) -> None:
        frame_fix = "give the name of a frame of the URDF (a link or a joint)"
        string(self.mount_frame, "tool mount_frame", frame_fix, nonempty=True)
        string(self.name, "tool name", "the name of the tip frame, e.g. 'tip'", nonempty=True)
        axis = np.array(_triple(self.axis, "axis"))
        norm = float(np.linalg.norm(axis))
        if not norm > 1e-9:
            raise ConfigurationError(
                f"tool axis {tuple(self.axis)} has zero length: give the instrument's direction "
                "in the mounting frame, e.g. axis = [0, 0, 1]"
            )
        object.__setattr__(self, "axis", tuple(float(a) for a in axis / norm))
        object.__setattr__(self, "offset", _triple(self.offset, "offset"))
        length = number(
            self.length,
            "tool length",
            "give the instrument's length [m] from its base point to the tip (the instrument has "
            "zero length otherwise)",
            positive=True,
        )
        object.__setattr__(self, "length", length)
        mass = number(self.mass, "tool mass [kg]", "0 for a massless instrument", nonnegative=True)
        object.__setattr__(self, "mass", mass)

    @property
    def tip_in_mount(self) -> np.ndarray:
        """Tip position in the mounting frame [m] (3,)."""
        return np.array(self.offset) + self.length * np.array(self.axis)

    def rod_inertia_in_mount(self) -> tuple[float, np.ndarray, np.ndarray]:
        """(mass [kg], centre of mass in the mounting frame [m], inertia about the centre of mass
        in the mounting frame [kg·m²]) of the shaft as a uniform thin rod: ``m L²/12`` about any
        axis orthogonal to the rod, 0 about the rod."""
        u = np.array(self.axis)
        com = np.array(self.offset) + 0.5 * self.length * u
        inertia = self.mass * self.length**2 / 12.0 * (np.eye(3) - np.outer(u, u))
        return self.mass, com, inertia

    def describe(self) -> dict:
        """JSON-able record of the instrument."""
        return {
            "mount_frame": self.mount_frame,
            "axis": list(self.axis),
            "length_m": self.length,
            "offset_m": list(self.offset),
            "mass_kg": self.mass,
            "name": self.name,
        }
