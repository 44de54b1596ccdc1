"""The server loop against a fake backend and an in-process master: the Backend interface is all
the loop needs; no packet and no failing law ends the session; the torque that reaches the robot
is always finite, within its limits and its slew limit; a failing robot stops the session with
its log written."""

from __future__ import annotations

import numpy as np
import pytest

from trocar.control.law import ControlOutput
from trocar.errors import ConfigurationError, SimulationDiverged
from trocar.teleop.backend import Backend, Observation
from trocar.teleop.hostile import FuzzSocket, HostileMaster, raw_command
from trocar.teleop.protocol import FLAG_ENABLE, FLAG_VELOCITY_VALID, Codec, FaultCode, RobotState
from trocar.teleop.safety import SafetyConfig, TeleopSafety, Workspace
from trocar.teleop.server import StopEvent, run_session
from trocar.teleop.session import SessionGate

KEY = b"server-test-key-0123456789"
Q0 = np.array([0.0, np.pi / 4, -np.pi / 2, 0.0, 0.0])


@pytest.fixture(scope="module")
def robot():
    from trocar.robot import load_robot

    return load_robot("d2m2")


class FakeBackend(Backend):
    period_s = 1e-3

    def __init__(self, robot, diverge_at=None):
        self.kinematics = robot
        self.q = Q0.copy()
        self.taus = []
        self.closed = False
        self.diverge_at = diverge_at

    def reset(self):
        self.taus = []
        return self.observe()

    def observe(self):
        z = np.zeros(5)
        q = self.q.copy()
        if self.diverge_at is not None and len(self.taus) >= self.diverge_at:
            q[:] = np.nan
        return Observation(q, z, q.copy(), z)

    def step(self, tau, periods=1):
        self.taus.append(np.array(tau))

    def close(self):
        self.closed = True


class StepLaw:
    """Zero torque, then ``value`` from the 5th call on (or ``bad`` over ``bad_calls``)."""

    name = "step"

    def __init__(self, value=0.0, bad=None, bad_calls=range(0)):
        self.value, self.bad, self.bad_calls = value, bad, bad_calls
        self.k = 0
        self.calls = 0  # never reset
        self.resets = 0

    def reset(self):
        self.k = 0
        self.resets += 1

    def parameters(self):
        return {}

    def compute(self, q, qd, ref):
        self.k += 1
        self.calls += 1
        if self.calls in self.bad_calls:
            if self.bad == "raise":
                raise ValueError("boom")
            return ControlOutput(np.full(5, self.bad), np.full(5, self.bad), 0, np.zeros(3), 0.0)
        tau = np.zeros(5) if self.k < 5 else np.full(5, self.value)
        return ControlOutput(tau, tau, 0, np.zeros(3), 0.0)


class Scripted(FuzzSocket):
    """A legitimate master (no hostile traffic) plus ``extra(tick, master)`` datagrams."""

    def __init__(self, master, extra=None, total=10**9, clock=None):
        super().__init__(master, total, **({} if clock is None else {"clock": clock}))
        self.extra = extra
        self.tick = 0

    def recvfrom(self, n):
        if self._armed and not self._tick and not self._served_this_tick:
            self.tick += 1
            self._tick = self.master.datagrams(self.clock())
            if self.extra:
                self._tick += [
                    type(self._tick[0])("extra", d) for d in self.extra(self.tick, self.master)
                ]
            self._served_this_tick = True
        return super().recvfrom(n)


def session(
    robot,
    law,
    *,
    duration_s=0.2,
    extra=None,
    workspace=None,
    backend=None,
    limits=True,
    clock=None,
    **kw,
):
    """A session of ``law`` on ``backend`` (a ``FakeBackend``) fed by a legitimate in-process
    master; ``clock``: the master's clock [ns] (None: the real one; the ``virtual_clock``'s
    ``monotonic_ns`` when the loop runs on it)."""
    backend = backend or FakeBackend(robot)
    tip = robot.tip_position(Q0)
    safety = TeleopSafety(SafetyConfig(workspace=workspace), tip)
    gate = SessionGate(Codec(KEY))
    master = HostileMaster(KEY, tip, hostile_per_tick=0, radius_m=0.005)
    sock = Scripted(master, extra, clock=clock)
    stats = run_session(
        backend,
        law,
        safety,
        gate,
        sock,
        np.zeros(3),
        duration_s=duration_s,
        rate_mode="sleep",
        ready=sock.arm,
        tau_max=np.asarray(robot.tau_max) if limits else None,
        **kw,
    )
    return backend, stats, master


def test_torque_slew_limit(robot):
    backend, stats, _ = session(robot, StepLaw(10.0), torque_step_limit=2.0, limits=False)
    steps = np.abs(np.diff(np.array(backend.taus), axis=0))
    assert steps.max() <= 2.0 + 1e-12
    assert stats.torque_limited_ticks >= 4  # 10 N reached in 2 N steps
    assert backend.closed


