"""The robot file (TOML): a modified-DH table, SYMORO inertial parameters, limits, provenance.

A robot file describes a serial chain in the modified Denavit–Hartenberg convention of
Khalil–Kleinfinger (SYMORO): ``T(j-1 -> j) = RotX(alpha) TransX(d) RotZ(theta) TransZ(r)``, the joint
variable added to ``theta`` (revolute, ``type = "R"``, sigma 0) or to ``r`` (prismatic, ``type =
"P"``, sigma 1). Each link carries SYMORO's standard inertial parameters, all in its own frame:
``XX XY XZ YY YZ ZZ`` (inertia about the frame ORIGIN) [kg·m²], ``MX MY MZ`` (first moments) [kg·m],
``M`` [kg], ``IA`` rotor inertia [kg·m² or kg], ``FV`` viscous [N·m·s/rad or N·s/m] and ``FS``
Coulomb [N·m or N] friction. See ``docs/robot_file.md`` for the format, and
``trocar/robot/data/d2m2.toml`` for a complete example.

Every validation error names the file, the table (``joints[2]`` / link name) and the field.
"""

from __future__ import annotations

import functools
import math
import tomllib
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from trocar import validate
from trocar.errors import ConfigurationError, RobotFileError
from trocar.robot.dh import joint_placement

if TYPE_CHECKING:
    from trocar.robot.urdf_robot import TipFrame, UrdfJoint

INERTIA_KEYS: tuple[str, ...] = (
    "XX", "XY", "XZ", "YY", "YZ", "ZZ", "MX", "MY", "MZ", "M", "IA", "FV", "FS",
)  # fmt: skip

# The validators of trocar.validate, raising RobotFileError (every message names the file).
_number = functools.partial(validate.number, error=RobotFileError)
_angle = functools.partial(validate.angle, error=RobotFileError)
_string = functools.partial(validate.string, error=RobotFileError)
_notes = functools.partial(validate.notes, error=RobotFileError)
_table = functools.partial(validate.table, error=RobotFileError)
_number_list = functools.partial(validate.number_list, error=RobotFileError)


@dataclass(frozen=True)
class LinkInertia:
    """SYMORO standard inertial parameters of one link, in its own DH frame (SI units).

    ``XX..ZZ`` inertia about the frame origin [kg·m²]; ``MX MY MZ`` first moments = M·(centre of
    mass in the link frame) [kg·m]; ``M`` mass [kg]; ``IA`` rotor inertia [kg·m²] (or [kg] on a
    prismatic joint); ``FV`` viscous friction [N·m·s/rad] (or [N·s/m]); ``FS`` Coulomb friction
    [N·m] (or [N]).
    """

    XX: float = 0.0
    XY: float = 0.0
    XZ: float = 0.0
    YY: float = 0.0
    YZ: float = 0.0
    ZZ: float = 0.0
    MX: float = 0.0
    MY: float = 0.0
    MZ: float = 0.0
    M: float = 0.0
    IA: float = 0.0
    FV: float = 0.0
    FS: float = 0.0

    @property
    def inertia_origin(self) -> np.ndarray:
        """3×3 inertia tensor about the frame origin [kg·m²]."""
        return np.array(
            [[self.XX, self.XY, self.XZ], [self.XY, self.YY, self.YZ], [self.XZ, self.YZ, self.ZZ]]
        )

    @property
    def first_moment(self) -> np.ndarray:
        """(MX, MY, MZ) [kg·m]."""
        return np.array([self.MX, self.MY, self.MZ])

    @property
    def com(self) -> np.ndarray:
        """Centre of mass in the link frame [m] (zero for a massless link)."""
        if self.M <= 0.0:
            return np.zeros(3)
        return self.first_moment / self.M

    def with_inertia_origin(self, inertia: np.ndarray) -> LinkInertia:
        """A copy with the inertia about the origin replaced (3×3 [kg·m²])."""
        i = np.asarray(inertia, dtype=float)
        return replace(self, XX=i[0, 0], XY=i[0, 1], XZ=i[0, 2], YY=i[1, 1], YZ=i[1, 2], ZZ=i[2, 2])

    def scaled(self, mass_scale: float = 1.0, inertia_scale: float = 1.0) -> LinkInertia:
        """Mass and first moments times ``mass_scale`` (centre of mass kept), inertia about the
        origin times ``inertia_scale``; rotor inertia and friction unchanged."""
        return replace(
            self,
            M=self.M * mass_scale,
            MX=self.MX * mass_scale,
            MY=self.MY * mass_scale,
            MZ=self.MZ * mass_scale,
            XX=self.XX * inertia_scale,
            XY=self.XY * inertia_scale,
            XZ=self.XZ * inertia_scale,
            YY=self.YY * inertia_scale,
            YZ=self.YZ * inertia_scale,
            ZZ=self.ZZ * inertia_scale,
        )


