"""The validators every constructor and file reader of trocar uses, and ``json_safe``.

Every validator has the same form, ``check(value, where, fix="", *, ..., error=...)``:

- ``value``: what to check;
- ``where``: what it is, as the message should name it: an argument (``"line length [m]"``) or
  a place in a file (``"robot.toml: joints[2] (q3).limits.qd_max"``);
- ``fix``: how to correct it, appended to the message (optional);
- ``error``: the ``TrocarError`` subclass raised (``ConfigurationError`` by default; the robot
  file readers pass ``RobotFileError``).

Each returns the value normalised (a float, a float array, the table) so that a constructor
reads ``self.radius = number(radius, "circle radius [m]", positive=True)``.
"""

from __future__ import annotations

import difflib
import math
import numbers
import re
from collections.abc import Callable, Iterable
from typing import Any, TypeGuard

import numpy as np

from trocar.errors import ConfigurationError, TrocarError

__all__ = [
    "angle",
    "is_real",
    "json_safe",
    "notes",
    "number",
    "number_list",
    "string",
    "table",
    "vector",
]


def _message(text: str, fix: str) -> str:
    return f"{text}; {fix}" if fix else text


def is_real(value: object) -> TypeGuard[float]:
    """A real scalar (Python or NumPy, a 0-d array included), not a bool and not a string (typed
    as a float: each of them compares and converts as one)."""
    if isinstance(value, bool | np.bool_):
        return False
    if isinstance(value, np.ndarray):
        return value.ndim == 0 and value.dtype.kind in "iuf"
    return isinstance(value, numbers.Real)


def number(
    value: object,
    where: str,
    fix: str = "",
    *,
    positive: bool = False,
    nonnegative: bool = False,
    integer: bool = False,
    error: type[TrocarError] = ConfigurationError,
) -> float:
    """``value`` as a finite float (an int when ``integer``); optionally > 0 or >= 0.

    A bool or a string is refused, even one that reads as a number (``"80"`` in a TOML file is a
    mistake to report, not to guess)."""
    if not is_real(value):
        raise error(
            _message(f"{where} must be a number, got {type(value).__name__} {value!r}", fix)
        )
    out = float(value)
    if positive and not out > 0:  # NaN included
        raise error(_message(f"{where} must be > 0, got {out!r}", fix))
    if nonnegative and not out >= 0:
        raise error(_message(f"{where} must be >= 0, got {out!r}", fix))
    if not math.isfinite(out):
        raise error(_message(f"{where} is not finite ({out!r}): it must be a finite number", fix))
    if integer and not out.is_integer():
        raise error(_message(f"{where} must be an integer, got {out!r}", fix))
    return int(out) if integer else out


def _all_real(value: object) -> bool:
    """Every entry of a (nested) list or tuple is a real scalar, or an array of numbers."""
    if isinstance(value, list | tuple):
        return all(_all_real(v) for v in value)
    if isinstance(value, np.ndarray):
        return value.dtype.kind in "iuf"
    return is_real(value)


def vector(
    value: object,
    where: str,
    fix: str = "",
    *,
    size: int | None = 3,
    scalar: bool = False,
    positive: bool = False,
    nonnegative: bool = False,
    error: type[TrocarError] = ConfigurationError,
) -> np.ndarray:
    """``value`` as ``size`` finite floats, a new array of shape ``(size,)`` (``size=None``: any
    non-zero length); with ``scalar``, one number stands for all ``size`` entries (a per-joint
    setting given once). Optionally every entry > 0 or >= 0. Strings and bools are refused, also
    as entries."""

    def need() -> str:
        if size is None:
            return "at least one finite number"
        text = f"{size} finite numbers" + (" (a 3-vector)" if size == 3 else "")
        return f"one finite number or {text}" if scalar else text

    if isinstance(value, str | bytes) or not _all_real(value):
        got = f"{type(value).__name__} {value!r}"
        raise error(_message(f"{where} must be {need()}, got {got}", fix))
    try:
        out = np.array(value, dtype=float).reshape(-1)
    except (TypeError, ValueError) as exc:
        raise error(_message(f"{where} must be {need()}, got {value!r}", fix)) from exc
    if scalar and size is not None and out.size == 1:
        out = np.full(size, out[0])
    if out.size == 0 or (size is not None and out.shape != (size,)):
        raise error(_message(f"{where} must be {need()}, got {value!r}", fix))
    if not np.isfinite(out).all():
        raise error(_message(f"{where} is not finite ({value!r}): it must be {need()}", fix))
    if positive and not (out > 0).all():
        raise error(_message(f"{where} must be > 0 (every entry), got {value!r}", fix))
    if nonnegative and not (out >= 0).all():
        raise error(_message(f"{where} must be >= 0 (every entry), got {value!r}", fix))
    return out


