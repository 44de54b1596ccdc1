"""The shared operational-space pieces: the gain helper, the damped task inertia against explicit
inverses, and the input check every law inherits."""

from __future__ import annotations

import numpy as np
import pytest

import trocar
from trocar.control.law import Reference
from trocar.control.opspace import factor_mass_matrix, gain, task_inertia
from trocar.control.registry import make_law
from trocar.errors import ConfigurationError

Q_NOM = np.array([0.0, np.pi / 4, -np.pi / 2, 0.0, 0.0])


@pytest.fixture(scope="module")
def robot():
    return trocar.load_robot("d2m2")


def test_gain_forms():
    np.testing.assert_array_equal(gain(2.0, 3, "kp"), [2.0, 2.0, 2.0])
    np.testing.assert_array_equal(gain([1, 2, 3], 3, "kp", matrix=True), np.diag([1, 2, 3]))
    K = np.array([[2.0, 0.5, 0.0], [0.5, 2.0, 0.0], [0.0, 0.0, 1.0]])
    np.testing.assert_array_equal(gain(K, 3, "kp", matrix=True), K)


@pytest.mark.parametrize(
    "value, matrix, match",
    [
        ([1.0, 2.0], False, "kd must be a scalar, a 3-vector, got shape"),
        (np.eye(3), False, "kd must be a scalar, a 3-vector, got shape"),
        ([1.0, 2.0], True, r"or a 3×3 matrix, got shape \(2,\)"),
        (-1.0, False, "kd must be finite and >= 0"),
        ([0.0, np.nan, 1.0], True, "kd must be finite and >= 0"),
        ([[1, 2, 0], [0, 1, 0], [0, 0, 1]], True, "symmetric"),
        (-np.eye(3), True, "positive semi-definite"),
    ],
)
def test_gain_refuses_with_the_gain_named(value, matrix, match):
    """A per-axis gain of the wrong length used to escape as a bare NumPy ValueError."""
    with pytest.raises(ConfigurationError, match=match):
        gain(value, 3, "kd", matrix=matrix)


def test_task_inertia_matches_explicit_inverses_and_floors_singular_tasks(robot):
    A = robot.mass_matrix(Q_NOM)
    J = robot.tip_jacobian(Q_NOM)
    t = task_inertia(J, factor_mass_matrix(A, Q_NOM), 1e-6)
    Ainv = np.linalg.inv(A)
    Lambda = np.linalg.inv(J @ Ainv @ J.T)
    assert not t.damped and t.mobility_damping == 0.0
    np.testing.assert_allclose(t.Lambda, Lambda, rtol=1e-9)
    np.testing.assert_allclose(t.Jbar, Ainv @ J.T @ Lambda, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(J @ t.N, 0.0, atol=1e-9)
    # two copies of one row: the mobility is singular, its smallest eigenvalue is raised to 1e-3
    J2 = np.vstack((J[:1], J[:1]))
    t2 = task_inertia(J2, factor_mass_matrix(A, Q_NOM), 1e-3)
    assert t2.damped and t2.mobility_damping == pytest.approx(1e-3, rel=1e-9)
    assert np.linalg.eigvalsh(t2.Lambda)[-1] == pytest.approx(1e3, rel=1e-9)


@pytest.mark.parametrize("name", ["decoupling-compensated", "hierarchical", "augmented"])
def test_every_law_names_a_bad_input(robot, name):
    law = make_law(name, robot)
    x = robot.tip_position(Q_NOM)
    ref = Reference.fixed(x, x + [0.0, 0.0, 0.1])
    with pytest.raises(ConfigurationError, match=r"measured joint velocity qd is not finite"):
        law.compute(Q_NOM, np.array([0.0, np.nan, 0.0, 0.0, 0.0]), ref)
    with pytest.raises(ConfigurationError, match=r"reference tip position x_d must have shape"):
        law.compute(Q_NOM, np.zeros(5), ref._replace(x_d=np.zeros(2)))
