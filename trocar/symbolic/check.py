"""Load the generated code (Python module or compiled C) and check it against Pinocchio.

``compare_with_pinocchio(model, robot)`` evaluates every generated function at random states and
returns the largest error of each against the ``Robot`` (Pinocchio's CRBA, RNEA, frame kinematics
and Jacobians), relative to max(1, |reference|). ``compile_c(source)`` builds a shared library with
``cc -std=c99 -Wall -Werror`` and ``CModel`` calls it through ctypes with the same function names
as the Python modules.
"""

from __future__ import annotations

import ctypes
import hashlib
import importlib.util
import shutil
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path
from types import ModuleType

import numpy as np
import pinocchio as pin

from trocar.errors import ConfigurationError
from trocar.robot.protocol import Robot

__all__ = ["CModel", "compare_with_pinocchio", "compile_c", "load_module"]

CFLAGS = ("-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-shared", "-fPIC")


def load_module(path: str | Path) -> ModuleType:
    """Import a generated Python module from its file."""
    path = Path(path)
    if not path.is_file():
        raise ConfigurationError(f"{path}: no such generated module")
    # a name that is the same in every process: numba's cache refers to the module by name
    # (and by the file's content: a regenerated file is a new module)
    digest = hashlib.sha256(str(path.resolve()).encode() + path.read_bytes()).hexdigest()[:12]
    name = f"trocar_generated_{path.stem}_{digest}"
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, path)
    if spec is None or spec.loader is None:
        raise ConfigurationError(f"{path}: not a Python module")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


def compile_c(source: str | Path, library: str | Path | None = None) -> Path:
    """Compile generated C into a shared library (``cc``, ``CFLAGS``); the library's path."""
    source = Path(source)
    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        raise ConfigurationError(
            "no C compiler (cc or gcc) on PATH: install one to build the C model"
        )
    library = Path(library) if library else source.with_suffix(".so")
    cmd = [cc, *CFLAGS, str(source), "-o", str(library), "-lm"]
    done = subprocess.run(cmd, capture_output=True, text=True)
    if done.returncode != 0:
        raise ConfigurationError(
            f"{source}: the C compiler failed ({' '.join(cmd)}):\n{done.stderr.strip()}"
        )
    return library


class CModel:
    """The compiled C model behind the Python modules' interface (allocating forms only)."""

    def __init__(self, library: str | Path, prefix: str, nq: int, nb: int) -> None:
        self._lib = ctypes.CDLL(str(library))
        self._prefix, self.NQ, self._nb = prefix, nq, nb
        self._shapes = {
            "link_transforms": ((nq + 1, 4, 4), 1),
            "tip_position": ((3,), 1),
            "tip_jacobian": ((3, nq), 1),
            "tip_bias_acceleration": ((3,), 2),
            "inverse_dynamics": ((nq,), 3),
            "inertia_matrix": ((nq, nq), 1),
            "gravity": ((nq,), 1),
            "coriolis": ((nq,), 2),
            "friction": ((nq,), 1),
            "dynamics_terms": ((nq + 1, nq), 2),
            "regressor": ((nq, nb), 3),
        }

    def _call(self, name: str, *arrays: np.ndarray) -> np.ndarray:
        shape, _ = self._shapes[name]
        out = np.zeros(shape)
        args = [np.ascontiguousarray(a, dtype=float) for a in arrays]
        ptr = ctypes.POINTER(ctypes.c_double)
        fn = getattr(self._lib, f"{self._prefix}_{name}")
        fn.restype = None
        fn(*[a.ctypes.data_as(ptr) for a in args], out.ctypes.data_as(ptr))
        return out

    def __getattr__(self, name: str) -> Callable[..., np.ndarray]:
        if name.startswith("_") or name not in self._shapes:
            raise AttributeError(name)
        return lambda *arrays: self._call(name, *arrays)

    def base_parameters(self) -> tuple[tuple[str, ...], np.ndarray]:
        values = np.zeros(self._nb)
        fn = self._lib[f"{self._prefix}_base_parameters"]
        fn.restype = None
        fn(values.ctypes.data_as(ctypes.POINTER(ctypes.c_double)))
        names = (ctypes.c_char_p * self._nb).in_dll(
            self._lib, f"{self._prefix}_base_parameter_names"
        )
        return tuple((n or b"").decode() for n in names), values


def _frames(robot: Robot, data: pin.Data, q: np.ndarray) -> np.ndarray:
    """Joint frames 1..n and the tip frame in the base frame, from Pinocchio (n+1, 4, 4)."""
    pin.framesForwardKinematics(robot.model, data, q)
    frames = [data.oMi[j].homogeneous for j in range(1, robot.nq + 1)]
    frames.append(data.oMf[robot.tip_frame_id].homogeneous)
    return np.array(frames)


def compare_with_pinocchio(
    model: ModuleType | CModel, robot: Robot, states: int = 100, seed: int = 0
) -> dict[str, float]:
    """Largest error of each generated function against ``robot`` over random states.

    States: q uniform within the joint limits, q̇ and q̈ standard normal (q̇ ≠ 0, so Coulomb
    friction is exercised). The regressor is checked through ``W(q, q̇, q̈) β`` against the RNEA
    with friction and rotor inertias."""
    rng = np.random.default_rng(seed)
    lo = np.where(np.isfinite(robot.q_min), robot.q_min, -np.pi)
    hi = np.where(np.isfinite(robot.q_max), robot.q_max, np.pi)
    _, beta = model.base_parameters()
    data = robot.model.createData()
    worst: dict[str, float] = {}
    for _ in range(states):
        q = rng.uniform(lo, hi)
        qd, qdd = rng.normal(size=robot.nq), rng.normal(size=robot.nq)
        tau = robot.inverse_dynamics(q, qd, qdd, with_friction=True)
        pairs = {
            "inertia_matrix": (model.inertia_matrix(q), robot.mass_matrix(q)),
            "gravity": (model.gravity(q), robot.gravity(q)),
            "coriolis": (model.coriolis(q, qd), robot.coriolis_centrifugal(q, qd)),
            "inverse_dynamics": (model.inverse_dynamics(q, qd, qdd), tau),
            "friction": (model.friction(qd), robot.friction(qd)),
            "dynamics_terms": (
                model.dynamics_terms(q, qd),
                np.vstack([robot.mass_matrix(q), robot.nonlinear_effects(q, qd)]),
            ),
            "tip_position": (model.tip_position(q), robot.tip_position(q)),
            "tip_jacobian": (model.tip_jacobian(q), robot.tip_jacobian(q)),
            "tip_bias_acceleration": (
                model.tip_bias_acceleration(q, qd),
                robot.tip_bias_acceleration(q, qd),
            ),
            "regressor": (model.regressor(q, qd, qdd) @ beta, tau),
            "link_transforms": (model.link_transforms(q), _frames(robot, data, q)),
        }
        for key, (got, ref) in pairs.items():
            err = float(
                np.max(np.abs(np.asarray(got) - ref)) / max(1.0, float(np.max(np.abs(ref))))
            )
            worst[key] = max(worst.get(key, 0.0), err)
    return worst