def inertia_about_com(link: LinkInertia) -> np.ndarray:
    """``I_c = I_O − M (|c|² 1 − c cᵀ)`` [kg·m²]: the inertia about the centre of mass, in the
    link frame's axes."""
    c = link.com
    return link.inertia_origin - link.M * (float(c @ c) * np.eye(3) - np.outer(c, c))


def inertia_about_origin(mass: float, com: np.ndarray, inertia_com: np.ndarray) -> np.ndarray:
    """Parallel-axis theorem: ``I_O = I_c + M (|c|² 1 − c cᵀ)`` [kg·m²]."""
    c = np.asarray(com, dtype=float)
    return inertia_com + mass * (float(c @ c) * np.eye(3) - np.outer(c, c))


class JointKind:
    """``sigma`` and ``is_prismatic`` of a joint from its ``type`` (``"R"`` or ``"P"``): shared by
    the modified-DH joints and the URDF joints."""

    type: str

    @property
    def sigma(self) -> int:
        """SYMORO's sigma: 0 revolute, 1 prismatic."""
        return 1 if self.type == "P" else 0

    @property
    def is_prismatic(self) -> bool:
        return self.type == "P"


@dataclass(frozen=True)
class DHJoint(JointKind):
    """One row of the modified-DH table plus the joint's limits and its link's inertia.

    ``alpha`` [rad], ``d`` [m], ``theta`` offset [rad], ``r`` offset [m]; the joint variable q adds
    to ``theta`` (type "R") or to ``r`` (type "P"). Limits: ``q_min``/``q_max`` [m or rad],
    ``qd_max`` [m/s or rad/s], ``tau_max`` [N or N·m].
    """

    name: str
    type: str
    alpha: float
    d: float
    theta: float
    r: float
    q_min: float
    q_max: float
    qd_max: float
    tau_max: float
    inertia: LinkInertia
    notes: tuple[str, ...] = ()

    @property
    def placement(self) -> np.ndarray:
        """4×4 placement of joint frame j in frame j-1 at q = 0 (the DH row with its constant
        offsets); the joint moves about (R) or along (P) the local z axis. The same accessor as
        ``trocar.robot.urdf_robot.UrdfJoint.placement``, so that model builders need not know
        which convention described the chain."""
        return joint_placement(self.alpha, self.d, self.theta, self.r)


@dataclass(frozen=True)
class ToolFrame:
    """The fixed frame of the instrument tip on the last link, as a modified-DH row."""

    name: str
    alpha: float
    d: float
    theta: float
    r: float
    notes: tuple[str, ...] = ()

    @property
    def placement(self) -> np.ndarray:
        """4×4 placement of the tip frame in the last joint frame (the DH row) [m]."""
        return joint_placement(self.alpha, self.d, self.theta, self.r)


