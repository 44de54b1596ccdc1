"""The fast closed loop against the straightforward one: same plant, sensor and seed, the
straightforward law in ``trocar.sim.simulate`` and the fast law in ``simulate_fast``; the logs and
metrics must agree to round-off, divergences must be the same events with the same words."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from trocar.control.registry import make_law
from trocar.errors import ConfigurationError
from trocar.experiment import build_trocar_motion
from trocar.fast.loop import simulate_fast, supports
from trocar.fast.plant import FastChainPlant
from trocar.fast.registry import make_fast_law
from trocar.scenario import reference_scenario
from trocar.sim.log import load_log
from trocar.sim.loop import simulate
from trocar.sim.mujoco_plant import MujocoPlant
from trocar.sim.pinocchio_plant import PinocchioPlant
from trocar.sim.sensors import Sensor

FIELDS = ("q", "qd", "q_measured", "qd_measured", "tau", "tau_unsaturated", "x", "x_measured",
          "D", "D_measured", "e")  # fmt: skip
METRICS = ("tracking_error_max_m", "tracking_error_rms_m", "trocar_distance_max_m",
           "trocar_distance_rms_m")  # fmt: skip


@pytest.fixture(scope="module")
def scenario(d2m2):
    sc = reference_scenario(d2m2)
    return sc, sc.path("helix"), build_trocar_motion("fixed", sc.p_tr)


def _mujoco(robot, dt=1e-3, integrator="rk4"):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return MujocoPlant(robot.description, dt=dt, integrator=integrator)


def _compare(fast, slow, rtol=1e-9):
    # the literal reading of eq. (15) with noise runs q1 into its limit: the same event in both
    assert (fast.diverged is None) == (slow.diverged is None)
    if fast.diverged is not None:
        assert fast.diverged == slow.diverged
    assert fast.log.n == slow.log.n
    for name in FIELDS:
        a, b = getattr(fast.log, name), getattr(slow.log, name)
        scale = max(float(np.max(np.abs(b))), 1e-12)
        assert float(np.max(np.abs(a - b))) <= rtol * scale, name
    np.testing.assert_array_equal(fast.log.n_saturated, slow.log.n_saturated)
    np.testing.assert_array_equal(fast.log.t, slow.log.t)
    np.testing.assert_array_equal(fast.log.x_d, slow.log.x_d)
    for k in METRICS:
        assert getattr(fast.metrics, k) == pytest.approx(getattr(slow.metrics, k), rel=rtol)
    np.testing.assert_allclose(fast.metrics.peak_torque, slow.metrics.peak_torque, rtol=rtol)
    np.testing.assert_allclose(
        fast.metrics.torque_increment_rms, slow.metrics.torque_increment_rms, rtol=1e-7
    )
    assert fast.metrics.saturation_count == slow.metrics.saturation_count
    np.testing.assert_allclose(fast.q_final, slow.q_final, rtol=0, atol=1e-9)


@pytest.mark.parametrize(
    "law_name, noise",
    [
        ("decoupling-compensated", "ideal"),
        ("decoupling-literal", "noisy"),
        ("hierarchical", "noisy+filter"),
        ("augmented", "noisy+filter-first-order"),
        ("damped-posture", "noisy-true-velocity"),
    ],
)
def test_mujoco_fast_loop_equals_straightforward_loop(d2m2, scenario, law_name, noise):
    sc, path, motion = scenario

    def sensor():
        if noise == "ideal":
            return None
        kw = {"seed": 7}
        if noise.startswith("noisy+filter"):
            kw["filter_cutoff_hz"] = 50.0
            kw["filter"] = "first-order" if noise.endswith("first-order") else "butterworth2"
        if noise == "noisy-true-velocity":
            kw["velocity"] = "true"
        return Sensor(d2m2, **kw)

    plant = _mujoco(d2m2)
    common = dict(q_guess=sc.q_nom, max_steps=400)
    fast_law = make_fast_law(law_name, d2m2, tau_limit=d2m2.tau_max)
    slow_law = make_law(law_name, d2m2, tau_limit=d2m2.tau_max)
    fast = simulate_fast(fast_law, plant, path, motion, sensor=sensor(), **common)
    slow = simulate(slow_law, plant, path, motion, sensor=sensor(), **common)
    _compare(fast, slow)
    if noise != "ideal":  # the noise really is in the loop
        assert np.max(np.abs(fast.log.q_measured - fast.log.q)) > 1e-6
    assert np.all(fast.log.compute_time_s > 0)
    assert fast.log.metadata["loop"].startswith("trocar.fast.loop")


def test_substeps_in_the_engine_and_a_second_run_repeats(d2m2, scenario):
    sc, path, motion = scenario
    plant = _mujoco(d2m2, dt=2e-4)
    law = make_fast_law("decoupling-compensated", d2m2, tau_limit=d2m2.tau_max)
    common = dict(q_guess=sc.q_nom, max_steps=200)
    a = simulate_fast(law, plant, path, motion, **common)
    assert plant.time == pytest.approx(200 * 1e-3, rel=1e-12)
    b = simulate_fast(law, plant, path, motion, **common)
    np.testing.assert_array_equal(a.log.tau, b.log.tau)
    slow = simulate(make_law("decoupling-compensated", d2m2, tau_limit=d2m2.tau_max), plant,
                    path, motion, **common)  # fmt: skip
    _compare(a, slow)


def test_chain_plant_equals_pinocchio_plant_in_the_loop(d2m2, scenario):
    """The compiled RK4 on the kernels' dynamics (published parameters) against PinocchioPlant
    (ABA) with the straightforward law and loop: the same run to round-off."""
    sc, path, motion = scenario
    common = dict(q_guess=sc.q_nom, max_steps=300)
    fast = simulate_fast(
        make_fast_law("hierarchical", d2m2, tau_limit=d2m2.tau_max),
        FastChainPlant(d2m2, dt=1e-4), path, motion, sensor=Sensor(d2m2, seed=3), **common,
    )  # fmt: skip
    slow = simulate(
        make_law("hierarchical", d2m2, tau_limit=d2m2.tau_max),
        PinocchioPlant(d2m2, dt=1e-4), path, motion, sensor=Sensor(d2m2, seed=3), **common,
    )  # fmt: skip
    _compare(fast, slow, rtol=1e-8)


def test_chain_plant_step_matches_pinocchio_plant_with_coulomb(chain7):
    """Open loop on a random chain with Coulomb friction (smoothed), gravity off-axis."""
    rng = np.random.default_rng(2)
    q0 = rng.uniform(chain7.q_min, chain7.q_max) * 0.5
    qd0 = rng.normal(size=chain7.nq)
    a, b = FastChainPlant(chain7, dt=1e-4), PinocchioPlant(chain7, dt=1e-4)
    for p in (a, b):
        p.reset(q0, qd0)
    for _ in range(50):
        tau = rng.normal(scale=5.0, size=chain7.nq)
        a.step(tau, 1e-3)
        b.step(tau, 1e-3)
    qa, va = a.state()
    qb, vb = b.state()
    np.testing.assert_allclose(qa, qb, rtol=0, atol=1e-10)
    np.testing.assert_allclose(va, vb, rtol=0, atol=1e-8)
    assert a.time == pytest.approx(b.time)
    assert np.max(np.abs(qa - q0)) > 1e-3  # it moved


@pytest.mark.parametrize("case", ["runaway", "limit", "runaway-go-on"])
def test_divergence_same_event_same_words(d2m2, scenario, case, tmp_path):
    sc, path, motion = scenario
    kw = dict(q_guess=sc.q_nom, max_steps=300)
    if case.startswith("runaway"):
        kw["runaway_factor"] = 1e-3  # the first tick that moves at all has run away
        kw["stop_on_divergence"] = case == "runaway"
    else:  # joint 2 starts at its upper limit, moving outwards
        from trocar.paths import solve_start_configuration

        q0 = np.array(solve_start_configuration(d2m2, path.sample(0.0).position, sc.p_tr,
                                                sc.q_nom), dtype=float)  # fmt: skip
        q0[1] = d2m2.q_max[1] - 1e-4
        qd0 = np.zeros(d2m2.nq)
        qd0[1] = 0.5 * d2m2.qd_max[1]
        kw.update(q0=q0, qd0=qd0, limit_margin=0.0)
    runs = []
    for fast in (True, False):
        law = (make_fast_law if fast else make_law)("decoupling-compensated", d2m2)
        sim = simulate_fast if fast else simulate
        runs.append(sim(law, _mujoco(d2m2), path, motion, log_path=tmp_path / f"{fast}.npz", **kw))
    fast, slow = runs
    kind = "limit" if case == "limit" else "runaway"
    assert fast.diverged is not None and slow.diverged is not None
    assert fast.diverged.kind == slow.diverged.kind == kind
    assert fast.diverged.step == slow.diverged.step
    assert fast.diverged.reason == slow.diverged.reason
    assert fast.log.n == slow.log.n
    assert fast.log.metadata["divergence"]["kind"] == kind
    assert load_log(fast.log_path).n == fast.log.n
    if case == "runaway-go-on":
        assert fast.log.n == 300  # recorded, went on
    else:
        assert fast.log.n == fast.diverged.step < 300


def test_refuses_what_it_does_not_model(d2m2, scenario):
    sc, path, motion = scenario
    slow_law = make_law("decoupling-compensated", d2m2)
    fast_law = make_fast_law("decoupling-compensated", d2m2)
    with pytest.raises(ConfigurationError, match="fast law"):
        simulate_fast(slow_law, _mujoco(d2m2), path, motion, q_guess=sc.q_nom, max_steps=5)
    with pytest.raises(ConfigurationError, match="PinocchioPlant"):
        simulate_fast(fast_law, PinocchioPlant(d2m2), path, motion, q_guess=sc.q_nom, max_steps=5)
    with pytest.raises(ConfigurationError, match="does not divide"):
        simulate_fast(fast_law, _mujoco(d2m2, dt=3e-4), path, motion, q_guess=sc.q_nom)
    assert supports(fast_law, _mujoco(d2m2)) and not supports(slow_law, _mujoco(d2m2))
    assert not supports(fast_law, PinocchioPlant(d2m2))


@pytest.mark.parametrize("plant", ["pinocchio", "mujoco"])
def test_run_experiment_fast_flag(plant):
    from trocar.experiment import RunConfig, run_experiment

    base = RunConfig(path="line", plant=plant, plant_dt=1e-3 if plant == "mujoco" else 1e-4,
                     noise="noisy+filter", seed=5, duration=0.3)  # fmt: skip
    fast = run_experiment(RunConfig(**{**base.as_dict(), "fast": True}))
    slow = run_experiment(base)
    assert fast.log.metadata["loop"].startswith("trocar.fast.loop")
    assert fast.log.metadata["config"]["fast"] is True
    _compare(fast, slow, rtol=1e-8)


OBSERVED = [
    ("hierarchical", "auto", False, False),
    ("hierarchical", "auto", True, False),
    ("decoupling-compensated", "auto", True, False),
    ("augmented", 30.0, False, False),
    ("damped-posture", "auto", True, False),
    ("decoupling-compensated", None, False, True),
    ("hierarchical", "auto", False, True),
    ("hierarchical", "auto", True, True),
]
"""(law, observer, disturbance compensation, zero-order-hold compensation)."""
CONDITIONS = {
    "ideal": {},
    "noisy+filter": {"noise": "noisy+filter", "seed": 3},
    "mass+20%": {"mass_scale": 1.2, "inertia_scale": 1.2},
    "mass-20%": {"mass_scale": 0.8, "inertia_scale": 0.8},
    "breathing": {"trocar_motion": "breathing"},
}


@pytest.mark.parametrize(("law", "observer", "dob", "zoh"), OBSERVED)
@pytest.mark.parametrize("condition", list(CONDITIONS))
def test_variants_compiled_against_python(law, observer, dob, zoh, condition):
    """``+observer``, ``+dob`` and ``+zoh`` in the compiled loop against the Python loop, every
    condition: the torque log to 1e-9 relative."""
    from trocar.experiment import RunConfig, run_experiment

    base = RunConfig(path="circle", law=law, observer=observer, observer_compensation=dob,
                     zoh_compensation=zoh, duration=0.25, **CONDITIONS[condition])  # fmt: skip
    fast = run_experiment(RunConfig(**{**base.as_dict(), "fast": True}))
    slow = run_experiment(base)
    assert fast.log.metadata["loop"].startswith("trocar.fast.loop")
    _compare(fast, slow, rtol=1e-9)


@pytest.mark.parametrize("zoh", [False, True])
def test_an_observer_on_the_mujoco_plant_compiled_against_python(zoh):
    """With the zero-order hold too: the observer's midpoint where the law ran, on both loops."""
    from trocar.experiment import RunConfig, run_experiment

    base = RunConfig(path="line", law="hierarchical", observer="auto", observer_compensation=True,
                     zoh_compensation=zoh, plant="mujoco", plant_dt=1e-3, noise="noisy+filter",
                     seed=2, duration=0.3)  # fmt: skip
    fast = run_experiment(RunConfig(**{**base.as_dict(), "fast": True}))
    slow = run_experiment(base)
    _compare(fast, slow, rtol=1e-8)


