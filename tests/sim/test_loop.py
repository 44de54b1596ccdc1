"""The closed loop: ticks and timing, divergence handling, the log it writes, the real pieces."""

from __future__ import annotations

import numpy as np
import pytest

import trocar
from tests.sim.helpers import Q_NOM, FixedPoint, JointPD
from trocar.errors import ConfigurationError, SimulationDiverged
from trocar.sim import PinocchioPlant, Sensor, load_log, simulate
from trocar.trocar_motion import FixedTrocar

DT = 1e-3


@pytest.fixture(scope="module")
def robot():
    return trocar.load_robot("d2m2")


@pytest.fixture(scope="module")
def setting(robot):
    tip = robot.tip_position(Q_NOM)
    p_tr = tip + np.array([0, 0, 0.12])
    return FixedPoint(tip, 0.05), FixedTrocar(p_tr)


def test_plant_step_not_dividing_the_control_period_is_refused(robot, setting):
    path, tr = setting
    law = JointPD(robot, Q_NOM)
    with pytest.raises(ConfigurationError, match="does not divide"):
        simulate(law, PinocchioPlant(robot, dt=3e-4), path, tr, q0=Q_NOM)
    assert law.calls == 0


def test_holding_run_log_contents(robot, setting, tmp_path):
    path, tr = setting
    law = JointPD(robot, Q_NOM)
    plant = PinocchioPlant(robot, dt=1e-4)
    res = simulate(
        law, plant, path, tr, q0=Q_NOM, log_path=tmp_path / "hold.npz", metadata={"tag": "t1"}
    )
    assert res.diverged is None
    log = res.log
    assert log.n == 51  # t = 0 … 0.05 s inclusive
    np.testing.assert_allclose(log.t, np.arange(51) * DT, rtol=0, atol=1e-15)
    assert plant.time == pytest.approx(51 * DT)
    assert law.calls == 51
    # gravity-compensated PD at rest: nothing moves (friction, FV, only acts with velocity)
    assert np.max(np.abs(log.q - Q_NOM)) < 1e-9
    np.testing.assert_allclose(log.x, np.tile(robot.tip_position(Q_NOM), (51, 1)), atol=1e-9)
    assert np.max(log.e) < 1e-9
    np.testing.assert_allclose(log.D, 0.0, atol=1e-9)  # trocar on the instrument line
    assert np.all(log.compute_time_s > 0) and np.all(np.isfinite(log.compute_time_s))
    assert res.metrics.n_samples == 51
    back = load_log(res.log_path)
    np.testing.assert_array_equal(back.q, log.q)
    meta = back.metadata
    assert meta["tag"] == "t1"
    assert meta["law"]["kp"] == 400.0
    assert meta["plant"]["engine"] == "pinocchio" and meta["plant"]["dt_s"] == 1e-4
    assert meta["robot"]["name"] == "d2m2"
    assert set(meta["versions"]) >= {"trocar", "numpy", "pinocchio", "mujoco"}
    assert meta["divergence"] is None and meta["control_dt_s"] == DT
    assert res.real_time_factor > 0


def test_torque_is_held_over_the_period(robot, setting):
    """The plant state after tick k equals a separate plant driven by the logged torques."""
    path, tr = setting
    q_ref = Q_NOM + np.array([0.01, 0.05, -0.05, 0.05, 0.05])
    res = simulate(JointPD(robot, q_ref), PinocchioPlant(robot), path, tr, q0=Q_NOM)
    other = PinocchioPlant(robot)
    other.reset(Q_NOM)
    for k in range(res.log.n - 1):
        np.testing.assert_array_equal(other.state().q, res.log.q[k])
        other.step(res.log.tau[k], DT)
    assert np.max(np.abs(res.log.q[-1] - Q_NOM)) > 1e-3  # it moved


def test_max_steps_and_sensor_in_the_loop(robot, setting):
    path, tr = setting
    sensor = Sensor(robot, seed=11)
    res = simulate(
        JointPD(robot, Q_NOM),
        PinocchioPlant(robot),
        path,
        tr,
        q0=Q_NOM,
        sensor=sensor,
        max_steps=20,
    )
    assert res.log.n == 20
    err = res.log.q_measured - res.log.q
    assert 0 < np.max(np.abs(err[:, 1:])) < 6e-4  # noise of σ = 1e-4 rad, a few σ at most
    again = simulate(
        JointPD(robot, Q_NOM),
        PinocchioPlant(robot),
        path,
        tr,
        q0=Q_NOM,
        sensor=sensor,
        max_steps=20,
    )
    np.testing.assert_array_equal(again.log.q_measured, res.log.q_measured)  # seeded
    np.testing.assert_array_equal(again.log.tau, res.log.tau)
    assert res.log.metadata["sensor"]["seed"] == 11


