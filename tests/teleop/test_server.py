"""The server loop against a fake backend and a fake socket: the Backend interface is all the loop
needs, the torque slew limit holds, a non-finite torque stops the session loudly."""

from __future__ import annotations

import numpy as np
import pytest

from trocar.control.law import ControlOutput
from trocar.errors import SimulationDiverged
from trocar.teleop.protocol import Codec
from trocar.teleop.session import SessionGate
from trocar.teleop.safety import SafetyConfig, TeleopSafety
from trocar.teleop.server import Backend, Observation, run_session

KEY = b"server-test-key-0123456789"


@pytest.fixture(scope="module")
def robot():
    from trocar.robot import load_robot

    return load_robot("d2m2")


class FakeBackend(Backend):
    period_s = 1e-3

    def __init__(self, robot):
        self.kinematics = robot
        self.q = np.array([0.0, np.pi / 4, -np.pi / 2, 0.0, 0.0])
        self.taus = []
        self.closed = False

    def reset(self):
        return self.observe()

    def observe(self):
        z = np.zeros(5)
        return Observation(self.q.copy(), z, self.q.copy(), z)

    def step(self, tau, periods=1):
        self.taus.append(np.array(tau))

    def close(self):
        self.closed = True


class StepLaw:
    name = "step"

    def __init__(self, value):
        self.value = value
        self.k = 0

    def reset(self):
        self.k = 0

    def parameters(self):
        return {}

    def compute(self, q, qd, ref):
        self.k += 1
        tau = np.zeros(5) if self.k < 5 else np.full(5, self.value)
        return ControlOutput(tau, tau, 0, np.zeros(3), 0.0)


class SilentSocket:
    def recvfrom(self, n):
        raise BlockingIOError

    def sendto(self, data, addr):
        pass


def session(robot, law, **kw):
    backend = FakeBackend(robot)
    safety = TeleopSafety(SafetyConfig(), robot.tip_position(backend.q))
    validator = SessionGate(Codec(KEY))
    stats = run_session(
        backend,
        law,
        safety,
        validator,
        SilentSocket(),
        np.zeros(3),
        duration_s=0.03,
        rate_mode="sleep",
        **kw,
    )
    return backend, stats


def test_torque_slew_limit(robot):
    backend, stats = session(robot, StepLaw(10.0), torque_step_limit=2.0)
    steps = np.abs(np.diff(np.array(backend.taus), axis=0))
    assert steps.max() <= 2.0 + 1e-12
    assert stats.torque_limited_ticks >= 4  # 10 N reached in 2 N steps
    assert backend.closed
    assert stats.final_state == "waiting"  # no master: never engaged


def test_without_a_limit_the_step_passes(robot):
    backend, stats = session(robot, StepLaw(10.0))
    assert np.abs(np.diff(np.array(backend.taus), axis=0)).max() == pytest.approx(10.0)
    assert stats.torque_limited_ticks == 0


def test_non_finite_torque_stops_the_session(robot, tmp_path):
    with pytest.raises(SimulationDiverged, match="non-finite"):
        session(robot, StepLaw(np.nan), log_path=tmp_path / "bad.npz")
    assert (tmp_path / "bad.npz").exists()


class RaisingLaw(StepLaw):
    def compute(self, q, qd, ref):
        raise ValueError("boom")


def test_a_law_that_raises_stops_the_session_and_keeps_the_log(robot, tmp_path):
    with pytest.raises(SimulationDiverged, match="boom"):
        session(robot, RaisingLaw(0.0), log_path=tmp_path / "raised.npz")
    assert (tmp_path / "raised.npz").exists()
