"""Simulation: plants (Pinocchio, MuJoCo), sensors, the closed loop, its log and metrics.

Heavy engines are imported lazily: ``import trocar.sim`` does not load MuJoCo until a
``MujocoPlant`` is asked for.
"""

from trocar.sim.log import FIELDS, Log, LogFormatError, load_log
from trocar.sim.loop import Divergence, SimResult, simulate
from trocar.sim.metrics import Metrics, compute_metrics, format_metrics
from trocar.sim.pinocchio_plant import PinocchioPlant
from trocar.sim.plant import Plant, PlantState, substep_count
from trocar.sim.sensors import IdealSensor, Measurement, Sensor

__all__ = [
    "FIELDS",
    "Divergence",
    "IdealSensor",
    "Log",
    "LogFormatError",
    "Measurement",
    "Metrics",
    "MujocoPlant",
    "PinocchioPlant",
    "Plant",
    "PlantState",
    "Sensor",
    "SimResult",
    "compute_metrics",
    "format_metrics",
    "load_log",
    "simulate",
    "substep_count",
]


def __getattr__(name: str) -> type:
    if name == "MujocoPlant":
        from trocar.sim.mujoco_plant import MujocoPlant

        return MujocoPlant
    raise AttributeError(f"module 'trocar.sim' has no attribute {name!r}")
