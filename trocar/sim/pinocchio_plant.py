"""A plant integrated from Pinocchio's forward dynamics (ABA), from the published parameters.

Pinocchio accepts the physically inconsistent links of the published D2M2 parameters as long as
A(q) stays positive definite (the rotor inertias see to it), so this plant runs the model exactly as
published (build the robot with ``load_robot(name)``, no repair). It is the reference for "the
full model" of the reference scenario: ABA with rotor inertias, viscous friction ``FV q̇`` and
Coulomb friction ``FS sign(q̇)``, integrated by classical Runge–Kutta 4 at ``dt`` (0.1 ms default).

Coulomb friction in an explicit integrator: ``sign(q̇)`` is discontinuous at q̇ = 0, where an
explicit scheme chatters around zero velocity instead of sticking. The plant therefore uses
``FS tanh(q̇ / v_c)`` with ``coulomb_velocity = v_c`` (1e-3 m/s or rad/s by default), which equals
``FS sign(q̇)`` to 1e-6 relative above 7 v_c and is smooth below. ``coulomb_velocity=0`` restores
the exact sign. (D2M2's published FS are all zero, so this only matters for other robot files.)
The slope ``FS / v_c`` is a stiffness for the explicit step: keep ``dt`` below about
``2 m_eff v_c / FS``.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from trocar.errors import ConfigurationError
from trocar.robot.protocol import Robot
from trocar.sim.plant import Plant, PlantState, robot_provenance
from trocar.validate import number

INTEGRATORS = ("rk4", "semi-implicit-euler")


class PinocchioPlant(Plant):
    """ABA + explicit integration of ``A q̈ + b + g = τ − FV q̇ − FS tanh(q̇/v_c)``.

    ``robot``: a ``trocar.Robot`` (its ``model`` and friction parameters; keep it unrepaired to
    simulate the published parameters). ``dt``: integration step [s]. ``integrator``: ``"rk4"``
    (classical Runge–Kutta, 4 ABA per step, default) or ``"semi-implicit-euler"`` (1 ABA per step,
    first order, for speed comparisons). ``coulomb_velocity`` [m/s, rad/s]: see the module docs.
    """

    def __init__(
        self,
        robot: Robot,
        dt: float = 1e-4,
        integrator: str = "rk4",
        *,
        coulomb_velocity: float = 1e-3,
    ) -> None:
        if integrator not in INTEGRATORS:
            raise ConfigurationError(
                f"unknown integrator {integrator!r}; choose one of {', '.join(INTEGRATORS)}"
            )
        dt = number(dt, "plant step dt [s]", positive=True)
        if robot.model.nq != robot.model.nv:
            raise ConfigurationError(
                "PinocchioPlant integrates q += dt·q̇ and needs nq == nv (revolute and prismatic "
                f"joints only); model {robot.name!r} has nq={robot.model.nq}, nv={robot.model.nv}"
            )
        coulomb_velocity = number(
            coulomb_velocity, "coulomb_velocity [m/s, rad/s]", nonnegative=True
        )
        self.robot = robot
        self.kinematics = robot
        self.nq = robot.nq
        self.integrator = integrator
        self.coulomb_velocity = float(coulomb_velocity)
        self._dt = dt
        self._model = robot.model
        self._data = robot.new_data()
        self._fv = np.array(robot.description.fv, dtype=float)
        self._fs = np.array(robot.description.fs, dtype=float)
        self._has_coulomb = bool(np.any(self._fs != 0))
        self._q = np.zeros(self.nq)
        self._qd = np.zeros(self.nq)
        self._time = 0.0
        self._steps = 0
        self._tip = np.zeros(3)

    # -- Plant interface ----------------------------------------------------------------------
    @property
    def dt(self) -> float:
        return self._dt

    @property
    def time(self) -> float:
        return self._time

    def reset(self, q: ArrayLike, qd: ArrayLike | None = None) -> None:
        q, qd = self._check_state(q, qd)
        self._q[:] = q
        self._qd[:] = qd
        self._time = 0.0
        self._steps = 0

    def state(self) -> PlantState:
        return PlantState(self._q.copy(), self._qd.copy())

    def read_state(self, q_out: np.ndarray, qd_out: np.ndarray) -> None:
        q_out[:] = self._q
        qd_out[:] = self._qd

    def step(self, tau: ArrayLike, duration: float) -> None:
        tau = self._check_tau(tau)
        n = self._substeps(duration)
        h = self._dt
        q, v = self._q, self._qd
        if self.integrator == "rk4" and not self._has_coulomb:
            # the same scheme as below with the viscous friction inlined (no Python calls)
            aba, model, data, fv = pin.aba, self._model, self._data, self._fv
            hh, h6 = 0.5 * h, h / 6.0
            for _ in range(n):
                a1 = aba(model, data, q, v, tau - fv * v)
                v2 = v + hh * a1
                a2 = aba(model, data, q + hh * v, v2, tau - fv * v2)
                v3 = v + hh * a2
                a3 = aba(model, data, q + hh * v2, v3, tau - fv * v3)
                v4 = v + h * a3
                a4 = aba(model, data, q + h * v3, v4, tau - fv * v4)
                q += h6 * (v + 2.0 * (v2 + v3) + v4)
                v += h6 * (a1 + 2.0 * (a2 + a3) + a4)
        elif self.integrator == "rk4":
            for _ in range(n):
                a1 = self.acceleration(q, v, tau)
                q2 = q + 0.5 * h * v
                v2 = v + 0.5 * h * a1
                a2 = self.acceleration(q2, v2, tau)
                q3 = q + 0.5 * h * v2
                v3 = v + 0.5 * h * a2
                a3 = self.acceleration(q3, v3, tau)
                q4 = q + h * v3
                v4 = v + h * a3
                a4 = self.acceleration(q4, v4, tau)
                q += (h / 6.0) * (v + 2.0 * v2 + 2.0 * v3 + v4)
                v += (h / 6.0) * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
        else:
            for _ in range(n):
                v += h * self.acceleration(q, v, tau)
                q += h * v
        self._steps += n
        self._time = self._steps * h

    def describe(self) -> dict:
        return {
            "engine": "pinocchio",
            "class": "PinocchioPlant",
            "pinocchio_version": pin.__version__,
            "dt_s": self._dt,
            "integrator": self.integrator,
            "forward_dynamics": "ABA (rotor inertias as armature)",
            "friction": "FV*qd + FS*tanh(qd/coulomb_velocity)",
            "coulomb_velocity": self.coulomb_velocity,
            **robot_provenance(self.robot),
        }

    # -- dynamics -----------------------------------------------------------------------------
    def friction(self, qd: np.ndarray) -> np.ndarray:
        """Friction force opposing the motion [N, N·m] (smoothed Coulomb, see module docs)."""
        f = self._fv * qd
        if self._has_coulomb:
            if self.coulomb_velocity > 0:
                f = f + self._fs * np.tanh(qd / self.coulomb_velocity)
            else:
                f = f + self._fs * np.sign(qd)
        return f

    def acceleration(self, q: np.ndarray, qd: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """q̈ [m/s², rad/s²] under torque ``tau`` with the plant's friction (ABA)."""
        return pin.aba(self._model, self._data, q, qd, tau - self.friction(qd))

    def tip_position(self) -> np.ndarray:
        """True tip position in the base frame [m] (3,)."""
        return self.robot.tip_position(self._q)
