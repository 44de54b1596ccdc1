"""The model-based observer: its gain, its estimates on a real plant, and the wrapped law."""

from __future__ import annotations

import numpy as np
import pytest

import trocar
from trocar.control.observer import ModelObserver, ObservedLaw, steady_state_gain
from trocar.control.registry import make_law
from trocar.sim.pinocchio_plant import PinocchioPlant
from trocar.sim.sensors import Sensor


@pytest.fixture(scope="module")
def robot():
    return trocar.load_robot("d2m2")


def test_gain_is_the_limit_of_the_kalman_recursion():
    """Iterate the Riccati recursion by hand (no DARE) and compare the converged gain."""
    T, sm, sd = 1e-3, 1e-4, 30.0
    F = np.array([[1, T, T * T / 2], [0, 1, T], [0, 0, 1]])
    Q = sd**2 * np.array(
        [[T**5 / 20, T**4 / 8, T**3 / 6], [T**4 / 8, T**3 / 3, T**2 / 2], [T**3 / 6, T**2 / 2, T]]
    )
    P = np.eye(3)
    for _ in range(200000):
        K = P[:, 0] / (P[0, 0] + sm**2)
        P_post = P - np.outer(K, P[0, :])
        P_next = F @ P_post @ F.T + Q
        if np.allclose(P_next, P, rtol=1e-13, atol=0):
            break
        P = P_next
    K = P[:, 0] / (P[0, 0] + sm**2)
    np.testing.assert_allclose(steady_state_gain(T, sm, sd), K, rtol=1e-6)
    assert 0 < K[0] < 1 and K[1] > 0 and K[2] > 0


def _open_loop(robot, plant_robot, observer, sensor, n=600):
    """Drive the plant with gravity compensation plus a sinusoid; return true and estimated qd,
    and the finite-difference velocity of the sensor."""
    dt = 1e-3
    plant = PinocchioPlant(plant_robot, dt=1e-4)
    q0 = np.array([0.0, np.pi / 4, -np.pi / 2, 0.0, 0.0])
    plant.reset(q0, np.zeros(5))
    sensor.reset(dt, q0, np.zeros(5))
    tau = None
    err_obs, err_fd = [], []
    for k in range(n):
        q, qd = plant.state()
        meas = sensor.measure(q, qd)
        _, qd_hat = observer.update(meas.q, tau, qd_initial=np.zeros(5))
        if k > 200:
            err_obs.append(qd_hat - qd)
            err_fd.append(meas.qd - qd)
        t = k * dt
        tau = robot.gravity(q) + np.array([20.0, 2.0, 0.5, 0.05, 0.02]) * np.sin(2 * np.pi * 2 * t)
        plant.step(tau, dt)
    return np.array(err_obs), np.array(err_fd)


def test_observer_velocity_beats_finite_differences_under_noise(robot):
    sensor = Sensor(robot, seed=3)
    observer = ModelObserver(robot, 1e-3, sigma_disturbance=5.0)
    err_obs, err_fd = _open_loop(robot, robot, observer, sensor)
    rms_obs = np.sqrt(np.mean(err_obs**2, axis=0))
    rms_fd = np.sqrt(np.mean(err_fd**2, axis=0))
    assert np.all(rms_obs < 0.2 * rms_fd), (rms_obs, rms_fd)


def test_disturbance_state_removes_the_bias_of_a_wrong_model(robot):
    """Plant 20 % heavier than the model: the estimate stays unbiased thanks to d."""
    plant_robot = robot.scaled(1.2, 1.2)
    sensor = Sensor(robot, sigma=0.0, quantization=0.0, seed=0)
    observer = ModelObserver(robot, 1e-3, sigma_disturbance=30.0)
    err_obs, _ = _open_loop(robot, plant_robot, observer, sensor, n=800)
    assert np.abs(err_obs[-100:].mean(axis=0)).max() < 2e-3
    assert np.abs(observer.d[0]) > 0.1  # the carriage's model error was seen (m/s²)


def test_observed_law_matches_inner_law_on_exact_noise_free_state(robot):
    inner = make_law("hierarchical", robot)
    law = ObservedLaw(make_law("hierarchical", robot), ModelObserver(robot, 1e-3))
    q = np.array([0.0, np.pi / 4, -np.pi / 2, 0.0, 0.0])
    ref = trocar.control.Reference.fixed(
        robot.tip_position(q) + 0.001, robot.tip_position(q) + [0, 0, 0.12]
    )
    out_a = law.compute(q, np.zeros(5), ref)
    out_b = inner.compute(q, np.zeros(5), ref)
    np.testing.assert_allclose(out_a.tau, out_b.tau, rtol=1e-12)
    assert law.name == "hierarchical+observer"
    # default disturbance rate: the same tracking index σ_d T² / σ_m on every joint
    obs = law.parameters()["observer"]
    index = np.array(obs["sigma_disturbance"]) * 1e-6 / np.array(obs["sigma_measurement"])
    np.testing.assert_allclose(index, 0.1)
    assert obs["sigma_disturbance"][0] == pytest.approx(1.0)  # prismatic: 1e-5 m encoders