def test_absurd_gains_diverge_with_a_clear_reason_and_a_log(robot, setting, tmp_path):
    path, tr = setting
    law = JointPD(robot, Q_NOM + 0.01, kp=1e7, kd=1e4)  # far beyond what 1 kHz can hold
    res = simulate(law, PinocchioPlant(robot), path, tr, q0=Q_NOM, log_path=tmp_path / "div.npz")
    d = res.diverged
    assert d is not None and d.kind in ("runaway", "limit", "non-finite-state")
    assert 0 < d.step < 51
    assert res.log.n == d.step  # the complete ticks before the event
    back = load_log(tmp_path / "div.npz")
    assert back.n == d.step
    assert back.metadata["divergence"]["step"] == d.step
    assert back.metadata["divergence"]["reason"] == d.reason
    with pytest.raises(SimulationDiverged, match=r"diverged at tick .*div\.npz") as exc:
        res.raise_if_diverged()
    assert exc.value.step == d.step and exc.value.log_path.endswith("div.npz")


def test_runaway_reason_names_the_joint(robot, setting):
    path, tr = setting
    qd0 = np.array([0.0, 0.0, 0.0, 0.0, 20.0])  # 4 × qd_max on q5
    res = simulate(JointPD(robot, Q_NOM), PinocchioPlant(robot), path, tr, q0=Q_NOM, qd0=qd0)
    assert res.diverged.kind == "runaway" and res.diverged.step == 0
    assert "q5" in res.diverged.reason and "qd_max" in res.diverged.reason
    assert res.log.n == 0 and res.metrics is None


def test_limit_violation(robot, setting):
    path, tr = setting
    q0 = Q_NOM.copy()
    q0[0] = 0.3  # q1 limits ±0.25 m, margin 5 % of 0.5 m = 0.025 m
    res = simulate(JointPD(robot, q0), PinocchioPlant(robot), path, tr, q0=q0)
    assert res.diverged.kind == "limit" and "q1" in res.diverged.reason
    res2 = simulate(
        JointPD(robot, q0), PinocchioPlant(robot), path, tr, q0=q0, stop_on_divergence=False
    )
    assert res2.diverged.kind == "limit" and res2.log.n == 51  # recorded, not stopped


def test_nan_torque_from_a_broken_law(robot, setting, tmp_path):
    path, tr = setting
    law = JointPD(robot, Q_NOM, nan_at=5)
    res = simulate(law, PinocchioPlant(robot), path, tr, q0=Q_NOM, log_path=tmp_path / "nan.npz")
    assert res.diverged.kind == "non-finite-torque" and res.diverged.step == 5
    assert "non-finite torque" in res.diverged.reason
    back = load_log(tmp_path / "nan.npz")
    assert back.n == 5 and np.all(np.isfinite(back.tau))


def test_exception_in_the_law_still_writes_the_log(robot, setting, tmp_path):
    path, tr = setting

    class Boom(JointPD):
        def compute(self, q, qd, ref):
            if self.calls >= 3:
                raise RuntimeError("boom")
            return super().compute(q, qd, ref)

    with pytest.raises(RuntimeError, match="boom"):
        simulate(Boom(robot, Q_NOM), PinocchioPlant(robot), path, tr, q0=Q_NOM,
                 log_path=tmp_path / "boom.npz")  # fmt: skip
    back = load_log(tmp_path / "boom.npz")
    assert back.n == 3 and "boom" in back.metadata["exception"]


# -- the real pieces: scenario, paths, the decoupling law -----------------------------------------
def test_decoupling_law_on_the_reference_line(robot, tmp_path):
    from trocar.control.registry import make_law
    from trocar.scenario import reference_scenario

    scenario = reference_scenario(robot)
    path = scenario.path("line")
    law = make_law("decoupling-compensated", robot, friction_compensation=True)
    res = simulate(
        law,
        PinocchioPlant(robot),
        path,
        scenario.trocar(),
        q_guess=scenario.q_nom,
        max_steps=300,
        log_path=tmp_path / "line.npz",
    )
    assert res.diverged is None
    m = res.metrics
    # exact model, friction compensated, RK4 plant: the tip error is integration-level
    assert m.tracking_error_max_m < 1e-5
    # ideal sensor: the loop's true D (its own point-line distance) equals the law's D
    np.testing.assert_allclose(res.log.D, res.log.D_measured, rtol=0, atol=1e-12)
    np.testing.assert_allclose(res.log.x, res.log.x_measured, rtol=0, atol=1e-12)
    assert load_log(res.log_path).metadata["law"]["name"] == "decoupling-compensated"
