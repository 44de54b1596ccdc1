"""Small dense linear algebra on workspace rows, in place, no allocation: Cholesky factor and
solve, the smallest eigenvalue of a symmetric block, and the (damped) task mobility."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from trocar.fast.kernels.layout import rows


@njit(cache=True, inline="always")
def _cholesky(X: np.ndarray, ra: int, rl: int, n: int) -> bool:
    """Lower Cholesky factor of the n×n block at rows ``ra`` into rows ``rl`` (upper part zeroed);
    False when the block is not positive definite. Reads only the lower triangle."""
    return _cholesky_forward(X, ra, X, rl, n, -1)


@njit(cache=True, inline="always")
def _cholesky_forward(A: np.ndarray, ra: int, X: np.ndarray, rl: int, n: int, r0: int) -> bool:
    """``_cholesky`` of the n×n block at rows ``ra`` of ``A`` (another array, or ``X`` itself)
    into rows ``rl`` of ``X``, and, when ``r0`` ≥ 0, the forward substitution ``L y = x`` of the
    row ``r0`` of ``X`` done as each row of L is complete (``_cho_solve``'s first half, the same
    operations in the same order: the same numbers), so that the two chains of dependent
    operations overlap; the back substitution (``_cho_back``) needs the whole factor. False when
    the block is not positive definite."""
    for j in range(n):
        s = A[ra + j, j]
        for k in range(j):
            s -= X[rl + j, k] * X[rl + j, k]
        if not s > 0.0:
            return False
        d = math.sqrt(s)
        X[rl + j, j] = d
        inv = 1.0 / d
        for i in range(j + 1, n):
            s = A[ra + i, j]
            for k in range(j):
                s -= X[rl + i, k] * X[rl + j, k]
            X[rl + i, j] = s * inv
        for i in range(j):
            X[rl + i, j] = 0.0
        if r0 >= 0:
            y = X[r0, j]
            for k in range(j):
                y -= X[rl + j, k] * X[r0, k]
            X[r0, j] = y * (1.0 / d)
    return True


@njit(cache=True, inline="always")
def _cho_solve(X: np.ndarray, rl: int, n: int, r0: int, c0: int, dr: int, dc: int) -> None:
    """Solve ``L Lᵀ y = x`` in place, L the factor at rows ``rl``; element i of x is
    ``X[r0 + i·dr, c0 + i·dc]`` (a column: dr = 1, dc = 0; a row: dr = 0, dc = 1).

    Each step multiplies by ``1 / L_ii`` instead of dividing by it: the reciprocals do not depend
    on the running sums, so the processor computes them ahead, and the chain of dependent
    operations holds multiplications only (a division's latency is several multiplications'). The
    result differs from the division's by at most an ulp per step."""
    for i in range(n):
        s = X[r0 + i * dr, c0 + i * dc]
        for k in range(i):
            s -= X[rl + i, k] * X[r0 + k * dr, c0 + k * dc]
        X[r0 + i * dr, c0 + i * dc] = s * (1.0 / X[rl + i, i])
    _cho_back(X, rl, n, r0, c0, dr, dc)


@njit(cache=True, inline="always")
def _cho_back(X: np.ndarray, rl: int, n: int, r0: int, c0: int, dr: int, dc: int) -> None:
    """The back substitution ``Lᵀ x = y`` of ``_cho_solve`` (its second half; after
    ``_cholesky_forward``: a row is dr = 0, dc = 1)."""
    for i in range(n - 1, -1, -1):
        s = X[r0 + i * dr, c0 + i * dc]
        for k in range(i + 1, n):
            s -= X[rl + k, i] * X[r0 + k * dr, c0 + k * dc]
        X[r0 + i * dr, c0 + i * dc] = s * (1.0 / X[rl + i, i])


@njit(cache=True, inline="always")
def _cho_solve_pair(Xa: np.ndarray, Xb: np.ndarray, rl: int, n: int, r0: int) -> None:
    """``_cho_solve`` of row ``r0`` of ``Xa`` with ``Xa``'s factor and of row ``r0`` of ``Xb``
    with ``Xb``'s (two workspaces, rows ``rl``), interleaved as ``_cho_solve_columns``: the same
    numbers as the two solves one after the other."""
    for i in range(n):
        sa = Xa[r0, i]
        sb = Xb[r0, i]
        for k in range(i):
            sa -= Xa[rl + i, k] * Xa[r0, k]
            sb -= Xb[rl + i, k] * Xb[r0, k]
        Xa[r0, i] = sa * (1.0 / Xa[rl + i, i])
        Xb[r0, i] = sb * (1.0 / Xb[rl + i, i])
    for i in range(n - 1, -1, -1):
        sa = Xa[r0, i]
        sb = Xb[r0, i]
        for k in range(i + 1, n):
            sa -= Xa[rl + k, i] * Xa[r0, k]
            sb -= Xb[rl + k, i] * Xb[r0, k]
        Xa[r0, i] = sa * (1.0 / Xa[rl + i, i])
        Xb[r0, i] = sb * (1.0 / Xb[rl + i, i])


