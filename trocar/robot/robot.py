"""The robot: an immutable description plus its Pinocchio model, with the quantities the control
laws need (tip kinematics, A, b, g, friction, the instrument line).

Units SI: q1 of D2M2 in [m], revolute joints in [rad]; torques in [N] / [N·m]. Every vector is in
the base frame (frame 0) unless its name says otherwise.

The convenience methods share one private ``pin.Data`` and are therefore not thread-safe; a fast
loop or a second thread makes its own with ``robot.new_data()``.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, NamedTuple, overload

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from trocar.errors import ConfigurationError, InconsistentInertiaError
from trocar.robot.description import RobotDescription, load_description
from trocar.robot.inertia import (
    LinkConsistency,
    RepairReport,
    check_description,
    repair_inertias,
)
from trocar.robot.pinocchio_model import build_pinocchio_model

if TYPE_CHECKING:
    from trocar.robot import protocol
    from trocar.robot.mjcf import MjcfModel
    from trocar.robot.tool import Tool

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


class RepairedParametersWarning(UserWarning):
    """A model was built from repaired (not published) inertial parameters."""


class InstrumentLine(NamedTuple):
    """The instrument as a line in the base frame."""

    origin_in_base: np.ndarray
    """Frame-5 (last joint frame) origin, where the instrument line starts [m]."""
    direction_in_base: np.ndarray
    """Unit vector from ``origin_in_base`` towards the tip [-]."""
    tip_in_base: np.ndarray
    """Tip position [m]."""
    length: float
    """Distance origin → tip [m]."""


@dataclass(frozen=True, eq=False)
class Robot:
    """An immutable robot: ``description`` (the validated file) and ``model`` (Pinocchio).

    Build it with ``trocar.load_robot``. ``repair`` is set when the model was built from repaired
    inertial parameters (never silently: a ``RepairedParametersWarning`` is issued and
    ``description.modifications`` says what changed).

    The fields cannot be reassigned (frozen dataclass; ``dataclasses.replace`` or ``scaled`` /
    ``repaired`` make a new robot). ``model`` is a ``pin.Model``, which Pinocchio does not let us
    freeze: treat it as read-only, or the model no longer matches ``description``.

    Scratch space: every convenience method (``tip_position``, ``mass_matrix``, ...) works in ONE
    private ``pin.Data`` shared by all of them. They are therefore not thread-safe, and a result
    never depends on a previous call (each method runs the Pinocchio algorithms it needs itself).
    A loop that wants its own preallocated scratch space, or a second thread, calls the Pinocchio
    algorithms on ``robot.model`` with ``robot.new_data()``.
    """

    description: RobotDescription
    model: pin.Model
    repair: RepairReport | None = None
    _data: pin.Data = field(init=False, repr=False, compare=False)
    _tip_id: int = field(init=False, repr=False, compare=False)
    _last_joint: int = field(init=False, repr=False, compare=False)
    _tip_in_last: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if self.model.nq != self.description.nq or self.model.njoints != self.description.nq + 1:
            raise ConfigurationError(
                f"model has nq={self.model.nq} ({self.model.njoints - 1} joints) but the "
                f"description {self.description.name!r} has {self.description.nq} joints; build "
                "the model with trocar.robot.robot.build_model(description)"
            )
        if not self.model.existFrame(self.description.tool.name):
            raise ConfigurationError(
                f"model has no frame {self.description.tool.name!r} (the tool of the description)"
            )
        object.__setattr__(self, "_data", self.model.createData())
        tip_id = self.model.getFrameId(self.description.tool.name)
        object.__setattr__(self, "_tip_id", tip_id)
        # the joint that carries the instrument: the tip frame's parent (the last joint of a chain)
        object.__setattr__(self, "_last_joint", int(self.model.frames[tip_id].parentJoint))
        tool_T = self.model.frames[self._tip_id].placement
        object.__setattr__(self, "_tip_in_last", np.array(tool_T.translation))

    # -- basic facts -------------------------------------------------------------------------
    @property
    def name(self) -> str:
        return self.description.name

    @property
    def nq(self) -> int:
        return self.model.nq

    @property
    def tip_frame_id(self) -> int:
        """Pinocchio frame id of the instrument tip."""
        return self._tip_id

    @property
    def last_joint_id(self) -> int:
        """Pinocchio joint id of the link that carries the instrument."""
        return self._last_joint

    @property
    def tip_in_last_link(self) -> np.ndarray:
        """Tip position in the last joint frame [m] (the instrument vector, from its origin)."""
        return self._tip_in_last.copy()

    @property
    def instrument_length(self) -> float:
        """Distance from the last joint frame's origin to the tip [m]."""
        return float(np.linalg.norm(self._tip_in_last))

    @property
    def q_min(self) -> np.ndarray:
        return self.description.q_min

    @property
    def q_max(self) -> np.ndarray:
        return self.description.q_max

    @property
    def qd_max(self) -> np.ndarray:
        return self.description.qd_max

    @property
    def tau_max(self) -> np.ndarray:
        return self.description.tau_max

    @property
    def gravity_in_base(self) -> np.ndarray:
        return np.array(self.description.gravity)

    @property
    def is_repaired(self) -> bool:
        return self.repair is not None and self.repair.changed

    def new_data(self) -> pin.Data:
        """A fresh ``pin.Data`` for loops that keep their own scratch space."""
        return self.model.createData()

    # -- kinematics --------------------------------------------------------------------------
    def _vec(self, x: ArrayLike, n: int, name: str) -> np.ndarray:
        """``x`` as a float vector of shape (n,), or a ``ConfigurationError`` naming it."""
        x = np.asarray(x, dtype=float)
        if x.shape != (n,):
            raise ConfigurationError(f"{name} must have shape ({n},), got {x.shape}")
        return x

    def _q(self, q: ArrayLike) -> np.ndarray:
        return self._vec(q, self.nq, "q")

    def _qd(self, qd: ArrayLike) -> np.ndarray:
        return self._vec(qd, self.nq, "qd")

    def tip_pose(self, q: ArrayLike) -> pin.SE3:
        """Pose of the tip frame in the base frame."""
        pin.framesForwardKinematics(self.model, self._data, self._q(q))
        return pin.SE3(self._data.oMf[self._tip_id])

    def tip_position(self, q: ArrayLike) -> np.ndarray:
        """Tip position in the base frame [m]."""
        return self.tip_pose(q).translation.copy()

    def tip_jacobian(self, q: ArrayLike) -> np.ndarray:
        """3×nq linear Jacobian of the tip in the base frame: ``ẋ = J q̇`` [m/s per joint unit]."""
        J = pin.computeFrameJacobian(self.model, self._data, self._q(q), self._tip_id, LWA)
        return J[:3].copy()

    def tip_velocity(self, q: ArrayLike, qd: ArrayLike) -> np.ndarray:
        """Tip linear velocity in the base frame [m/s]."""
        return self.tip_jacobian(q) @ self._qd(qd)

    def tip_bias_acceleration(self, q: ArrayLike, qd: ArrayLike) -> np.ndarray:
        """``J̇ q̇``: the tip's classical linear acceleration at zero joint acceleration [m/s²]."""
        q = self._q(q)
        pin.forwardKinematics(self.model, self._data, q, self._qd(qd), np.zeros(self.nq))
        acc = pin.getFrameClassicalAcceleration(self.model, self._data, self._tip_id, LWA)
        return acc.linear.copy()

    def instrument_line(self, q: ArrayLike) -> InstrumentLine:
        """The instrument: origin of the last joint frame and unit direction towards the tip."""
        pin.framesForwardKinematics(self.model, self._data, self._q(q))
        oMi = self._data.oMi[self._last_joint]
        tip = self._data.oMf[self._tip_id].translation.copy()
        origin = oMi.translation.copy()
        vec = tip - origin
        length = float(np.linalg.norm(vec))
        return InstrumentLine(origin, vec / length, tip, length)

    def point_jacobian(self, q: ArrayLike, point_in_base: ArrayLike) -> np.ndarray:
        """3×nq linear Jacobian, in the base frame, of the point of the last link that coincides
        with ``point_in_base`` [m] at configuration ``q``: ``ṗ = J q̇`` [m/s per joint unit].

        ``J = J_v(o) + ω-part × (p − o)``, with ``o`` the last joint frame's origin.
        """
        q = self._q(q)
        p = self._vec(point_in_base, 3, "point_in_base")
        # computeJointJacobian alone does not update data.oMi: run the forward kinematics first,
        # then read the joint Jacobian with world-aligned axes.
        pin.computeJointJacobians(self.model, self._data, q)
        J6 = pin.getJointJacobian(self.model, self._data, self._last_joint, LWA)
        r = p - self._data.oMi[self._last_joint].translation
        return J6[:3] + np.cross(J6[3:].T, r).T

    # -- dynamics ----------------------------------------------------------------------------
    def mass_matrix(self, q: ArrayLike) -> np.ndarray:
        """Joint-space inertia A(q), rotor inertias IA included [kg, kg·m], symmetric."""
        M = pin.crba(self.model, self._data, self._q(q))
        M = np.triu(M) + np.triu(M, 1).T
        return M

    def coriolis_centrifugal(self, q: ArrayLike, qd: ArrayLike) -> np.ndarray:
        """b(q, q̇): Coriolis and centrifugal joint forces [N, N·m]."""
        q, qd = self._q(q), self._qd(qd)
        tau = pin.rnea(self.model, self._data, q, qd, np.zeros(self.nq)).copy()
        return tau - self.gravity(q)

    def gravity(self, q: ArrayLike) -> np.ndarray:
        """g(q): joint forces that hold the robot against gravity [N, N·m]."""
        return pin.computeGeneralizedGravity(self.model, self._data, self._q(q)).copy()

    def nonlinear_effects(self, q: ArrayLike, qd: ArrayLike) -> np.ndarray:
        """b(q, q̇) + g(q) [N, N·m]."""
        return pin.nonLinearEffects(self.model, self._data, self._q(q), self._qd(qd)).copy()

    def friction(self, qd: ArrayLike) -> np.ndarray:
        """Joint friction force ``FV q̇ + FS sign(q̇)`` [N, N·m]; it opposes motion, so the plant
        applies ``tau − friction(q̇)``. Not part of eq. (1); Pinocchio's algorithms ignore it."""
        qd = self._qd(qd)
        return self.description.fv * qd + self.description.fs * np.sign(qd)

    def inverse_dynamics(
        self, q: ArrayLike, qd: ArrayLike, qdd: ArrayLike, with_friction: bool = False
    ) -> np.ndarray:
        """``A q̈ + b + g`` (+ ``friction(q̇)`` if asked) [N, N·m], by the RNEA.

        The rotor inertias are counted once: Pinocchio's RNEA adds ``armature · q̈`` itself (checked
        at import, ``_RNEA_HAS_ARMATURE``); only an RNEA without it gets ``IA · q̈`` added here.
        """
        q, qd = self._q(q), self._qd(qd)
        qdd = self._vec(qdd, self.nq, "qdd")
        tau = pin.rnea(self.model, self._data, q, qd, qdd).copy()
        if not _RNEA_HAS_ARMATURE:
            tau += self.model.armature * qdd
        if with_friction:
            tau += self.friction(qd)
        return tau

    def forward_dynamics(
        self, q: ArrayLike, qd: ArrayLike, tau: ArrayLike, with_friction: bool = True
    ) -> np.ndarray:
        """``q̈ = A⁻¹ (τ − b − g − friction)`` [m/s², rad/s²] (ABA, armature included).

        ``tau`` [N, N·m]; ``with_friction=False`` leaves out ``friction(q̇)``.
        """
        q, qd = self._q(q), self._qd(qd)
        tau = self._vec(tau, self.nq, "tau")
        if with_friction:
            tau = tau - self.friction(qd)
        return pin.aba(self.model, self._data, q, qd, tau).copy()

    def kinetic_energy(self, q: ArrayLike, qd: ArrayLike) -> float:
        """½ q̇ᵀ A q̇ [J] (rotor inertias included)."""
        qd = self._qd(qd)
        return 0.5 * float(qd @ self.mass_matrix(q) @ qd)

    def potential_energy(self, q: ArrayLike) -> float:
        """Gravitational potential energy [J] (zero at the base origin)."""
        return float(pin.computePotentialEnergy(self.model, self._data, self._q(q)))

    # -- derived models ----------------------------------------------------------------------
    def consistency(self) -> list[LinkConsistency]:
        """Physical consistency of every link (see ``trocar.robot.inertia``)."""
        return check_description(self.description)

    def repaired(self, epsilon: float = 1e-5) -> Robot:
        """A robot built from the repaired inertial parameters (reported; see ``repair``)."""
        return load_robot(self.description, repair=True, epsilon=epsilon)

    def scaled(self, mass_scale: ArrayLike = 1.0, inertia_scale: ArrayLike = 1.0) -> Robot:
        """Model mismatch: a robot whose link masses and inertias are scaled (scalar or per link)."""
        description = self.description.scaled(mass_scale, inertia_scale)
        return Robot(description, build_model(description), self.repair)

    def mjcf(self, **kwargs: Any) -> MjcfModel:
        """The MJCF model of this robot for MuJoCo (``trocar.robot.mjcf.build_mjcf``)."""
        from trocar.robot.mjcf import build_mjcf

        return build_mjcf(self.description, **kwargs)


