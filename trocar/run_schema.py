"""One declaration per parameter of a run, read by every view of it.

Each field of ``trocar.experiment.RunConfig`` carries a ``Param`` in its dataclass metadata
(``field(default=..., metadata=declare(...))``): its unit, the ``Kind`` of value it takes (the
check), its command-line flag(s) with their help, how a sweep file may give it, and whether it is
internal. ``RunConfig`` checks itself with ``check_declared``; ``trocar run`` and ``trocar serve``
build their options from the declarations (``trocar.cli.options``), the sweep file its parameter
table and its stable run keys (``trocar.sweep.parameters``, ``trocar.sweep.keys``). A new field is
declared once, here in its metadata, and appears in all of them.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from dataclasses import MISSING, dataclass, fields
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np

from trocar.errors import ConfigurationError
from trocar.validate import is_real

if TYPE_CHECKING:
    from _typeshed import DataclassInstance

__all__ = [
    "BOOLEAN",
    "COUNT",
    "FACTORS",
    "NON_NEGATIVE",
    "OBSERVER_RATE",
    "OPTIONS",
    "POINT",
    "POSITIVE",
    "REAL",
    "TEXT",
    "UNSET",
    "Choice",
    "Flag",
    "Kind",
    "Number",
    "Param",
    "check_declared",
    "declare",
    "declared",
    "default_of",
    "non_default",
]


class Kind:
    """The values a parameter takes: ``accepts`` (the check), ``requirement`` (said in errors),
    ``from_file`` (a sweep file's value, normalised) and ``from_text`` (a command-line value)."""

    name = "value"
    """Short name (a sweep file's parameter table, the docs): 'float > 0', 'choice', ..."""
    requirement = "a value"
    """What a good value is, completing '<name> must be ...'."""
    sampleable = False
    """Whether a sweep may draw it from a low/high range."""

    def accepts(self, value: Any) -> bool:
        return True

    def from_file(self, value: Any) -> Any:
        return value

    def from_text(self, text: str) -> Any:
        return text


@dataclass(frozen=True)
class Number(Kind):
    """A finite number, optionally bounded below (``low``, strictly or not) or whole."""

    low: float | None = None
    strict: bool = True
    integer: bool = False

    def _bounded(self, what: str) -> str:
        return what if self.low is None else f"{what} {'>' if self.strict else '>='} {self.low:g}"

    @property
    def name(self) -> str:  # type: ignore[override]
        return self._bounded("int" if self.integer else "float")

    @property
    def requirement(self) -> str:  # type: ignore[override]
        return self._bounded("an integer" if self.integer else "a finite number")

    @property
    def sampleable(self) -> bool:  # type: ignore[override]
        return not self.integer

    def accepts(self, value: Any) -> bool:
        if not is_real(value) or not math.isfinite(value):
            return False
        if self.integer and not isinstance(value, int | np.integer):
            return False
        if self.low is None:
            return True
        return value > self.low if self.strict else value >= self.low

    def from_file(self, value: Any) -> Any:
        if not is_real(value):
            return value
        if self.integer:
            return int(value) if math.isfinite(value) and float(value).is_integer() else value
        return float(value)

    def from_text(self, text: str) -> Any:
        return int(text) if self.integer else float(text)


@dataclass(frozen=True)
class Choice(Kind):
    """One of a few names."""

    options: tuple[str, ...] = ()
    name = "choice"

    @property
    def requirement(self) -> str:  # type: ignore[override]
        return f"one of {', '.join(self.options)}"

    def accepts(self, value: Any) -> bool:
        return isinstance(value, str) and value in self.options


class _Boolean(Kind):
    name = "bool"
    requirement = "true or false"

    def accepts(self, value: Any) -> bool:
        return isinstance(value, bool | np.bool_)


class _Text(Kind):
    name = "str"
    requirement = "a name or a file"

    def accepts(self, value: Any) -> bool:
        return isinstance(value, str | os.PathLike) and str(value) != ""


class _Point(Kind):
    name = "3 floats"
    requirement = "[x, y, z]: 3 finite numbers"

    def accepts(self, value: Any) -> bool:
        if isinstance(value, str | bytes | Mapping):
            return False
        try:
            items = list(value)
        except TypeError:
            return False
        return len(items) == 3 and all(is_real(x) and math.isfinite(x) for x in items)

    def from_file(self, value: Any) -> Any:
        return tuple(float(x) for x in value) if self.accepts(value) else value

    def from_text(self, text: str) -> Any:
        return float(text)


def _positive_numbers(value: Any, allow_scalar: bool = True) -> bool:
    """A finite number > 0, or a non-empty 1-D sequence of them."""
    if is_real(value):
        return allow_scalar and math.isfinite(value) and value > 0
    if isinstance(value, str | bytes | Mapping):
        return False
    try:
        arr = np.asarray(value)
    except (TypeError, ValueError):
        return False
    if arr.ndim != 1 or arr.size == 0 or arr.dtype.kind not in "iuf":
        return False
    return bool(np.all(np.isfinite(arr)) and np.all(arr > 0))


class _Factors(Kind):
    name = "float > 0"
    requirement = "finite and > 0 (a scalar or one factor per link)"
    sampleable = True

    def accepts(self, value: Any) -> bool:
        return _positive_numbers(value)

    def from_file(self, value: Any) -> Any:
        if isinstance(value, list):
            return [float(x) if is_real(x) else x for x in value]
        return float(value) if is_real(value) else value

    def from_text(self, text: str) -> Any:
        return float(text)


class _ObserverRate(Kind):
    name = "σ_d or 'auto'"
    requirement = "'auto' or a disturbance rate σ_d > 0 (a scalar or one per joint)"
    sampleable = True

    def accepts(self, value: Any) -> bool:
        return value == "auto" or _positive_numbers(value)

    def from_text(self, text: str) -> Any:
        return text if text == "auto" else float(text)


class _Options(Kind):
    name = "law options"
    requirement = "a mapping of law option names to values"

    def accepts(self, value: Any) -> bool:
        return isinstance(value, Mapping)


class _Unset:
    def __repr__(self) -> str:
        return "UNSET"


UNSET = _Unset()
"""No value (``Param.serve_default``: the field's own default)."""

POSITIVE = Number(low=0.0)
NON_NEGATIVE = Number(low=0.0, strict=False)
REAL = Number()
COUNT = Number(low=0.0, strict=False, integer=True)
BOOLEAN = _Boolean()
TEXT = _Text()
POINT = _Point()
FACTORS = _Factors()
OBSERVER_RATE = _ObserverRate()
OPTIONS = _Options()


class Flag(NamedTuple):
    """A command-line flag of a parameter (``trocar run``, and ``trocar serve`` for served ones)."""

    name: str
    """'--plant-dt', or a name without dashes for a positional argument."""
    help: str
    metavar: str | tuple[str, ...] | None = None
    factor: float = 1.0
    """The field's value = the flag's value × this (1e-3: a flag in mm for a field in m)."""
    const: Any = None
    """For a flag that takes no value: the value it sets (None: a value follows the flag, or the
    opposite of a boolean field's default)."""
    nargs: int | str | None = None
    implies: tuple[tuple[str, Any], ...] = ()
    """Other fields the flag sets when given: ((field, value), ...)."""
    option: str | None = None
    """For the flags of ``law_options``: the law option the flag sets."""
    kind: Kind | None = None
    """The value's kind when it is not the field's (a law option's)."""


@dataclass(frozen=True)
class Param:
    """Everything about one run parameter besides its name, type and default."""

    unit: str
    """SI unit of the value ('s', 'Hz', 'm', '-' for a ratio, '' for a name or a switch)."""
    kind: Kind
    """The values it takes (checked by ``check_declared``)."""
    none: str = ""
    """What None means when None is allowed (empty: None is not allowed)."""
    flags: tuple[Flag, ...] = ()
    """Its command-line flags (usually one)."""
    sweep: str = "axis"
    """How a sweep file gives it: 'axis' (in [fixed] or as an axis), 'fixed' ([fixed] only) or
    'sweep' (not a parameter: the [sweep] table names it, ``sweep_hint`` says how)."""
    sweep_hint: str = ""
    as_written: bool = False
    """A sweep file's value goes to RunConfig as the file wrote it (an integer stays an integer),
    as sweeps always did for this field: its run keys stay those of older results."""
    added_later: bool = False
    """Added after sweeps were first written: left out of run keys and derived seeds while at its
    default, so the keys and seeds of older sweep files do not change."""
    internal: str = ""
    """Why neither command-line flag nor sweep file is meant to set it (empty: not internal)."""
    serve: bool = False
    """``trocar serve`` runs it (robot, law, plant, noise ...); the others it refuses."""
    serve_default: Any = UNSET
    """The default of ``trocar serve`` where it differs from the field's."""

    @property
    def requirement(self) -> str:
        """What a good value is, with its unit: 'a finite number > 0 [s]'."""
        unit = f" [{self.unit}]" if self.unit not in ("", "-") else ""
        return f"{self.kind.requirement}{unit}"

    def check(self, name: str, value: object) -> None:
        """``ConfigurationError`` naming ``name``, its unit and what it takes, if ``value`` is bad."""
        if value is None and self.none:
            return
        if not self.kind.accepts(value):
            none = f" (or None: {self.none})" if self.none else ""
            raise ConfigurationError(f"{name} must be {self.requirement}{none}, got {value!r}")


def declare(unit: str, kind: Kind, *flags: Flag, **more: Any) -> dict[str, Param]:
    """The ``metadata`` of a declared dataclass field: ``field(default=..., metadata=declare(...))``."""
    return {"param": Param(unit, kind, flags=tuple(flags), **more)}


def declared(cls: type[DataclassInstance]) -> dict[str, Param]:
    """Field name → ``Param`` of every declared field of the dataclass ``cls``, in order."""
    return {f.name: f.metadata["param"] for f in fields(cls) if "param" in f.metadata}


def default_of(cls: type[DataclassInstance], name: str) -> Any:
    """The default value of field ``name`` of the dataclass ``cls``."""
    for f in fields(cls):
        if f.name == name:
            if f.default is not MISSING:
                return f.default
            if f.default_factory is not MISSING:
                return f.default_factory()
            raise ConfigurationError(f"{cls.__name__}.{name} has no default")
    raise ConfigurationError(f"{cls.__name__} has no field {name!r}")


def check_declared(obj: DataclassInstance) -> None:
    """Check every declared field of the dataclass instance ``obj`` against its ``Param``."""
    for name, param in declared(type(obj)).items():
        param.check(name, getattr(obj, name))


def non_default(obj: DataclassInstance) -> list[str]:
    """The declared fields of ``obj`` whose value differs from the field's default."""
    cls = type(obj)
    return [n for n in declared(cls) if getattr(obj, n) != default_of(cls, n)]