def test_without_a_limit_the_step_passes(robot):
    backend, stats, _ = session(robot, StepLaw(10.0), limits=False)
    assert np.abs(np.diff(np.array(backend.taus), axis=0)).max() == pytest.approx(10.0)
    assert stats.torque_limited_ticks == 0


@pytest.mark.parametrize("bad", [np.nan, np.inf, 1e6, "raise"])
def test_a_failing_law_holds_the_robot_and_the_session_goes_on(robot, bad, tmp_path, virtual_clock):
    """NaN, infinite, beyond tau_max, or an exception: safe hold (fault control), finite and
    limited torques, and the operator re-enables (the master here does it on a fault); the
    session runs to its end. On the virtual clock every one of its 400 ticks runs, however
    loaded the machine."""
    law = StepLaw(0.0, bad=bad, bad_calls=range(60, 61))
    backend, stats, master = session(
        robot, law, duration_s=0.4, log_path=tmp_path / "s.npz", clock=virtual_clock.monotonic_ns
    )
    taus = np.array(backend.taus)
    assert np.all(np.isfinite(taus)) and np.all(np.abs(taus) <= np.asarray(robot.tau_max))
    assert stats.control_faults == 1 and stats.control_fault_events[0]["tick"] > 0
    side = np.load(tmp_path / "s.teleop.npz")
    faulted = side["fault"] == int(FaultCode.CONTROL)
    assert faulted.any()
    k = int(np.argmax(faulted))
    running = side["state"] == int(RobotState.RUNNING)
    assert running[k:].any(), "never re-enabled"
    back = k + int(np.argmax(running[k:]))
    assert not faulted[back:].any() and running[back:].all()  # the law runs again to the end
    assert back - k <= 10  # the hold ends once the master re-enables (3 commands, feedback)
    assert law.resets >= 2  # the law starts afresh after the hold
    assert stats.stopped_by == "duration" and stats.failure is None and stats.ticks == 400


def test_a_robot_failing_over_skipped_periods_is_reported_as_the_robots(
    robot, tmp_path, virtual_clock
):
    """Holding through overruns, the backend integrates the held torque over the skipped
    periods: when that step raises, the session ends on the robot's failure (as for the tick's
    own step), not on an "internal error" of the loop."""

    class Stalling(FakeBackend):
        def step(self, tau, periods=1):
            if periods > 1:
                raise RuntimeError("the drive refused the torque")
            super().step(tau, periods)
            if len(self.taus) == 20:
                virtual_clock.sleep(4.5e-3)  # overrun: tick 20 starts 3.5 ms late, 3 periods lost

    backend = Stalling(robot)
    with pytest.raises(
        SimulationDiverged, match=r"step\(\) raised at tick 20 over 3 skipped"
    ) as info:
        session(
            robot,
            StepLaw(0.0),
            backend=backend,
            log_path=tmp_path / "s.npz",
            clock=virtual_clock.monotonic_ns,
            hold_through_overruns=True,
        )
    assert "the drive refused the torque" in str(info.value) and "a bug" not in str(info.value)
    stats = info.value.stats
    assert stats.stopped_by == "failure" and stats.ticks == 20 and (tmp_path / "s.npz").exists()
    assert backend.closed


@pytest.mark.parametrize("duration_s", [np.nan, np.inf, -np.inf, -1.0, 4e-4])
def test_a_session_shorter_than_a_period_or_not_finite_is_refused(robot, duration_s):
    """A NaN or infinite duration used to escape as ValueError / OverflowError (round)."""
    with pytest.raises(ConfigurationError, match="duration_s must be"):
        session(robot, StepLaw(0.0), duration_s=duration_s)


def test_a_diverging_robot_stops_the_session_and_keeps_the_log(robot, tmp_path):
    backend = FakeBackend(robot, diverge_at=50)
    with pytest.raises(SimulationDiverged, match="not finite") as info:
        session(robot, StepLaw(0.0), backend=backend, log_path=tmp_path / "bad.npz")
    assert (tmp_path / "bad.npz").exists()
    assert info.value.stats.stopped_by == "failure" and info.value.stats.ticks == 50


