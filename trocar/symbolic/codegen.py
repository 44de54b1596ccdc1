"""Source code from ``Function`` objects: a NumPy module, a numba module, C (header + source).

Every function comes in two forms: ``name(inputs) -> array`` (allocates its result) and
``name_into(inputs, out)`` (writes into ``out``, allocates nothing; the form for a 1 kHz loop). In
C only the second exists, as ``void PREFIX_name(const double *q, ..., double *out)`` with
row-major outputs. Constants (geometry, gravity, parameters) are named as in the report and set
to the robot file's values; the generated code reads the inputs it needs and nothing else, so it
compiles with ``-Wall -Werror``.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import sympy as sp
from sympy.printing.c import C99CodePrinter
from sympy.printing.pycode import PythonCodePrinter

from trocar.symbolic.program import Function

__all__ = ["c_header", "c_source", "python_module"]


class _Py(PythonCodePrinter):
    def _print_Pow(self, expr: sp.Pow, rational: bool = False) -> str:
        if expr.exp == 2:
            base = self._print(expr.base)
            return f"{base}*{base}" if expr.base.is_Atom else f"({base})*({base})"
        return super()._print_Pow(expr, rational=rational)

    def _print_Float(self, expr: sp.Float) -> str:
        return repr(float(expr))

    def _print_Rational(self, expr: sp.Rational) -> str:
        return repr(float(expr))

    def _print_sign(self, expr: sp.Expr) -> str:
        x = self._print(expr.args[0])
        return f"(1.0 if {x} > 0.0 else (-1.0 if {x} < 0.0 else 0.0))"


class _C(C99CodePrinter):
    def _print_Pow(self, expr: sp.Pow) -> str:
        if expr.exp == 2:
            base = self._print(expr.base)
            return f"{base}*{base}" if expr.base.is_Atom else f"({base})*({base})"
        return super()._print_Pow(expr)

    def _print_Float(self, expr: sp.Float) -> str:
        return repr(float(expr))

    def _print_Rational(self, expr: sp.Rational) -> str:
        return repr(float(expr))

    def _print_Integer(self, expr: sp.Integer) -> str:
        return f"{int(expr)}.0" if abs(int(expr)) < 2**52 else super()._print_Integer(expr)

    def _print_sign(self, expr: sp.Expr) -> str:
        x = self._print(expr.args[0])
        return f"(({x} > 0.0) - ({x} < 0.0))"


_PY = _Py({"fully_qualified_modules": True, "standard": "python3"})
_CC = _C()


def _inputs_used(fn: Function, nq: int) -> list[tuple[str, int, str]]:
    """(array, index, local name) of every joint input ``fn`` reads."""
    free = {str(s) for s in fn.free_symbols()}
    out = []
    for arr in fn.inputs:
        for j in range(1, nq + 1):
            local = f"{arr}{j}"
            if local in free:
                out.append((arr, j - 1, local))
    return out


def _constants_used(fn: Function, constants: dict[str, float]) -> list[str]:
    free = {str(s) for s in fn.free_symbols()}
    return [name for name in constants if name in free]


def _flat_index(k: int, shape: tuple[int, ...]) -> str:
    idx = []
    for dim in reversed(shape):
        idx.append(k % dim)
        k //= dim
    return ", ".join(str(i) for i in reversed(idx))


def _ops_comment(fn: Function) -> str:
    ops = fn.operations
    return (
        f"{ops.multiplications} multiplications, {ops.additions} additions, "
        f"{ops.functions} sin/cos/sign"
    )


def python_module(
    functions: Sequence[Function],
    constants: dict[str, float],
    nq: int,
    header: str,
    base_names: Sequence[str],
    base_values: Iterable[float],
    numba: bool = False,
) -> str:
    """A Python module with every function (``numba``: each compiled with ``njit``)."""
    lines = [f'"""{header}"""', "", "import math", "", "import numpy as np"]
    if numba:
        lines += ["from numba import njit"]
    lines += ["", f"NQ = {nq}", ""]
    lines += ["# constants: geometry [m], gravity [m/s²], standard parameters (SI)"]
    for name, value in constants.items():
        lines.append(f"{name} = {value!r}")
    lines += ["", f"BASE_PARAMETER_NAMES = {tuple(base_names)!r}"]
    lines += [
        "BASE_PARAMETER_VALUES = np.array(["
        + ", ".join(repr(float(v)) for v in base_values)
        + "])",
        "",
    ]
    deco = "@njit(cache=True)" if numba else None
    for fn in functions:
        args = ", ".join(fn.inputs)
        lines += [""]
        if deco:
            lines.append(deco)
        lines += [f"def {fn.name}_into({args}, out):"]
        lines += [f'    """{fn.doc} Writes ``out`` {fn.shape}. {_ops_comment(fn)}."""']
        for arr, i, local in _inputs_used(fn, nq):
            lines.append(f"    {local} = {arr}[{i}]")
        for sym, expr in fn.assignments:
            lines.append(f"    {sym} = {_PY.doprint(expr)}")
        for k, expr in enumerate(fn.outputs):
            lines.append(f"    out[{_flat_index(k, fn.shape)}] = {_PY.doprint(sp.sympify(expr))}")
        lines += ["", ""]
        if deco:
            lines.append(deco)
        lines += [f"def {fn.name}({args}):"]
        lines += [f'    """{fn.doc}"""']
        lines += [f"    out = np.empty({fn.shape!r})", f"    {fn.name}_into({args}, out)"]
        lines += ["    return out", ""]
    if numba and any(fn.name == "dynamics_terms" for fn in functions):
        lines += [
            "",
            "from numba import carray, cfunc, types  # noqa: E402",
            "",
            "_F64P = types.CPointer(types.float64)",
            "",
            "",
            "@cfunc(types.void(_F64P, _F64P, _F64P), cache=True)",
            "def dynamics_terms_at(q, qd, out):",
            '    """``dynamics_terms_into`` on raw pointers (q, q̇: NQ doubles; out: (NQ + 1) × NQ,',
            "    row-major): the C entry point that trocar.fast's compiled loop calls by its",
            '    address (``dynamics_terms_at.address``)."""',
            "    dynamics_terms_into(carray(q, (NQ,)), carray(qd, (NQ,)), carray(out, (NQ + 1, NQ)))",
            "",
        ]
    lines += [
        "",
        "def base_parameters():",
        '    """(names, values) of the base parameters, in the regressor\'s column order."""',
        "    return BASE_PARAMETER_NAMES, BASE_PARAMETER_VALUES.copy()",
        "",
    ]
    return "\n".join(lines)


