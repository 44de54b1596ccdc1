"""Generated models kept on disk, so that a program can use a robot's compiled regressor without
regenerating and recompiling it every time (identification, excitation design).

``compiled_model(robot)`` generates the model of ``robot`` into a folder keyed by a hash of the
robot's description (``$TROCAR_CACHE`` or ``~/.cache/trocar/symbolic/<name>-<hash>``), then imports
its numba module (numba's own cache beside it keeps the machine code). The same description gives
the same folder; a changed file gives a new one.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import tempfile
from pathlib import Path
from types import ModuleType
from typing import TYPE_CHECKING

from trocar.robot.protocol import Robot

if TYPE_CHECKING:
    from trocar.symbolic.generate import SymbolicModel

__all__ = ["cache_folder", "compiled_model"]

_LOADED: dict[str, tuple[ModuleType, SymbolicModel | None]] = {}


def _generator_digest() -> str:
    """What the generated code depends on besides the robot: the generator's sources and the
    versions of sympy and trocar (a changed generator must not reuse an old folder)."""
    import sympy

    import trocar

    h = hashlib.sha256(f"{trocar.__version__}|{sympy.__version__}".encode())
    for src in sorted(Path(__file__).parent.glob("*.py")):
        h.update(src.read_bytes())
    return h.hexdigest()


def cache_folder(robot: Robot) -> Path:
    """The folder of ``robot``'s generated model."""
    root = os.environ.get("TROCAR_CACHE")
    base = Path(root) if root else Path.home() / ".cache" / "trocar"
    key = repr(robot.description) + _generator_digest()
    digest = hashlib.sha256(key.encode()).hexdigest()[:16]
    return base / "symbolic" / f"{robot.name}-{digest}"


def compiled_model(robot: Robot, numba: bool = True) -> tuple[ModuleType, SymbolicModel | None]:
    """``(module, SymbolicModel or None)``: the generated module of ``robot`` (numba by default,
    else the NumPy one), generated on first use. The ``SymbolicModel`` is returned when this call
    generated it (else None: the module's ``base_parameters()`` and ``BASE_PARAMETER_NAMES`` say
    what it holds)."""
    from trocar.symbolic.check import load_module
    from trocar.symbolic.generate import _identifier, generate

    folder = cache_folder(robot)
    key = f"{folder}:{numba}"
    if key in _LOADED:
        return _LOADED[key]
    stem = f"{_identifier(robot.name)}_model"
    path = folder / (f"{stem}_numba.py" if numba else f"{stem}.py")
    model = None
    if not path.is_file():
        # generate beside it, then rename: processes that race here all end with one whole folder
        folder.parent.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=f".{folder.name}-", dir=folder.parent))
        try:
            model, _ = generate(robot, tmp)
            os.chmod(tmp, 0o755)  # mkdtemp makes it private; a shared cache stays shared
            try:
                os.rename(tmp, folder)
            except OSError:
                if not folder.is_dir():  # not "another process was first": a real failure
                    raise
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
        if not path.is_file():
            from trocar.errors import ConfigurationError

            raise ConfigurationError(
                f"{folder}: the cache folder has no {path.name}; delete the folder (it is "
                "regenerated) or set TROCAR_CACHE to another folder"
            )
    out = (load_module(path), model)
    _LOADED[key] = out
    return out