@dataclass(frozen=True)
class RobotDescription:
    """A validated robot file: a serial chain of ``DHJoint`` and a ``ToolFrame``. Immutable.

    (Its subclass ``trocar.robot.urdf_robot.UrdfRobotDescription`` holds ``UrdfJoint`` and a
    ``TipFrame`` instead: code that reads the DH rows checks which it has.)"""

    name: str
    joints: tuple[DHJoint | UrdfJoint, ...]
    tool: ToolFrame | TipFrame
    gravity: tuple[float, float, float] = (0.0, 0.0, -9.81)
    notes: tuple[str, ...] = ()
    source: str = "<memory>"
    modifications: tuple[str, ...] = field(default=())
    """What was changed from the file after loading (repair, scaling): never empty when changed."""

    @property
    def nq(self) -> int:
        return len(self.joints)

    @property
    def q_min(self) -> np.ndarray:
        return np.array([j.q_min for j in self.joints])

    @property
    def q_max(self) -> np.ndarray:
        return np.array([j.q_max for j in self.joints])

    @property
    def qd_max(self) -> np.ndarray:
        return np.array([j.qd_max for j in self.joints])

    @property
    def tau_max(self) -> np.ndarray:
        return np.array([j.tau_max for j in self.joints])

    @property
    def fv(self) -> np.ndarray:
        """Viscous friction per joint [N·s/m or N·m·s/rad]."""
        return np.array([j.inertia.FV for j in self.joints])

    @property
    def fs(self) -> np.ndarray:
        """Coulomb friction per joint [N or N·m]."""
        return np.array([j.inertia.FS for j in self.joints])

    @property
    def armature(self) -> np.ndarray:
        """Rotor inertia IA per joint [kg·m² or kg]."""
        return np.array([j.inertia.IA for j in self.joints])

    def with_inertias(self, inertias: list[LinkInertia], modification: str) -> RobotDescription:
        """A copy with new link inertias and ``modification`` appended to ``modifications``."""
        if len(inertias) != self.nq:
            raise ConfigurationError(f"expected {self.nq} link inertias, got {len(inertias)}")
        joints = tuple(replace(j, inertia=i) for j, i in zip(self.joints, inertias, strict=True))
        return replace(self, joints=joints, modifications=self.modifications + (modification,))

    def scaled(
        self, mass_scale: ArrayLike = 1.0, inertia_scale: ArrayLike = 1.0
    ) -> RobotDescription:
        """Model mismatch: per link (a scalar for all, or one factor per link [-]), mass and first
        moments times ``mass_scale`` (centre of mass kept) and inertia about the origin times
        ``inertia_scale``; rotor inertia and friction unchanged. The change is recorded in
        ``modifications``. Factors must be finite and > 0 (``ConfigurationError``)."""
        factors = []
        for label, value in (("mass_scale", mass_scale), ("inertia_scale", inertia_scale)):
            arr = np.asarray(value, dtype=float)
            if arr.ndim > 1 or (arr.ndim == 1 and arr.shape != (self.nq,)):
                raise ConfigurationError(
                    f"{label}: expected a scalar or {self.nq} factors (one per link), got shape "
                    f"{arr.shape}"
                )
            arr = np.broadcast_to(arr, (self.nq,))
            if not np.all(np.isfinite(arr)) or np.any(arr <= 0):
                raise ConfigurationError(f"{label}: factors must be finite and > 0, got {arr}")
            factors.append(arr)
        ms, is_ = factors
        new = [
            j.inertia.scaled(float(m), float(i))
            for j, m, i in zip(self.joints, ms, is_, strict=True)
        ]
        return self.with_inertias(
            new, f"scaled: mass x {ms.round(4).tolist()}, inertia x {is_.round(4).tolist()}"
        )

    def perturbed(
        self,
        seed: int,
        *,
        mass: float = 0.2,
        first_moment: float = 0.2,
        inertia: float = 0.2,
        friction: float = 0.5,
    ) -> RobotDescription:
        """A random per-link model error, drawn from ``seed``: each link's mass, its first moments
        (mass × centre of mass) and its rotational inertia about the centre of mass multiplied by
        three independent factors drawn uniformly in 1 ± ``mass`` / ``first_moment`` /
        ``inertia`` (so the centre of mass moves too), then written about the frame origin again;
        viscous and Coulomb friction by two more factors in 1 ± ``friction``; rotor inertias
        unchanged. A physically consistent link stays consistent (its inertia about the centre of
        mass stays positive definite). The draw is recorded in ``modifications``."""
        for label, value in (
            ("mass", mass), ("first_moment", first_moment), ("inertia", inertia),
            ("friction", friction),
        ):  # fmt: skip
            if validate.number(value, label, "a relative error in [0, 1)", nonnegative=True) >= 1:
                raise ConfigurationError(f"{label}: a relative error in [0, 1), got {value!r}")
        if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
            raise ConfigurationError(f"model-error seed: an integer >= 0, got {seed!r}")
        rng = np.random.default_rng(seed)
        links = []
        for joint in self.joints:
            f_m, f_ms, f_i = 1 + rng.uniform(-1, 1, 3) * (mass, first_moment, inertia)
            f_fv, f_fs = 1 + rng.uniform(-1, 1, 2) * friction
            link = joint.inertia
            if link.M <= 0:
                links.append(replace(link, FV=link.FV * f_fv, FS=link.FS * f_fs))
                continue
            m_new = link.M * f_m
            ms_new = link.first_moment * f_ms
            i_origin = inertia_about_origin(m_new, ms_new / m_new, inertia_about_com(link) * f_i)
            new = link.with_inertia_origin(i_origin)
            links.append(
                replace(
                    new,
                    M=m_new,
                    MX=ms_new[0],
                    MY=ms_new[1],
                    MZ=ms_new[2],
                    FV=link.FV * f_fv,
                    FS=link.FS * f_fs,
                )  # fmt: skip
            )
        return self.with_inertias(
            links,
            f"perturbed: seed {seed}, mass ±{mass:g}, first moments ±{first_moment:g}, inertia "
            f"about the centre of mass ±{inertia:g}, friction ±{friction:g} per link",
        )


