"""Fixtures of the fast-path tests: D2M2 and a random 7-joint chain with mixed joint types."""

from __future__ import annotations

import numpy as np
import pytest

import trocar
from trocar.robot.description import parse_robot_dict


def random_chain_dict(nq: int, seed: int, prismatic=(2,)) -> dict:
    """A random modified-DH chain with consistent inertias (random boxes, random centres of mass)
    and a tool offset; joints listed in ``prismatic`` are prismatic."""
    rng = np.random.default_rng(seed)
    joints = []
    for j in range(nq):
        m = float(rng.uniform(0.5, 5.0))
        c = rng.uniform(-0.1, 0.1, 3)
        a, b, h = rng.uniform(0.05, 0.4, 3)
        Ic = np.diag([m * (b * b + h * h), m * (a * a + h * h), m * (a * a + b * b)]) / 12
        Q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        Ic = Q @ Ic @ Q.T
        Io = Ic + m * (c @ c * np.eye(3) - np.outer(c, c))
        joints.append(
            {
                "name": f"j{j}",
                "type": "P" if j in prismatic else "R",
                "alpha": float(rng.choice([0.0, np.pi / 2, -np.pi / 2, rng.uniform(-3, 3)])),
                "d": float(rng.uniform(-0.3, 0.3)),
                "theta": float(rng.uniform(-3, 3)),
                "r": float(rng.uniform(-0.3, 0.3)),
                "limits": {"q_min": -2.0, "q_max": 2.0, "qd_max": 3.0, "tau_max": 100.0},
                "inertia": {
                    "XX": Io[0, 0],
                    "XY": Io[0, 1],
                    "XZ": Io[0, 2],
                    "YY": Io[1, 1],
                    "YZ": Io[1, 2],
                    "ZZ": Io[2, 2],
                    "MX": m * c[0],
                    "MY": m * c[1],
                    "MZ": m * c[2],
                    "M": m,
                    "IA": float(rng.uniform(0.0, 0.1)),
                    "FV": float(rng.uniform(0.0, 1.0)),
                    "FS": float(rng.uniform(0.0, 0.5)),
                },  # fmt: skip
            }
        )
    return {
        "robot": {"name": f"random{nq}", "gravity": [0.3, -0.2, -9.81]},
        "joints": joints,
        "tool": {"alpha": -np.pi / 2, "d": 0.02, "theta": 0.3, "r": -0.3},
    }


@pytest.fixture(scope="session")
def d2m2():
    return trocar.load_robot("d2m2")


@pytest.fixture(scope="session")
def chain7():
    """7 joints, joint 3 prismatic, gravity not along an axis."""
    return trocar.load_robot(parse_robot_dict(random_chain_dict(7, seed=3), source="<random7>"))


@pytest.fixture(scope="session")
def panda():
    """The built-in 7-dof URDF robot (joints reduced onto z), when its URDF is installed."""
    import importlib.util

    if importlib.util.find_spec("example_robot_data") is None and not _erd_installed():
        pytest.skip("example-robot-data is not installed (pip install 'trocar[robots]')")
    return trocar.load_robot("panda")


def _erd_installed() -> bool:
    """example-robot-data 6 ships data only (no Python package): look for its share folder."""
    import sys
    from pathlib import Path

    return any(
        (Path(p) / "cmeel.prefix" / "share" / "example-robot-data").exists() for p in sys.path
    )


@pytest.fixture(scope="session", params=["d2m2", "chain7", "panda"])
def robot(request):
    return request.getfixturevalue(request.param)


def random_state(robot, rng, speed=1.0):
    """q within the joint limits, q̇ ~ N(0, speed²)."""
    q = rng.uniform(robot.q_min, robot.q_max)
    qd = speed * rng.normal(size=robot.nq)
    return q, qd
