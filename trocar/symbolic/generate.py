"""``generate(robot, out_dir)``: every symbolic model of a robot, as code and as a report.

Writes, for a robot named NAME:

- ``NAME_model.py`` (NumPy), ``NAME_model_numba.py`` (numba, ``njit``), ``NAME_model.h`` and
  ``NAME_model.c`` (C99), each with ``inverse_dynamics``, ``inertia_matrix``, ``gravity``,
  ``coriolis``, ``friction``, ``tip_position``, ``tip_jacobian``, ``tip_bias_acceleration``,
  ``link_transforms``, ``dynamics_terms`` (A and b + g at once, for a forward dynamics),
  ``regressor`` and ``base_parameters``; the numba module also has ``dynamics_terms_at``, a C
  entry point of ``dynamics_terms`` that ``trocar.fast``'s compiled loop calls by address;
- ``NAME_model.md`` and ``NAME_model.tex``: the geometry, the base parameters with their
  expressions, the operation counts;
- ``NAME_model.json``: the same numbers, machine-readable.

``docs/symbolic.md`` documents the functions, their conventions and the checks.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path

from trocar.robot.protocol import Robot
from trocar.symbolic.base_parameters import BaseParameterSet, base_parameters
from trocar.symbolic.chain import SymbolicChain, symbolic_chain
from trocar.symbolic.codegen import c_header, c_source, python_module
from trocar.symbolic.models import Models
from trocar.symbolic.program import Function
from trocar.symbolic.report import latex_report, markdown_report

__all__ = ["SymbolicModel", "build", "generate"]


@dataclass(frozen=True)
class SymbolicModel:
    """Every model of one robot, before it is written: functions, base parameters, timings [s]."""

    robot_name: str
    chain: SymbolicChain
    functions: tuple[Function, ...]
    base: BaseParameterSet
    seconds: dict[str, float]

    def function(self, name: str) -> Function:
        for fn in self.functions:
            if fn.name == name:
                return fn
        raise KeyError(name)

    def constants(self) -> dict[str, float]:
        """Every named constant the functions may read, in a stable order."""
        return {str(s): v for s, v in sorted(self.chain.values.items(), key=_constant_order)}

    def summary(self) -> dict:
        return {
            "robot": self.robot_name,
            "nq": self.chain.n,
            "base_parameters": {
                "names": list(self.base.names),
                "values": [float(v) for v in self.base.values],
                "expressions": [str(p.expression) for p in self.base.parameters],
                "count": len(self.base.parameters),
                "numerical_rank": self.base.numerical_rank,
                "standard": 13 * self.chain.n,
                "regrouped_by_rules": len(self.base.by_rules),
                "no_effect": [f"{k}{j}" for j, k in self.base.no_effect],
                "folded_by_qr": [f"{k}{j}" for j, k in self.base.dependent],
                "check_relative_error": self.base.check_error,
            },
            "operations": {fn.name: fn.operations.as_dict() for fn in self.functions},
            "seconds": self.seconds,
        }


def _constant_order(item: tuple[object, float]) -> tuple[int, int, str]:
    sym, _ = item
    name = str(sym)
    head = name.rstrip("0123456789")
    digits = name[len(head) :]
    return (0 if head in ("D", "RL", "GX", "GY", "GZ") else 1, int(digits or 0), head)


def build(robot: Robot) -> SymbolicModel:
    """The ``SymbolicModel`` of a ``trocar.Robot``."""
    t0 = time.perf_counter()
    chain = symbolic_chain(robot)
    models = Models(chain)
    seconds: dict[str, float] = {}
    functions = []
    for name in (
        "link_transforms",
        "tip_position",
        "tip_jacobian",
        "tip_bias_acceleration",
        "inverse_dynamics",
        "inertia_matrix",
        "gravity",
        "coriolis",
        "friction",
        "dynamics_terms",
    ):
        t = time.perf_counter()
        functions.append(getattr(models, name)())
        seconds[name] = time.perf_counter() - t
    t = time.perf_counter()
    base = base_parameters(robot, chain)
    seconds["base_parameters"] = time.perf_counter() - t
    t = time.perf_counter()
    functions.append(models.regressor(base.columns))
    seconds["regressor"] = time.perf_counter() - t
    seconds["total_models"] = time.perf_counter() - t0
    return SymbolicModel(robot.name, chain, tuple(functions), base, seconds)


def generate(robot: Robot, out_dir: str | Path) -> tuple[SymbolicModel, dict[str, Path]]:
    """Build and write every model of ``robot`` under ``out_dir`` (created); returns the model
    and the written files by kind (``numpy``, ``numba``, ``c_header``, ``c_source``,
    ``markdown``, ``latex``, ``json``)."""
    t0 = time.perf_counter()
    model = build(robot)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    stem = f"{_identifier(robot.name)}_model"
    constants = model.constants()
    nq = model.chain.n
    names, values = model.base.names, model.base.values
    head = (
        f"Symbolic model of the robot {robot.name!r} ({nq} joints), generated by trocar symbolic "
        "from its robot file; see docs/symbolic.md. Do not edit: regenerate."
    )
    files = {
        "numpy": out / f"{stem}.py",
        "numba": out / f"{stem}_numba.py",
        "c_header": out / f"{stem}.h",
        "c_source": out / f"{stem}.c",
        "markdown": out / f"{stem}.md",
        "latex": out / f"{stem}.tex",
        "json": out / f"{stem}.json",
    }
    fns = model.functions
    files["numpy"].write_text(python_module(fns, constants, nq, head, names, values))
    files["numba"].write_text(python_module(fns, constants, nq, head, names, values, numba=True))
    prefix = _identifier(robot.name)
    files["c_header"].write_text(c_header(fns, prefix, nq, len(names), head))
    files["c_source"].write_text(
        c_source(fns, constants, prefix, nq, files["c_header"].name, head, names, values)
    )
    model.seconds["total"] = time.perf_counter() - t0
    files["markdown"].write_text(markdown_report(model))
    files["latex"].write_text(latex_report(model))
    files["json"].write_text(json.dumps(model.summary(), indent=2) + "\n")
    return model, files


def _identifier(name: str) -> str:
    out = "".join(ch if ch.isalnum() else "_" for ch in name)
    return out if out and not out[0].isdigit() else f"robot_{out}"
