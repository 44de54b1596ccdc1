"""Safety chain: smoother limits, workspace, scaling and clutch, watchdog hold and re-enable."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from trocar.errors import ConfigurationError
from trocar.teleop.protocol import CommandPacket, FaultCode, RobotState
from trocar.teleop.safety import (
    MotionMapping,
    SafetyConfig,
    Smoother,
    TeleopSafety,
    Workspace,
)

DT = 1e-3
START = np.array([0.6, -0.03, -0.4])


def cmd(seq, p, enable=True, clutch=False, v=None):
    return CommandPacket(
        seq,
        seq * 1_000_000,
        tuple(float(x) for x in p),
        (0.0, 0.0, 0.0) if v is None else tuple(v),
        enable,
        clutch,
        v is not None,
    )


vec = st.tuples(*[st.floats(-0.5, 0.5)] * 3)


@settings(max_examples=60, deadline=None)
@given(
    st.lists(st.tuples(vec, vec, st.integers(1, 80)), min_size=1, max_size=6),
    st.sampled_from([None, 200.0]),
)
def test_smoother_never_exceeds_its_limits(segments, j_max):
    sm = Smoother(DT, v_max=0.25, a_max=3.0, j_max=j_max)
    sm.reset(np.zeros(3))
    x_prev, v_prev = sm.x.copy(), sm.v.copy()
    for target, tvel, n in segments:
        for _ in range(n):
            s = sm.step(np.array(target), np.array(tvel))
            assert np.linalg.norm(s.velocity) <= 0.25 + 1e-12
            assert np.linalg.norm(s.acceleration) <= 3.0 + 1e-9
            assert np.linalg.norm(s.velocity - v_prev) <= 3.0 * DT + 1e-12
            assert np.linalg.norm(s.position - x_prev) <= 0.25 * DT + 1e-12  # never steps
            x_prev, v_prev = s.position, s.velocity
        for _ in range(5):
            s = sm.brake()
            assert np.linalg.norm(s.acceleration) <= 3.0 + 1e-9
            x_prev, v_prev = s.position, s.velocity


def test_smoother_jerk_limit_holds_on_a_step():
    sm = Smoother(DT, v_max=10.0, a_max=3.0, j_max=200.0)  # speed limit not reached
    sm.reset(np.zeros(3))
    a_prev = np.zeros(3)
    for _ in range(400):
        s = sm.step(np.array([0.02, 0.0, 0.0]))
        assert np.linalg.norm(s.acceleration - a_prev) <= 200.0 * DT + 1e-9
        a_prev = s.acceleration


def test_smoother_reaches_a_static_target_without_overshoot():
    sm = Smoother(DT, v_max=0.25, a_max=3.0)
    sm.reset(np.zeros(3))
    target = np.array([0.10, -0.05, 0.02])
    dist = []
    for _ in range(2000):
        s = sm.step(target)
        dist.append(float((target - s.position) @ target / np.linalg.norm(target)))
    assert np.linalg.norm(s.position - target) < 1e-6
    assert min(dist) > -1e-6  # no overshoot


def test_smoother_tracks_a_moving_target_with_velocity_feedforward():
    sm = Smoother(DT)
    t = np.arange(3000) * DT
    pos = np.stack([0.05 * np.cos(t), 0.05 * np.sin(t), 0 * t], 1)
    vel = np.stack([-0.05 * np.sin(t), 0.05 * np.cos(t), 0 * t], 1)
    sm.reset(pos[0], vel[0])
    err = [np.linalg.norm(sm.step(p, v).position - p) for p, v in zip(pos, vel, strict=True)]
    assert max(err[500:]) < 2e-4


def test_smoother_bad_options():
    with pytest.raises(ConfigurationError):
        Smoother(DT, v_max=0)
    with pytest.raises(ConfigurationError):
        Smoother(DT, k_position=500)  # k_velocity·dt = 2 > 1


def test_workspace_box_and_sphere():
    box = Workspace.box([0, 0, 0], [1, 1, 1])
    p, c = box.clamp(np.array([0.5, 2.0, -1.0]))
    assert c and np.allclose(p, [0.5, 1.0, 0.0])
    p, c = box.clamp(np.array([0.5, 0.5, 0.5]))
    assert not c
    sph = Workspace.sphere([0, 0, 0], 0.1)
    p, c = sph.clamp(np.array([0.3, 0.0, 0.4]))
    assert c and np.allclose(p, [0.06, 0.0, 0.08])
    with pytest.raises(ConfigurationError):
        Workspace.box([0, 0, 0], [1, 0, 1])
    with pytest.raises(ConfigurationError):
        Workspace.sphere([0, 0, 0], -1)


def test_motion_mapping_scale():
    m = MotionMapping(0.5)
    m.anchor([1, 2, 3], [10, 10, 10])
    assert np.allclose(m.position([10.2, 10, 9.9]), [1.1, 2, 2.95])
    with pytest.raises(ConfigurationError):
        MotionMapping(0)


class Session:
    """Drives TeleopSafety tick by tick, like the server does."""

    def __init__(self, **kw):
        self.safety = TeleopSafety(SafetyConfig(dt=DT, **kw), START)
        self.t = 0.0
        self.seq = 0

    def tick(self, p=None, **kw):
        self.t += DT
        if p is not None:
            self.seq += 1
            self.safety.on_command(cmd(self.seq, p, **kw), self.t)
        return self.safety.step(self.t)

    def settle(self, p, n=400, **kw):
        for _ in range(n):
            r = self.tick(p, **kw)
        return r


def test_waits_for_enable_then_follows():
    s = Session()
    r = s.tick()
    assert r.state is RobotState.WAITING
    r = s.settle([5, 5, 5], n=50, enable=False)
    assert r.state is RobotState.WAITING and np.allclose(r.position, START)
    r = s.settle([5, 5, 5], n=1)
    assert r.state is RobotState.RUNNING
    r = s.settle([5.01, 5, 5])
    assert np.allclose(r.position, START + [0.01, 0, 0], atol=1e-6)


def test_scaling_and_clutch_reanchor():
    s = Session(scale=0.5)
    s.settle([0, 0, 0], n=1)
    r = s.settle([0.02, 0, 0])
    assert np.allclose(r.position, START + [0.01, 0, 0], atol=1e-6)
    # clutch: reposition the master by -10 cm, the robot stays
    r = s.settle([-0.08, 0, 0], clutch=True)
    assert r.state is RobotState.HOLDING and r.fault is FaultCode.NONE
    assert np.allclose(r.position, START + [0.01, 0, 0], atol=1e-4)
    held = r.position.copy()
    # release: re-anchored where it stands; a further +2 cm of master moves the robot +1 cm
    r = s.settle([-0.08, 0, 0], n=1)
    assert r.state is RobotState.RUNNING
    r = s.settle([-0.06, 0, 0])
    assert np.allclose(r.position, held + [0.01, 0, 0], atol=1e-6)


def test_workspace_clamps_within_the_margin_and_counts():
    ws = Workspace.sphere(START, 0.02)
    s = Session(workspace=ws)
    s.settle([0, 0, 0], n=1)
    r = s.settle([0.06, 0, 0])  # 4 cm outside: within the 5 cm margin, clamped
    assert r.state is RobotState.RUNNING
    assert np.linalg.norm(r.position - START) <= 0.02 + 1e-9
    assert s.safety.clamped_commands > 0 and s.safety.refused_commands == 0


def test_a_target_beyond_the_margin_is_refused_and_holds_until_reenabled():
    ws = Workspace.sphere(START, 0.02)
    s = Session(workspace=ws)
    s.settle([0, 0, 0], n=1)
    s.settle([0.01, 0, 0])
    r = s.settle([0.5, 0, 0], n=20)  # 48 cm outside
    assert r.state is RobotState.HOLDING and r.fault is FaultCode.WORKSPACE
    assert s.safety.refused_commands == 1
    assert np.linalg.norm(r.position - START) <= 0.02 + 1e-9
    s.settle([0.5, 0, 0], n=1, enable=False)  # the re-enable edge re-anchors where it stands
    r = s.settle([0.5, 0, 0], n=1)
    assert r.state is RobotState.RUNNING
    held = r.position.copy()
    r = s.settle([0.505, 0, 0])
    assert np.allclose(r.position, held + [0.005, 0, 0], atol=1e-6)


def test_safety_options_are_bounded():
    for bad in (dict(scale=1e300), dict(v_max=-1.0), dict(a_max=np.inf), dict(watchdog_s=5.0)):
        with pytest.raises(ConfigurationError, match=next(iter(bad))):
            SafetyConfig(**bad)


def test_control_fault_holds_and_the_reference_restarts_at_the_measured_tip():
    s = Session()
    s.settle([0, 0, 0], n=1)
    s.settle([0.01, 0, 0])
    s.safety.control_fault()
    r = s.settle([0.01, 0, 0], n=5)
    assert r.state is RobotState.HOLDING and r.fault is FaultCode.CONTROL
    s.safety.measured_tip_in_base = START + [0.003, 0, 0]
    s.settle([0.01, 0, 0], n=1, enable=False)
    r = s.settle([0.01, 0, 0], n=1)
    assert r.state is RobotState.RUNNING
    assert np.allclose(r.position, START + [0.003, 0, 0], atol=1e-6)


def test_a_new_session_needs_an_enable_edge():
    s = Session()
    s.settle([0, 0, 0], n=1)
    s.safety.new_session()
    r = s.settle([0.01, 0, 0], n=10)
    assert r.state is not RobotState.RUNNING
    s.settle([0.01, 0, 0], n=1, enable=False)
    assert s.settle([0.01, 0, 0], n=1).state is RobotState.RUNNING


def test_watchdog_engages_within_timeout_plus_one_period_and_holds():
    s = Session(watchdog_s=0.030)
    s.settle([0, 0, 0], n=1)
    # the master moves at 0.1 m/s along x, then falls silent
    for k in range(300):
        r = s.tick([1e-4 * k, 0, 0], v=[0.1, 0, 0])
    assert r.state is RobotState.RUNNING
    t_last = s.t
    while r.state is RobotState.RUNNING:
        r = s.tick()
        assert s.t - t_last <= 0.030 + DT + 1e-9
    assert r.state is RobotState.HOLDING and r.fault is FaultCode.WATCHDOG
    assert s.t - t_last > 0.030
    hold_pos = r.position.copy()
    v_prev = r.velocity
    for _ in range(300):
        r = s.tick()
        assert np.linalg.norm(r.velocity - v_prev) <= 3.0 * DT + 1e-12  # smooth hold
        v_prev = r.velocity
    assert np.allclose(r.velocity, 0)
    assert np.linalg.norm(r.position - hold_pos) < 1e-3
    assert s.safety.watchdog_trips == 1


def test_watchdog_resumes_only_after_reenable():
    s = Session()
    s.settle([0, 0, 0], n=1)
    for _ in range(50):
        s.tick()  # silence: trips
    # the master comes back with enable still set: the robot keeps holding
    r = s.settle([0.03, 0, 0], n=100)
    assert r.state is RobotState.HOLDING and r.fault is FaultCode.WATCHDOG
    held = r.position.copy()
    r = s.settle([0.03, 0, 0], n=5, enable=False)
    assert r.state is RobotState.HOLDING
    r = s.settle([0.03, 0, 0], n=1)
    assert r.state is RobotState.RUNNING and r.fault is FaultCode.NONE
    # re-anchored: no jump toward where the master went during the silence
    r = s.settle([0.03, 0, 0], n=200)
    assert np.allclose(r.position, held, atol=1e-6)


def test_disable_holds_and_rising_edge_resumes():
    s = Session()
    s.settle([0, 0, 0], n=1)
    r = s.settle([0, 0, 0], n=10, enable=False)
    assert r.state is RobotState.HOLDING and r.fault is FaultCode.DISABLED
    r = s.settle([0, 0, 0], n=1)
    assert r.state is RobotState.RUNNING


def test_bad_safety_config():
    with pytest.raises(ConfigurationError):
        SafetyConfig(watchdog_s=0)


def test_step_over_skipped_periods_advances_the_smoother_within_limits():
    a = Session()
    b = Session()
    for s in (a, b):
        s.settle([0, 0, 0], n=1)
    for _ in range(50):
        ra = a.tick([0.01, 0, 0])
    # b: same commands, but the loop ran every other tick (periods=2)
    for _ in range(25):
        b.t += DT
        b.seq += 1
        b.safety.on_command(cmd(b.seq, [0.01, 0, 0]), b.t)
        b.t += DT
        rb = b.safety.step(b.t, periods=2)
    assert np.allclose(ra.position, rb.position, atol=1e-4)
    assert np.linalg.norm(rb.velocity) <= 0.25
