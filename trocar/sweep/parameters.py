"""What a sweep file may fix or sweep, and how each value is checked.

The table comes from the ``RunConfig`` declarations (``trocar.run_schema``): every declared field
with its ``Kind``, plus the names that exist only in sweep files — ``mass_scale_<j>`` /
``inertia_scale_<j>`` (link j from 1, multiplying ``mass_scale`` / ``inertia_scale``) and
``trocar_offset_{x,y,z}`` [m] (the trocar and the paths moved). Any other name is a law option,
checked when the laws are built. Every error is a ``SweepSpecError`` naming file, table and key.
"""

from __future__ import annotations

from functools import cache
from typing import Any, NamedTuple

from trocar.errors import ConfigurationError
from trocar.run_schema import POSITIVE, REAL, Kind, Param

__all__ = ["Parameter", "SweepSpecError", "TROCAR_OFFSETS", "check_value", "parameter"]

TROCAR_OFFSETS = ("trocar_offset_x", "trocar_offset_y", "trocar_offset_z")
_SCALES = ("mass_scale", "inertia_scale")


class SweepSpecError(ConfigurationError):
    """A sweep file is malformed; the message names the file, the table and the key."""


class Parameter(NamedTuple):
    """One name a sweep file may give in [fixed] or [axes]."""

    name: str
    target: str
    """'config' (a RunConfig field), 'mass_link' / 'inertia_link' (one link's factor),
    'offset' (a trocar offset) or 'law' (a law option)."""
    kind: Kind | None
    """How its values are checked (None: a law option, checked when the law is built)."""
    param: Param | None
    """The RunConfig field's declaration (None for the sweep-only names and law options)."""

    @property
    def as_written(self) -> bool:
        return self.param is not None and self.param.as_written


@cache
def declarations() -> dict[str, Param]:
    """Field name → ``Param`` of ``RunConfig``."""
    from trocar.experiment import RunConfig
    from trocar.run_schema import declared

    return declared(RunConfig)


def link_of(name: str) -> int:
    """The link number j of ``mass_scale_<j>`` / ``inertia_scale_<j>``."""
    return int(name.rsplit("_", 1)[1])


def parameter(name: str) -> Parameter:
    """What ``name`` is in a sweep file."""
    for scale, target in zip(_SCALES, ("mass_link", "inertia_link"), strict=True):
        prefix = f"{scale}_"
        if name.startswith(prefix) and name[len(prefix) :].isdigit():
            return Parameter(name, target, POSITIVE, None)
    if name in TROCAR_OFFSETS:
        return Parameter(name, "offset", REAL, None)
    param = declarations().get(name)
    if param is not None:
        return Parameter(name, "config", param.kind, param)
    return Parameter(name, "law", None, None)


def not_a_parameter(name: str) -> str | None:
    """How a sweep file gives ``name`` when it is a RunConfig field named in [sweep] (robot,
    path, law, law options), else None."""
    param = declarations().get(name)
    return param.sweep_hint if param is not None and param.sweep == "sweep" else None


# -- errors and plain values ----------------------------------------------------------------------


def place(where: str, table: str, key: str | None = None) -> str:
    """``key`` of ``[table]`` in the file ``where``, as a message names it."""
    return f"{where}: [{table}]" + (f" {key}" if key else "")


def where_error(where: str, table: str, key: str | None, message: str) -> SweepSpecError:
    """The error for ``key`` of ``[table]`` in the file ``where``."""
    return SweepSpecError(f"{place(where, table, key)}: {message}")


# -- parameter values -----------------------------------------------------------------------------


def check_value(where: str, table: str, key: str, name: str, v: Any, robot_nq: int | None) -> Any:
    """Check one value of parameter ``name`` (at ``[table] key``); returns it normalised as the
    run gets it (floats as float, unless the field is ``as_written``)."""
    p = parameter(name)
    if p.kind is None:  # a law option: any TOML scalar, checked when the law is built
        if isinstance(v, dict):
            raise where_error(where, table, key, "a law option must be a value, not a table")
        return v
    kind: Kind = p.kind
    if name in _SCALES:
        if isinstance(v, list) and table == "fixed":
            return _per_link(where, table, key, name, v, robot_nq)
        kind = POSITIVE  # one factor for all links: a scalar
        p = Parameter(name, "config", kind, None)
    value = v if p.as_written else kind.from_file(v)
    if not kind.accepts(value):
        what = p.param.requirement if p.param is not None else kind.requirement
        raise where_error(where, table, key, f"must be {what}, got {v!r}")
    return value


def _per_link(where: str, table: str, key: str, name: str, v: list, robot_nq: int | None) -> list:
    """[fixed] mass_scale / inertia_scale as a list: one factor per link."""
    if robot_nq is not None and len(v) != robot_nq:
        raise where_error(
            where, table, key, f"expected 1 factor or {robot_nq} (one per link), got {len(v)}"
        )
    return [check_value(where, table, key, f"{name}_1", x, robot_nq) for x in v]