def test_absurd_authenticated_values_are_dropped_and_the_loop_goes_on(robot):
    """Finding: two commands at x + 1e155 m, or one at 1e300 m/s with velocity_valid then a
    15 ms gap, overflowed the safety chain and ended the server."""

    def extra(tick, m):
        if m.session is None or tick not in (40, 41):
            return []
        codec = Codec(KEY)
        m.sequence += 1
        p = m.p0 + np.array([1e155, 0.0, 0.0])
        a = raw_command(codec, m.session, m.sequence, m.clock_ns(), [*p, 0, 0, 0])
        m.sequence += 1
        flags = FLAG_ENABLE | FLAG_VELOCITY_VALID
        b = raw_command(codec, m.session, m.sequence, m.clock_ns(), [*m.p0, 1e300, 0, 0], flags)
        return [a, b]

    HostileMaster.clock_ns = staticmethod(lambda: __import__("time").monotonic_ns())
    backend, stats, _ = session(robot, StepLaw(0.0), extra=extra)
    assert stats.dropped["out_of_range"] == 4
    assert np.all(np.isfinite(np.array(backend.taus))) and stats.stopped_by == "duration"


def test_a_far_target_is_refused_and_the_robot_holds(robot, tmp_path):
    """Finding: one authenticated far target drove the tip at v_max towards it."""
    tip = robot.tip_position(Q0)
    ws = Workspace.sphere(tip, 0.05)

    def extra(tick, m):
        if m.session is None or tick != 60:
            return []
        m.sequence += 1
        far = m.p0 + np.array([2.0, 0.0, 0.0])  # within the wire's bounds, far outside
        return [raw_command(Codec(KEY), m.session, m.sequence, m.clock_ns(), [*far, 0, 0, 0])]

    HostileMaster.clock_ns = staticmethod(lambda: __import__("time").monotonic_ns())
    _, stats, _ = session(
        robot, StepLaw(0.0), extra=extra, workspace=ws, log_path=tmp_path / "f.npz"
    )
    assert stats.refused_commands == 1
    from trocar.sim.log import load_log

    log = load_log(tmp_path / "f.npz")
    assert np.max(np.linalg.norm(log.x_d - tip, axis=1)) <= 0.05 + 1e-9
    side = np.load(tmp_path / "f.teleop.npz")
    assert (side["fault"] == int(FaultCode.WORKSPACE)).any()


def test_what_was_queued_before_ready_is_discarded(robot):
    class Queued(Scripted):
        def __init__(self, *a, **k):
            super().__init__(*a, **k)
            self.queued = [b"stale-datagram"] * 300

        def recvfrom(self, n):
            if self.queued:
                return self.queued.pop(), ("127.0.0.1", 9)
            return super().recvfrom(n)

    tip = robot.tip_position(Q0)
    master = HostileMaster(KEY, tip, hostile_per_tick=0)
    sock = Queued(master)
    stats = run_session(
        FakeBackend(robot),
        StepLaw(0.0),
        TeleopSafety(SafetyConfig(), tip),
        SessionGate(Codec(KEY)),
        sock,
        np.zeros(3),
        duration_s=0.05,
        rate_mode="sleep",
        ready=sock.arm,
    )
    assert stats.dropped["before_ready"] == 300
    assert stats.packets_received == sock.count  # the discarded ones are not "received"


def test_a_stop_event_ends_the_session_cleanly(robot, tmp_path):
    stop = StopEvent()

    def extra(tick, m):
        if tick == 30:
            stop.stop("SIGTERM")
        return []

    _, stats, _ = session(robot, StepLaw(0.0), extra=extra, stop=stop, log_path=tmp_path / "s.npz")
    assert stats.stopped_by == "SIGTERM" and 25 <= stats.ticks <= 35
    assert (tmp_path / "s.npz").exists()


def test_law_impl_python_on_the_compiled_plant_builds_the_python_law(robot):
    """The plant (fast-chain) and the law implementation are chosen independently: asking for
    the Python law on the compiled plant used to build the compiled law and call it "python"."""
    from trocar.experiment import RunConfig
    from trocar.teleop.robot_side import build_controller as _build_law

    config = RunConfig(law="decoupling-compensated", fast=True)
    law, impl = _build_law(config, robot, "python")
    assert impl == "python" and type(law).__module__.startswith("trocar.control")
    law, impl = _build_law(config, robot, "fast")
    assert impl == "fast" and type(law).__module__.startswith("trocar.fast")


def test_a_bug_in_the_loop_stops_the_session_with_its_log(robot, tmp_path):
    """Not a packet nor the law: something raising inside the loop itself (here a backend that
    breaks its contract and returns a misshapen state) ends the session, the log written."""

    class Misshapen(FakeBackend):
        def observe(self):
            obs = super().observe()
            if len(self.taus) >= 20:
                z = np.zeros(3)
                return Observation(z, z, z, z)
            return obs

    backend = Misshapen(robot)
    with pytest.raises(SimulationDiverged, match="internal error") as info:
        session(robot, StepLaw(0.0), backend=backend, log_path=tmp_path / "bug.npz")
    assert (tmp_path / "bug.npz").exists() and info.value.stats.ticks >= 20
    assert np.all(np.isfinite(np.array(backend.taus)))
