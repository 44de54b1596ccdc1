"""The common part of the laws that treat the trocar as an operational task (the hierarchical,
augmented and damped-posture laws): their options, the measured state and the references checked,
the model terms, the commanded tip and trocar-error accelerations, and the finishing step
(friction compensation, the finiteness check, saturation).

The tip task's commanded acceleration is ``ẍ₁* = ẍ_d + K_d (ẋ_d − ẋ) + K_p (x_d − x)``, the trocar
error's ``ë* = −K_p,tr e − K_d,tr ė`` (``e`` the 2-D trocar error of
``trocar.instrument.trocar_error_2d``), the posture acceleration a joint damping plus an optional
preferred posture. Each law combines them in its own way (its module docstring).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from trocar.control.law import ControlLaw, ControlOutput, Reference
from trocar.control.opspace import DEFAULT_KD, DEFAULT_KP, gain, singularity_floor
from trocar.errors import TrocarError
from trocar.instrument import TrocarTask2D, trocar_error_2d
from trocar.robot.protocol import Robot
from trocar.validate import vector

__all__ = [
    "TASK_SINGULARITY_DAMPING",
    "OperationalTrocarLaw",
    "TrocarLawTerms",
    "task_rates",
]

TASK_SINGULARITY_DAMPING = 1e-6
"""Default floor of the mobility's eigenvalues of the operational trocar laws [1/kg]
(``trocar.control.opspace.damped_task_inertia``)."""


class TrocarLawTerms(NamedTuple):
    """What the operational trocar laws share at one state (``OperationalTrocarLaw._terms``)."""

    q: np.ndarray
    """Measured joint position [m, rad] (checked finite)."""
    qd: np.ndarray
    """Measured joint velocity [m/s, rad/s]."""
    A: np.ndarray
    """Joint-space inertia A(q) [kg, kg·m²]."""
    h: np.ndarray
    """b(q, q̇) + g(q) [N, N·m]."""
    x: np.ndarray
    """Tip position, base frame [m]."""
    J1: np.ndarray
    """Tip Jacobian (3, nq)."""
    dJ1qd: np.ndarray
    """J̇ q̇ of the tip [m/s²]."""
    task: TrocarTask2D
    """The 2-D trocar task."""
    xdd1: np.ndarray
    """Commanded tip acceleration [m/s²]."""
    edd: np.ndarray
    """Commanded trocar-error acceleration [m/s²]."""
    posture: np.ndarray
    """Posture acceleration (damping, optional stiffness) [m/s², rad/s²]."""


def task_rates(task: TrocarTask2D) -> tuple[np.ndarray, np.ndarray]:
    """(ė [m/s], ë at q̈ = 0 [m/s²]) of a trocar task, which ``trocar_error_2d`` computes whenever
    it is given q̇ (``OperationalTrocarLaw._terms`` always gives it)."""
    if task.velocity is None or task.bias_acceleration is None:
        raise TrocarError("the trocar task was computed without qd: its rates are unknown")
    return task.velocity, task.bias_acceleration


class OperationalTrocarLaw(ControlLaw):
    """Common state of the laws that treat the trocar as an operational task.

    Default gains: the paper's tip gains (K_p = 3000 1/s², K_d = 25 1/s) and the same pair on the
    trocar error. Chosen on measurement (reference line, the reference noise, 50 Hz velocity filter,
    friction compensated): larger K_d (60, 110) amplified the velocity noise and raised both
    errors; a softer trocar task (K_p,tr = 1000) raised D and the q1 torque increment.
    """

    def __init__(
        self,
        robot: Robot,
        kp: ArrayLike = DEFAULT_KP,
        kd: ArrayLike = DEFAULT_KD,
        kp_trocar: ArrayLike = DEFAULT_KP,
        kd_trocar: ArrayLike = DEFAULT_KD,
        posture_damping: ArrayLike = 1.0,
        q_posture: ArrayLike | None = None,
        kp_posture: ArrayLike = 0.0,
        friction_compensation: bool = False,
        singularity_damping: float = TASK_SINGULARITY_DAMPING,
        tau_limit: ArrayLike | None = None,
    ) -> None:
        super().__init__(robot, tau_limit)
        self.kp = gain(kp, 3, "kp")
        self.kd = gain(kd, 3, "kd")
        self.kp_trocar = gain(kp_trocar, 2, "kp_trocar")
        self.kd_trocar = gain(kd_trocar, 2, "kd_trocar")
        self.posture_damping = gain(posture_damping, robot.nq, "posture_damping")
        self.kp_posture = gain(kp_posture, robot.nq, "kp_posture")
        self.q_posture = (
            None if q_posture is None else vector(q_posture, "q_posture [m, rad]", size=robot.nq)
        )
        self.friction_compensation = bool(friction_compensation)
        self.singularity_damping = singularity_floor(singularity_damping)

    def parameters(self) -> dict:
        return {
            "name": self.name,
            "kp": self.kp.tolist(),
            "kd": self.kd.tolist(),
            "kp_trocar": self.kp_trocar.tolist(),
            "kd_trocar": self.kd_trocar.tolist(),
            "posture_damping": self.posture_damping.tolist(),
            "kp_posture": self.kp_posture.tolist(),
            "q_posture": None if self.q_posture is None else self.q_posture.tolist(),
            "friction_compensation": self.friction_compensation,
            "singularity_damping": self.singularity_damping,
            "tau_limit": None if self.tau_limit is None else self.tau_limit.tolist(),
        }

    def _terms(self, q: np.ndarray, qd: np.ndarray, ref: Reference) -> TrocarLawTerms:
        """Everything the laws need at this state (a named tuple: unpack it or use the names)."""
        q, qd, (x_d, xd_d, xdd_d, p_tr, pd_tr) = self.check_inputs(q, qd, ref)
        robot = self.robot
        A = robot.mass_matrix(q)
        h = robot.nonlinear_effects(q, qd)
        x = robot.tip_position(q)
        J1 = robot.tip_jacobian(q)
        dJ1qd = robot.tip_bias_acceleration(q, qd)
        # The trocar's velocity is fed forward, not its acceleration (Reference carries none: a
        # breathing trocar's ẍ_Tr is ~0.01 m/s², a few µm of error at these gains).
        task = trocar_error_2d(robot, q, p_tr, qd, pd_tr, None)
        xdd1 = xdd_d + self.kd * (xd_d - J1 @ qd) + self.kp * (x_d - x)
        edd = -self.kp_trocar * task.error - self.kd_trocar * task_rates(task)[0]
        posture = -self.posture_damping * qd
        if self.q_posture is not None:
            posture = posture + self.kp_posture * (self.q_posture - q)
        return TrocarLawTerms(q, qd, A, h, x, J1, dJ1qd, task, xdd1, edd, posture)

    def _finish(
        self, tau: np.ndarray, qd: np.ndarray, x: np.ndarray, task: TrocarTask2D
    ) -> ControlOutput:
        if self.friction_compensation:
            tau = tau + self.robot.friction(qd)
        if not np.all(np.isfinite(tau)):
            raise TrocarError(
                f"{self.name}: the torque is not finite ({tau}); the state or the model is "
                "degenerate (check the robot's inertial parameters and the measured state)"
            )
        tau_sat, n = self.saturate(tau)
        return ControlOutput(tau_sat, tau, n, x, task.distance)