def test_batches_take_the_compiled_loop_by_default_with_the_same_results():
    """``run_batch`` (what compare, sweep and reproduce use) runs each configuration on the
    compiled loop when it has one, with the results of the straightforward loop;
    ``prefer_compiled=False`` forces the straightforward loop."""
    from trocar.experiment import RunConfig, compiled_config
    from trocar.report.batch import run_batch

    configs = [
        RunConfig(path="line", law="hierarchical", observer="auto", observer_compensation=True,
                  noise="noisy+filter", seed=1, duration=0.2),
        RunConfig(path="circle", law="decoupling-compensated", mass_scale=1.2, duration=0.2),
        RunConfig(path="line", law="decoupling-compensated", guard_d_limit=0.01, duration=0.05),
        RunConfig(path="line", law="decoupling-compensated", zoh_compensation=True, duration=0.1),
    ]  # fmt: skip
    assert compiled_config(RunConfig(law="decoupling-compensated", plant="mujoco")).fast
    assert compiled_config(RunConfig(zoh_compensation=True)).fast
    fast = run_batch(configs, workers=1, progress=False)
    slow = run_batch(configs, workers=1, progress=False, prefer_compiled=False)
    assert [r["loop"] for r in fast] == ["compiled"] * 4
    assert [r["loop"] for r in slow] == ["python"] * 4
    for a, b in zip(fast, slow, strict=True):
        assert a["config"] == b["config"]  # the row keeps the configuration asked for
        for k in METRICS:
            assert a["metrics"][k] == pytest.approx(b["metrics"][k], rel=1e-8), k