def build_model(description: RobotDescription) -> pin.Model:
    """The Pinocchio model of a description: its own ``build_model()`` when it has one (URDF
    robots, ``trocar.robot.urdf_robot``), else the modified-DH builder."""
    builder = getattr(description, "build_model", None)
    if builder is not None:
        return builder()
    return build_pinocchio_model(description)


def _rnea_has_armature() -> bool:
    m = pin.Model()
    m.addJoint(0, pin.JointModelRZ(), pin.SE3.Identity(), "j")
    m.appendBodyToJoint(1, pin.Inertia(1.0, np.zeros(3), np.eye(3)), pin.SE3.Identity())
    m.armature = np.array([1.0])
    d = m.createData()
    tau = pin.rnea(m, d, np.zeros(1), np.zeros(1), np.ones(1))
    return abs(tau[0] - 2.0) < 1e-12


_RNEA_HAS_ARMATURE = _rnea_has_armature()


@overload
def consistent_robot(robot: Robot) -> Robot: ...
@overload
def consistent_robot(robot: protocol.Robot) -> protocol.Robot: ...
def consistent_robot(robot: protocol.Robot) -> protocol.Robot:
    """``robot`` if every link is physically consistent, else its nearest consistent repair
    (``Robot.repaired``, without the warning: the callers report it)."""
    if all(c.consistent for c in robot.consistency()):
        return robot
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RepairedParametersWarning)
        return robot.repaired()


