"""Run an excitation on a plant robot and record what a real robot gives: the measured joint
positions and the commanded torques.

The plant (``trocar.sim``: the compiled Pinocchio twin or MuJoCo) stands for the real robot; its
parameters are the truth the identification does not see. The excitation is tracked at the
control period by a joint-space computed-torque controller on the nominal model (what one has
before identifying), fed by the encoders (``trocar.sim.sensors.Sensor``: quantization, noise, a
filtered finite-difference velocity); the commanded torque, after the robot's torque limits, is
held for the period (zero-order hold). Only ``q_measured`` and ``tau`` leave this module.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from trocar.errors import SimulationDiverged
from trocar.robot.protocol import Robot

if TYPE_CHECKING:
    from trocar.identification.excitation import FourierExcitation
    from trocar.sim.plant import Plant
    from trocar.sim.sensors import JointSensor

__all__ = ["Recording", "record_excitation"]


@dataclass(frozen=True)
class Recording:
    """Samples at the control period: ``t`` [s] (N,), ``q_measured`` [m, rad] (N, nq),
    ``tau`` commanded torque [N, N·m] (N, nq), applied from ``t[i]`` to ``t[i] + period``."""

    t: np.ndarray
    q_measured: np.ndarray
    tau: np.ndarray
    period_s: float
    saturated: int
    """Ticks where the torque limit clipped at least one joint."""
    tracking_rms: np.ndarray
    """RMS of (reference − true position) per joint [m, rad]: how well the excitation was run."""


def _plant(robot: Robot, kind: str, dt: float) -> Plant:
    if kind == "pinocchio":
        from trocar.fast.plant import FastChainPlant

        return FastChainPlant(robot, dt=dt)
    if kind == "mujoco":
        from trocar.sim.mujoco_plant import MujocoPlant

        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the repair is in the plant's describe()
            return MujocoPlant(robot.description, dt=dt)
    from trocar.errors import ConfigurationError

    raise ConfigurationError(f"plant: 'pinocchio' or 'mujoco', got {kind!r}")


def record_excitation(
    excitation: FourierExcitation,
    plant_robot: Robot,
    model_robot: Robot,
    *,
    duration_s: float | None = None,
    plant: str = "pinocchio",
    plant_dt: float = 1e-4,
    control_dt: float = 1e-3,
    noise: bool = True,
    seed: int = 0,
    bandwidth_hz: float = 5.0,
) -> Recording:
    """Track ``excitation`` (``FourierExcitation``) for ``duration_s`` (default one period) on
    ``plant_robot`` with a computed-torque controller built on ``model_robot``.

    ``bandwidth_hz``: the controller's closed-loop natural frequency (critically damped).
    ``noise``: the reference encoders (else exact measurements). Raises ``SimulationDiverged``
    (with the time and tick) if the plant's state stops being finite."""
    from trocar.sim.sensors import IdealSensor, Sensor

    duration_s = excitation.period_s if duration_s is None else float(duration_s)
    steps = int(round(duration_s / control_dt))
    sim = _plant(plant_robot, plant, plant_dt)
    sensor: JointSensor = (
        Sensor(model_robot, seed=seed, filter_cutoff_hz=50.0) if noise else IdealSensor()
    )
    t = np.arange(steps) * control_dt
    q_ref, qd_ref, qdd_ref = excitation.sample(t)
    sim.reset(q_ref[0], qd_ref[0])
    sensor.reset(control_dt, q_ref[0], qd_ref[0])
    wn = 2 * np.pi * bandwidth_hz
    kp, kd = wn * wn, 2 * wn
    tau_max = model_robot.tau_max
    q_meas = np.empty((steps, model_robot.nq))
    taus = np.empty((steps, model_robot.nq))
    err = np.zeros(model_robot.nq)
    saturated = 0
    for i in range(steps):
        q_true, qd_true = sim.state()
        if not (np.all(np.isfinite(q_true)) and np.all(np.isfinite(qd_true))):
            raise SimulationDiverged(
                f"identification run: the plant's state is not finite at t = {t[i]:.3f} s "
                f"(after {i} ticks); lower the excitation's amplitude or the controller bandwidth"
            )
        m = sensor.measure(q_true, qd_true)
        err += (q_ref[i] - q_true) ** 2
        acc = qdd_ref[i] + kp * (q_ref[i] - m.q) + kd * (qd_ref[i] - m.qd)
        tau = model_robot.mass_matrix(m.q) @ acc + model_robot.nonlinear_effects(m.q, m.qd)
        tau = tau + model_robot.friction(qd_ref[i])
        clipped = np.clip(tau, -tau_max, tau_max)
        saturated += int(np.any(clipped != tau))
        q_meas[i] = m.q
        taus[i] = clipped
        sim.step(clipped, control_dt)
    return Recording(t, q_meas, taus, control_dt, saturated, np.sqrt(err / steps))