@pytest.mark.parametrize(
    ("law", "extra"),
    [
        ("decoupling-literal", {}),
        ("hierarchical", {"observer": "auto", "observer_compensation": True}),
        ("decoupling-compensated", {"zoh_compensation": True}),
    ],
)
@pytest.mark.parametrize("condition", list(CONDITIONS))
@pytest.mark.parametrize("d_limit", [2e-6, 2e-4])
def test_the_guard_trips_at_the_same_tick_on_both_loops(law, extra, condition, d_limit):
    """The same trip tick and reason (or no trip on either loop), the same hold torques."""
    from trocar.experiment import RunConfig, run_experiment

    base = RunConfig(path="line", law=law, guard_d_limit=d_limit, duration=0.6,
                     **extra, **CONDITIONS[condition])  # fmt: skip
    fast = run_experiment(RunConfig(**{**base.as_dict(), "fast": True}))
    slow = run_experiment(base)
    g_fast, g_slow = fast.log.metadata["guard"], slow.log.metadata["guard"]
    if d_limit < 1e-5:
        assert g_slow is not None, "the limit was not crossed: lower it"
    assert g_fast == g_slow
    np.testing.assert_array_equal(fast.log.holding, slow.log.holding)
    _compare(fast, slow, rtol=1e-9)