def perturbed_description(robot: protocol.Robot, seed: int, **errors: float) -> RobotDescription:
    """``robot``'s description with a random per-link model error
    (``RobotDescription.perturbed(seed, **errors)``), drawn around its nearest consistent repair
    when its own parameters are inconsistent (the published D2M2: a random change of inconsistent
    links can make A(q) indefinite)."""
    return consistent_robot(robot).description.perturbed(seed, **errors)


def load_robot(
    name_or_path: str | Path | RobotDescription,
    *,
    repair: bool = False,
    epsilon: float = 1e-5,
    strict: bool = False,
    tool: Tool | None = None,
) -> Robot:
    """Load a robot: a built-in name (``"d2m2"``, ``"panda"``), a path to a robot file (TOML:
    modified DH, or a ``[urdf]`` table pointing at a URDF), a path to a ``.urdf`` file with its
    instrument ``tool`` (a ``trocar.robot.tool.Tool``), or a description.

    ``tool``: the instrument (mounting frame, axis, length); required for a ``.urdf`` path, and
    replaces the instrument of a URDF-based robot file. DH robots carry their tool in the file.

    ``repair=False`` (default) keeps the published parameters as they are: Pinocchio accepts
    physically inconsistent links as long as A(q) stays positive definite. ``repair=True`` builds
    the model from the nearest consistent parameters and says so (``RepairedParametersWarning``,
    ``robot.repair``). ``strict=True`` refuses inconsistent links instead
    (``InconsistentInertiaError``). A URDF robot with inconsistent inertias is refused unless
    ``repair=True`` (MuJoCo could not simulate it).
    """
    from trocar.robot.urdf_robot import (
        UrdfRobotDescription,
        check_urdf_consistency,
        load_urdf_description,
    )

    description: RobotDescription
    if isinstance(name_or_path, RobotDescription):
        description = name_or_path
    elif str(name_or_path).lower().endswith(".urdf"):
        if tool is None:
            raise ConfigurationError(
                f"{name_or_path}: a URDF has no instrument: give it, e.g. load_robot(path, "
                "tool=Tool(mount_frame='<link>', axis=(0, 0, 1), length=0.30)), or write a robot "
                "file with [urdf] and [tool] tables (docs/urdf_robots.md)"
            )
        description = load_urdf_description(name_or_path, tool)
        tool = None
    else:
        description = load_description(name_or_path)
    if tool is not None:
        if not isinstance(description, UrdfRobotDescription):
            raise ConfigurationError(
                f"robot {description.name!r} is a modified-DH robot: its tool is the [tool] row of "
                "its file; tool= applies to URDF robots"
            )
        description = description.with_tool(tool)
    if isinstance(description, UrdfRobotDescription):
        published = description
        description, report = check_urdf_consistency(description, repair, epsilon)
        if report is None and repair:
            report = RepairReport(published, (), epsilon, method="nearest")
        return Robot(description, build_model(description), report)
    report = None
    if strict or repair:
        bad = [c for c in check_description(description) if not c.consistent]
        if bad and strict and not repair:
            raise InconsistentInertiaError(
                f"{description.source}: inconsistent inertial parameters:\n  "
                + "\n  ".join(c.describe() for c in bad)
                + "\nload with repair=True (or --repair) to use the nearest consistent parameters"
            )
    if repair:
        report = repair_inertias(description, epsilon=epsilon)
        if report.changed:
            warnings.warn(
                f"robot {description.name!r} built from REPAIRED inertial parameters "
                f"({report.description.modifications[-1]})",
                RepairedParametersWarning,
                stacklevel=2,
            )
        description = report.description
    return Robot(description, build_pinocchio_model(description), report)
