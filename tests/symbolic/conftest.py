"""Shared fixtures: the generated models of D2M2, the Panda and a robot with offsets everywhere
(generated once per session into a temporary folder)."""

from __future__ import annotations

import numpy as np
import pytest

import trocar
from trocar.symbolic import generate
from trocar.symbolic.check import load_module


def _box_inertia(m: float, size, com) -> dict[str, float]:
    """SYMORO parameters of a solid box (axes along the frame) with centre of mass ``com``."""
    a, b, c = size
    cx, cy, cz = com
    return {
        "XX": m * (b * b + c * c) / 12 + m * (cy * cy + cz * cz),
        "YY": m * (a * a + c * c) / 12 + m * (cx * cx + cz * cz),
        "ZZ": m * (a * a + b * b) / 12 + m * (cx * cx + cy * cy),
        "XY": -m * cx * cy,
        "XZ": -m * cx * cz,
        "YZ": -m * cy * cz,
        "MX": m * cx,
        "MY": m * cy,
        "MZ": m * cz,
        "M": m,
    }


def offsets_robot_text() -> str:
    """A 4-joint arm (P, R, R, P) whose every DH column has a non-zero offset on every row,
    none a multiple of π/2, full inertia tensors, Coulomb friction and a tilted gravity."""
    rows = [
        ("P", 0.3, 0.05, 0.2, 0.1),
        ("R", -0.7, 0.25, 0.4, 0.07),
        ("R", 1.1, 0.2, -0.9, -0.05),
        ("P", 0.45, -0.03, 0.6, 0.15),
    ]
    rng = np.random.default_rng(3)
    out = [
        "[robot]",
        'name = "offsets"',
        'notes = "Test arm: offsets on every DH column, mixed joints."',
        "gravity = [0.8, -0.5, -9.7]",
        "",
    ]
    for j, (kind, alpha, d, theta, r) in enumerate(rows, start=1):
        inertia = _box_inertia(
            1.0 + j, (0.1 + 0.05 * j, 0.2, 0.15), tuple(rng.uniform(-0.1, 0.1, 3))
        )
        out += [
            "[[joints]]",
            f'name = "j{j}"',
            f'type = "{kind}"',
            f"alpha = {alpha}",
            f"d = {d}",
            f"theta = {theta}",
            f"r = {r}",
            "[joints.limits]",
            "q_min = -0.5",
            "q_max = 0.5",
            "qd_max = 2.0",
            "tau_max = 100.0",
            "[joints.inertia]",
        ]
        out += [f"{k} = {float(v)!r}" for k, v in inertia.items()]
        out += [f"IA = {0.01 * j}", f"FV = {0.1 * j}", f"FS = {0.05 * j}", ""]
    out += ["[tool]", 'name = "tip"', "alpha = 0.2", "d = 0.03", "theta = -0.4", "r = 0.12", ""]
    return "\n".join(out)


@pytest.fixture(scope="session")
def offsets_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("robots") / "offsets.toml"
    path.write_text(offsets_robot_text())
    return path


@pytest.fixture(scope="session")
def generated(tmp_path_factory, offsets_file):
    """{robot name: (robot, SymbolicModel, files)} for d2m2, panda and the offsets robot."""
    out = {}
    for name in ("d2m2", "panda", str(offsets_file)):
        robot = trocar.load_robot(name)
        folder = tmp_path_factory.mktemp(f"sym_{robot.name}")
        model, files = generate(robot, folder)
        out[robot.name] = (robot, model, files)
    return out


@pytest.fixture(scope="session")
def numpy_modules(generated):
    return {name: load_module(files["numpy"]) for name, (_, _, files) in generated.items()}
