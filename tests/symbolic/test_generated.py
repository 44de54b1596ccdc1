"""The generated models against Pinocchio (an independent implementation of the same physics),
the base parameters against the numerical rank of Pinocchio's own regressor, the C code through a
real compiler, and the operation counter against hand counts."""

from __future__ import annotations

import shutil
from dataclasses import replace

import numpy as np
import pinocchio as pin
import pytest
import sympy as sp

import trocar
from trocar.symbolic.base_parameters import standard_regressor
from trocar.symbolic.check import CModel, compare_with_pinocchio, compile_c, load_module
from trocar.symbolic.program import count_operations

ROBOTS = ("d2m2", "panda", "offsets")
TOL = 1e-10


@pytest.mark.parametrize("name", ROBOTS)
def test_numpy_model_equals_pinocchio_at_100_states(generated, numpy_modules, name):
    robot, _, _ = generated[name]
    errors = compare_with_pinocchio(numpy_modules[name], robot, states=100, seed=11)
    assert set(errors) >= {
        "inertia_matrix", "gravity", "coriolis", "inverse_dynamics", "tip_position",
        "tip_jacobian", "tip_bias_acceleration", "regressor", "link_transforms", "friction",
    }  # fmt: skip
    bad = {k: v for k, v in errors.items() if not v <= TOL}
    assert not bad, bad


@pytest.mark.parametrize("name", ("d2m2", "offsets"))  # the Panda's: benchmarks/bench_symbolic.py
def test_numba_model_equals_pinocchio(generated, name):
    robot, _, files = generated[name]
    module = load_module(files["numba"])
    errors = compare_with_pinocchio(module, robot, states=20, seed=5)
    assert max(errors.values()) <= TOL, errors
    # the allocation-free form writes what the allocating one returns
    q = 0.5 * (robot.q_min + robot.q_max) + 0.1
    qd = np.linspace(-1.0, 1.0, robot.nq)
    out = np.full(robot.nq, np.nan)
    module.inverse_dynamics_into(q, qd, qd, out)
    np.testing.assert_array_equal(out, module.inverse_dynamics(q, qd, qd))


@pytest.mark.skipif(shutil.which("cc") is None, reason="no C compiler on this machine")
@pytest.mark.parametrize("name", ROBOTS)
def test_c_model_compiles_with_all_warnings_as_errors_and_equals_pinocchio(generated, name):
    robot, model, files = generated[name]
    library = compile_c(files["c_source"])  # -std=c99 -Wall -Wextra -Werror
    prefix = files["c_source"].stem.removesuffix("_model")
    cmodel = CModel(library, prefix, robot.nq, len(model.base.parameters))
    errors = compare_with_pinocchio(cmodel, robot, states=100, seed=2)
    assert max(errors.values()) <= TOL, errors
    names, values = cmodel.base_parameters()
    assert names == model.base.names
    np.testing.assert_array_equal(values, model.base.values)


def test_c_compiler_errors_name_the_file(tmp_path):
    bad = tmp_path / "bad.c"
    bad.write_text("void f(void) { int unused; }\n")
    if shutil.which("cc") is None:
        pytest.skip("no C compiler on this machine")
    with pytest.raises(trocar.errors.ConfigurationError, match="bad.c: the C compiler failed"):
        compile_c(bad)


def _pinocchio_rank(robot, states: int = 80) -> int:
    """Numerical rank of Pinocchio's joint-torque regressor (plus rotor and friction columns),
    stacked over random states, columns scaled to unit norm (zero columns dropped)."""
    rng = np.random.default_rng(99)
    lo = np.where(np.isfinite(robot.q_min), robot.q_min, -np.pi)
    hi = np.where(np.isfinite(robot.q_max), robot.q_max, np.pi)
    blocks = []
    data = robot.model.createData()
    for _ in range(states):
        q, qd, qdd = rng.uniform(lo, hi), rng.normal(size=robot.nq), rng.normal(size=robot.nq)
        Y = pin.computeJointTorqueRegressor(robot.model, data, q, qd, qdd)
        extra = np.hstack([np.diag(qdd), np.diag(qd), np.diag(np.sign(qd))])
        blocks.append(np.hstack([Y, extra]))
    W = np.vstack(blocks)
    norms = np.linalg.norm(W, axis=0)
    W = W[:, norms > 1e-10 * norms.max()] / norms[norms > 1e-10 * norms.max()]
    s = np.linalg.svd(W, compute_uv=False)
    return int(np.sum(s > 1e-9 * s[0]))


