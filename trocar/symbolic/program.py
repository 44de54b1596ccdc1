"""Straight-line symbolic programs: intermediate variables, dead-code elimination, operation counts.

The customised Newton–Euler algorithm of Khalil & Kleinfinger owes its low operation count to two
habits, both kept here: every non-trivial intermediate result gets its own variable (so that no
expression is ever expanded or repeated), and products with 0 or 1 are never written (sympy's
automatic evaluation drops them as the expressions are built, since the constant parts of the
geometry are exact 0 and ±1 where the robot file's angles are multiples of π/2).

A ``Program`` is a list of assignments ``symbol = expression``; ``Program.function(...)`` keeps the
assignments a set of outputs needs and counts their operations.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import sympy as sp

__all__ = ["Function", "OperationCount", "Program", "count_operations", "is_atomic"]


def is_atomic(expr: sp.Expr) -> bool:
    """A symbol, a number, or a negated symbol: worth no variable of its own."""
    if expr.is_Atom:
        return True
    return bool(expr.is_Mul and len(expr.args) == 2 and expr.args[0] == -1 and expr.args[1].is_Atom)


@dataclass(frozen=True)
class OperationCount:
    """Multiplications (divisions included), additions (subtractions included) and calls of
    sin / cos / sign, as SYMORO reports them (a negation is free: it folds into an addition)."""

    multiplications: int = 0
    additions: int = 0
    functions: int = 0

    def __add__(self, other: OperationCount) -> OperationCount:
        return OperationCount(
            self.multiplications + other.multiplications,
            self.additions + other.additions,
            self.functions + other.functions,
        )

    def as_dict(self) -> dict[str, int]:
        return {
            "multiplications": self.multiplications,
            "additions": self.additions,
            "functions": self.functions,
        }


def count_operations(expr: sp.Expr) -> OperationCount:
    """Operations to evaluate ``expr`` as written (no common subexpressions found)."""
    counts = [0, 0, 0]
    _count(sp.sympify(expr), counts)
    return OperationCount(*counts)


def _count(e: sp.Expr, c: list[int]) -> None:
    if e.is_Atom:
        return
    if e.is_Add:
        c[1] += len(e.args) - 1
        for a in e.args:
            _count(a, c)
        return
    if e.is_Mul:
        args = list(e.args)
        if args[0] == -1:
            args = args[1:]
        elif args[0].is_Number and args[0] < 0:
            args[0] = -args[0]
        factors = 0
        for a in args:
            if a.is_Pow and a.exp.is_Integer and a.exp > 0:
                factors += int(a.exp)
                _count(a.base, c)
            else:
                factors += 1
                _count(a, c)
        c[0] += max(factors - 1, 0)
        return
    if e.is_Pow:
        if e.exp.is_Integer and e.exp > 0:
            c[0] += int(e.exp) - 1
        else:
            c[0] += 1
        _count(e.base, c)
        return
    c[2] += 1  # sin, cos, sign
    for a in e.args:
        _count(a, c)


@dataclass(frozen=True)
class Function:
    """One generated function: its inputs (``q``, ``qd``, ``qdd``, each an array of nq), its
    output shape, the assignments it needs (in order) and its outputs (row-major)."""

    name: str
    doc: str
    inputs: tuple[str, ...]
    shape: tuple[int, ...]
    assignments: tuple[tuple[sp.Symbol, sp.Expr], ...]
    outputs: tuple[sp.Expr, ...]

    @property
    def operations(self) -> OperationCount:
        total = OperationCount()
        for _, expr in self.assignments:
            total = total + count_operations(expr)
        for expr in self.outputs:
            total = total + count_operations(expr)
        return total

    def free_symbols(self) -> set[sp.Symbol]:
        """Every symbol the function reads that it does not assign: inputs and constants."""
        assigned = {s for s, _ in self.assignments}
        used: set[sp.Symbol] = set()
        for _, expr in self.assignments:
            used |= expr.free_symbols
        for expr in self.outputs:
            used |= sp.sympify(expr).free_symbols
        return used - assigned


class Program:
    """Assignments in the order they were made; ``let`` names a result, ``function`` prunes."""

    def __init__(self, reserved: Iterable[str] = ()) -> None:
        self.assignments: list[tuple[sp.Symbol, sp.Expr]] = []
        self._names: set[str] = set(reserved)
        self._cache: dict[sp.Expr, sp.Expr] = {}

    def let(self, name: str, expr: object) -> sp.Expr:
        """``expr`` itself if atomic, else a new variable ``name`` (made unique) holding it.

        The same expression asked for twice gets the same variable (the cheap common
        subexpressions: the same product met in two recursions)."""
        expr = sp.sympify(expr)
        if is_atomic(expr):
            return expr
        hit = self._cache.get(expr)
        if hit is not None:
            return hit
        sym = sp.Symbol(self._unique(name), real=True)
        self.assignments.append((sym, expr))
        self._cache[expr] = sym
        return sym

    def vector(self, name: str, exprs: Sequence) -> list[sp.Expr]:
        """``let`` on each of three components, named ``name`` + x / y / z."""
        return [self.let(f"{name}{axis}", e) for axis, e in zip("xyz", exprs, strict=True)]

    def _unique(self, name: str) -> str:
        out, k = name, 1
        while out in self._names:
            k += 1
            out = f"{name}_{k}"
        self._names.add(out)
        return out

    def function(
        self,
        name: str,
        doc: str,
        inputs: tuple[str, ...],
        shape: tuple[int, ...],
        outputs: Sequence,
    ) -> Function:
        """The function computing ``outputs`` (row-major for ``shape``): only the assignments
        they need, in program order."""
        outs = tuple(sp.sympify(o) for o in outputs)
        needed: set[sp.Symbol] = set()
        for o in outs:
            needed |= o.free_symbols
        kept: list[tuple[sp.Symbol, sp.Expr]] = []
        for sym, expr in reversed(self.assignments):
            if sym in needed:
                kept.append((sym, expr))
                needed |= expr.free_symbols
        kept.reverse()
        return Function(name, doc, inputs, shape, tuple(kept), outs)
