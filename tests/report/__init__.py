"""Tests of trocar.report. ``synthetic_log`` makes a small run log without a simulation."""

from __future__ import annotations

import numpy as np

import trocar
from trocar.sim.log import Log

Q_NOM = np.array([0.0, np.pi / 4, -np.pi / 2, 0.0, 0.0])


def synthetic_log(duration_s: float = 2.0, rate_hz: float = 1000.0, seed: int = 0):
    """A ``trocar.sim.log.Log`` (SI units): D2M2 moving its joints
    smoothly away from the nominal posture, tip by FK, a desired path 0.5 mm off the real one, a
    fixed trocar 12 cm above the nominal tip. Not a closed-loop run: only for reports."""
    robot = trocar.load_robot("d2m2")
    rng = np.random.default_rng(seed)
    t = np.arange(int(round(duration_s * rate_hz)) + 1) / rate_hz
    w = np.pi / max(duration_s, 1e-3)  # half a period: the end posture differs from the start
    amp = np.array([0.02, 0.3, -0.3, 0.02, 0.02])
    q = Q_NOM + amp * (0.5 - 0.5 * np.cos(w * t))[:, None]
    qd = amp * (0.5 * w * np.sin(w * t))[:, None]
    x = np.array([robot.tip_position(qi) for qi in q])
    x_d = x + 0.5e-3 * np.column_stack([np.sin(3 * w * t), np.cos(3 * w * t), 0 * t])
    p_tr = np.tile(robot.tip_position(Q_NOM) + [0.0, 0.0, 0.12], (t.size, 1))
    D = np.empty(t.size)
    for i, qi in enumerate(q):
        line = robot.instrument_line(qi)
        r = p_tr[i] - line.origin_in_base
        D[i] = np.linalg.norm(r - (r @ line.direction_in_base) * line.direction_in_base)
    tau = np.array([60.0, 20.0, 10.0, 4.0, 1.0]) * np.sin(w * t + np.arange(5)[:, None]).T
    metadata = {
        "robot": {"name": "d2m2", "source": str(robot.description.source)},
        "law": {"name": "decoupling-compensated", "kp": 3000.0, "kd": 25.0, "alpha": -4600.0},
        "path": {"name": "synthetic"},
        "seed": seed,
    }
    log = Log.allocate(t.size, robot.nq, metadata)
    log.t[:] = t
    log.q[:] = q
    log.qd[:] = qd
    log.q_measured[:] = q + 1e-5 * rng.standard_normal(q.shape)
    log.qd_measured[:] = qd
    log.tau[:] = tau
    log.tau_unsaturated[:] = tau
    log.x[:] = x
    log.x_measured[:] = x
    log.x_d[:] = x_d
    log.xd_d[:] = np.gradient(x_d, t, axis=0)
    log.xdd_d[:] = np.gradient(log.xd_d, t, axis=0)
    log.p_tr[:] = p_tr
    log.D[:] = D
    log.D_measured[:] = D
    log.e[:] = np.linalg.norm(x - x_d, axis=1)
    log.compute_time_s[:] = 5e-5
    return log
