"""Shared fixtures of the robot tests: the published D2M2, its two repairs (computed once), and a
D2M2 whose links are solid boxes (physically consistent by construction, built by hand here)."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from trocar.robot.description import LinkInertia, RobotDescription, load_description
from trocar.robot.inertia import repair_inertias

# (a, b, c) box sizes [m] and the centre of mass of each D2M2 link (published M and MX MY MZ kept)
BOXES = ((0.3, 0.3, 0.2), (0.5, 0.1, 0.08), (0.1, 0.1, 0.3), (0.08, 0.08, 0.5), (0.03, 0.5, 0.03))


def box_link(link: LinkInertia, size: tuple[float, float, float]) -> LinkInertia:
    """``link`` with the inertia of a solid box of ``size`` centred on its centre of mass, the
    box axes along the frame axes, written about the frame origin by the parallel-axis theorem
    element by element (independent of trocar.robot.inertia)."""
    a, b, c = size
    m = link.M
    cx, cy, cz = link.MX / m, link.MY / m, link.MZ / m
    return LinkInertia(
        XX=m * (b * b + c * c) / 12 + m * (cy * cy + cz * cz),
        YY=m * (a * a + c * c) / 12 + m * (cx * cx + cz * cz),
        ZZ=m * (a * a + b * b) / 12 + m * (cx * cx + cy * cy),
        XY=-m * cx * cy,
        XZ=-m * cx * cz,
        YZ=-m * cy * cz,
        MX=link.MX,
        MY=link.MY,
        MZ=link.MZ,
        M=m,
        IA=link.IA,
        FV=link.FV,
        FS=link.FS,
    )


@pytest.fixture(scope="session")
def d2m2() -> RobotDescription:
    return load_description("d2m2")


@pytest.fixture(scope="session")
def box_d2m2(d2m2) -> RobotDescription:
    """D2M2 geometry and masses with solid-box inertias: every link consistent."""
    links = [box_link(j.inertia, s) for j, s in zip(d2m2.joints, BOXES, strict=True)]
    return d2m2.with_inertias(links, "test: solid-box inertias")


@pytest.fixture(scope="session")
def repair_mass_matrix(d2m2):
    return repair_inertias(d2m2, method="mass-matrix")


@pytest.fixture(scope="session")
def repair_nearest(d2m2):
    return repair_inertias(d2m2, method="nearest")


@pytest.fixture
def no_warnings():
    """Turn every warning into an error inside the test."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        yield


def random_states(description: RobotDescription, n: int, seed: int):
    """``n`` seeded (q, q̇) within the joint and velocity limits."""
    rng = np.random.default_rng(seed)
    q = rng.uniform(description.q_min, description.q_max, size=(n, description.nq))
    qd = rng.uniform(-description.qd_max, description.qd_max, size=(n, description.nq))
    return list(zip(q, qd, strict=True))