def dh_rows(description: RobotDescription) -> tuple[tuple[DHJoint, ...], ToolFrame]:
    """The modified-DH joints and tool row of ``description``, or a ``ConfigurationError`` for a
    robot described otherwise (a URDF robot: its joints and tool have a ``placement``)."""
    joints = tuple(j for j in description.joints if isinstance(j, DHJoint))
    tool = description.tool
    if len(joints) != description.nq or not isinstance(tool, ToolFrame):
        raise ConfigurationError(
            f"robot {description.name!r} ({description.source}) is not described by modified-DH "
            "rows; read its joints' and tool's placement instead"
        )
    return joints, tool


_ROBOT_KEYS = {"name"}, {"gravity", "notes", "description"}
_JOINT_KEYS = (
    {"name", "type", "alpha", "d", "theta", "r", "limits", "inertia"},
    {"sigma", "notes"},
)
_LIMIT_KEYS = {"q_min", "q_max", "qd_max", "tau_max"}, {"notes"}
_TOOL_KEYS = {"alpha", "d", "theta", "r"}, {"name", "notes"}


def parse_robot_dict(data: dict[str, Any], source: str = "<memory>") -> RobotDescription:
    """Validate a parsed robot file; every error names ``source``, the link and the field."""
    _table(data, source, {"robot", "joints", "tool"})
    name, gravity, notes = parse_robot_table(data["robot"], f"{source}: [robot]")
    rows = data["joints"]
    if not isinstance(rows, list) or not rows:
        raise RobotFileError(f"{source}: [[joints]]: expected at least one [[joints]] table")
    joints: list[DHJoint] = []
    for k, row in enumerate(rows):
        label = row.get("name", "?") if isinstance(row, dict) else "?"
        joint = _parse_joint(row, f"{source}: joints[{k}] ({label})")
        if any(j.name == joint.name for j in joints):
            raise RobotFileError(
                f"{source}: joints[{k}] ({label}).name: duplicate joint name {joint.name!r}"
            )
        joints.append(joint)
    return RobotDescription(
        name=name,
        joints=tuple(joints),
        tool=_parse_tool(data["tool"], f"{source}: [tool]"),
        gravity=gravity,
        notes=notes,
        source=source,
    )


def parse_robot_table(
    rob: Any, where: str
) -> tuple[str, tuple[float, float, float], tuple[str, ...]]:
    """``[robot]`` (of a DH or a URDF robot file): its name, gravity [m/s²] (base frame) and
    notes (the description first)."""
    _table(rob, where, *_ROBOT_KEYS)
    name = _string(rob["name"], f"{where}.name", nonempty=True)
    gx, gy, gz = _number_list(
        rob.get("gravity", [0.0, 0.0, -9.81]), f"{where}.gravity", "give 3 numbers [m/s²]", size=3
    )
    gravity = (gx, gy, gz)
    notes = _notes(rob.get("notes", []), f"{where}.notes")
    if "description" in rob:
        notes = (_string(rob["description"], f"{where}.description"),) + notes
    return name, gravity, notes


def _parse_joint(row: Any, where: str) -> DHJoint:
    """One ``[[joints]]`` table: the DH row, its type, limits and the link's inertia."""
    _table(row, where, *_JOINT_KEYS)
    jtype = row["type"]
    if jtype not in ("P", "R"):
        raise RobotFileError(
            f"{where}.type: must be 'P' (prismatic) or 'R' (revolute), got {jtype!r}"
        )
    if "sigma" in row:
        sigma = row["sigma"]
        if sigma not in (0, 1) or isinstance(sigma, bool):
            raise RobotFileError(f"{where}.sigma: must be 0 (revolute) or 1 (prismatic)")
        if sigma != (1 if jtype == "P" else 0):
            raise RobotFileError(
                f"{where}.sigma: sigma={sigma} contradicts type={jtype!r} "
                "(sigma 1 is prismatic 'P', 0 revolute 'R')"
            )
    limits = _table(row["limits"], f"{where}.limits", *_LIMIT_KEYS)
    inertia = _table(row["inertia"], f"{where}.inertia", set(INERTIA_KEYS), {"notes"})
    notes = _notes(row.get("notes", []), f"{where}.notes")
    notes += _notes(inertia.get("notes", []), f"{where}.inertia.notes")
    notes += _notes(limits.get("notes", []), f"{where}.limits.notes")
    return DHJoint(
        name=_string(row["name"], f"{where}.name"),
        type=jtype,
        alpha=_angle(row["alpha"], f"{where}.alpha"),
        d=_number(row["d"], f"{where}.d"),
        theta=_angle(row["theta"], f"{where}.theta"),
        r=_number(row["r"], f"{where}.r"),
        **_parse_limits(limits, f"{where}.limits"),
        inertia=_parse_inertia(inertia, f"{where}.inertia"),
        notes=notes,
    )


