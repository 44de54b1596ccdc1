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

__all__ = ["cache_folder", "compiled_model"]

_LOADED: dict[str, tuple] = {}


def cache_folder(robot) -> Path:
    """The folder of ``robot``'s generated model."""
    root = os.environ.get("TROCAR_CACHE")
    base = Path(root) if root else Path.home() / ".cache" / "trocar"
    digest = hashlib.sha256(repr(robot.description).encode()).hexdigest()[:16]
    return base / "symbolic" / f"{robot.name}-{digest}"


def compiled_model(robot, numba: bool = True):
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
        model, _ = generate(robot, tmp)
        try:
            os.rename(tmp, folder)
        except OSError:  # another process was first
            shutil.rmtree(tmp, ignore_errors=True)
    out = (load_module(path), model)
    _LOADED[key] = out
    return out
