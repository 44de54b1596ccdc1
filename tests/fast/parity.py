"""The fast↔straightforward parity check, shared by the registry-parametrised tests and the test
of docs/adding_a_law.md: the same torque to 1e-9 on random states, reproducibly seeded."""

from __future__ import annotations

import zlib

import numpy as np

from tests.fast.conftest import random_state
from trocar.control.law import Reference
from trocar.control.registry import make_law
from trocar.fast.registry import make_fast_law

RTOL = 1e-9


def rel(a, b) -> float:
    """‖a − b‖ / ‖b‖."""
    return float(np.linalg.norm(np.asarray(a) - np.asarray(b)) / max(np.linalg.norm(b), 1e-300))


def seed(*parts) -> int:
    """A seed from the test's parameters that is the same in every process (unlike hash())."""
    return zlib.crc32(repr(parts).encode())


def random_reference(robot, rng, q, moving: bool) -> Reference:
    """A reference near the current tip, the trocar near the instrument, moving or fixed."""
    line = robot.instrument_line(q)
    return Reference(
        robot.tip_position(q) + rng.normal(scale=0.01, size=3),
        rng.normal(scale=0.1, size=3),
        rng.normal(scale=0.5, size=3),
        line.origin_in_base + 0.6 * line.length * line.direction_in_base
        + rng.normal(scale=0.005, size=3),
        rng.normal(scale=0.02, size=3) if moving else None,
    )  # fmt: skip


def assert_same_torque(name: str, robot, options: dict, states: int = 20) -> int:
    """``make_fast_law(name)`` against ``make_law(name)`` on ``states`` random states: torque,
    unsaturated torque, saturation count, tip and D; the three fast entry points (``compute``,
    ``compute_into`` and the buffer ``step``) agree exactly. Returns the number of saturated joints seen."""
    slow = make_law(name, robot, **options)
    fast = make_fast_law(name, robot, **options)
    rng = np.random.default_rng(seed(name, robot.name, sorted(options.items())))
    saturated = 0
    for i in range(states):
        q, qd = random_state(robot, rng)
        ref = random_reference(robot, rng, q, moving=i % 2 == 1)
        a = slow.compute(q, qd, ref)
        b = fast.compute(q, qd, ref)
        assert rel(b.tau_unsaturated, a.tau_unsaturated) <= RTOL, (name, i, b.tau, a.tau)
        assert rel(b.tau, a.tau) <= RTOL, (name, i)
        assert b.n_saturated == a.n_saturated, (name, i)
        assert abs(b.trocar_distance - a.trocar_distance) <= 1e-12, (name, i)
        np.testing.assert_allclose(b.tip_in_base, a.tip_in_base, rtol=0, atol=1e-12)
        tau = np.zeros(robot.nq)
        D = fast.compute_into(q, qd, *ref[:4], tau, ref.pd_tr)
        assert D == b.trocar_distance
        np.testing.assert_array_equal(tau, b.tau)
        fast.q[:], fast.qd[:] = q, qd
        fast.x_d[:], fast.xd_d[:], fast.xdd_d[:], fast.p_tr[:] = ref[:4]
        fast.pd_tr[:] = 0.0 if ref.pd_tr is None else ref.pd_tr
        assert fast.step() == b.trocar_distance
        np.testing.assert_array_equal(fast.tau, b.tau)
        saturated += a.n_saturated
    return saturated
