"""The laws on the 7-dof Panda: the posture task in the null space left by the tip (3)
and the trocar (2) leaves both task accelerations unchanged on an exact model; the trocar
gradient on a URDF robot against finite differences; the reference scenario; short closed loops.
"""

from __future__ import annotations

import numpy as np
import pytest

import trocar
from trocar.control.law import Reference
from trocar.control.registry import make_law
from trocar.experiment import RunConfig, run_experiment
from trocar.instrument import trocar_error_2d, trocar_geometry
from trocar.scenario import reference_scenario


@pytest.fixture(scope="module")
def panda():
    return trocar.load_robot("panda")


@pytest.fixture(scope="module")
def scenario(panda):
    return reference_scenario(panda)


def limit_posture(robot, gain: float) -> dict:
    """Joint-limit avoidance as the laws' posture task: the gradient of
    ``½ gain Σ ((q − q_mid)/(q_max − q_min))²`` (Liégeois 1977), i.e. ``q_posture = q_mid`` and
    ``kp_posture = gain / range²`` [N·m/rad per rad]."""
    span = robot.q_max - robot.q_min
    return {"q_posture": 0.5 * (robot.q_min + robot.q_max), "kp_posture": gain / span**2}


def _states(panda, scenario, n, seed):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        q = scenario.q_nom + rng.normal(0.0, 0.2, panda.nq)
        qd = rng.normal(0.0, 0.5, panda.nq)
        line = panda.instrument_line(q)
        p_tr = line.origin_in_base + 0.15 * line.direction_in_base + rng.normal(0, 0.003, 3)
        ref = Reference(
            line.tip_in_base + rng.normal(0, 0.002, 3),
            rng.normal(0, 0.05, 3),
            rng.normal(0, 0.2, 3),
            p_tr,
        )
        yield q, qd, ref


@pytest.mark.parametrize("law_name", ["hierarchical", "augmented"])
def test_posture_task_leaves_tip_and_trocar_accelerations_unchanged(panda, scenario, law_name):
    """Exact model: q̈ from the forward dynamics of each torque; the posture changes q̈ (by much)
    but neither J₁ q̈ (tip) nor J_e q̈ (trocar error), to 1e-9 m/s²."""
    bare = make_law(law_name, panda, posture_damping=0.0, kp_posture=0.0)
    posture = make_law(law_name, panda, posture_damping=5.0, **limit_posture(panda, 200.0))
    for q, qd, ref in _states(panda, scenario, 5, 0):
        qdd = {}
        for key, law in (("bare", bare), ("posture", posture)):
            tau = law.compute(q, qd, ref).tau
            qdd[key] = panda.forward_dynamics(q, qd, tau, with_friction=False)
        dq = qdd["posture"] - qdd["bare"]
        assert np.linalg.norm(dq) > 1e-2  # the posture task does act
        J_tip = panda.tip_jacobian(q)
        J_trocar = trocar_error_2d(panda, q, ref.p_tr).jacobian
        assert np.abs(J_tip @ dq).max() < 1e-9
        assert np.abs(J_trocar @ dq).max() < 1e-9
        # and the exact model gives the commanded tip acceleration (error dynamics of the PD)
        x, xd = panda.tip_position(q), J_tip @ qd
        xdd_star = ref.xdd_d + 25.0 * (ref.xd_d - xd) + 3000.0 * (ref.x_d - x)
        xdd = J_tip @ qdd["posture"] + panda.tip_bias_acceleration(q, qd)
        np.testing.assert_allclose(xdd, xdd_star, atol=1e-7)


def test_trocar_gradient_matches_finite_differences_on_the_panda(panda, scenario):
    rng = np.random.default_rng(4)
    q = scenario.q_nom + rng.normal(0, 0.1, panda.nq)
    p_tr = scenario.p_tr + np.array([0.004, -0.003, 0.01])
    g = trocar_geometry(panda, q, p_tr)
    h = 1e-6
    fd = np.array(
        [
            (
                trocar_geometry(panda, q + h * e, p_tr).phi
                - trocar_geometry(panda, q - h * e, p_tr).phi
            )
            / (2 * h)
            for e in np.eye(panda.nq)
        ]
    )
    np.testing.assert_allclose(g.gradient, fd, atol=1e-9)
    assert np.abs(g.gradient).max() > 1e-4
    # the 2-D trocar error has |e| = D on the URDF robot too (its origin is on the line)
    assert np.linalg.norm(trocar_error_2d(panda, q, p_tr).error) == pytest.approx(g.distance)


def test_panda_reference_scenario(panda, scenario):
    np.testing.assert_allclose(scenario.p_tr - panda.tip_position(scenario.q_nom), [0, 0, 0.12])
    line = panda.instrument_line(scenario.q_nom)
    np.testing.assert_allclose(line.direction_in_base, [0, 0, -1], atol=1e-12)  # vertical
    assert np.all(scenario.q_nom > panda.q_min) and np.all(scenario.q_nom < panda.q_max)
    q0 = scenario.start_configuration(panda, scenario.path("circle"))
    np.testing.assert_allclose(panda.tip_position(q0), scenario.path("circle").start, atol=1e-8)
    assert trocar_geometry(panda, q0, scenario.p_tr).distance < 1e-8


def test_short_closed_loop_on_the_panda():
    result = run_experiment(
        RunConfig(
            robot="panda",
            path="circle",
            law="hierarchical",
            duration=0.3,
            law_options={"friction_compensation": True},
        )
    )
    m = result.metrics
    assert result.log.n == 301
    assert m.tracking_error_max_m < 1e-5
    assert m.trocar_distance_max_m < 1e-5
    assert result.log.metadata["config"]["robot"] == "panda"


def test_joint_limit_posture_pulls_the_free_joints_to_mid_range_in_closed_loop(panda):
    """Joint 7 only rolls the instrument (π/4 at the start, 0 mid-range): the posture task moves
    it, the tasks stay as accurate."""
    common = dict(robot="panda", path="circle", law="augmented", duration=0.5)
    fc = {"friction_compensation": True}
    free = run_experiment(RunConfig(**common, law_options=fc))
    pulled = run_experiment(RunConfig(**common, law_options={**fc, **limit_posture(panda, 200.0)}))
    q7_free, q7_pulled = free.log.q[-1, 6], pulled.log.q[-1, 6]
    assert abs(q7_free - np.pi / 4) < 0.01
    assert q7_pulled < np.pi / 4 - 0.05
    assert pulled.metrics.tracking_error_max_m < 1e-5
    assert pulled.metrics.trocar_distance_max_m < 1e-5
