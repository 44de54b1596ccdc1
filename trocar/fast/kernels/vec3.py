"""3-vector and 3×3 algebra on tuples, for the kernels: inlined, so the values stay in registers.

3×3 matrices are row-major 9-tuples. ``g3`` / ``p3`` read / write three consecutive columns of a
2-D array's row (``g9``: nine, a matrix); ``get3`` / ``put3`` the same on a 1-D array.
"""

from __future__ import annotations

from numba import njit


@njit(cache=True, inline="always")
def cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


@njit(cache=True, inline="always")
def dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@njit(cache=True, inline="always")
def add(a, b):
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


@njit(cache=True, inline="always")
def sub(a, b):
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


@njit(cache=True, inline="always")
def scale(s, a):
    return (s * a[0], s * a[1], s * a[2])


@njit(cache=True, inline="always")
def get3(x, o):
    return (x[o], x[o + 1], x[o + 2])


@njit(cache=True, inline="always")
def put3(x, o, v):
    x[o] = v[0]
    x[o + 1] = v[1]
    x[o + 2] = v[2]


@njit(cache=True, inline="always")
def g3(x, j, o):
    return (x[j, o], x[j, o + 1], x[j, o + 2])


@njit(cache=True, inline="always")
def p3(x, j, o, v):
    x[j, o] = v[0]
    x[j, o + 1] = v[1]
    x[j, o + 2] = v[2]


@njit(cache=True, inline="always")
def g9(x, j, o):
    """A 3×3 matrix stored row-major in nine consecutive columns of row ``j``, as a 9-tuple."""
    return (
        x[j, o],
        x[j, o + 1],
        x[j, o + 2],
        x[j, o + 3],
        x[j, o + 4],
        x[j, o + 5],
        x[j, o + 6],
        x[j, o + 7],
        x[j, o + 8],
    )


@njit(cache=True, inline="always")
def mat_vec(a, v):
    """a v: ``a`` 3×3 row-major 9-tuple, ``v`` a 3-tuple."""
    return (
        a[0] * v[0] + a[1] * v[1] + a[2] * v[2],
        a[3] * v[0] + a[4] * v[1] + a[5] * v[2],
        a[6] * v[0] + a[7] * v[1] + a[8] * v[2],
    )


@njit(cache=True, inline="always")
def mat_mul(a, b):
    """a b, both 3×3 row-major 9-tuples."""
    return (
        a[0] * b[0] + a[1] * b[3] + a[2] * b[6],
        a[0] * b[1] + a[1] * b[4] + a[2] * b[7],
        a[0] * b[2] + a[1] * b[5] + a[2] * b[8],
        a[3] * b[0] + a[4] * b[3] + a[5] * b[6],
        a[3] * b[1] + a[4] * b[4] + a[5] * b[7],
        a[3] * b[2] + a[4] * b[5] + a[5] * b[8],
        a[6] * b[0] + a[7] * b[3] + a[8] * b[6],
        a[6] * b[1] + a[7] * b[4] + a[8] * b[7],
        a[6] * b[2] + a[7] * b[5] + a[8] * b[8],
    )


@njit(cache=True, inline="always")
def mat_mul_t(a, b):
    """a bᵀ, both 3×3 row-major 9-tuples."""
    return (
        a[0] * b[0] + a[1] * b[1] + a[2] * b[2],
        a[0] * b[3] + a[1] * b[4] + a[2] * b[5],
        a[0] * b[6] + a[1] * b[7] + a[2] * b[8],
        a[3] * b[0] + a[4] * b[1] + a[5] * b[2],
        a[3] * b[3] + a[4] * b[4] + a[5] * b[5],
        a[3] * b[6] + a[4] * b[7] + a[5] * b[8],
        a[6] * b[0] + a[7] * b[1] + a[8] * b[2],
        a[6] * b[3] + a[7] * b[4] + a[8] * b[5],
        a[6] * b[6] + a[7] * b[7] + a[8] * b[8],
    )
