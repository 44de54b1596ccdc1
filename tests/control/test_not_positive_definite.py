"""A model whose A(q) is not positive definite: every law (straightforward and compiled) and the
compiled plant raise the one ``NotPositiveDefiniteError``, naming the configuration."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

import trocar
from trocar.control.law import Reference
from trocar.control.registry import law_names, make_law
from trocar.errors import ConfigurationError, NotPositiveDefiniteError, TrocarError
from trocar.fast.registry import fast_law_names, make_fast_law


@pytest.fixture(scope="module")
def bad_robot():
    d = trocar.load_robot("d2m2").description
    links = [j.inertia if k != 1 else replace(j.inertia, ZZ=-10.0) for k, j in enumerate(d.joints)]
    robot = trocar.load_robot(d.with_inertias(links, "test: ZZ2 = -10 kg·m² (A(q) indefinite)"))
    assert np.linalg.eigvalsh(robot.mass_matrix(np.zeros(5)))[0] < 0
    return robot


def _reference():
    return Reference(
        np.array([0.6, 0.0, -0.2]), np.zeros(3), np.zeros(3), np.array([0.6, 0.0, -0.3])
    )


@pytest.mark.parametrize("law", law_names())
def test_straightforward_laws_raise_the_one_error(bad_robot, law):
    q = np.array([0.0, 0.3, -0.6, 0.2, 0.1])
    with pytest.raises(
        NotPositiveDefiniteError, match=r"not positive definite at q = \[0\.0, 0\.3"
    ) as err:
        make_law(law, bad_robot).compute(q, np.zeros(5), _reference())
    assert err.value.q == pytest.approx(q.tolist())
    assert isinstance(err.value, ConfigurationError) and isinstance(err.value, TrocarError)


@pytest.mark.parametrize("law", fast_law_names())
def test_compiled_laws_raise_the_one_error(bad_robot, law):
    q = np.array([0.0, 0.3, -0.6, 0.2, 0.1])
    with pytest.raises(NotPositiveDefiniteError, match="not positive definite at q =") as err:
        make_fast_law(law, bad_robot).compute(q, np.zeros(5), _reference())
    assert err.value.q == pytest.approx(q.tolist())


def test_compiled_plant_raises_the_one_error(bad_robot):
    from trocar.fast.plant import FastChainPlant

    q = np.array([0.0, 0.3, -0.6, 0.2, 0.1])
    plant = FastChainPlant(bad_robot, dt=1e-4)
    plant.reset(q, np.zeros(5))
    with pytest.raises(NotPositiveDefiniteError, match="plant's inertial parameters"):
        plant.step(np.zeros(5), 1e-3)