@pytest.mark.parametrize("name", ROBOTS)
def test_number_of_base_parameters_is_the_numerical_rank(generated, name):
    robot, model, _ = generated[name]
    assert len(model.base.parameters) == _pinocchio_rank(robot)
    assert model.base.check_error < 1e-12


@pytest.mark.parametrize("name", ROBOTS)
def test_noise_free_identification_recovers_the_base_parameters(generated, numpy_modules, name):
    """Least squares on the generated regressor, torques from Pinocchio's RNEA (+ friction):
    the base parameters come back to 1e-8 (relative to the largest)."""
    robot, model, _ = generated[name]
    module = numpy_modules[name]
    rng = np.random.default_rng(4)
    rows, taus = [], []
    lo, hi = robot.q_min, robot.q_max
    for _ in range(200):
        q, qd, qdd = rng.uniform(lo, hi), rng.normal(size=robot.nq), rng.normal(size=robot.nq)
        rows.append(module.regressor(q, qd, qdd))
        taus.append(robot.inverse_dynamics(q, qd, qdd, with_friction=True))
    beta, *_ = np.linalg.lstsq(np.vstack(rows), np.concatenate(taus), rcond=None)
    scale = max(1.0, np.max(np.abs(model.base.values)))
    np.testing.assert_allclose(beta, model.base.values, rtol=0, atol=1e-8 * scale)


@pytest.mark.parametrize("name", ("d2m2", "offsets"))
def test_base_parameter_expressions_hold_for_other_parameter_values(generated, numpy_modules, name):
    """The expressions, not only their values: evaluated at a robot whose every standard
    parameter is different, W β' equals that robot's RNEA (the regressor does not depend on
    the parameters)."""
    robot, model, _ = generated[name]
    rng = np.random.default_rng(8)
    joints = []
    for joint in robot.description.joints:
        link = joint.inertia
        changes = {
            k: getattr(link, k) * rng.uniform(0.5, 1.5) + rng.uniform(-0.01, 0.01)
            for k in ("XX", "XY", "XZ", "YY", "YZ", "ZZ", "MX", "MY", "MZ")
        }
        changes.update(M=link.M * 1.3 + 0.1, IA=link.IA + 0.02, FV=link.FV + 0.1, FS=0.3)
        joints.append(replace(joint, inertia=replace(link, **changes)))
    description = replace(robot.description, joints=tuple(joints))
    other = trocar.load_robot(description)
    values = {}
    for j, joint in enumerate(other.description.joints, start=1):
        for k in ("XX", "XY", "XZ", "YY", "YZ", "ZZ", "MX", "MY", "MZ", "M", "IA", "FV", "FS"):
            values[sp.Symbol(f"{k}{j}", real=True)] = getattr(joint.inertia, k)
    geometry = {s: v for s, v in model.chain.values.items() if str(s) not in map(str, values)}
    beta = np.array(
        [float(p.expression.subs({**geometry, **values})) for p in model.base.parameters]
    )
    module = numpy_modules[name]
    for _ in range(20):
        q = rng.uniform(other.q_min, other.q_max)
        qd, qdd = rng.normal(size=other.nq), rng.normal(size=other.nq)
        tau = other.inverse_dynamics(q, qd, qdd, with_friction=True)
        np.testing.assert_allclose(
            module.regressor(q, qd, qdd) @ beta, tau, atol=1e-10 * max(1, np.abs(tau).max())
        )