def number_list(
    value: object,
    where: str,
    fix: str = "",
    *,
    size: int | None = None,
    item: Callable[..., float] = number,
    error: type[TrocarError] = ConfigurationError,
) -> tuple[float, ...]:
    """A list read from a file, every entry checked by ``item`` (``number`` or ``angle``) so that
    a message names the entry (``where[2]``). ``size``: the required length (None: any >= 1)."""
    if (
        not isinstance(value, list | tuple)
        or not value
        or (size is not None and len(value) != size)
    ):
        need = "a non-empty list of numbers" if size is None else f"a list of {size} numbers"
        raise error(_message(f"{where} must be {need}, got {value!r}", fix))
    return tuple(item(v, f"{where}[{i}]", fix, error=error) for i, v in enumerate(value))


_PI_EXPRESSION = re.compile(
    r"^\s*(?P<sign>[+-])?\s*(?P<coef>\d+(\.\d*)?|\.\d+)?\s*\*?\s*pi\s*(/\s*(?P<den>\d+(\.\d*)?))?\s*$"
)


def angle(
    value: object, where: str, fix: str = "", *, error: type[TrocarError] = ConfigurationError
) -> float:
    """An angle [rad]: a finite number, or an expression ``"pi/2"``, ``"-pi/2"``, ``"2*pi/3"``
    (what a file may write for exact multiples of pi). Division by zero is refused."""
    if not isinstance(value, str):
        return number(value, where, fix, error=error)
    forms = "a number [rad] or an expression like 'pi/2', '-pi/2', '2*pi/3'"
    m = _PI_EXPRESSION.match(value)
    if m is None:
        raise error(_message(f"{where} must be an angle: {forms}; got {value!r}", fix))
    den = float(m["den"]) if m["den"] else 1.0
    if den == 0.0:
        raise error(
            _message(f"{where} must be an angle, but {value!r} divides by zero; write {forms}", fix)
        )
    out = (float(m["coef"]) if m["coef"] else 1.0) * math.pi / den
    return -out if m["sign"] == "-" else out


def string(
    value: object,
    where: str,
    fix: str = "",
    *,
    nonempty: bool = False,
    error: type[TrocarError] = ConfigurationError,
) -> str:
    """``value`` when it is a string (and not empty, with ``nonempty``)."""
    if not isinstance(value, str):
        raise error(
            _message(f"{where} must be a string, got {type(value).__name__} {value!r}", fix)
        )
    if nonempty and not value:
        raise error(_message(f"{where} must be a non-empty string", fix))
    return value


def notes(
    value: object, where: str, fix: str = "", *, error: type[TrocarError] = ConfigurationError
) -> tuple[str, ...]:
    """Free-text notes: one string or a list of strings, as a tuple."""
    if isinstance(value, str):
        return (value,)
    if isinstance(value, list | tuple) and all(isinstance(v, str) for v in value):
        return tuple(value)
    raise error(_message(f"{where} must be a string or a list of strings, got {value!r}", fix))


def table(
    value: object,
    where: str,
    required: Iterable[str] = (),
    optional: Iterable[str] = (),
    *,
    fix: str = "",
    error: type[TrocarError] = ConfigurationError,
) -> dict[str, Any]:
    """A table of a file (a dict) with every ``required`` key and no key outside ``required`` and
    ``optional``; an unknown key close to an allowed one is named as the likely typo."""
    required, allowed = set(required), set(required) | set(optional)
    if not isinstance(value, dict):
        raise error(_message(f"{where}: expected a table, got {type(value).__name__}", fix))
    unknown = sorted(set(value) - allowed)
    if unknown:
        close = difflib.get_close_matches(unknown[0], sorted(allowed), n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise error(
            _message(f"{where}: unknown key(s) {unknown}{hint}; allowed: {sorted(allowed)}", fix)
        )
    missing = sorted(required - set(value))
    if missing:
        raise error(_message(f"{where}: missing key(s) {missing}", fix))
    return value


def json_safe(value: object) -> Any:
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