def test_bad_observer_options_are_clear(robot):
    with pytest.raises(trocar.ConfigurationError, match="sigma_disturbance"):
        ModelObserver(robot, 1e-3, sigma_disturbance=0.0)
    with pytest.raises(trocar.ConfigurationError, match="period"):
        ModelObserver(robot, -1.0)
    with pytest.raises(trocar.ConfigurationError, match="prediction"):
        ModelObserver(robot, 1e-3, prediction="rk45")


def test_midpoint_prediction_is_more_accurate_than_euler(robot):
    """Noise-free, exact model, fast motion: the innovation (what the prediction missed, which the
    disturbance state must absorb) is smaller with the midpoint prediction."""
    q = np.array([0.0, np.pi / 4, -np.pi / 2, 0.3, -0.2])
    qd = np.array([0.2, 1.5, -1.2, 2.0, 1.0])
    tau = robot.gravity(q) + np.array([30.0, 5.0, -2.0, 1.0, 0.5])
    plant = PinocchioPlant(robot, dt=1e-5)
    plant.reset(q, qd)
    plant.step(tau, 1e-3)
    q1, _ = plant.state()
    missed = {}
    for prediction in ("euler", "midpoint"):
        obs = ModelObserver(robot, 1e-3, prediction=prediction)
        obs.update(q, None, qd_initial=qd)
        obs.update(q1, tau)
        missed[prediction] = np.abs(obs.innovation).max()
    assert 0 < missed["midpoint"] < 0.2 * missed["euler"], missed


def test_the_observer_noise_defaults_are_the_reference_encoders():
    """The observer's default measurement noise is the sensor's Gaussian noise and quantization
    in quadrature (two constants with two names: the sensor's σ is not the observer's)."""
    import math

    from trocar.control import observer
    from trocar.sim import sensors

    rev = math.hypot(sensors.REVOLUTE_SIGMA, sensors.REVOLUTE_QUANTIZATION / math.sqrt(12))
    pri = math.hypot(sensors.PRISMATIC_SIGMA, sensors.PRISMATIC_QUANTIZATION / math.sqrt(12))
    assert observer.MEASUREMENT_SIGMA_REVOLUTE == float(f"{rev:.3g}")
    assert observer.MEASUREMENT_SIGMA_PRISMATIC == float(f"{pri:.2g}")
    assert not hasattr(observer, "REVOLUTE_SIGMA")


