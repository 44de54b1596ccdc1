"""A robot as sympy sees it: joint variables, exact geometric constants, named parameters.

Every joint of a trocar robot moves about (R) or along (P) the local z axis of its frame, placed at
a constant transform of the previous frame (the modified-DH row with its offsets, or a URDF
joint's placement). Here that constant transform becomes symbolic:

- a DH row keeps its lengths as named constants (``D3``, ``RL4``: SYMORO's names) and its angles as
  exact cosines and sines where they are multiples of π/2 (0, ±1: the products they would give are
  never written), numbers otherwise;
- a URDF placement keeps its numbers, with the entries within 1e-12 of 0 or ±1 made exact (the
  axis normalisation of the loader leaves such round-off).

Inertial parameters are SYMORO's standard set per link j, as symbols ``XXj XYj XZj YYj YZj ZZj MXj
MYj MZj Mj IAj FVj FSj`` (inertia about the frame origin, first moments, mass, rotor inertia,
viscous and Coulomb friction); ``values`` maps every constant symbol to its number in the file.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import sympy as sp

from trocar.errors import ConfigurationError
from trocar.robot.description import DHJoint, ToolFrame
from trocar.robot.protocol import Robot

__all__ = ["INERTIAL", "STANDARD", "SymbolicChain", "SymbolicJoint", "symbolic_chain"]

INERTIAL: tuple[str, ...] = ("XX", "XY", "XZ", "YY", "YZ", "ZZ", "MX", "MY", "MZ", "M")
"""The ten inertial parameters of a link, in SYMORO's order."""

STANDARD: tuple[str, ...] = INERTIAL + ("IA", "FV", "FS")
"""The standard parameters of a link: inertial, rotor inertia, viscous and Coulomb friction."""

_SNAP = 1e-12


def _exact(x: float) -> sp.Expr:
    """0, ±1 where ``x`` is within 1e-12 of them, else the number."""
    for v in (0, 1, -1):
        if abs(x - v) < _SNAP:
            return sp.Integer(v)
    return sp.Float(x, 17)


def _cos_sin(angle: float) -> tuple[sp.Expr, sp.Expr]:
    k = angle / (math.pi / 2)
    if abs(k - round(k)) < 1e-12:
        c, s = [(1, 0), (0, 1), (-1, 0), (0, -1)][round(k) % 4]
        return sp.Integer(c), sp.Integer(s)
    return _exact(math.cos(angle)), _exact(math.sin(angle))


@dataclass(frozen=True)
class SymbolicJoint:
    """Joint j: ``prismatic`` or revolute, the constant placement ``R0`` (3×3 nested lists of
    expressions) and ``p0`` (3 expressions) of its frame in frame j−1 at q = 0 [m]."""

    index: int
    name: str
    prismatic: bool
    R0: tuple[tuple[sp.Expr, ...], ...]
    p0: tuple[sp.Expr, ...]

    @property
    def sigma(self) -> int:
        return 1 if self.prismatic else 0


@dataclass
class SymbolicChain:
    """The symbolic robot: joints, tool placement, joint variables, parameters and gravity."""

    name: str
    joints: list[SymbolicJoint]
    tool_R: tuple[tuple[sp.Expr, ...], ...]
    tool_p: tuple[sp.Expr, ...]
    gravity: tuple[sp.Expr, ...]
    """Gravity in the base frame [m/s²] (named constants ``GX GY GZ`` where not zero)."""
    values: dict[sp.Symbol, float] = field(default_factory=dict)
    """Number of every constant symbol: geometry, gravity, parameters."""
    geometry: dict[str, float] = field(default_factory=dict)
    """The named geometric constants and gravity components, for the report."""
    dh_rows: list[dict[str, float | str]] = field(default_factory=list)

    @property
    def n(self) -> int:
        return len(self.joints)

    def q(self, j: int) -> sp.Symbol:
        return sp.Symbol(f"q{j}", real=True)

    def qd(self, j: int) -> sp.Symbol:
        return sp.Symbol(f"qd{j}", real=True)

    def qdd(self, j: int) -> sp.Symbol:
        return sp.Symbol(f"qdd{j}", real=True)

    def parameter(self, key: str, j: int) -> sp.Symbol:
        """The symbol of standard parameter ``key`` (``STANDARD``) of link ``j`` (1-based)."""
        return sp.Symbol(f"{key}{j}", real=True)

    def parameter_value(self, key: str, j: int) -> float:
        return self.values[self.parameter(key, j)]

    def nominal(self, key: str, j: int) -> sp.Expr:
        """The parameter as the dynamic models use it: its symbol, or an exact 0 when the robot
        file gives 0 (the customised model does not carry a parameter that is zero)."""
        sym = self.parameter(key, j)
        return sp.Integer(0) if self.values[sym] == 0.0 else sym

    def reserved_names(self) -> set[str]:
        names = {str(s) for s in self.values}
        for j in range(1, self.n + 1):
            names |= {f"q{j}", f"qd{j}", f"qdd{j}"}
        return names


