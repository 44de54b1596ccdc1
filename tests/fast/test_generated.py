"""The generated dynamics inside the compiled loop (``trocar.fast.generated``) against the chain
kernels it replaces, and its C entry point against the generated function it wraps."""

from __future__ import annotations

import ctypes

import numpy as np
import pytest

from trocar.fast.generated import ENVIRONMENT, dynamics_terms_address, enabled
from trocar.fast.plant import FastChainPlant
from trocar.symbolic.cache import compiled_model


def test_the_entry_point_writes_what_the_generated_function_and_pinocchio_give(chain7):
    """``dynamics_terms_at`` called through its address (as the loop calls it) on a random chain
    with a prismatic joint and arbitrary twists: [A; b + g] equal to the generated function and,
    to round-off, to Pinocchio's CRBA and nonlinear effects."""
    module, _ = compiled_model(chain7)
    entry = ctypes.CFUNCTYPE(None, *[ctypes.POINTER(ctypes.c_double)] * 3)(
        dynamics_terms_address(chain7)
    )
    rng = np.random.default_rng(4)
    n = chain7.nq
    for _ in range(5):
        q = rng.uniform(chain7.q_min, chain7.q_max)
        qd = rng.normal(size=n)
        out = np.full((n + 1, n), np.nan)
        ptr = ctypes.POINTER(ctypes.c_double)
        entry(q.ctypes.data_as(ptr), qd.ctypes.data_as(ptr), out.ctypes.data_as(ptr))
        np.testing.assert_array_equal(out, module.dynamics_terms(q, qd))
        ref = np.vstack([chain7.mass_matrix(q), chain7.nonlinear_effects(q, qd)])
        np.testing.assert_allclose(out, ref, rtol=0, atol=1e-12 * np.abs(ref).max())


@pytest.fixture(autouse=True)
def _switch_on(monkeypatch):
    """Every test here starts with the generated dynamics on, whatever the environment says."""
    monkeypatch.delenv(ENVIRONMENT, raising=False)


def test_the_environment_switch_turns_it_off(monkeypatch, chain7):
    assert enabled()
    assert dynamics_terms_address(chain7) != 0
    assert dynamics_terms_address(None) == 0  # no robot: the chain kernels, switch on or off
    monkeypatch.setenv(ENVIRONMENT, "0")
    assert not enabled()
    assert dynamics_terms_address(chain7) == 0


@pytest.mark.parametrize("plant", ["pinocchio", "mujoco"])
def test_generated_and_chain_kernel_dynamics_give_the_same_run(monkeypatch, plant):
    """The best law with every wrapper that predicts with the model (observer, disturbance
    compensation, zero-order hold) under noise and a 20 % heavier plant, once on the generated
    dynamics and once on the chain kernels: the same run to round-off, and the log says which."""
    from trocar.experiment import RunConfig, run_experiment

    config = RunConfig(
        path="circle", law="hierarchical", observer="auto", observer_compensation=True,
        zoh_compensation=True, noise="noisy+filter", seed=5, mass_scale=1.2, inertia_scale=1.2,
        plant=plant, duration=0.4, fast=True,
    )  # fmt: skip
    generated = run_experiment(config)
    monkeypatch.setenv(ENVIRONMENT, "0")
    chain = run_experiment(config)
    used = generated.log.metadata["forward_dynamics"]
    assert used["observer"].startswith("generated")
    assert used["zero_order_hold"].startswith("generated")
    # the heavier plant is not the controller's model: its RK4 keeps the chain kernels
    assert used.get("plant", "chain kernels") == "chain kernels"
    assert ("plant" in used) == (plant == "pinocchio")
    assert set(chain.log.metadata["forward_dynamics"].values()) == {"chain kernels"}
    scale = np.abs(chain.log.tau).max()
    np.testing.assert_allclose(generated.log.tau, chain.log.tau, rtol=0, atol=1e-10 * scale)
    assert not np.array_equal(generated.log.tau, chain.log.tau)  # two computations, not one


def test_the_chain_plant_names_its_dynamics(chain7, monkeypatch):
    assert (
        "generated"
        in FastChainPlant(chain7, generated_dynamics=True).describe()["forward_dynamics"]
    )
    assert "chain kernels" in FastChainPlant(chain7).describe()["forward_dynamics"]
    monkeypatch.setenv(ENVIRONMENT, "0")
    assert (
        "chain kernels"
        in FastChainPlant(chain7, generated_dynamics=True).describe()["forward_dynamics"]
    )


def test_the_twin_plant_takes_the_generated_model_only_when_it_runs_the_controllers():
    """The choice depends on the configuration, never on what the cache holds: the controller's
    own model (generated for its observer anyway) is; a scaled plant, met once, is not."""
    from trocar.experiment import RunConfig, run_experiment

    base = RunConfig(path="line", law="hierarchical", duration=0.05, fast=True)
    own = run_experiment(base).log.metadata["forward_dynamics"]
    scaled = run_experiment(RunConfig(**{**base.as_dict(), "mass_scale": 1.1}))
    assert own == {"plant": "generated (trocar.symbolic dynamics_terms)"}
    assert scaled.log.metadata["forward_dynamics"] == {"plant": "chain kernels"}


def test_a_cache_that_cannot_be_written_falls_back_on_the_chain_kernels(monkeypatch):
    """The generated model cannot be written (here: the cache refuses with PermissionError): a
    warning that names the cache folder and says how to fix it, address 0 (the chain kernels), and
    the run goes on, its log saying which dynamics ran."""
    import trocar
    import trocar.symbolic.cache as cache
    from trocar.experiment import RunConfig, run_experiment
    from trocar.fast.generated import GeneratedDynamicsWarning

    def refuse(robot, numba=True):
        raise PermissionError(13, "Permission denied", str(cache.cache_folder(robot)))

    monkeypatch.setattr(cache, "compiled_model", refuse)
    robot = trocar.load_robot("d2m2")
    with pytest.warns(GeneratedDynamicsWarning, match="TROCAR_CACHE"):
        assert dynamics_terms_address(robot) == 0
    config = RunConfig(path="line", law="hierarchical", observer="auto", duration=0.1, fast=True)
    with pytest.warns(GeneratedDynamicsWarning):
        result = run_experiment(config)
    assert set(result.log.metadata["forward_dynamics"].values()) == {"chain kernels"}
    assert result.diverged is None
