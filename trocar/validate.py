"""Small argument validators shared by the path and trocar-motion constructors, and
``json_safe`` (strict JSON of results).

Each validator raises ``ConfigurationError`` naming the argument and what was wrong with it.
"""

from __future__ import annotations

import math

import numpy as np

from trocar.errors import ConfigurationError


def finite_number(name: str, value, *, positive: bool = False, nonnegative: bool = False) -> float:
    """``value`` as a finite float (a bool is refused); optionally > 0 or >= 0."""
    if isinstance(value, bool):
        raise ConfigurationError(f"{name} must be a number, got {value!r}")
    try:
        out = float(value)
    except (TypeError, ValueError) as exc:
        raise ConfigurationError(f"{name} must be a number, got {value!r}") from exc
    if not math.isfinite(out):
        raise ConfigurationError(f"{name} must be finite, got {value!r}")
    if positive and out <= 0:
        raise ConfigurationError(f"{name} must be > 0, got {out:g}")
    if nonnegative and out < 0:
        raise ConfigurationError(f"{name} must be >= 0, got {out:g}")
    return out


def vector3(name: str, value) -> np.ndarray:
    """``value`` as 3 finite floats, shape (3,)."""
    try:
        out = np.asarray(value, dtype=float).reshape(-1)
    except (TypeError, ValueError) as exc:
        raise ConfigurationError(f"{name} must be 3 numbers, got {value!r}") from exc
    if out.shape != (3,) or not np.all(np.isfinite(out)):
        raise ConfigurationError(f"{name} must be 3 finite numbers, got {value!r}")
    return out


def json_safe(value):
    """``value`` with every non-finite float replaced by None (JSON ``null``), recursively:
    ``json.dumps(json_safe(x), allow_nan=False)`` then never writes a bare ``NaN``."""
    if isinstance(value, float | np.floating):
        return float(value) if math.isfinite(value) else None
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.ndarray):
        return json_safe(value.tolist())
    if isinstance(value, dict):
        return {str(k): json_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [json_safe(v) for v in value]
    return value
