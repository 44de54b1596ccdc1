"""Write an identified model as a robot file that ``--controller-robot FILE`` loads.

A DH robot gets a complete robot file (its geometry and limits as in the nominal file, the
identified inertial parameters, rotor inertias and friction in ``[joints.inertia]``). A URDF robot
gets the nominal robot file with the identified parameters as per-joint overrides
(``[joints.NAME]``: ``IA FV FS`` and ``XX … M`` in the joint's normalised frame,
``docs/urdf_robots.md``), pointing at the same URDF.
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from trocar.errors import ConfigurationError
from trocar.robot.description import dh_rows
from trocar.robot.protocol import Robot
from trocar.robot.urdf_robot import UrdfRobotDescription
from trocar.symbolic.chain import STANDARD

__all__ = ["dumps_toml", "identified_robot_text"]


def _value(v: object) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if not math.isfinite(v):
            raise ConfigurationError(f"cannot write a non-finite number ({v!r}) to a robot file")
        return repr(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    raise ConfigurationError(f"cannot write {type(v).__name__} to TOML")


def dumps_toml(data: dict) -> str:
    """TOML text of nested dicts (tables), lists of dicts (arrays of tables) and scalars."""
    lines: list[str] = []
    _table(data, [], lines)
    return "\n".join(lines).strip() + "\n"


def _table(data: dict, path: list[str], lines: list[str]) -> None:
    scalars = {k: v for k, v in data.items() if not _is_table(v) and not _is_table_list(v)}
    if path and (scalars or not data):
        lines.append(f"[{'.'.join(_key(p) for p in path)}]")
    for k, v in scalars.items():
        lines.append(f"{_key(k)} = {_value(v)}")
    if scalars:
        lines.append("")
    for k, v in data.items():
        if _is_table(v):
            _table(v, path + [k], lines)
        elif _is_table_list(v):
            for item in v:
                lines.append(f"[[{'.'.join(_key(p) for p in path + [k])}]]")
                sub = {kk: vv for kk, vv in item.items() if not _is_table(vv)}
                for kk, vv in sub.items():
                    lines.append(f"{_key(kk)} = {_value(vv)}")
                for kk, vv in item.items():
                    if _is_table(vv):
                        _table(vv, path + [k, kk], lines)
                lines.append("")


def _is_table(v: object) -> bool:
    return isinstance(v, dict)


def _is_table_list(v: object) -> bool:
    return isinstance(v, list) and bool(v) and all(isinstance(x, dict) for x in v)


def _key(k: str) -> str:
    return k if k.replace("_", "").replace("-", "").isalnum() else _value(k)


def identified_robot_text(nominal: Robot, pi: np.ndarray, name: str, notes: Sequence[str]) -> str:
    """Robot-file text of ``nominal`` (a ``Robot``) with the standard parameters ``pi`` (13 per
    link, ``STANDARD`` order)."""
    d = nominal.description
    params = [dict(zip(STANDARD, (float(x) for x in pi[13 * j : 13 * j + 13]), strict=True))
              for j in range(d.nq)]  # fmt: skip
    if isinstance(d, UrdfRobotDescription) and d.urdf:
        return _urdf_text(d, params, name, notes)
    dh_joints, tool = dh_rows(d)
    joints: list[dict[str, Any]] = []
    data = {
        "robot": {
            "name": name,
            "gravity": list(d.gravity),
            "notes": list(notes) + [f"nominal: {n}" for n in d.notes],
        },
        "joints": joints,
        "tool": {"name": tool.name, "alpha": tool.alpha, "d": tool.d,
                 "theta": tool.theta, "r": tool.r},
    }  # fmt: skip
    for joint, p in zip(dh_joints, params, strict=True):
        joints.append(
            {
                "name": joint.name,
                "type": joint.type,
                "alpha": joint.alpha,
                "d": joint.d,
                "theta": joint.theta,
                "r": joint.r,
                "limits": {
                    "q_min": joint.q_min,
                    "q_max": joint.q_max,
                    "qd_max": joint.qd_max,
                    "tau_max": joint.tau_max,
                },
                "inertia": p,
            }
        )
    return dumps_toml(data)


def _urdf_text(
    d: UrdfRobotDescription, params: list[dict[str, float]], name: str, notes: Sequence[str]
) -> str:
    source = Path(d.source)
    if not source.is_file():
        raise ConfigurationError(
            f"{d.source}: the nominal robot file is needed to write the identified one"
        )
    data = tomllib.loads(source.read_text())
    data["robot"]["name"] = name
    data["robot"]["notes"] = list(notes) + [f"nominal: {n}" for n in d.notes]
    if not d.urdf_reference.startswith("package://"):
        data["urdf"]["file"] = d.urdf  # resolved: the new file may live elsewhere
    joints = data.setdefault("joints", {})
    for joint, p in zip(d.joints, params, strict=True):
        table = joints.setdefault(joint.name, {})
        table.update(p)
    return dumps_toml(data)
