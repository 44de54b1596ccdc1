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
from typing import NamedTuple

import numpy as np
import pinocchio as pin

from trocar.errors import InconsistentInertiaError
from trocar.robot.description import RobotDescription, load_description
from trocar.robot.inertia import (
    LinkConsistency,
    RepairReport,
    check_description,
    repair_inertias,
)
from trocar.robot.pinocchio_model import build_pinocchio_model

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
    """

    description: RobotDescription
    model: pin.Model
    repair: RepairReport | None = None
    _data: pin.Data = field(repr=False, default=None)

    def __post_init__(self) -> None:
        if self._data is None:
            object.__setattr__(self, "_data", self.model.createData())
        object.__setattr__(self, "_tip_id", self.model.getFrameId(self.description.tool.name))
        object.__setattr__(self, "_last_joint", self.model.njoints - 1)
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
    def _q(self, q) -> np.ndarray:
        q = np.asarray(q, dtype=float)
        if q.shape != (self.nq,):
            raise ValueError(f"q must have shape ({self.nq},), got {q.shape}")
        return q

    def tip_pose(self, q) -> pin.SE3:
        """Pose of the tip frame in the base frame."""
        pin.framesForwardKinematics(self.model, self._data, self._q(q))
        return pin.SE3(self._data.oMf[self._tip_id])

    def tip_position(self, q) -> np.ndarray:
        """Tip position in the base frame [m]."""
        return self.tip_pose(q).translation.copy()

    def tip_jacobian(self, q) -> np.ndarray:
        """3×nq linear Jacobian of the tip in the base frame: ``ẋ = J q̇`` [m/s per joint unit]."""
        J = pin.computeFrameJacobian(self.model, self._data, self._q(q), self._tip_id, LWA)
        return J[:3].copy()

    def tip_velocity(self, q, qd) -> np.ndarray:
        """Tip linear velocity in the base frame [m/s]."""
        return self.tip_jacobian(q) @ np.asarray(qd, dtype=float)

    def tip_bias_acceleration(self, q, qd) -> np.ndarray:
        """``J̇ q̇``: the tip's classical linear acceleration at zero joint acceleration [m/s²]."""
        q = self._q(q)
        pin.forwardKinematics(self.model, self._data, q, np.asarray(qd, float), np.zeros(self.nq))
        acc = pin.getFrameClassicalAcceleration(self.model, self._data, self._tip_id, LWA)
        return acc.linear.copy()

    def instrument_line(self, q) -> InstrumentLine:
        """The instrument: origin of the last joint frame and unit direction towards the tip."""
        pin.framesForwardKinematics(self.model, self._data, self._q(q))
        oMi = self._data.oMi[self._last_joint]
        tip = self._data.oMf[self._tip_id].translation.copy()
        origin = oMi.translation.copy()
        vec = tip - origin
        length = float(np.linalg.norm(vec))
        return InstrumentLine(origin, vec / length, tip, length)

    def point_jacobian(self, q, point_in_base) -> np.ndarray:
        """3×nq Jacobian of the point of the last link that coincides with ``point_in_base`` [m]."""
        q = self._q(q)
        J6 = pin.computeJointJacobian(self.model, self._data, q, self._last_joint)  # LOCAL
        oMi = self._data.oMi[self._last_joint]
        R = oMi.rotation
        Jv = R @ J6[:3]
        Jw = R @ J6[3:]
        r = np.asarray(point_in_base, dtype=float) - oMi.translation
        return Jv + np.cross(Jw.T, r).T

    # -- dynamics ----------------------------------------------------------------------------
    def mass_matrix(self, q) -> np.ndarray:
        """Joint-space inertia A(q), rotor inertias IA included [kg, kg·m], symmetric."""
        M = pin.crba(self.model, self._data, self._q(q))
        M = np.triu(M) + np.triu(M, 1).T
        return M

    def coriolis_centrifugal(self, q, qd) -> np.ndarray:
        """b(q, q̇): Coriolis and centrifugal joint forces [N, N·m]."""
        q = self._q(q)
        qd = np.asarray(qd, dtype=float)
        return pin.rnea(self.model, self._data, q, qd, np.zeros(self.nq)) - self.gravity(q)

    def gravity(self, q) -> np.ndarray:
        """g(q): joint forces that hold the robot against gravity [N, N·m]."""
        return pin.computeGeneralizedGravity(self.model, self._data, self._q(q)).copy()

    def nonlinear_effects(self, q, qd) -> np.ndarray:
        """b(q, q̇) + g(q) [N, N·m]."""
        return pin.nonLinearEffects(self.model, self._data, self._q(q), np.asarray(qd, float)).copy()

    def friction(self, qd) -> np.ndarray:
        """Joint friction force ``FV q̇ + FS sign(q̇)`` [N, N·m]; it opposes motion, so the plant
        applies ``tau − friction(q̇)``. Not part of eq. (1); Pinocchio's algorithms ignore it."""
        qd = np.asarray(qd, dtype=float)
        return self.description.fv * qd + self.description.fs * np.sign(qd)

    def inverse_dynamics(self, q, qd, qdd, with_friction: bool = False) -> np.ndarray:
        """``A q̈ + b + g`` (+ friction) [N, N·m] (RNEA, armature included)."""
        q = self._q(q)
        tau = pin.rnea(self.model, self._data, q, np.asarray(qd, float), np.asarray(qdd, float))
        tau = tau + self.model.armature * np.asarray(qdd, float) if not _RNEA_HAS_ARMATURE else tau
        return tau + self.friction(qd) if with_friction else tau.copy()

    def forward_dynamics(self, q, qd, tau, with_friction: bool = True) -> np.ndarray:
        """``q̈ = A⁻¹ (τ − b − g − friction)`` [m/s², rad/s²] (ABA, armature included)."""
        tau = np.asarray(tau, dtype=float)
        if with_friction:
            tau = tau - self.friction(qd)
        return pin.aba(self.model, self._data, self._q(q), np.asarray(qd, float), tau).copy()

    def kinetic_energy(self, q, qd) -> float:
        """½ q̇ᵀ A q̇ [J] (rotor inertias included)."""
        qd = np.asarray(qd, dtype=float)
        return 0.5 * float(qd @ self.mass_matrix(q) @ qd)

    def potential_energy(self, q) -> float:
        """Gravitational potential energy [J] (zero at the base origin)."""
        return float(pin.computePotentialEnergy(self.model, self._data, self._q(q)))

    # -- derived models ----------------------------------------------------------------------
    def consistency(self) -> list[LinkConsistency]:
        """Physical consistency of every link (see ``trocar.robot.inertia``)."""
        return check_description(self.description)

    def repaired(self, epsilon: float = 1e-5) -> Robot:
        """A robot built from the repaired inertial parameters (reported; see ``repair``)."""
        return load_robot(self.description, repair=True, epsilon=epsilon)

    def scaled(self, mass_scale=1.0, inertia_scale=1.0) -> Robot:
        """Model mismatch: a robot whose link masses and inertias are scaled (scalar or per link)."""
        description = self.description.scaled(mass_scale, inertia_scale)
        return Robot(description, build_pinocchio_model(description), self.repair)

    def mjcf(self, **kwargs) -> str:
        """MJCF text of this robot for MuJoCo (``trocar.robot.mjcf.build_mjcf``)."""
        from trocar.robot.mjcf import build_mjcf

        return build_mjcf(self.description, **kwargs)