@njit(cache=True, inline="always")
def _cho_solve_columns(X: np.ndarray, rl: int, n: int, r0: int, c0: int, m: int) -> None:
    """``_cho_solve`` of the ``m`` columns ``c0 … c0 + m − 1`` of the n-row block at rows ``r0``,
    in place, interleaved: the columns' substitutions are independent, and one loop over them
    lets the processor overlap their chains of dependent operations. Each column sees the same
    operations in the same order as a ``_cho_solve`` of it alone: the same numbers."""
    for i in range(n):
        inv = 1.0 / X[rl + i, i]
        for c in range(c0, c0 + m):
            s = X[r0 + i, c]
            for k in range(i):
                s -= X[rl + i, k] * X[r0 + k, c]
            X[r0 + i, c] = s * inv
    for i in range(n - 1, -1, -1):
        inv = 1.0 / X[rl + i, i]
        for c in range(c0, c0 + m):
            s = X[r0 + i, c]
            for k in range(i + 1, n):
                s -= X[rl + k, i] * X[r0 + k, c]
            X[r0 + i, c] = s * inv


@njit(cache=True)
def min_eigenvalue(X: np.ndarray, rm: int, m: int, rw: int) -> float:
    """Smallest eigenvalue of the symmetric m×m block at rows ``rm`` (cyclic Jacobi, to round-off;
    rows ``rw`` hold an m×m scratch copy). Used only near singularities."""
    for i in range(m):
        for k in range(m):
            X[rw + i, k] = X[rm + i, k]
    for _sweep in range(100):
        off = 0.0
        scale = 0.0
        for i in range(m):
            scale += X[rw + i, i] * X[rw + i, i]
            for k in range(i + 1, m):
                off += X[rw + i, k] * X[rw + i, k]
        if off == 0.0 or off <= 1e-32 * scale:
            break
        for p in range(m):
            for r in range(p + 1, m):
                apr = X[rw + p, r]
                if apr == 0.0:
                    continue
                theta = (X[rw + r, r] - X[rw + p, p]) / (2.0 * apr)
                t = (1.0 if theta >= 0.0 else -1.0) / (abs(theta) + math.sqrt(theta * theta + 1.0))
                c = 1.0 / math.sqrt(t * t + 1.0)
                s = t * c
                for k in range(m):
                    akp = X[rw + k, p]
                    akr = X[rw + k, r]
                    X[rw + k, p] = c * akp - s * akr
                    X[rw + k, r] = s * akp + c * akr
                for k in range(m):
                    apk = X[rw + p, k]
                    ark = X[rw + r, k]
                    X[rw + p, k] = c * apk - s * ark
                    X[rw + r, k] = s * apk + c * ark
    out = X[rw, 0]
    for i in range(1, m):
        if X[rw + i, i] < out:
            out = X[rw + i, i]
    return out


@njit(cache=True, inline="always")
def task_factor(
    X: np.ndarray, n: int, m: int, eps: float, rj: int, ry: int, rm: int, rmc: int, rw: int
) -> float:
    """For the m-row task Jacobian at rows ``rj`` and A's factor (rows ``rows(n)[1]``):
    ``Y = A⁻¹ Jᵀ`` (rows ``ry``, n×m), the mobility ``M = J A⁻¹ Jᵀ`` (rows ``rm``, symmetrised)
    and the Cholesky factor (rows ``rmc``) of its damped version: when the smallest eigenvalue
    λ_min of M is below ``eps`` [1/kg], ``eps − λ_min`` is added to its diagonal (as
    ``trocar.control.opspace.damped_task_inertia``);
    rows ``rw``: m×m scratch. Returns λ² ≥ 0, or −1 on failure."""
    rl = rows(n)[1]
    for k in range(m):
        for i in range(n):
            X[ry + i, k] = X[rj + k, i]
    _cho_solve_columns(X, rl, n, ry, 0, m)
    return mobility_factor(X, n, m, eps, rj, ry, rm, rmc, rw)


@njit(cache=True, inline="always")
def mobility_factor(
    X: np.ndarray, n: int, m: int, eps: float, rj: int, ry: int, rm: int, rmc: int, rw: int
) -> float:
    """The second half of ``task_factor``, with ``Y = A⁻¹ Jᵀ`` already in rows ``ry`` (columns
    0 … m − 1): the mobility, its damping and its factor. Returns λ² ≥ 0, or −1 on failure."""
    for a in range(m):
        for b in range(m):
            s = 0.0
            for i in range(n):
                s += X[rj + a, i] * X[ry + i, b]
            X[rm + a, b] = s
    for a in range(m):
        for b in range(a + 1, m):
            s = 0.5 * (X[rm + a, b] + X[rm + b, a])
            X[rm + a, b] = s
            X[rm + b, a] = s
    # λ_min > eps exactly when M − eps·1 has a Cholesky factor
    for a in range(m):
        X[rm + a, a] -= eps
    ok = _cholesky(X, rm, rmc, m)
    for a in range(m):
        X[rm + a, a] += eps
    lambda2 = 0.0
    if not ok:
        lmin = min_eigenvalue(X, rm, m, rw)
        if lmin < eps:
            lambda2 = eps - lmin
    for a in range(m):
        X[rm + a, a] += lambda2
    ok = _cholesky(X, rm, rmc, m)
    for a in range(m):
        X[rm + a, a] -= lambda2
    if not ok:
        return -1.0
    return lambda2
