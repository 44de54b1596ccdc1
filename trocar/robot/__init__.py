"""Robot models: the robot file, modified DH, inertial consistency, Pinocchio and MuJoCo models."""

from trocar.robot.description import (
    DHJoint,
    LinkInertia,
    RobotDescription,
    ToolFrame,
    builtin_robots,
    load_description,
    parse_robot_dict,
)
from trocar.robot.inertia import (
    LinkConsistency,
    RepairReport,
    check_description,
    repair_inertias,
)
from trocar.robot.robot import InstrumentLine, RepairedParametersWarning, Robot, load_robot

__all__ = [
    "DHJoint",
    "InstrumentLine",
    "LinkConsistency",
    "LinkInertia",
    "RepairReport",
    "RepairedParametersWarning",
    "Robot",
    "RobotDescription",
    "ToolFrame",
    "builtin_robots",
    "check_description",
    "load_description",
    "load_robot",
    "parse_robot_dict",
    "repair_inertias",
]