def _rnea_has_armature() -> bool:
    m = pin.Model()
    m.addJoint(0, pin.JointModelRZ(), pin.SE3.Identity(), "j")
    m.appendBodyToJoint(1, pin.Inertia(1.0, np.zeros(3), np.eye(3)), pin.SE3.Identity())
    m.armature = np.array([1.0])
    d = m.createData()
    tau = pin.rnea(m, d, np.zeros(1), np.zeros(1), np.ones(1))
    return abs(tau[0] - 2.0) < 1e-12


_RNEA_HAS_ARMATURE = _rnea_has_armature()


def load_robot(
    name_or_path: str | Path | RobotDescription,
    *,
    repair: bool = False,
    epsilon: float = 1e-5,
    strict: bool = False,
) -> Robot:
    """Load a robot: a built-in name (``"d2m2"``), a path to a robot file, or a description.

    ``repair=False`` (default) keeps the published parameters as they are: Pinocchio accepts
    physically inconsistent links as long as A(q) stays positive definite. ``repair=True`` builds
    the model from the nearest consistent parameters and says so (``RepairedParametersWarning``,
    ``robot.repair``). ``strict=True`` refuses inconsistent links instead
    (``InconsistentInertiaError``).
    """
    if isinstance(name_or_path, RobotDescription):
        description = name_or_path
    else:
        description = load_description(name_or_path)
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