def _parse_limits(lim: dict[str, Any], where: str) -> dict[str, float]:
    """``q_min < q_max`` [m, rad], ``qd_max > 0`` [m/s, rad/s], ``tau_max > 0`` [N, N·m]."""
    q_min = _number(lim["q_min"], f"{where}.q_min")
    q_max = _number(lim["q_max"], f"{where}.q_max")
    if not q_min < q_max:
        raise RobotFileError(f"{where}: q_min ({q_min}) must be < q_max ({q_max})")
    return {
        "q_min": q_min,
        "q_max": q_max,
        "qd_max": _number(lim["qd_max"], f"{where}.qd_max", positive=True),
        "tau_max": _number(lim["tau_max"], f"{where}.tau_max", positive=True),
    }


_PHYSICAL = {
    "M": "M is the link's mass [kg]",
    "IA": "IA is the rotor inertia [kg·m², kg on a prismatic joint]",
    "FV": "FV is the viscous friction [N·m·s/rad, N·s/m]",
    "FS": "FS is the Coulomb friction [N·m, N]",
}
"""The parameters that cannot be negative, and what they are."""


def _parse_inertia(inert: dict[str, Any], where: str) -> LinkInertia:
    """The 13 SYMORO parameters; mass, rotor inertia and friction >= 0."""
    values = {
        key: _number(
            inert[key], f"{where}.{key}", _PHYSICAL.get(key, ""), nonnegative=key in _PHYSICAL
        )
        for key in INERTIA_KEYS
    }
    return LinkInertia(**values)


def _parse_tool(tool: Any, where: str) -> ToolFrame:
    """``[tool]``: the tip frame as a DH row on the last link; the instrument has a length."""
    _table(tool, where, *_TOOL_KEYS)
    frame = ToolFrame(
        name=_string(tool.get("name", "tip"), f"{where}.name"),
        alpha=_angle(tool["alpha"], f"{where}.alpha"),
        d=_number(tool["d"], f"{where}.d"),
        theta=_angle(tool["theta"], f"{where}.theta"),
        r=_number(tool["r"], f"{where}.r"),
        notes=_notes(tool.get("notes", []), f"{where}.notes"),
    )
    if math.hypot(frame.d, frame.r) < 1e-9:
        raise RobotFileError(
            f"{where}: the instrument has zero length (d and r both 0); the instrument "
            "line runs from the last joint frame's origin to the tip"
        )
    return frame


BUILTIN_DIR = Path(__file__).parent / "data"


def builtin_robots() -> list[str]:
    """Names of the robot files shipped with trocar."""
    return sorted(p.stem for p in BUILTIN_DIR.glob("*.toml"))


def resolve_robot_path(name_or_path: str | Path) -> Path:
    """A built-in name (``"d2m2"``) or a path to a ``.toml`` robot file."""
    p = Path(name_or_path)
    if p.suffix == "" and (BUILTIN_DIR / f"{p.name}.toml").exists() and not p.exists():
        return BUILTIN_DIR / f"{p.name}.toml"
    if not p.exists():
        raise RobotFileError(
            f"{name_or_path}: no such robot file and not a built-in robot; "
            f"built-in robots: {builtin_robots()}"
        )
    return p


def load_description(name_or_path: str | Path) -> RobotDescription:
    """Read and validate a robot file (TOML) or a built-in robot by name."""
    path = resolve_robot_path(name_or_path)
    if path.suffix.lower() == ".urdf":
        raise RobotFileError(
            f"{path}: a URDF has no instrument: load it with trocar.load_robot(path, tool=Tool(...)) "
            "or write a robot file with [urdf] and [tool] tables (docs/urdf_robots.md)"
        )
    try:
        with open(path, "rb") as f:
            data = tomllib.load(f)
    except tomllib.TOMLDecodeError as exc:
        raise RobotFileError(f"{path}: not valid TOML: {exc}") from exc
    except UnicodeDecodeError as exc:
        raise RobotFileError(f"{path}: not valid TOML (a TOML file is UTF-8 text): {exc}") from exc
    except OSError as exc:
        raise RobotFileError(f"{path}: cannot read the robot file: {exc}") from exc
    if "urdf" in data:  # a robot file that points at a URDF
        from trocar.robot.urdf_robot import parse_urdf_robot_dict

        return parse_urdf_robot_dict(data, source=str(path))
    return parse_robot_dict(data, source=str(path))
