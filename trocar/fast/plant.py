"""A plant integrated by a compiled RK4 on the kernels' forward dynamics: the fast twin of
``trocar.sim.pinocchio_plant.PinocchioPlant``.

Same model (the published parameters as given, rotor inertias on the diagonal of A, viscous
friction ``FV q̇`` and Coulomb friction ``FS tanh(q̇ / v_c)``), same classical Runge–Kutta 4 with
the same stages, but the acceleration ``q̈ = A⁻¹ (τ − friction − (b + g))`` comes from
``trocar.fast.kernels.chain_dynamics`` (CRBA and RNEA in the base frame) or, with
``generated_dynamics``, the robot's generated model (``trocar.fast.generated``), and a Cholesky
solve in place, instead of
``pin.aba`` from Python: the whole sub-stepping of a control period is one compiled call with no
allocation. The two agree to round-off per step (against ABA: ~1e-14 relative), which over a run
stays far below any metric's resolution (tests/fast).

``trocar.fast.loop_kernels.chain_rk4`` is also what ``trocar.fast.loop.simulate_fast`` calls inside its compiled loop.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from trocar.errors import NotPositiveDefiniteError
from trocar.fast.generated import describe
from trocar.robot.protocol import Robot
from trocar.sim.plant import Plant, PlantState, robot_provenance
from trocar.validate import number

__all__ = ["FastChainPlant"]


class FastChainPlant(Plant):
    """RK4 of ``A q̈ + b + g = τ − FV q̇ − FS tanh(q̇/v_c)`` in one compiled call per period.

    ``robot``: a ``trocar.Robot`` (keep it unrepaired to simulate the published parameters, as
    ``PinocchioPlant``). ``dt``: integration step [s] (0.1 ms default). ``coulomb_velocity``
    [m/s, rad/s]: v_c of the smoothed Coulomb friction (0: exact sign), as ``PinocchioPlant``.
    ``generated_dynamics``: take A and b + g from the robot's generated model
    (``trocar.fast.generated``, about 1.3× faster a run) instead of the chain kernels. A robot
    description met for the first time costs its generation once, so ``run_experiment`` asks for it
    only when the plant runs the controller's own model (generated for its observer anyway): a
    ±20 % plant drawn for one run keeps the chain kernels.
    """

    def __init__(
        self,
        robot: Robot,
        dt: float = 1e-4,
        *,
        coulomb_velocity: float = 1e-3,
        generated_dynamics: bool = False,
    ) -> None:
        from trocar.fast import kernels
        from trocar.fast.chain import pack_robot

        dt = number(dt, "plant step dt [s]", positive=True)
        coulomb_velocity = number(
            coulomb_velocity, "coulomb_velocity [m/s, rad/s]", nonnegative=True
        )
        self.robot = robot
        self.kinematics = robot
        self.nq = robot.nq
        self.integrator = "rk4"
        self.coulomb_velocity = float(coulomb_velocity)
        self._dt = dt
        self.parameters = np.ascontiguousarray(pack_robot(robot).rows)
        """Packed chain (``trocar.fast.chain``) the kernel integrates."""
        self.workspace = kernels.workspace(self.nq)
        """Scratch space of the integrator."""
        self.q = np.zeros(self.nq)
        """True joint position [m, rad] (updated in place by ``step``)."""
        self.qd = np.zeros(self.nq)
        """True joint velocity [m/s, rad/s] (updated in place by ``step``)."""
        self._steps = 0
        from trocar.fast.loop_kernels import chain_rk4

        self._rk4 = chain_rk4
        self._terms: tuple[int, np.ndarray] | None = None
        self.generated_dynamics = bool(generated_dynamics)

    def dynamics_terms(self) -> tuple[int, np.ndarray]:
        """(address, scratch): the generated dynamics of this robot that the RK4 stages call
        (``trocar.fast.generated``; address 0: the chain kernels), resolved on first use."""
        if self._terms is None:
            from trocar.fast.generated import dynamics_terms_address

            robot = self.robot if self.generated_dynamics else None
            self._terms = (dynamics_terms_address(robot), np.zeros((self.nq + 1, self.nq)))
        return self._terms

    @property
    def dt(self) -> float:
        return self._dt

    @property
    def time(self) -> float:
        return self._steps * self._dt

    def reset(self, q: ArrayLike, qd: ArrayLike | None = None) -> None:
        q, qd = self._check_state(q, qd)
        self.q[:] = q
        self.qd[:] = qd
        self._steps = 0

    def state(self) -> PlantState:
        return PlantState(self.q.copy(), self.qd.copy())

    def read_state(self, q_out: np.ndarray, qd_out: np.ndarray) -> None:
        q_out[:] = self.q
        qd_out[:] = self.qd

    def step(self, tau: ArrayLike, duration: float) -> None:
        tau = np.ascontiguousarray(self._check_tau(tau), dtype=np.float64)
        n = self._substeps(duration)
        fn, terms = self.dynamics_terms()
        status = self._rk4(
            self.parameters, self.workspace, self.q, self.qd, tau, self._dt, n,
            self.coulomb_velocity, fn, terms,
        )  # fmt: skip
        self._steps += n
        if status != 0:
            raise NotPositiveDefiniteError.at(self.q, whose="the plant's inertial parameters")

    def advance(self, steps: int) -> None:
        """Count ``steps`` plant steps integrated outside ``step`` (by the fast loop's kernel)."""
        self._steps += int(steps)

    def describe(self) -> dict:
        return {
            "engine": "trocar.fast",
            "class": "FastChainPlant",
            "dt_s": self._dt,
            "integrator": "rk4",
            "forward_dynamics": (
                f"A and b + g from the {describe(self.dynamics_terms()[0])}, Cholesky solve"
            ),
            "friction": "FV*qd + FS*tanh(qd/coulomb_velocity)",
            "coulomb_velocity": self.coulomb_velocity,
            **robot_provenance(self.robot),
        }
