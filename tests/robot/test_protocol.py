"""The concrete robot satisfies the Robot protocol (at run time here, statically under mypy:
.ci/typecheck checks this file)."""

from __future__ import annotations

import numpy as np
import pytest

from trocar import load_robot
from trocar.robot import protocol
from trocar.robot.robot import Robot as ConcreteRobot


@pytest.fixture(scope="module")
def robot() -> ConcreteRobot:
    return load_robot("d2m2")


def _as_protocol(robot: protocol.Robot) -> protocol.Robot:
    return robot


def test_the_loaded_robot_satisfies_the_protocol(robot: ConcreteRobot) -> None:
    assert isinstance(robot, protocol.Robot)
    as_protocol = _as_protocol(robot)  # mypy: ConcreteRobot is a protocol.Robot
    q = np.zeros(robot.nq)
    assert as_protocol.tip_jacobian(q).shape == (3, robot.nq)
    assert as_protocol.mass_matrix(q).shape == (robot.nq, robot.nq)
    assert isinstance(robot.scaled(1.1), protocol.Robot)


def test_every_protocol_member_exists_on_the_robot(robot: ConcreteRobot) -> None:
    members = [
        name for name in dir(protocol.Robot) if not name.startswith("_") and name not in dir(object)
    ]
    assert len(members) > 30
    missing = [name for name in members if not hasattr(robot, name)]
    assert not missing


def test_an_object_without_the_contract_is_not_a_robot(robot: ConcreteRobot) -> None:
    class NotARobot:
        nq = 3

    assert not isinstance(NotARobot(), protocol.Robot)
    assert not isinstance(robot.description, protocol.Robot)
