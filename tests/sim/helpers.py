"""Small stand-ins for the sim tests: a joint PD law and a fixed-point path/trocar."""

from __future__ import annotations

import numpy as np

from trocar.control.law import ControlLaw, ControlOutput
from trocar.paths import PathSample

Q_NOM = np.array([0.0, np.pi / 4, -np.pi / 2, 0.0, 0.0])


class JointPD(ControlLaw):
    """τ = g(q) + Kp (q_ref − q) − Kd q̇: holds ``q_ref`` (ignores the task reference)."""

    name = "test-joint-pd"

    def __init__(self, robot, q_ref, kp=400.0, kd=40.0, tau_limit=None, nan_at=None):
        super().__init__(robot, tau_limit)
        self.q_ref = np.asarray(q_ref, dtype=float)
        self.kp = kp
        self.kd = kd
        self.nan_at = nan_at
        self.calls = 0

    def reset(self):
        self.calls = 0

    def compute(self, q, qd, ref):
        self.calls += 1
        A = self.robot.mass_matrix(q)
        tau_u = self.robot.gravity(q) + A @ (self.kp * (self.q_ref - q) - self.kd * qd)
        if self.nan_at is not None and self.calls > self.nan_at:
            tau_u = np.full(self.nq, np.nan)
        tau, n_sat = self.saturate(tau_u)
        line = self.robot.instrument_line(q)
        r = ref.p_tr - line.origin_in_base
        d = float(np.linalg.norm(r - (r @ line.direction_in_base) * line.direction_in_base))
        return ControlOutput(tau, tau_u, n_sat, line.tip_in_base, d)

    def parameters(self):
        return {"name": self.name, "kp": self.kp, "kd": self.kd}


class FixedPoint:
    """A 'path' that stays at ``p`` for ``total_duration`` [s]."""

    def __init__(self, p, total_duration):
        self.p = np.asarray(p, dtype=float)
        self.total_duration = float(total_duration)

    def sample(self, t):
        z = np.zeros(3)
        return PathSample(self.p.copy(), z, z.copy())

    def describe(self):
        return {"kind": "fixed-point", "position_m": self.p.tolist()}
