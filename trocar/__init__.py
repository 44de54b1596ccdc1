"""trocar: a redundant robot moves a surgical instrument through a fixed point (the trocar).

Operational-space torque control of the instrument tip with a null-space posture torque that pulls
the instrument onto the trocar (Michelin, Poignet, Dombre, IROS 2004), reproduced and extended.
"""

from trocar.errors import (
    ConfigurationError,
    InconsistentInertiaError,
    ProtocolError,
    RobotFileError,
    SimulationDiverged,
    TrocarError,
    UnreachablePathError,
)
from trocar.robot import RepairedParametersWarning, Robot, RobotDescription, load_robot

__version__ = "0.1.0"

__all__ = [
    "ConfigurationError",
    "InconsistentInertiaError",
    "ProtocolError",
    "RepairedParametersWarning",
    "Robot",
    "RobotDescription",
    "RobotFileError",
    "SimulationDiverged",
    "TrocarError",
    "UnreachablePathError",
    "__version__",
    "load_robot",
]
