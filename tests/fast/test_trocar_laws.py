"""The fast trocar-task laws against their straightforward implementations."""

from __future__ import annotations

import numpy as np
import pytest

from tests.fast.conftest import random_state
from trocar.control.augmented import AugmentedTrocarLaw
from trocar.control.damped_posture import DampedPostureLaw
from trocar.control.hierarchical import HierarchicalTrocarLaw
from trocar.control.law import Reference
from trocar.errors import TrocarError
from trocar.fast import FastAugmentedLaw, FastDampedPostureLaw, FastHierarchicalLaw

RTOL = 1e-9
PAIRS = [
    (HierarchicalTrocarLaw, FastHierarchicalLaw),
    (AugmentedTrocarLaw, FastAugmentedLaw),
    (DampedPostureLaw, FastDampedPostureLaw),
]
OPTIONS = [
    {},
    {"friction_compensation": True, "tau_limit": 8.0},
    {"kp": [1000.0, 2000.0, 3000.0], "kd_trocar": [20.0, 40.0], "posture_damping": 3.0},
    {"kp_posture": 5.0, "q_posture": "nominal"},
    {"singularity_damping": 1.0},
]


def _rel(a, b) -> float:
    return float(np.linalg.norm(np.asarray(a) - np.asarray(b)) / max(np.linalg.norm(b), 1e-300))


def _reference(robot, rng, q, moving: bool):
    line = robot.instrument_line(q)
    return Reference(
        robot.tip_position(q) + rng.normal(scale=0.01, size=3),
        rng.normal(scale=0.1, size=3),
        rng.normal(scale=0.5, size=3),
        line.origin_in_base + 0.6 * line.length * line.direction_in_base
        + rng.normal(scale=0.005, size=3),
        rng.normal(scale=0.02, size=3) if moving else None,
    )  # fmt: skip


@pytest.mark.parametrize("slow_cls,fast_cls", PAIRS, ids=lambda c: getattr(c, "__name__", ""))
@pytest.mark.parametrize("options", OPTIONS, ids=lambda o: ",".join(o) or "default")
def test_same_torque_as_straightforward_law(robot, slow_cls, fast_cls, options):
    options = dict(options)
    if options.get("q_posture") == "nominal":
        options["q_posture"] = 0.5 * (robot.q_min + robot.q_max) + 0.1
    if slow_cls is DampedPostureLaw:
        options.pop("kd_trocar", None)
        options.pop("kp_posture", None)
        options.pop("q_posture", None)
        options.setdefault("beta", 80.0)
    slow = slow_cls(robot, **options)
    fast = fast_cls(robot, **options)
    rng = np.random.default_rng(11)
    saturated = 0
    for i in range(20):
        q, qd = random_state(robot, rng)
        ref = _reference(robot, rng, q, moving=i % 2 == 1)
        a = slow.compute(q, qd, ref)
        b = fast.compute(q, qd, ref)
        assert _rel(b.tau_unsaturated, a.tau_unsaturated) <= RTOL, (i, b.tau, a.tau)
        assert _rel(b.tau, a.tau) <= RTOL
        assert b.n_saturated == a.n_saturated
        assert abs(b.trocar_distance - a.trocar_distance) <= 1e-12
        np.testing.assert_allclose(b.tip_in_base, a.tip_in_base, atol=1e-12)
        saturated += a.n_saturated
    if "tau_limit" in options:
        assert saturated > 0


@pytest.mark.parametrize("slow_cls,fast_cls", PAIRS, ids=lambda c: getattr(c, "__name__", ""))
def test_step_and_compute_into_agree(d2m2, slow_cls, fast_cls):
    fast = fast_cls(d2m2)
    rng = np.random.default_rng(12)
    q, qd = random_state(d2m2, rng)
    ref = _reference(d2m2, rng, q, moving=True)
    out = fast.compute(q, qd, ref)
    tau = np.zeros(d2m2.nq)
    D = fast.compute_into(q, qd, ref.x_d, ref.xd_d, ref.xdd_d, ref.p_tr, tau, ref.pd_tr)
    np.testing.assert_array_equal(tau, out.tau)
    assert D == out.trocar_distance
    fast.q[:], fast.qd[:] = q, qd
    fast.x_d[:], fast.xd_d[:], fast.xdd_d[:] = ref.x_d, ref.xd_d, ref.xdd_d
    fast.p_tr[:], fast.pd_tr[:] = ref.p_tr, ref.pd_tr
    assert fast.step() == D
    np.testing.assert_array_equal(fast.tau, out.tau)
    assert fast.parameters()["name"] == slow_cls(d2m2).name


def test_bad_input_raises_the_straightforward_error(d2m2):
    fast = FastHierarchicalLaw(d2m2)
    q = np.array([0.0, 0.8, -1.5, 0.0, 0.0])
    ref = Reference.fixed(d2m2.tip_position(q), d2m2.tip_position(q) + [0, 0, 0.1])
    with pytest.raises(TrocarError, match="qd"):
        fast.compute(q, np.full(5, np.nan), ref)
