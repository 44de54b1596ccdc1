"""FastDecouplingLaw against the straightforward DecouplingLaw: the same torque to 1e-9."""

from __future__ import annotations

import os
import subprocess
import sys
import zlib

import numpy as np
import pytest

from tests.fast.conftest import random_state
from tests.fast.parity import RTOL, random_reference
from tests.fast.parity import rel as _rel
from trocar.control.decoupling import DecouplingLaw
from trocar.control.law import Reference
from trocar.errors import ConfigurationError
from trocar.fast import FastDecouplingLaw, fast_law_names, make_fast_law


def _reference(robot, rng, q):
    return random_reference(robot, rng, q, moving=False)


OPTIONS = [
    {},
    {"friction_compensation": True},
    {"kp": [1000.0, 2000.0, 3000.0], "kd": 40.0, "alpha": -1000.0},
    {"kp": [[3000.0, 100.0, 0.0], [100.0, 2500.0, 50.0], [0.0, 50.0, 2000.0]], "kd": 30.0},
    {"tau_limit": "robot"},
    {"tau_limit": 5.0},
    {"singularity_damping": 1.0},  # damping active at most states (λ_min 0.03–1 1/kg on D2M2)
]


@pytest.mark.parametrize("reading", ["literal", "compensated"])
@pytest.mark.parametrize("options", OPTIONS, ids=lambda o: ",".join(o) or "default")
def test_same_torque_as_straightforward_law(robot, reading, options):
    slow = DecouplingLaw(robot, reading, **options)
    fast = FastDecouplingLaw(robot, reading, **options)
    rng = np.random.default_rng(zlib.crc32(f"{reading} {sorted(options.items())}".encode()))
    saturated = damped = 0
    for _ in range(25):
        q, qd = random_state(robot, rng)
        ref = _reference(robot, rng, q)
        a = slow.compute(q, qd, ref)
        terms = slow.terms(q, qd, ref)
        b = fast.compute(q, qd, ref)
        assert _rel(b.tau_unsaturated, a.tau_unsaturated) <= RTOL
        assert _rel(b.tau, a.tau) <= RTOL
        assert b.n_saturated == a.n_saturated
        assert _rel(b.tip_in_base, a.tip_in_base) <= 1e-12
        assert abs(b.trocar_distance - a.trocar_distance) <= 1e-12
        assert abs(fast.workspace.mobility_damping - terms.mobility_damping) <= 1e-9 * max(
            1.0, terms.mobility_damping
        )
        saturated += a.n_saturated
        damped += terms.mobility_damping > 0.0
    if options.get("tau_limit") == 5.0:
        assert saturated > 0, "the saturation case must saturate"
    if options.get("singularity_damping") == 1.0 and robot.nq == 5:
        assert damped > 10, "the damped case must damp"


def test_damping_near_a_singularity(d2m2):
    """With q5 such that the instrument is aligned, or at any state, no NaN and the same torque
    as the straightforward law when the floor is close to the smallest eigenvalue."""
    rng = np.random.default_rng(7)
    for floor in (0.01, 0.03, 0.05, 0.3):
        slow = DecouplingLaw(d2m2, "literal", singularity_damping=floor)
        fast = FastDecouplingLaw(d2m2, "literal", singularity_damping=floor)
        for _ in range(20):
            q, qd = random_state(d2m2, rng)
            ref = _reference(d2m2, rng, q)
            assert _rel(fast.compute(q, qd, ref).tau, slow.compute(q, qd, ref).tau) <= RTOL


def test_entry_points_agree(d2m2):
    fast = FastDecouplingLaw(d2m2, "compensated", tau_limit="robot")
    rng = np.random.default_rng(8)
    q, qd = random_state(d2m2, rng)
    ref = _reference(d2m2, rng, q)
    out = fast.compute(q, qd, ref)
    tau = np.zeros(5)
    D = fast.compute_into(q, qd, ref.x_d, ref.xd_d, ref.xdd_d, ref.p_tr, tau)
    np.testing.assert_array_equal(tau, out.tau)
    assert D == out.trocar_distance
    fast.q[:], fast.qd[:] = q, qd
    fast.x_d[:], fast.xd_d[:], fast.xdd_d[:], fast.p_tr[:] = ref.x_d, ref.xd_d, ref.xdd_d, ref.p_tr
    assert fast.step() == D
    np.testing.assert_array_equal(fast.tau, out.tau)
    # compute() accepts lists like the straightforward law, and returns fresh arrays
    out2 = fast.compute(list(q), list(qd), Reference(*(list(v) for v in ref[:4])))
    np.testing.assert_array_equal(out2.tau, out.tau)
    assert out2.tau is not out.tau and not np.shares_memory(out2.tau, fast.tau)