def c_header(functions: Sequence[Function], prefix: str, nq: int, nb: int, header: str) -> str:
    guard = f"{prefix.upper()}_MODEL_H"
    lines = [f"/* {header} */", f"#ifndef {guard}", f"#define {guard}", ""]
    lines += [f"#define {prefix.upper()}_NQ {nq}", f"#define {prefix.upper()}_NB {nb}", ""]
    for fn in functions:
        args = ", ".join(f"const double *{a}" for a in fn.inputs)
        lines += [f"/* {fn.doc} out: {' x '.join(map(str, fn.shape))}, row-major. */"]
        lines += [f"void {prefix}_{fn.name}({args}, double *out);", ""]
    lines += [
        "/* Names of the base parameters, in the regressor's column order. */",
        f"extern const char *const {prefix}_base_parameter_names[{nb}];",
        "/* Values of the base parameters (the robot file's), out: nb. */",
        f"void {prefix}_base_parameters(double *out);",
        "",
        f"#endif /* {guard} */",
        "",
    ]
    return "\n".join(lines)


def c_source(
    functions: Sequence[Function],
    constants: dict[str, float],
    prefix: str,
    nq: int,
    header_name: str,
    header: str,
    base_names: Sequence[str],
    base_values: Iterable[float],
) -> str:
    lines = [f"/* {header} */", "#include <math.h>", f'#include "{header_name}"', ""]
    for fn in functions:
        args = ", ".join(f"const double *{a}" for a in fn.inputs)
        lines += [f"/* {fn.doc} {_ops_comment(fn)}. */"]
        lines += [f"void {prefix}_{fn.name}({args}, double *out)", "{"]
        read = {arr for arr, _, _ in _inputs_used(fn, nq)}
        for a in fn.inputs:
            if a not in read:
                lines.append(f"    (void){a};")
        for name in _constants_used(fn, constants):
            lines.append(f"    const double {name} = {constants[name]!r};")
        for arr, i, local in _inputs_used(fn, nq):
            lines.append(f"    const double {local} = {arr}[{i}];")
        for sym, expr in fn.assignments:
            lines.append(f"    const double {sym} = {_CC.doprint(expr)};")
        for k, expr in enumerate(fn.outputs):
            lines.append(f"    out[{k}] = {_CC.doprint(sp.sympify(expr))};")
        lines += ["}", ""]
    names = ", ".join(f'"{n}"' for n in base_names)
    lines += [f"const char *const {prefix}_base_parameter_names[{len(base_names)}] = {{{names}}};"]
    lines += ["", f"void {prefix}_base_parameters(double *out)", "{"]
    for k, v in enumerate(base_values):
        lines.append(f"    out[{k}] = {float(v)!r};")
    lines += ["}", ""]
    return "\n".join(lines)
