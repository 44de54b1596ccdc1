"""Reports of runs: paper-style figures (``figures``) and a self-contained 3-D replay (``replay``).

This module holds only what both need: reading fields of a run log and finding the robot it was
run with. The figure and replay functions import matplotlib / build HTML lazily, in their modules:

    from trocar.report.figures import plot_run
    from trocar.report.replay import write_replay_html
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Literal, overload

import numpy as np

from trocar.errors import ConfigurationError
from trocar.robot.protocol import Robot

__all__ = ["log_array", "log_metadata", "robot_for_log", "robot_name_for_log"]


@overload
def log_array(log: Any, name: str, *, required: Literal[True] = True) -> np.ndarray: ...
@overload
def log_array(log: Any, name: str, *, required: bool) -> np.ndarray | None: ...


def log_array(log: Any, name: str, *, required: bool = True) -> np.ndarray | None:
    """Field ``name`` of a run log as a float array (SI units, as stored in the log).

    A log is anything with the documented fields as attributes or items (``trocar.sim.log.Log``,
    a loaded NPZ, a dict). Raises ``ConfigurationError`` naming the field when it is missing and
    ``required``; returns None otherwise.
    """
    value = getattr(log, name, None)
    if value is None:
        try:
            value = log[name]
        except (KeyError, TypeError, IndexError, ValueError):
            value = None
    if value is None:
        if required:
            raise ConfigurationError(
                f"the log has no field {name!r}; write it with trocar.sim.log (fields t, q, x, x_d, "
                f"p_tr, D, e, tau, ...)"
            )
        return None
    return np.asarray(value, dtype=float)


def log_metadata(log: Any) -> dict[str, Any]:
    """The log's metadata record as a dict (it may be stored as a JSON string or bytes)."""
    meta = getattr(log, "metadata", None)
    if meta is None:
        try:
            meta = log["metadata"]
        except (KeyError, TypeError, IndexError, ValueError):
            meta = None
    if meta is None:
        return {}
    if isinstance(meta, np.ndarray):
        meta = meta.item() if meta.shape == () else meta.tolist()
    if isinstance(meta, bytes):
        meta = meta.decode()
    if isinstance(meta, str):
        try:
            meta = json.loads(meta)
        except json.JSONDecodeError as exc:
            raise ConfigurationError(f"the log's metadata is not valid JSON: {exc}") from exc
    if not isinstance(meta, dict):
        raise ConfigurationError(f"the log's metadata must be a JSON object, got {type(meta)}")
    return meta


def _robot_record(meta: dict) -> tuple[str | None, str | None]:
    """(name, source path) of the robot in a metadata record, whatever its exact shape."""
    robot = meta.get("robot")
    name = meta.get("robot_name")
    source = meta.get("robot_source") or meta.get("robot_path")
    if isinstance(robot, str):
        name = name or robot
    elif isinstance(robot, dict):
        name = name or robot.get("name")
        source = source or robot.get("source") or robot.get("path") or robot.get("file")
    return name, source


def robot_name_for_log(log: Any) -> str:
    """The robot's name as recorded in the log's metadata ('' when absent)."""
    name, source = _robot_record(log_metadata(log))
    return str(name or source or "")


def robot_for_log(log: Any, override: str | Path | None = None) -> Robot:
    """The robot a log was run with: ``override`` (built-in name or robot file) when given, else
    the robot file recorded in the metadata when it still exists, else the recorded built-in name.

    Raises ``ConfigurationError`` when none of them can be loaded (say ``--robot NAME|FILE``).
    """
    from trocar import load_robot

    if override:
        return load_robot(override)
    name, source = _robot_record(log_metadata(log))
    candidates = []
    if source and Path(source).is_file():
        candidates.append(source)
    if name:
        candidates.append(name)
    errors = []
    for candidate in candidates:
        try:
            return load_robot(candidate)
        except Exception as exc:  # a missing built-in, a moved file: try the next one
            errors.append(f"{candidate}: {exc}")
    detail = "; ".join(errors) if errors else "the metadata names no robot"
    raise ConfigurationError(
        f"cannot find the robot of this log ({detail}); give it with --robot NAME|FILE"
    )