def test_registry_and_parameters(d2m2):
    assert set(fast_law_names()) >= {"decoupling-literal", "decoupling-compensated"}
    law = make_fast_law("decoupling-literal", d2m2, alpha=-2000.0)
    assert law.name == "decoupling-literal"
    p = law.parameters()
    assert p["alpha"] == -2000.0 and p["reading"] == "literal" and "numba" in p["implementation"]
    with pytest.raises(ConfigurationError, match="no fast implementation"):
        make_fast_law("nope", d2m2)
    with pytest.raises(ConfigurationError, match="bad options"):
        make_fast_law("decoupling-literal", d2m2, bogus=1)
    with pytest.raises(ConfigurationError, match="alpha"):
        FastDecouplingLaw(d2m2, alpha=10.0)


def test_bad_inputs_raise(d2m2):
    fast = FastDecouplingLaw(d2m2)
    rng = np.random.default_rng(9)
    q, qd = random_state(d2m2, rng)
    ref = _reference(d2m2, rng, q)
    bad_q = q.copy()
    bad_q[2] = np.nan
    with pytest.raises(ConfigurationError, match="joint position"):
        fast.compute(bad_q, qd, ref)
    with pytest.raises(ConfigurationError, match="trocar point"):
        fast.compute(q, qd, ref._replace(p_tr=np.array([np.inf, 0.0, 0.0])))
    with pytest.raises(ConfigurationError, match="shape"):
        fast.compute(q[:4], qd, ref)
    tau = np.zeros(4)
    with pytest.raises(ConfigurationError, match="tau_out"):
        fast.compute_into(q, qd, ref.x_d, ref.xd_d, ref.xdd_d, ref.p_tr, tau)
    fast.q[:] = q
    fast.q[0] = np.nan
    with pytest.raises(ConfigurationError, match="joint position"):
        fast.step()
    # after an error the law still works
    assert np.all(np.isfinite(fast.compute(q, qd, ref).tau))


_NO_ALLOC = """
import numpy as np, tracemalloc
from numba.core.runtime import rtsys
import trocar
from trocar.control.law import Reference
from trocar.fast import FastDecouplingLaw
robot = trocar.load_robot("d2m2")
law = FastDecouplingLaw(robot, "literal", tau_limit="robot", friction_compensation=True)
q = np.array([0.01, 0.8, -1.5, 0.1, -0.1]); qd = np.full(5, 0.1)
x = robot.tip_position(q); z = np.zeros(3); p = x + np.array([0.0, 0.0, 0.12]); tau = np.zeros(5)
law.q[:], law.qd[:], law.x_d[:], law.p_tr[:] = q, qd, x, p
for _ in range(10):
    law.step(); law.compute_into(q, qd, x, z, z, p, tau)
a0 = rtsys.get_allocation_stats().alloc
tracemalloc.start()
m0 = tracemalloc.get_traced_memory()[0]
for _ in range(4000):
    law.step()
m1, peak = tracemalloc.get_traced_memory()
tracemalloc.stop()
a1 = rtsys.get_allocation_stats().alloc
for _ in range(1000):
    law.compute_into(q, qd, x, z, z, p, tau)
a2 = rtsys.get_allocation_stats()
print(a1 - a0, m1 - m0, peak - m0, a2.alloc - a1, a2.alloc - a2.free)
"""


def test_no_allocation_in_the_loop():
    """``step()``: no numba (NRT) allocation and no lasting Python allocation over 4000 calls.
    ``compute_into``: numba's dispatcher makes one record per array argument (11) and frees
    each one at return: nothing outstanding."""
    env = dict(os.environ, NUMBA_NRT_STATS="1")
    out = subprocess.run(
        [sys.executable, "-c", _NO_ALLOC], capture_output=True, text=True, env=env, check=True
    )
    nrt, kept, peak, nrt_into, outstanding = (int(v) for v in out.stdout.split())
    assert nrt == 0, f"step(): {nrt} NRT allocations in 4000 calls"
    # a leak of one object per call would keep >= 4000 x 16 B; a few interpreter bytes are noise
    assert kept < 256 and peak < 1024, f"step(): Python memory kept {kept} B, peak {peak} B"
    assert nrt_into <= 11 * 1000, f"compute_into: {nrt_into} NRT allocations in 1000 calls"
    assert outstanding == 0, f"{outstanding} NRT allocations never freed"


def test_import_does_not_load_numba():
    code = (
        "import sys, trocar, trocar.fast, trocar.cli; trocar.cli.build_parser(); "
        "print('numba' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
