"""3-vector and 3×3 algebra on tuples, for the kernels: inlined, so the values stay in registers.

3×3 matrices are row-major 9-tuples. ``g3`` / ``p3`` read / write three consecutive columns of a
2-D array's row (``g9``: nine, a matrix); ``get3`` / ``put3`` the same on a 1-D array.
"""

from __future__ import annotations

import numpy as np
from numba import njit

Vec3 = tuple[float, float, float]
"""A 3-vector as a tuple (it stays in registers)."""
Vec3Like = Vec3 | np.ndarray
"""A 3-vector as a tuple or a (3,) array."""
Rot3 = tuple[float, float, float, float, float, float, float, float, float]
"""A rotation matrix as a row-major 9-tuple."""
Sym3 = tuple[float, float, float, float, float, float]
"""A symmetric 3×3 matrix as its upper triangle ``(00, 01, 02, 11, 12, 22)``."""


@njit(cache=True, inline="always")
def cross(a: Vec3Like, b: Vec3Like) -> Vec3:
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


@njit(cache=True, inline="always")
def dot(a: Vec3Like, b: Vec3Like) -> float:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@njit(cache=True, inline="always")
def add(a: Vec3Like, b: Vec3Like) -> Vec3:
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


@njit(cache=True, inline="always")
def sub(a: Vec3Like, b: Vec3Like) -> Vec3:
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


@njit(cache=True, inline="always")
def scale(s: float, a: Vec3Like) -> Vec3:
    return (s * a[0], s * a[1], s * a[2])


@njit(cache=True, inline="always")
def get3(x: np.ndarray, o: int) -> Vec3:
    return (x[o], x[o + 1], x[o + 2])


@njit(cache=True, inline="always")
def put3(x: np.ndarray, o: int, v: Vec3Like) -> None:
    x[o] = v[0]
    x[o + 1] = v[1]
    x[o + 2] = v[2]


@njit(cache=True, inline="always")
def g3(x: np.ndarray, j: int, o: int) -> Vec3:
    return (x[j, o], x[j, o + 1], x[j, o + 2])


@njit(cache=True, inline="always")
def p3(x: np.ndarray, j: int, o: int, v: Vec3Like) -> None:
    x[j, o] = v[0]
    x[j, o + 1] = v[1]
    x[j, o + 2] = v[2]


@njit(cache=True, inline="always")
def g9(x: np.ndarray, j: int, o: int) -> Rot3:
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
def mat_vec(a: Rot3, v: Vec3Like) -> Vec3:
    """a v: ``a`` 3×3 row-major 9-tuple, ``v`` a 3-tuple."""
    return (
        a[0] * v[0] + a[1] * v[1] + a[2] * v[2],
        a[3] * v[0] + a[4] * v[1] + a[5] * v[2],
        a[6] * v[0] + a[7] * v[1] + a[8] * v[2],
    )


@njit(cache=True, inline="always")
def mat_mul(a: Rot3, b: Rot3) -> Rot3:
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
def mat_mul_t(a: Rot3, b: Rot3) -> Rot3:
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
