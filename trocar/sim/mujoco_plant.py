"""A plant simulated by MuJoCo, built from a robot description through ``build_mjcf``.

MuJoCo refuses physically inconsistent bodies, so the MJCF is built from repaired inertial
parameters whenever a link of the description is inconsistent (the published D2M2 is). The repair
is never silent: ``build_mjcf`` reports it, this plant issues a ``RepairedParametersWarning`` and
puts it in ``describe()``. Compare with ``PinocchioPlant`` on the SAME (repaired) description when
the engines themselves are under test.

The torque goes through ``data.ctrl`` (one motor per joint, gear 1, no control range) and the
zero-order hold of a control period is ``mj_step(model, data, nstep)``: the sub-stepping loop runs
inside the engine, with no Python per sub-step. Viscous friction ``FV`` is MuJoCo's joint
``damping``, Coulomb ``FS`` its ``frictionloss`` (a constraint, not a smoothed sign).

Integrator: MuJoCo's default ``Euler`` is semi-implicit in the joint damping; ``implicitfast`` also
treats the velocity derivatives of the passive forces implicitly; ``RK4`` is explicit and of
order 4. Chosen on measurement (D2M2, repaired, open loop, 0.5 s of g(q_nom) plus 2 Hz sinusoids
up to 20 N; error = max over q, q̇ against Pinocchio RK4 at 1e-5 s): ``euler`` 6e-4 at 1 ms,
6e-5 at 0.1 ms; ``implicitfast`` the same (the damping FV is far from stiff here); ``rk4``
1e-11 at 1 ms, 6e-13 at 0.5 ms, 3e-14 at 0.1 ms. RK4 is the default: at the same step the
first-order schemes are 6 to 9 orders of magnitude less accurate on this smooth, contact-free
system, for 1.5 to 4 times less cost. Dry friction (``frictionloss``, FS ≠ 0) was not part of
the measurement (D2M2's FS are all 0).
"""

from __future__ import annotations

import warnings

import mujoco
import numpy as np
from numpy.typing import ArrayLike

from trocar.errors import ConfigurationError
from trocar.robot.description import RobotDescription
from trocar.robot.protocol import Robot
from trocar.sim.plant import Plant, PlantState
from trocar.validate import number

_MJCF_INTEGRATOR = {
    "euler": "Euler",
    "implicit": "implicit",
    "implicitfast": "implicitfast",
    "rk4": "RK4",
}
INTEGRATORS = {
    "euler": mujoco.mjtIntegrator.mjINT_EULER,
    "implicit": mujoco.mjtIntegrator.mjINT_IMPLICIT,
    "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
    "rk4": mujoco.mjtIntegrator.mjINT_RK4,
}


