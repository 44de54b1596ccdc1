"""3-vector algebra on tuples, for the kernels: inlined, so the vectors stay in registers.

``_g3`` / ``_p3`` read / write three consecutive columns of a 2-D array's row; ``_get3`` /
``_put3`` the same on a 1-D array.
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
