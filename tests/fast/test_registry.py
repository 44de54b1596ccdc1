"""Every registered fast law against its straightforward twin, parametrised over the registry
(a new fast law is checked without editing this file): the same torque to 1e-9, both fast entry
points, the compiled loop, the constants packed as their layout declares."""

from __future__ import annotations

import numpy as np
import pytest

from tests.fast.parity import assert_same_torque
from trocar.control.registry import law_names, make_law
from trocar.errors import ConfigurationError
from trocar.experiment import build_trocar_motion
from trocar.fast.base import FastLaw
from trocar.fast.constants import JOINTS, ConstantLayout, Field
from trocar.fast.loop import simulate_fast
from trocar.fast.plant import FastChainPlant
from trocar.fast.registry import (
    FAST_LAWS,
    LawSpec,
    fast_law_names,
    fast_law_spec,
    make_fast_law,
    register_fast_law,
)
from trocar.scenario import reference_scenario
from trocar.sim.loop import simulate

NAMES = fast_law_names()
OPTIONS = [
    {},
    {"friction_compensation": True, "tau_limit": "robot"},
    {"tau_limit": 5.0},
    {"singularity_damping": 1.0},
]
"""Options every law takes; law-specific ones are in test_decoupling.py and
test_trocar_laws.py."""


def test_every_fast_law_is_a_law():
    assert NAMES, "no fast law registered"
    assert set(NAMES) <= set(law_names())


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("options", OPTIONS, ids=lambda o: ",".join(o) or "default")
def test_same_torque_as_straightforward_law(robot, name, options):
    try:
        make_law(name, robot, **options)
    except ConfigurationError as exc:
        if "bad options" not in str(exc):
            raise
        pytest.skip(f"{name} takes no {sorted(options)}")
    saturated = assert_same_torque(name, robot, options)
    if options.get("tau_limit") == 5.0:
        assert saturated > 0, "the saturation case must saturate"


@pytest.mark.parametrize("name", NAMES)
def test_fast_law_is_built_from_its_spec(d2m2, name):
    spec = fast_law_spec(name)
    law = make_fast_law(name, d2m2, tau_limit="robot")
    assert isinstance(law, FastLaw) and law.name == name
    assert law.parameters() == {
        **make_law(name, d2m2, tau_limit="robot").parameters(),
        "implementation": law.implementation,
    }
    kernels = spec.kernels()
    assert law.step_at_address == kernels.step_at.address
    # every field of the layout holds the straightforward law's value, the rest is zero
    K = law._K
    covered = np.zeros(K.shape[0], dtype=bool)
    for field in (*spec.constants.fixed, *spec.constants.per_joint):
        where = spec.constants.span(field.name, d2m2.nq)
        value = field.value(law.reference)
        expected = 0.0 if value is None else np.asarray(value, dtype=float).ravel()
        np.testing.assert_array_equal(K[where], np.broadcast_to(expected, K[where].shape))
        assert not covered[where].any(), f"{field.name} overlaps another field"
        covered[where] = True
    assert covered.all()


@pytest.fixture(scope="module")
def helix(d2m2):
    sc = reference_scenario(d2m2)
    return sc, sc.path("helix"), build_trocar_motion("fixed", sc.p_tr)


@pytest.mark.parametrize("name", NAMES)
def test_compiled_loop_runs_every_registered_law(d2m2, helix, name):
    """``simulate_fast`` calls the spec's kernel (by its address): the same run as the
    straightforward law in the Python loop on the same plant."""
    sc, path, motion = helix
    common = dict(q_guess=sc.q_nom, max_steps=150)
    fast = simulate_fast(make_fast_law(name, d2m2, tau_limit=d2m2.tau_max),
                         FastChainPlant(d2m2), path, motion, **common)  # fmt: skip
    slow = simulate(make_law(name, d2m2, tau_limit=d2m2.tau_max), FastChainPlant(d2m2), path,
                    motion, **common)  # fmt: skip
    assert fast.log.n == slow.log.n == 150
    for field in ("tau", "tau_unsaturated", "q", "qd"):
        a, b = getattr(fast.log, field), getattr(slow.log, field)
        assert float(np.max(np.abs(a - b))) <= 1e-9 * float(np.max(np.abs(b))), field


def test_a_fast_law_needs_a_straightforward_twin():
    with pytest.raises(ConfigurationError, match="no straightforward law"):
        register_fast_law(LawSpec("no-such-law", "trocar.fast.kernels.decoupling:decoupling_step"))
    with pytest.raises(ConfigurationError, match="already registered"):
        register_fast_law(FAST_LAWS["hierarchical"])
    assert "no-such-law" not in fast_law_names()


@pytest.mark.parametrize(
    "kernel, match",
    [
        ("trocar.fast.kernels.decoupling", "must read"),
        ("trocar.fast.kernels.decoupling:", "must read"),
        ("trocar.fast.kernels.nope:decoupling_step", "cannot import"),
        ("trocar.fast.kernels.decoupling:nope_step", "nope_step, nope_step_at"),
        ("trocar.fast.kernels.dynamics:chain_terms", "chain_terms_at, CONSTANTS"),
    ],
)
def test_bad_kernel_ids_say_what_is_wrong(d2m2, kernel, match):
    with pytest.raises(ConfigurationError, match=match):
        LawSpec("hierarchical", kernel).make(d2m2)


def test_constant_layout_offsets_follow_the_declaration():
    layout = ConstantLayout(
        "Toy",
        Field("a", 3, lambda law: law["a"]),
        Field("lim", JOINTS, lambda law: law["lim"]),
        Field("flag", 1, lambda law: law["flag"]),
        Field("q0", JOINTS, lambda law: law["q0"]),
    )
    ix = layout.index
    assert (ix.a, ix.flag, ix.joints, ix.lim, ix.q0) == (0, 3, 4, 0, 1)
    assert layout.size(5) == 4 + 2 * 5
    K = layout.pack({"a": 2.0, "lim": [1, 2, 3, 4, 5], "flag": True, "q0": None}, 5)
    np.testing.assert_array_equal(K, [2, 2, 2, 1, 1, 2, 3, 4, 5, 0, 0, 0, 0, 0])
    assert K[ix.joints + ix.lim * 5 + 4] == 5.0
    with pytest.raises(ConfigurationError, match="field 'lim': expected 5 values"):
        layout.pack({"a": 0.0, "lim": [1, 2], "flag": 0, "q0": None}, 5)


def test_constant_layout_refuses_a_repeated_field():
    with pytest.raises(ConfigurationError, match="fields \\['a'\\] repeated"):
        ConstantLayout("Bad", Field("a", 1, float), Field("a", 2, float))


@pytest.mark.parametrize(
    "name, size", [("joints", 1), ("index", 1), ("_x", 1), ("a b", 1), ("a", 0), ("a", "n")]
)
def test_constant_field_names_and_sizes_are_checked(name, size):
    with pytest.raises(ConfigurationError, match=repr(name) if name != "a" else "size"):
        Field(name, size, float)