class MujocoPlant(Plant):
    """MuJoCo simulation of a robot description.

    ``description``: a ``RobotDescription`` (or a ``Robot``, whose description is used); the MJCF
    comes from ``trocar.robot.mjcf.build_mjcf`` (repaired when needed, reported).
    ``dt``: MuJoCo timestep [s] (overrides the MJCF's). ``integrator``: ``"rk4"`` (default),
    ``"euler"``, ``"implicitfast"`` or ``"implicit"``.
    """

    def __init__(
        self, description: RobotDescription | Robot, dt: float = 1e-4, integrator: str = "rk4"
    ) -> None:
        from trocar.robot.mjcf import build_mjcf
        from trocar.robot.robot import RepairedParametersWarning, load_robot

        if not isinstance(description, RobotDescription):
            description = description.description  # a Robot
        if integrator not in INTEGRATORS:
            raise ConfigurationError(
                f"unknown MuJoCo integrator {integrator!r}; choose one of {', '.join(INTEGRATORS)}"
            )
        dt = number(dt, "plant step dt [s]", positive=True)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # warned below, pointing at the caller
            mjcf = build_mjcf(description, timestep=dt, integrator=_MJCF_INTEGRATOR[integrator])
        self.mjcf = mjcf
        self.repair = repair = mjcf.repair
        if repair is not None and repair.changed:
            effective = repair.description
            warnings.warn(
                f"MujocoPlant for {description.name!r} uses REPAIRED inertial parameters "
                f"({effective.modifications[-1] if effective.modifications else 'see repair'})",
                RepairedParametersWarning,
                stacklevel=2,
            )
        else:
            effective = description
        self.description = effective
        self.kinematics = load_robot(effective)
        self.nq = effective.nq
        self.integrator = integrator
        self.model = mujoco.MjModel.from_xml_string(mjcf.xml)
        self.model.opt.timestep = dt
        self.model.opt.integrator = INTEGRATORS[integrator]
        self.data = mujoco.MjData(self.model)
        m = self.model
        joint_ids = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n) for n in mjcf.joint_names]
        if len(joint_ids) != self.nq or min(joint_ids) < 0:
            raise ConfigurationError(
                f"MJCF joints {mjcf.joint_names} do not match the description's {self.nq} joints"
            )
        self._qpos_adr = np.array([m.jnt_qposadr[j] for j in joint_ids])
        self._dof_adr = np.array([m.jnt_dofadr[j] for j in joint_ids])
        self._site = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, mjcf.tip_site)
        if self._site < 0:
            raise ConfigurationError(f"MJCF has no tip site {mjcf.tip_site!r}")
        self._actuation = self._find_motors(joint_ids)
        self._contiguous = bool(
            np.array_equal(self._qpos_adr, np.arange(self.nq))
            and np.array_equal(self._dof_adr, np.arange(self.nq))
            and m.nq == self.nq
            and m.nv == self.nq
        )

    def _find_motors(self, joint_ids: list[int]) -> np.ndarray | None:
        """Actuator index per joint when every joint has a gear-1 motor, else None."""
        m = self.model
        index = []
        for j in joint_ids:
            hits = [
                a
                for a in range(m.nu)
                if m.actuator_trntype[a] == mujoco.mjtTrn.mjTRN_JOINT
                and m.actuator_trnid[a, 0] == j
                and m.actuator_gear[a, 0] == 1.0
                and not m.actuator_ctrllimited[a]
            ]
            if len(hits) != 1:
                return None
            index.append(hits[0])
        return np.array(index)

    # -- Plant interface ----------------------------------------------------------------------
    @property
    def dt(self) -> float:
        return float(self.model.opt.timestep)

    @property
    def time(self) -> float:
        return float(self.data.time)

    def reset(self, q: ArrayLike, qd: ArrayLike | None = None) -> None:
        q, qd = self._check_state(q, qd)
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[self._qpos_adr] = q
        self.data.qvel[self._dof_adr] = qd
        mujoco.mj_forward(self.model, self.data)

    def state(self) -> PlantState:
        if self._contiguous:
            return PlantState(self.data.qpos.copy(), self.data.qvel.copy())
        return PlantState(self.data.qpos[self._qpos_adr], self.data.qvel[self._dof_adr])

    def read_state(self, q_out: np.ndarray, qd_out: np.ndarray) -> None:
        if self._contiguous:
            q_out[:] = self.data.qpos
            qd_out[:] = self.data.qvel
        else:
            q_out[:] = self.data.qpos[self._qpos_adr]
            qd_out[:] = self.data.qvel[self._dof_adr]

    def step(self, tau: ArrayLike, duration: float) -> None:
        tau = self._check_tau(tau)
        n = self._substeps(duration)
        if self._actuation is not None:
            self.data.ctrl[self._actuation] = tau
        else:
            self.data.qfrc_applied[self._dof_adr] = tau
        mujoco.mj_step(self.model, self.data, n)

    def tip_position(self) -> np.ndarray:
        """True tip position in the base frame [m] (3,), from MuJoCo's kinematics."""
        mujoco.mj_kinematics(self.model, self.data)
        return self.data.site_xpos[self._site].copy()

    def describe(self) -> dict:
        d = self.description
        repair = None
        if self.repair is not None and getattr(self.repair, "changed", True):
            repair = self.repair.summary() if hasattr(self.repair, "summary") else str(self.repair)
        return {
            "engine": "mujoco",
            "class": "MujocoPlant",
            "mujoco_version": mujoco.__version__,
            "dt_s": self.dt,
            "integrator": self.integrator,
            "torque_input": "data.ctrl (motors)" if self._actuation is not None else "qfrc_applied",
            "friction": "FV as joint damping, FS as frictionloss",
            "robot": d.name,
            "robot_source": d.source,
            "robot_modifications": list(d.modifications),
            "repaired": repair is not None,
            "repair": repair,
        }
