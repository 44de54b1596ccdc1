"""The settle phase: the controller engaged before the path (RunConfig.settle_s)."""

import numpy as np
import pytest

from trocar.errors import ConfigurationError
from trocar.experiment import RunConfig, build_law, run_experiment
from trocar.paths import DelayedPath, line_path
from trocar.robot import load_robot
from trocar.sim.metrics import compute_metrics
from trocar.trocar_motion import BreathingTrocar, DelayedTrocar


def test_delayed_path_holds_the_start_then_follows_the_inner_path():
    inner = line_path((0.0, 0.0, 0.0), (1.0, 0.0, 0.0), 0.1, 0.16, 0.25)
    path = DelayedPath(inner, 0.3)
    assert path.total_duration == pytest.approx(inner.total_duration + 0.3)
    t = np.linspace(0.0, 0.29, 7)  # the trapezoid accelerates from t = 0 (0.3 here) on
    held = path.sample_many(t)
    np.testing.assert_allclose(held.position, np.tile(inner.start, (7, 1)), atol=0)
    assert np.all(held.velocity == 0) and np.all(held.acceleration == 0)
    t2 = np.linspace(0.3, path.total_duration, 50)
    a, b = path.sample_many(t2), inner.sample_many(t2 - 0.3)
    for x, y in zip(a, b, strict=True):
        np.testing.assert_allclose(x, y, atol=1e-15)
    np.testing.assert_allclose(path.end, inner.end)
    with pytest.raises(ConfigurationError, match="settle delay"):
        DelayedPath(inner, -0.1)


def test_delayed_trocar_shifts_the_motion():
    inner = BreathingTrocar((0.1, 0.2, 0.3), amplitude=0.005, frequency=0.25)
    moved = DelayedTrocar(inner, 0.5)
    for t in (0.5, 0.9, 2.0):
        np.testing.assert_allclose(moved.position(t), inner.position(t - 0.5))
        np.testing.assert_allclose(moved.velocity(t), inner.velocity(t - 0.5))
    assert not moved.is_fixed
    # during the settle phase a breathing trocar keeps breathing, phase-shifted
    np.testing.assert_allclose(moved.position(0.1), inner.position(-0.4))
    assert abs(moved.position(0.1)[2] - inner.p0[2]) > 1e-4
    with pytest.raises(ConfigurationError, match="settle delay"):
        DelayedTrocar(inner, float("nan"))


def test_settle_config_is_validated():
    with pytest.raises(ConfigurationError, match="settle_s"):
        RunConfig(settle_s=-1.0)
    with pytest.raises(ConfigurationError, match="observer_tracking_index"):
        RunConfig(observer_tracking_index=0.0)
    with pytest.raises(ConfigurationError, match="observer_cutoff_hz"):
        RunConfig(observer_cutoff_hz=float("inf"))
    with pytest.raises(ConfigurationError, match="whole number of control periods"):
        RunConfig(settle_s=0.0005)
    with pytest.raises(ConfigurationError, match="needs observer = 'auto'"):
        RunConfig(observer_tracking_index=0.3)
    with pytest.raises(ConfigurationError, match="needs observer_compensation"):
        RunConfig(observer="auto", observer_cutoff_hz=5.0)


def test_observer_options_reach_the_law():
    robot = load_robot("d2m2")
    law = build_law(
        RunConfig(
            observer="auto",
            observer_compensation=True,
            observer_tracking_index=0.3,
            observer_cutoff_hz=5.0,
        ),
        robot,
    )
    default = build_law(RunConfig(observer="auto", observer_compensation=True), robot)
    assert law.compensation_cutoff_hz == 5.0
    # σ_d = λ σ_m / T²: three times the default tracking index, three times σ_d
    np.testing.assert_allclose(
        law.observer.sigma_disturbance, 3.0 * default.observer.sigma_disturbance
    )


def test_settle_phase_is_logged_but_left_out_of_the_metrics():
    """Engaged 0.2 s early with 20 % heavier links: the engagement transient falls in the settle
    phase, so the path's metrics are far below the whole log's, and they equal the metrics of the
    log's path part computed independently."""
    base = RunConfig(path="line", mass_scale=1.2, inertia_scale=1.2, law="hierarchical",
                     law_options={"friction_compensation": True}, plant_dt=1e-3, duration=0.6,
                     observer="auto", observer_compensation=True)  # fmt: skip
    settled = run_experiment(RunConfig(**{**base.as_dict(), "settle_s": 0.2}))
    plain = run_experiment(base)
    assert settled.diverged is None and plain.diverged is None
    log = settled.log
    t = np.asarray(log.t)
    assert (
        log.n == 801
    )  # 200 settle ticks + the 0.6 s path cap (601 ticks): the cap counts path time
    assert log.metadata["metrics_from_s"] == 0.2
    x_d = np.asarray(log.x_d)
    np.testing.assert_allclose(x_d[t < 0.2], np.tile(x_d[0], (int(np.sum(t < 0.2)), 1)))
    whole = compute_metrics(log, from_s=0.0)
    # a reloaded log gives the run's own metrics by default (its metrics_from_s)
    assert compute_metrics(log).tracking_error_max_m == settled.metrics.tracking_error_max_m
    m = settled.metrics
    assert m.n_samples == int(np.sum(t >= 0.2 - 1e-9))
    e = np.asarray(log.e)
    assert m.tracking_error_max_m == pytest.approx(e[t >= 0.2 - 1e-9].max())
    # the engagement transient of the wrong gravity model is in the settle phase
    assert whole.tracking_error_max_m > 3 * m.tracking_error_max_m
    assert plain.metrics.tracking_error_max_m > 3 * m.tracking_error_max_m


def test_metrics_window_errors():
    r = run_experiment(RunConfig(path="line", plant_dt=1e-3, duration=0.05))
    with pytest.raises(ConfigurationError, match="no tick at or after"):
        compute_metrics(r.log, from_s=10.0)


def test_a_run_that_diverges_in_the_settle_phase_has_no_path_metrics():
    """The literal reading of eq. (15) diverges within ~1 s on D2M2 (docs/results): with a 5 s
    settle phase it stops before the path starts; the log is kept, there are no path metrics."""
    r = run_experiment(
        RunConfig(path="line", law="decoupling-literal", plant_dt=1e-3, settle_s=5.0)
    )
    assert r.diverged is not None and r.diverged.time_s < 5.0
    assert r.metrics is None and r.log.n > 0