def test_d2m2_regrouping_matches_the_closed_form_rules(generated):
    """Khalil–Gautier's rules by hand for D2M2 (joint 1 prismatic vertical, joints 2 and 3
    parallel vertical revolute, D3 = 0.4 m, RL4 = 0.451 m)."""
    _, model, _ = generated["d2m2"]
    s = {str(x): x for x in model.chain.values}
    expr = {p.name: p.expression for p in model.base.parameters}
    M = [s[f"M{j}"] for j in range(1, 6)]
    D3, RL4 = s["D3"], s["RL4"]
    assert sp.simplify(expr["MR1"] - sum(M)) == 0
    assert sp.simplify(expr["ZZR2"] - (s["ZZ2"] + s["IA2"] + D3**2 * (M[2] + M[3] + M[4]))) == 0
    zzr3 = s["ZZ3"] + s["YY4"] + 2 * RL4 * s["MZ4"] + RL4**2 * (M[3] + M[4])
    assert sp.simplify(expr["ZZR3"] - zzr3) == 0
    assert sp.simplify(expr["XXR5"] - (s["XX5"] - s["YY5"])) == 0
    assert "MX1" in [f"{k}{j}" for j, k in model.base.no_effect]


def test_customised_model_writes_no_product_with_a_zero_parameter(generated, tmp_path):
    """The same robot with every parameter non-zero needs more operations: the zeros of the
    robot file are eliminated, not multiplied."""
    robot, model, _ = generated["d2m2"]
    joints = []
    for joint in robot.description.joints:
        full = {
            k: (getattr(joint.inertia, k) or 0.01)
            for k in ("XX", "XY", "XZ", "YY", "YZ", "ZZ", "MX", "MY", "MZ")
        }
        joints.append(replace(joint, inertia=replace(joint.inertia, **full)))
    dense = trocar.load_robot(replace(robot.description, joints=tuple(joints)))
    from trocar.symbolic import build

    dense_model = build(dense)
    for name in ("inverse_dynamics", "inertia_matrix", "gravity"):
        sparse_ops = model.function(name).operations
        dense_ops = dense_model.function(name).operations
        assert sparse_ops.multiplications < dense_ops.multiplications, name
    assert (
        compare_with_pinocchio(_module_of(dense, tmp_path), dense, states=10)["inverse_dynamics"]
        < TOL
    )


def _module_of(robot, folder):
    from trocar.symbolic import generate

    _, files = generate(robot, folder)
    return load_module(files["numpy"])


def test_operation_counter_on_hand_counted_expressions():
    a, b, c, d = sp.symbols("a b c d", real=True)
    assert count_operations(a * b + c).as_dict() == {
        "multiplications": 1,
        "additions": 1,
        "functions": 0,
    }
    assert count_operations(a - b * c * d).as_dict() == {
        "multiplications": 2,
        "additions": 1,
        "functions": 0,
    }
    assert count_operations(a**2).multiplications == 1
    assert count_operations(-a).as_dict() == {"multiplications": 0, "additions": 0, "functions": 0}
    assert count_operations(sp.sin(a) * 2).as_dict() == {
        "multiplications": 1,
        "additions": 0,
        "functions": 1,
    }


def test_standard_regressor_times_parameters_is_the_rnea(generated):
    """The numerical reference the QR uses: Pinocchio's regressor in SYMORO's order."""
    robot, model, _ = generated["offsets"]
    rng = np.random.default_rng(0)
    pi = np.array(
        [model.chain.parameter_value(k, j) for j in range(1, robot.nq + 1)
         for k in ("XX", "XY", "XZ", "YY", "YZ", "ZZ", "MX", "MY", "MZ", "M", "IA", "FV", "FS")]
    )  # fmt: skip
    for _ in range(10):
        q, qd, qdd = rng.uniform(robot.q_min, robot.q_max), rng.normal(size=4), rng.normal(size=4)
        tau = robot.inverse_dynamics(q, qd, qdd, with_friction=True)
        np.testing.assert_allclose(standard_regressor(robot, q, qd, qdd) @ pi, tau, atol=1e-10)