def test_around_a_zoh_law_the_midpoint_is_where_that_law_ran(robot):
    """``ObservedLaw(ZohCompensated(law))``: the observer's midpoint acceleration is taken at the
    state the inner law ran at on the previous tick, under the torque applied (after the
    disturbance compensation), and that state is its own midpoint up to O(T² (Δq̈ + d))."""
    from trocar.control.zoh import ZohCompensated

    T = 1e-3
    calls = []
    fd = robot.forward_dynamics

    class Recorded:
        """The robot, its forward dynamics' arguments recorded (the observer's model)."""

        def __getattr__(self, name):
            return getattr(robot, name)

        def forward_dynamics(self, q, qd, tau, with_friction=True):
            calls.append((np.array(q), np.array(qd), np.array(tau)))
            return fd(q, qd, tau, with_friction=with_friction)

    observer = ModelObserver(Recorded(), T)
    zoh = ZohCompensated(make_law("hierarchical", robot), T)
    law = ObservedLaw(zoh, observer, compensate_disturbance=True)
    q0 = np.array([0.0, np.pi / 4, -np.pi / 2, 0.0, 0.0])
    ref = trocar.control.Reference.fixed(
        robot.tip_position(q0) + [0.002, -0.001, 0.001], robot.tip_position(q0) + [0, 0, 0.12]
    )
    plant = PinocchioPlant(robot, dt=1e-4)
    plant.reset(q0, np.zeros(5))
    sensor = Sensor(robot, seed=1)
    sensor.reset(T, q0, np.zeros(5))
    compensated = False
    tau_applied = tau_law = tau_held = None  # of the previous tick
    for k in range(20):
        meas = sensor.measure(*plant.state())
        q_hat, qd_hat, d = observer.q, observer.qd.copy(), observer.d.copy()
        q_s, qd_s = zoh.last_mid_state if k > 0 else (None, None)
        held_now = zoh._tau_prev  # the torque of this tick's zero-order-hold prediction
        calls.clear()
        tau = law.compute(meas.q, meas.qd, ref).tau
        if k > 0:
            (q_a, qd_a, tau_a), (q_m, qd_m, tau_m) = calls
            np.testing.assert_array_equal(q_a, q_hat)
            np.testing.assert_array_equal(q_m, q_s)
            np.testing.assert_array_equal(qd_m, qd_s)
            np.testing.assert_array_equal(tau_m, tau_applied)
            compensated = compensated or not np.array_equal(tau_applied, tau_law)
            # the observer's own midpoint, and how far the law's is from it
            acc0 = fd(q_hat, qd_hat, tau_applied)
            a_prev = np.zeros(5) if tau_held is None else fd(q_hat, qd_hat, tau_held)
            own_q = q_hat + 0.5 * T * qd_hat + 0.125 * T * T * (acc0 + d)
            own_qd = qd_hat + 0.5 * T * (acc0 + d)
            np.testing.assert_allclose(
                q_s - own_q, 0.125 * T * T * (a_prev - acc0 - d), rtol=0, atol=1e-15
            )
            np.testing.assert_allclose(
                qd_s - own_qd, 0.5 * T * (a_prev - acc0 - d), rtol=0, atol=1e-12
            )
        tau_held = held_now  # None on the first tick: q̈ = 0
        tau_law = zoh._tau_prev  # the law's torque, before the compensation
        tau_applied = tau.copy()
        plant.step(tau, T)
    assert compensated  # the applied torque was the compensated one, not the law's


def test_the_online_compensation_is_nil_on_an_exact_model_and_not_on_a_wrong_one(monkeypatch):
    """The disturbance compensation (the online method of ``--law recommended``) learns only
    model error: on the exact model with ideal encoders its estimate stays at the discretisation
    level over a run; on a 20 % heavier plant it is large, and so is the torque it adds."""
    import trocar.experiment as experiment
    from trocar.experiment import RunConfig, law_variant, run_experiment

    build, update = experiment.build_law, ModelObserver.update
    laws: list[ObservedLaw] = []
    seen: list[float] = []

    def capture(config: RunConfig, robot: trocar.Robot) -> ObservedLaw:
        law = build(config, robot)
        assert isinstance(law, ObservedLaw)
        laws.append(law)
        return law

    def record(self: ModelObserver, *args: object, **kwargs: object) -> object:
        out = update(self, *args, **kwargs)  # type: ignore[arg-type]
        seen.append(float(np.abs(self.d).max()))
        return out

    monkeypatch.setattr(experiment, "build_law", capture)
    monkeypatch.setattr(ModelObserver, "update", record)

    def peak(config: RunConfig) -> tuple[float, float]:
        """(max |d̂| over the run [m/s², rad/s²], max |A(q̂) d̄| at the end / max |τ|)."""
        laws.clear()
        seen.clear()
        result = run_experiment(config)
        assert result.diverged is None
        law = laws[0]
        q_hat = law.observer.q
        assert q_hat is not None
        compensation = law.robot.mass_matrix(q_hat) @ law._d_filtered
        return max(seen), float(np.abs(compensation).max() / np.abs(result.log.tau).max())

    base = RunConfig(path="line", noise="ideal", duration=0.4, **law_variant("recommended"))
    d_exact, comp_exact = peak(base)
    heavier = {**base.as_dict(), "mass_scale": 1.2, "inertia_scale": 1.2}
    d_wrong, comp_wrong = peak(RunConfig(**heavier))
    assert d_exact < 1e-3 and comp_exact < 1e-6
    assert d_wrong > 100 * d_exact and d_wrong > 0.1
    assert comp_wrong > 1e3 * comp_exact and comp_wrong > 1e-3


def test_around_a_zoh_law_the_observer_needs_the_same_period(robot):
    from trocar.control.zoh import ZohCompensated
    from trocar.errors import ConfigurationError

    inner = ZohCompensated(make_law("hierarchical", robot), 2e-3)
    with pytest.raises(ConfigurationError, match="period"):
        ObservedLaw(inner, ModelObserver(robot, 1e-3))
    ObservedLaw(ZohCompensated(make_law("hierarchical", robot), 1e-3), ModelObserver(robot, 1e-3))