def _dh_placement(
    chain_consts: dict, geometry: dict, j: int, alpha: float, d: float, theta: float, r: float
) -> tuple[tuple[tuple[sp.Expr, ...], ...], tuple[sp.Expr, ...]]:
    """RotX(alpha)·TransX(d)·RotZ(theta)·TransZ(r) with named lengths and exact angles."""
    ca, sa = _cos_sin(alpha)
    ct, st = _cos_sin(theta)
    d_s = _length(chain_consts, geometry, f"D{j}", d)
    r_s = _length(chain_consts, geometry, f"RL{j}", r)
    R = ((ct, -st, sp.Integer(0)), (ca * st, ca * ct, -sa), (sa * st, sa * ct, ca))
    p = (d_s, -r_s * sa, r_s * ca)
    return R, p


def _length(consts: dict, geometry: dict, name: str, value: float) -> sp.Expr:
    if value == 0.0:
        return sp.Integer(0)
    sym = sp.Symbol(name, real=True)
    consts[sym] = float(value)
    geometry[name] = float(value)
    return sym


def _matrix_placement(T: np.ndarray):
    R = tuple(tuple(_exact(float(T[i, k])) for k in range(3)) for i in range(3))
    p = tuple(_exact(float(T[i, 3])) for i in range(3))
    return R, p


def symbolic_chain(robot: Robot) -> SymbolicChain:
    """The ``SymbolicChain`` of a ``trocar.Robot`` (DH or URDF robot file)."""
    description = robot.description
    consts: dict[sp.Symbol, float] = {}
    geometry: dict[str, float] = {}
    joints: list[SymbolicJoint] = []
    dh_rows: list[dict[str, float | str]] = []
    for j, joint in enumerate(description.joints, start=1):
        if joint.type not in ("R", "P"):
            raise ConfigurationError(
                f"{description.source}: joint {joint.name!r} has type {joint.type!r}; the symbolic "
                "models know revolute (R) and prismatic (P) joints"
            )
        if isinstance(joint, DHJoint):
            R, p = _dh_placement(consts, geometry, j, joint.alpha, joint.d, joint.theta, joint.r)
            dh_rows.append(
                {
                    "j": j,
                    "sigma": joint.sigma,
                    "alpha": joint.alpha,
                    "d": joint.d,
                    "theta": joint.theta,
                    "r": joint.r,
                }
            )
        else:
            R, p = _matrix_placement(joint.placement)
        joints.append(SymbolicJoint(j, joint.name, joint.is_prismatic, R, p))
        link = joint.inertia
        for key in STANDARD:
            consts[sp.Symbol(f"{key}{j}", real=True)] = float(getattr(link, key))
    tool = description.tool
    if isinstance(tool, ToolFrame):
        tool_R, tool_p = _dh_placement(
            consts, geometry, len(joints) + 1, tool.alpha, tool.d, tool.theta, tool.r
        )
    else:
        tool_R, tool_p = _matrix_placement(tool.placement)
    gravity = []
    for axis, value in zip("XYZ", description.gravity, strict=True):
        if value == 0.0:
            gravity.append(sp.Integer(0))
        else:
            sym = sp.Symbol(f"G{axis}", real=True)
            consts[sym] = float(value)
            geometry[f"G{axis}"] = float(value)
            gravity.append(sym)
    return SymbolicChain(
        name=description.name,
        joints=joints,
        tool_R=tool_R,
        tool_p=tool_p,
        gravity=tuple(gravity),
        values=consts,
        geometry=geometry,
        dh_rows=dh_rows,
    )
