"""3-vector algebra on tuples, for the kernels: inlined, so the vectors stay in registers.

``_g3`` / ``_p3`` read / write three consecutive columns of a 2-D array's row; ``_get3`` /
``_put3`` the same on a 1-D array.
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
