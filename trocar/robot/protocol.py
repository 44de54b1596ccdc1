"""The Robot contract: what control laws, plants and reports may ask of a robot model.

``trocar.load_robot`` returns a ``trocar.robot.robot.Robot``, which satisfies this protocol; code
that only needs the contract annotates its parameter with this ``Robot`` so that another model
(a wrapper, a real robot's model, a test double) can stand in for it.

Conventions: ``nq`` joints; q in [m] (prismatic) or [rad] (revolute), q̇ in [m/s] or [rad/s], q̈ in
[m/s²] or [rad/s²], τ in [N] (prismatic) or [N·m] (revolute). Every vector is in the base frame
(frame 0) unless its name says otherwise. Joint vectors have shape (nq,), Cartesian ones (3,),
Jacobians (3, nq). The methods that take a state do not keep it: each call computes its result
from its arguments alone.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike

if TYPE_CHECKING:
    import pinocchio as pin

    from trocar.robot.description import RobotDescription
    from trocar.robot.inertia import LinkConsistency, RepairReport
    from trocar.robot.mjcf import MjcfModel
    from trocar.robot.robot import InstrumentLine


@runtime_checkable
class Robot(Protocol):
    """An immutable robot model: geometry, limits and rigid-body dynamics (eq. 1,
    ``A(q) q̈ + b(q, q̇) + g(q) = τ − friction(q̇)``)."""

    # -- facts and limits --------------------------------------------------------------------
    @property
    def name(self) -> str:
        """The robot's name (from its file)."""
        ...

    @property
    def description(self) -> RobotDescription:
        """The validated robot file the model was built from."""
        ...

    @property
    def model(self) -> pin.Model:
        """The Pinocchio model (read-only: it must keep matching ``description``)."""
        ...

    @property
    def repair(self) -> RepairReport | None:
        """How the inertial parameters were repaired, or None when they are the published ones."""
        ...

    @property
    def is_repaired(self) -> bool:
        """Whether the model was built from changed (repaired) inertial parameters."""
        ...

    @property
    def nq(self) -> int:
        """Number of joints (= degrees of freedom)."""
        ...

    @property
    def tip_frame_id(self) -> int:
        """Pinocchio frame id of the instrument tip."""
        ...

    @property
    def last_joint_id(self) -> int:
        """Pinocchio joint id of the link that carries the instrument."""
        ...

    @property
    def tip_in_last_link(self) -> np.ndarray:
        """Tip position in the last joint frame [m] (3,)."""
        ...

    @property
    def instrument_length(self) -> float:
        """Distance from the last joint frame's origin to the tip [m]."""
        ...

    @property
    def q_min(self) -> np.ndarray:
        """Lower joint limits [m, rad] (nq,)."""
        ...

    @property
    def q_max(self) -> np.ndarray:
        """Upper joint limits [m, rad] (nq,)."""
        ...

    @property
    def qd_max(self) -> np.ndarray:
        """Joint speed limits [m/s, rad/s] (nq,), symmetric."""
        ...

    @property
    def tau_max(self) -> np.ndarray:
        """Actuator limits [N, N·m] (nq,), symmetric."""
        ...

    @property
    def gravity_in_base(self) -> np.ndarray:
        """Gravity acceleration in the base frame [m/s²] (3,)."""
        ...

    def new_data(self) -> pin.Data:
        """A fresh ``pin.Data`` for a loop that keeps its own scratch space."""
        ...

    # -- kinematics --------------------------------------------------------------------------
    def tip_pose(self, q: np.ndarray) -> pin.SE3:
        """Pose of the tip frame in the base frame (translation [m])."""
        ...

    def tip_position(self, q: np.ndarray) -> np.ndarray:
        """Tip position [m] (3,)."""
        ...

    def tip_jacobian(self, q: np.ndarray) -> np.ndarray:
        """Linear tip Jacobian ``ẋ = J q̇`` (3, nq) [m/s per joint unit]."""
        ...

    def tip_velocity(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """Tip linear velocity [m/s] (3,)."""
        ...

    def tip_bias_acceleration(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """``J̇ q̇``: the tip's linear acceleration at zero joint acceleration [m/s²] (3,)."""
        ...

    def instrument_line(self, q: np.ndarray) -> InstrumentLine:
        """The instrument line: origin [m], unit direction [-], tip [m], length [m]."""
        ...

    def point_jacobian(self, q: np.ndarray, point_in_base: np.ndarray) -> np.ndarray:
        """Linear Jacobian (3, nq) of the point of the last link at ``point_in_base`` [m]."""
        ...

    # -- dynamics ----------------------------------------------------------------------------
    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """Joint-space inertia A(q) (nq, nq), rotor inertias included [kg, kg·m²], symmetric."""
        ...

    def coriolis_centrifugal(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """b(q, q̇): Coriolis and centrifugal joint forces [N, N·m] (nq,)."""
        ...

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """g(q): joint forces that hold the robot against gravity [N, N·m] (nq,)."""
        ...

    def nonlinear_effects(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """b(q, q̇) + g(q) [N, N·m] (nq,)."""
        ...

    def friction(self, qd: np.ndarray) -> np.ndarray:
        """Joint friction ``FV q̇ + FS sign(q̇)`` [N, N·m] (nq,); it opposes motion."""
        ...

    def inverse_dynamics(
        self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, with_friction: bool = False
    ) -> np.ndarray:
        """``A q̈ + b + g`` (+ ``friction(q̇)``) [N, N·m] (nq,)."""
        ...

    def forward_dynamics(
        self, q: np.ndarray, qd: np.ndarray, tau: np.ndarray, with_friction: bool = True
    ) -> np.ndarray:
        """``q̈ = A⁻¹ (τ − b − g − friction)`` [m/s², rad/s²] (nq,); ``tau`` [N, N·m]."""
        ...

    def kinetic_energy(self, q: np.ndarray, qd: np.ndarray) -> float:
        """½ q̇ᵀ A q̇ [J]."""
        ...

    def potential_energy(self, q: np.ndarray) -> float:
        """Gravitational potential energy [J] (zero at the base origin)."""
        ...

    # -- derived models ----------------------------------------------------------------------
    def consistency(self) -> list[LinkConsistency]:
        """Physical consistency of every link."""
        ...

    def repaired(self, epsilon: float = 1e-5) -> Robot:
        """The robot built from the nearest physically consistent inertial parameters."""
        ...

    def scaled(self, mass_scale: ArrayLike = 1.0, inertia_scale: ArrayLike = 1.0) -> Robot:
        """A robot whose link masses and inertias are scaled (scalar or per link) [-]."""
        ...

    def mjcf(self, **kwargs: Any) -> MjcfModel:
        """The MJCF model of this robot for MuJoCo (its text in ``.xml``)."""
        ...


if TYPE_CHECKING:
    import trocar.robot.robot

    def _loaded_robot_satisfies_the_protocol(robot: trocar.robot.robot.Robot) -> Robot:
        """Never called: mypy checks here that the concrete robot satisfies ``Robot``."""
        return robot
