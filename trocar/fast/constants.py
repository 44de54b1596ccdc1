"""The constants of a law kernel, declared once: the packing and the kernel's indices both come
from that declaration.

A law kernel reads its gains and options from one float64 array ``K``. Its layout is a
``ConstantLayout`` of ``Field`` s, each with a name, a size (a count, or ``JOINTS``: one value per
joint) and where its value comes from in the straightforward law (which has validated it). The
fixed-size fields come first, in the order declared; the per-joint fields follow, in the order
declared, ``nq`` values each. From the same declaration:

- ``layout.pack(law, nq)`` writes the array the kernel reads (plain NumPy, once per law object);
- ``layout.index`` is a named tuple of the offsets the kernel uses (numba reads a global named
  tuple as compile-time constants): for a fixed-size field its offset, for a per-joint field its
  slot, the value of joint ``j`` being at ``index.joints + index.<field> * nq + j``.

Declare the layout in the kernel's own file: numba's on-disk cache keys a kernel on its own file,
so for a kernel outside ``trocar/fast`` (which ``trocar.fast.kernel_cache`` does not watch) a
layout edited elsewhere would leave stale offsets in the cached machine code.
"""

from __future__ import annotations

import keyword
from collections import namedtuple
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from trocar.errors import ConfigurationError

__all__ = ["JOINTS", "ConstantLayout", "Field"]

JOINTS = "joints"
"""The size of a per-joint field: ``nq`` values."""

_RESERVED = frozenset({"joints", "count", "index"})

_make_named_tuple: Callable[..., Any] = namedtuple
"""``collections.namedtuple``, for the index types: their names are the layout's, known at run
time only (so mypy types an index's attributes as Any)."""


@dataclass(frozen=True)
class Field:
    """One entry of a kernel's constants.

    ``name``: the index name in the kernel (a Python identifier); ``size``: number of float64,
    or ``JOINTS``; ``value``: ``value(law)`` reads it from the straightforward law (a number, a
    bool (1.0 / 0.0), an array of ``size`` values or one value to broadcast; None leaves zeros);
    ``doc``: meaning and unit.
    """

    name: str
    size: int | str
    value: Callable[[Any], Any]
    doc: str = ""

    def __post_init__(self) -> None:
        if not self.name.isidentifier() or keyword.iskeyword(self.name):
            raise ConfigurationError(f"constant field name {self.name!r} is not an identifier")
        if self.name.startswith("_") or self.name in _RESERVED:
            raise ConfigurationError(
                f"constant field name {self.name!r} is reserved (names starting with '_' and "
                f"{sorted(_RESERVED)}); rename it"
            )
        if self.size != JOINTS and not (isinstance(self.size, int) and self.size >= 1):
            raise ConfigurationError(
                f"constant field {self.name!r}: size must be an int >= 1 or JOINTS, "
                f"got {self.size!r}"
            )


class ConstantLayout:
    """The layout of a law kernel's constants (see the module docstring)."""

    def __init__(self, name: str, *fields: Field) -> None:
        names = [f.name for f in fields]
        repeated = sorted({n for n in names if names.count(n) > 1})
        if repeated:
            raise ConfigurationError(f"constant layout {name!r}: fields {repeated} repeated")
        self.name = name
        self.fixed = tuple(f for f in fields if f.size != JOINTS)
        """The fixed-size fields, in layout order."""
        self.per_joint = tuple(f for f in fields if f.size == JOINTS)
        """The per-joint fields, in layout order."""
        offsets: dict[str, int] = {}
        o = 0
        for f in self.fixed:
            offsets[f.name] = o
            o += int(f.size)
        self.fixed_size = o
        """Number of float64 before the per-joint block [count]."""
        for slot, f in enumerate(self.per_joint):
            offsets[f.name] = slot
        index_type = _make_named_tuple(f"{name}Index", ["joints", *offsets])
        self.index: Any = index_type(self.fixed_size, *offsets.values())
        """Offsets (fixed-size fields), slots (per-joint fields) and ``joints`` (start of the
        per-joint block), for the kernel."""

    def __repr__(self) -> str:
        return f"<ConstantLayout {self.name}: {', '.join(self.index._fields)}>"

    def size(self, nq: int) -> int:
        """Number of float64 of the constants of an ``nq``-joint robot."""
        return self.fixed_size + len(self.per_joint) * nq

    def span(self, name: str, nq: int) -> slice:
        """Where field ``name`` lies in the constants of an ``nq``-joint robot."""
        for f in self.fixed:
            if f.name == name:
                o = getattr(self.index, name)
                return slice(o, o + f.size)
        for f in self.per_joint:
            if f.name == name:
                o = self.fixed_size + getattr(self.index, name) * nq
                return slice(o, o + nq)
        raise ConfigurationError(
            f"constant layout {self.name!r} has no field {name!r}; fields: "
            f"{', '.join(self.index._fields[1:])}"
        )

    def pack(self, law: object, nq: int) -> np.ndarray:
        """The constants of ``law`` (the straightforward law, validated) for its kernel."""
        out = np.zeros(self.size(nq))
        for f in (*self.fixed, *self.per_joint):
            value = f.value(law)
            if value is None:
                continue
            where = self.span(f.name, nq)
            n = where.stop - where.start
            try:
                out[where] = np.broadcast_to(np.asarray(value, dtype=float), (n,))
            except ValueError as exc:
                raise ConfigurationError(
                    f"constant layout {self.name!r}, field {f.name!r}: expected {n} values, "
                    f"got shape {np.shape(value)} from {type(law).__name__}"
                ) from exc
        return out
