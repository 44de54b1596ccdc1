"""Compiled kernels (numba, cached on disk) for a serial chain of z-axis joints.

Importing this module imports numba; ``trocar.fast`` imports it only when a fast law is built, so
``import trocar`` and ``trocar --help`` stay fast. ``cache=True``: the machine code is written next
to this file (or under ``NUMBA_CACHE_DIR``) on the first build and reused by every later process.

Everything is expressed in the base frame, with spatial vectors (angular part first) about the
base origin (Featherstone's "spatial" convention), so that composite inertias are plain sums:

- forward pass: joint frames ``(R_j, p_j)``, motion subspaces ``S_j``, spatial velocities
  ``V_j = V_{j-1} + S_j q̇_j`` and accelerations at q̈ = 0, ``a_j = a_{j-1} + V_j × S_j q̇_j``;
  link spatial inertias about the base origin and Newton–Euler forces ``I a + V ×* I V``;
- backward pass: ``b + g`` and ``g`` (gravity as the force of the acceleration ``−g`` on each
  link), the composite inertias and ``A_ij = S_iᵀ IC_max(i,j) S_j`` (CRBA), IA on the diagonal;
- the tip: position, Jacobian (3×nq), ``J̇ q̇`` (classical acceleration at q̈ = 0);
- the instrument line (origin of the last joint frame towards the tip), the projection ``p_l`` of
  the trocar on it, ``D`` and ``∇φ = −2 J_lᵀ (x_Tr − p_l)``.

No kernel allocates or creates array views in the loop: scratch space is one preallocated 2-D
float64 array ``ws`` whose row blocks (``rows(nq)``) hold each quantity, indexed directly; 3-vectors
live in registers as tuples.
"""

from __future__ import annotations

import math

import numpy as np
from numba import carray, njit, types
from numba.core.extending import intrinsic

from trocar.fast import chain as C

LK = 64
"""Columns of the workspace: float64 per link in the link block (and the minimum width)."""
# link block columns
L_R, L_P, L_S, L_V, L_A, L_I, L_F, L_FG, L_FC = 0, 9, 12, 18, 24, 30, 40, 46, 52
MT = 6
"""Largest task dimension the task-space helpers handle."""
NV = 12
"""Joint-space vector rows in the workspace."""
# joint-space vector rows (offsets from the vector block)
V_NLE, V_GRAV, V_GRAD, V_TAU_RAW, V_T0, V_T1, V_T2, V_T3, V_T4, V_T5, V_T6, V_T7 = range(NV)
# scalar row: 3-vectors then scalars (columns)
S_TIP, S_JDQD, S_XDOT, S_PA, S_U, S_PL, S_E, S_W, S_VO, S_AW, S_AO = (3 * i for i in range(11))
S_D, S_DEPTH, S_LEN, S_DAMPED, S_NSAT, S_STATUS = 33, 34, 35, 36, 37, 38
# the 2-D trocar error task: e, ė, its bias acceleration (2 each), |e|, second task damping
S_E2, S_ED2, S_BIAS2, S_D2, S_DAMPED2 = 40, 42, 44, 46, 47

# status codes (returned as -code by the law kernels)
OK, BAD_INPUT, NOT_PD, NONFINITE, BAD_SHAPE = 0, 1, 2, 3, 4


@njit(cache=True, inline="always")
def rows(n):
    """First rows of the workspace blocks for ``n`` joints, and the number of rows.

    Link block at row 0 (n rows, ``LK`` columns), then A (n rows), its Cholesky factor L (n),
    the task Jacobian (``MT`` rows), Y = A⁻¹ Jᵀ (n rows, task index in the column), the task
    mobility (MT) and its factor (MT), the joint vectors (``NV`` rows), the scalar row, and the
    task vectors (4 rows + an MT×MT scratch)."""
    ra = n
    rl = ra + n
    rj = rl + n
    ry = rj + MT
    rm = ry + n
    rmc = rm + MT
    rv = rmc + MT
    rs = rv + NV
    rt = rs + 1
    total = rt + 4 + MT
    return ra, rl, rj, ry, rm, rmc, rv, rs, rt, total


@njit(cache=True, inline="always")
def rows2(n):
    """First rows of the second task block (after ``rows(n)``): Jacobian (MT rows),
    Y = A⁻¹ Jᵀ (n), mobility (MT), its factor (MT); and the total number of workspace rows."""
    rj2 = rows(n)[-1]
    ry2 = rj2 + MT
    rm2 = ry2 + n
    rmc2 = rm2 + MT
    return rj2, ry2, rm2, rmc2, rmc2 + MT


def workspace_shape(nq: int) -> tuple[int, int]:
    """Shape of the workspace of an ``nq``-joint chain."""
    return (rows2(nq)[-1], max(LK, nq))


def workspace(nq: int) -> np.ndarray:
    """A zeroed workspace (2-D float64, C order) for an ``nq``-joint chain."""
    return np.zeros(workspace_shape(nq))


# -- 3-vector algebra on tuples (stays in registers) ------------------------------------------
@njit(cache=True, inline="always")
def _cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


@njit(cache=True, inline="always")
def _dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@njit(cache=True, inline="always")
def _add(a, b):
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


@njit(cache=True, inline="always")
def _sub(a, b):
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


@njit(cache=True, inline="always")
def _scale(s, a):
    return (s * a[0], s * a[1], s * a[2])


@njit(cache=True, inline="always")
def _get3(x, o):
    return (x[o], x[o + 1], x[o + 2])


@njit(cache=True, inline="always")
def _put3(x, o, v):
    x[o] = v[0]
    x[o + 1] = v[1]
    x[o + 2] = v[2]


@njit(cache=True, inline="always")
def _g3(x, j, o):
    return (x[j, o], x[j, o + 1], x[j, o + 2])


@njit(cache=True, inline="always")
def _p3(x, j, o, v):
    x[j, o] = v[0]
    x[j, o + 1] = v[1]
    x[j, o + 2] = v[2]


@njit(cache=True)
def chain_terms(P, q, qd, p_tr, ws):
    """Fill ``ws`` with every model term at ``(q, q̇)`` and trocar point ``p_tr`` [m].

    ``P``: ``ChainParameters.rows``; ``q`` [m, rad], ``qd`` [m/s, rad/s] (nq,). Read the results
    with ``trocar.fast.workspace.Workspace``.
    """
    _chain(P, q, qd, p_tr, ws, True)


@njit(cache=True)
def chain_dynamics(P, q, qd, ws):
    """Only the joint-space dynamics of ``chain_terms``: A (rotor inertias included), b + g and
    g at ``(q, q̇)``; the tip, the Jacobians and the trocar terms are left as they were. What a
    forward dynamics needs (the plant's RK4, the observer's and the zero-order hold's
    predictions)."""
    _chain(P, q, qd, q, ws, False)


@njit(cache=True, inline="always")
def _chain(P, q, qd, p_tr, ws, full):
    """The body of ``chain_terms``; ``full`` False stops after the CRBA (``chain_dynamics``)."""
    n = P.shape[0] - 1
    ra, rl, rj, ry, rm, rmc, rv, rs, rt, total = rows(n)
    X = ws
    ag = (-P[n, C.GRAVITY], -P[n, C.GRAVITY + 1], -P[n, C.GRAVITY + 2])
    # parent pose
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0
    pp = (0.0, 0.0, 0.0)
    w = (0.0, 0.0, 0.0)
    vo = (0.0, 0.0, 0.0)
    aw = (0.0, 0.0, 0.0)
    ao = (0.0, 0.0, 0.0)
    for j in range(n):
        o = C.R0
        a00, a01, a02 = P[j, o], P[j, o + 1], P[j, o + 2]
        a10, a11, a12 = P[j, o + 3], P[j, o + 4], P[j, o + 5]
        a20, a21, a22 = P[j, o + 6], P[j, o + 7], P[j, o + 8]
        # Rt = Rparent @ R0
        t00 = r00 * a00 + r01 * a10 + r02 * a20
        t01 = r00 * a01 + r01 * a11 + r02 * a21
        t02 = r00 * a02 + r01 * a12 + r02 * a22
        t10 = r10 * a00 + r11 * a10 + r12 * a20
        t11 = r10 * a01 + r11 * a11 + r12 * a21
        t12 = r10 * a02 + r11 * a12 + r12 * a22
        t20 = r20 * a00 + r21 * a10 + r22 * a20
        t21 = r20 * a01 + r21 * a11 + r22 * a21
        t22 = r20 * a02 + r21 * a12 + r22 * a22
        px, py, pz = P[j, C.P0], P[j, C.P0 + 1], P[j, C.P0 + 2]
        p = (
            pp[0] + r00 * px + r01 * py + r02 * pz,
            pp[1] + r10 * px + r11 * py + r12 * pz,
            pp[2] + r20 * px + r21 * py + r22 * pz,
        )
        z = (t02, t12, t22)
        prismatic = P[j, C.SIGMA] != 0.0
        if prismatic:
            p = _add(p, _scale(q[j], z))
            r00, r01, r02, r10, r11, r12, r20, r21, r22 = (
                t00,
                t01,
                t02,
                t10,
                t11,
                t12,
                t20,
                t21,
                t22,
            )
            sw = (0.0, 0.0, 0.0)
            sv = z
        else:
            c = math.cos(q[j])
            s = math.sin(q[j])
            r00, r01, r02 = c * t00 + s * t01, c * t01 - s * t00, t02
            r10, r11, r12 = c * t10 + s * t11, c * t11 - s * t10, t12
            r20, r21, r22 = c * t20 + s * t21, c * t21 - s * t20, t22
            sw = z
            sv = _cross(p, z)
        pp = p
        X[j, L_R + 0], X[j, L_R + 1], X[j, L_R + 2] = r00, r01, r02
        X[j, L_R + 3], X[j, L_R + 4], X[j, L_R + 5] = r10, r11, r12
        X[j, L_R + 6], X[j, L_R + 7], X[j, L_R + 8] = r20, r21, r22
        _p3(X, j, L_P, p)
        _p3(X, j, L_S, sw)
        _p3(X, j, L_S + 3, sv)
        # velocity and acceleration (q̈ = 0): a += V × (S q̇)
        qdj = qd[j]
        mw = _scale(qdj, sw)
        mv = _scale(qdj, sv)
        w = _add(w, mw)
        vo = _add(vo, mv)
        aw = _add(aw, _cross(w, mw))
        ao = _add(ao, _add(_cross(w, mv), _cross(vo, mw)))
        _p3(X, j, L_V, w)
        _p3(X, j, L_V + 3, vo)
        _p3(X, j, L_A, aw)
        _p3(X, j, L_A + 3, ao)
        # spatial inertia about the base origin, base axes
        m = P[j, C.MASS]
        hl = (P[j, C.FIRST], P[j, C.FIRST + 1], P[j, C.FIRST + 2])
        h = (
            r00 * hl[0] + r01 * hl[1] + r02 * hl[2],
            r10 * hl[0] + r11 * hl[1] + r12 * hl[2],
            r20 * hl[0] + r21 * hl[1] + r22 * hl[2],
        )  # first moment about p_j, base axes
        o = C.INERTIA
        i00, i01, i02 = P[j, o], P[j, o + 1], P[j, o + 2]
        i11, i12, i22 = P[j, o + 4], P[j, o + 5], P[j, o + 8]
        i10, i20, i21 = P[j, o + 3], P[j, o + 6], P[j, o + 7]
        # B = R I
        b00 = r00 * i00 + r01 * i10 + r02 * i20
        b01 = r00 * i01 + r01 * i11 + r02 * i21
        b02 = r00 * i02 + r01 * i12 + r02 * i22
        b10 = r10 * i00 + r11 * i10 + r12 * i20
        b11 = r10 * i01 + r11 * i11 + r12 * i21
        b12 = r10 * i02 + r11 * i12 + r12 * i22
        b20 = r20 * i00 + r21 * i10 + r22 * i20
        b21 = r20 * i01 + r21 * i11 + r22 * i21
        b22 = r20 * i02 + r21 * i12 + r22 * i22
        # R I Rᵀ (symmetric part)
        w00 = b00 * r00 + b01 * r01 + b02 * r02
        w01 = b00 * r10 + b01 * r11 + b02 * r12
        w02 = b00 * r20 + b01 * r21 + b02 * r22
        w11 = b10 * r10 + b11 * r11 + b12 * r12
        w12 = b10 * r20 + b11 * r21 + b12 * r22
        w22 = b20 * r20 + b21 * r21 + b22 * r22
        # shift from p_j to the base origin: + (2 h·e + m|e|²) 1 − h eᵀ − e hᵀ − m e eᵀ, e = p_j
        e = p
        dd = 2.0 * _dot(h, e) + m * _dot(e, e)
        w00 += dd - 2.0 * h[0] * e[0] - m * e[0] * e[0]
        w11 += dd - 2.0 * h[1] * e[1] - m * e[1] * e[1]
        w22 += dd - 2.0 * h[2] * e[2] - m * e[2] * e[2]
        w01 += -h[0] * e[1] - e[0] * h[1] - m * e[0] * e[1]
        w02 += -h[0] * e[2] - e[0] * h[2] - m * e[0] * e[2]
        w12 += -h[1] * e[2] - e[1] * h[2] - m * e[1] * e[2]
        hw = _add(h, _scale(m, e))  # first moment about the base origin
        X[j, L_I] = m
        _p3(X, j, L_I + 1, hw)
        X[j, L_I + 4], X[j, L_I + 5], X[j, L_I + 6] = w00, w01, w02
        X[j, L_I + 7], X[j, L_I + 8], X[j, L_I + 9] = w11, w12, w22
        # Newton–Euler force F = I a + V ×* (I V); I (ω, v) = (I_O ω + h × v, m v − h × ω)
        n_a = _add(
            (
                w00 * aw[0] + w01 * aw[1] + w02 * aw[2],
                w01 * aw[0] + w11 * aw[1] + w12 * aw[2],
                w02 * aw[0] + w12 * aw[1] + w22 * aw[2],
            ),
            _cross(hw, ao),
        )
        f_a = _sub(_scale(m, ao), _cross(hw, aw))
        n_v = _add(
            (
                w00 * w[0] + w01 * w[1] + w02 * w[2],
                w01 * w[0] + w11 * w[1] + w12 * w[2],
                w02 * w[0] + w12 * w[1] + w22 * w[2],
            ),
            _cross(hw, vo),
        )
        f_v = _sub(_scale(m, vo), _cross(hw, w))
        # V ×* (n, f) = (ω × n + v × f, ω × f)
        _p3(X, j, L_F, _add(n_a, _add(_cross(w, n_v), _cross(vo, f_v))))
        _p3(X, j, L_F + 3, _add(f_a, _cross(w, f_v)))
        _p3(X, j, L_FG, _cross(hw, ag))
        _p3(X, j, L_FG + 3, _scale(m, ag))

    # backward pass: b + g, g, composite inertias (CRBA columns IC_j S_j)
    fn = (0.0, 0.0, 0.0)
    ff = (0.0, 0.0, 0.0)
    gn = (0.0, 0.0, 0.0)
    gf = (0.0, 0.0, 0.0)
    cm = 0.0
    ch = (0.0, 0.0, 0.0)
    c00 = c01 = c02 = c11 = c12 = c22 = 0.0
    rn = rv + V_NLE
    rg = rv + V_GRAV
    for j in range(n - 1, -1, -1):
        fn = _add(fn, _g3(X, j, L_F))
        ff = _add(ff, _g3(X, j, L_F + 3))
        gn = _add(gn, _g3(X, j, L_FG))
        gf = _add(gf, _g3(X, j, L_FG + 3))
        sw = _g3(X, j, L_S)
        sv = _g3(X, j, L_S + 3)
        X[rg, j] = _dot(sw, gn) + _dot(sv, gf)
        X[rn, j] = _dot(sw, fn) + _dot(sv, ff) + X[rg, j]
        cm += X[j, L_I]
        ch = _add(ch, _g3(X, j, L_I + 1))
        c00 += X[j, L_I + 4]
        c01 += X[j, L_I + 5]
        c02 += X[j, L_I + 6]
        c11 += X[j, L_I + 7]
        c12 += X[j, L_I + 8]
        c22 += X[j, L_I + 9]
        cn = _add(
            (
                c00 * sw[0] + c01 * sw[1] + c02 * sw[2],
                c01 * sw[0] + c11 * sw[1] + c12 * sw[2],
                c02 * sw[0] + c12 * sw[1] + c22 * sw[2],
            ),
            _cross(ch, sv),
        )
        cf = _sub(_scale(cm, sv), _cross(ch, sw))
        _p3(X, j, L_FC, cn)
        _p3(X, j, L_FC + 3, cf)
    for j in range(n):
        cn = _g3(X, j, L_FC)
        cf = _g3(X, j, L_FC + 3)
        for i in range(j + 1):
            val = _dot(_g3(X, i, L_S), cn) + _dot(_g3(X, i, L_S + 3), cf)
            X[ra + i, j] = val
            X[ra + j, i] = val
        X[ra + j, j] += P[j, C.ARMATURE]
    if not full:
        return

    # tip: position, Jacobian, velocity, J̇ q̇
    k = n - 1
    pa = _g3(X, k, L_P)
    tl = (P[n, C.TIP], P[n, C.TIP + 1], P[n, C.TIP + 2])
    x = (
        pa[0] + X[k, L_R + 0] * tl[0] + X[k, L_R + 1] * tl[1] + X[k, L_R + 2] * tl[2],
        pa[1] + X[k, L_R + 3] * tl[0] + X[k, L_R + 4] * tl[1] + X[k, L_R + 5] * tl[2],
        pa[2] + X[k, L_R + 6] * tl[0] + X[k, L_R + 7] * tl[1] + X[k, L_R + 8] * tl[2],
    )
    vx = _add(vo, _cross(w, x))
    jdqd = _add(_add(ao, _cross(aw, x)), _cross(w, vx))
    _p3(X, rs, S_TIP, x)
    _p3(X, rs, S_XDOT, vx)
    _p3(X, rs, S_JDQD, jdqd)
    _p3(X, rs, S_W, w)
    _p3(X, rs, S_VO, vo)
    _p3(X, rs, S_AW, aw)
    _p3(X, rs, S_AO, ao)
    # instrument line and trocar
    dv = _sub(x, pa)
    length = math.sqrt(_dot(dv, dv))
    u = _scale(1.0 / length, dv)
    pt = (p_tr[0], p_tr[1], p_tr[2])
    depth = _dot(_sub(pt, pa), u)
    pl = _add(pa, _scale(depth, u))
    err = _sub(pt, pl)
    _p3(X, rs, S_PA, pa)
    _p3(X, rs, S_U, u)
    _p3(X, rs, S_PL, pl)
    _p3(X, rs, S_E, err)
    X[rs, S_D] = math.sqrt(_dot(err, err))
    X[rs, S_DEPTH] = depth
    X[rs, S_LEN] = length
    for j in range(n):
        sw = _g3(X, j, L_S)
        sv = _g3(X, j, L_S + 3)
        # tip Jacobian column: v + ω × x; point of link n at p_l: v + ω × p_l
        jt = _add(sv, _cross(sw, x))
        X[rj + 0, j] = jt[0]
        X[rj + 1, j] = jt[1]
        X[rj + 2, j] = jt[2]
        jl = _add(sv, _cross(sw, pl))
        X[rv + V_GRAD, j] = -2.0 * _dot(jl, err)


# -- small dense linear algebra on workspace rows (in place, no allocation) -------------------
@njit(cache=True, inline="always")
def _cholesky(X, ra, rl, n):
    """Lower Cholesky factor of the n×n block at rows ``ra`` into rows ``rl`` (upper part zeroed);
    False when the block is not positive definite. Reads only the lower triangle."""
    for j in range(n):
        s = X[ra + j, j]
        for k in range(j):
            s -= X[rl + j, k] * X[rl + j, k]
        if not s > 0.0:
            return False
        d = math.sqrt(s)
        X[rl + j, j] = d
        inv = 1.0 / d
        for i in range(j + 1, n):
            s = X[ra + i, j]
            for k in range(j):
                s -= X[rl + i, k] * X[rl + j, k]
            X[rl + i, j] = s * inv
        for i in range(j):
            X[rl + i, j] = 0.0
    return True


@njit(cache=True, inline="always")
def _cho_solve(X, rl, n, r0, c0, dr, dc):
    """Solve ``L Lᵀ y = x`` in place, L the factor at rows ``rl``; element i of x is
    ``X[r0 + i·dr, c0 + i·dc]`` (a column: dr = 1, dc = 0; a row: dr = 0, dc = 1)."""
    for i in range(n):
        s = X[r0 + i * dr, c0 + i * dc]
        for k in range(i):
            s -= X[rl + i, k] * X[r0 + k * dr, c0 + k * dc]
        X[r0 + i * dr, c0 + i * dc] = s / X[rl + i, i]
    for i in range(n - 1, -1, -1):
        s = X[r0 + i * dr, c0 + i * dc]
        for k in range(i + 1, n):
            s -= X[rl + k, i] * X[r0 + k * dr, c0 + k * dc]
        X[r0 + i * dr, c0 + i * dc] = s / X[rl + i, i]


@njit(cache=True)
def min_eigenvalue(X, rm, m, rw):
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
def task_factor(X, n, m, eps, rj, ry, rm, rmc, rw):
    """For the m-row task Jacobian at rows ``rj`` and A's factor (rows ``rows(n)[1]``):
    ``Y = A⁻¹ Jᵀ`` (rows ``ry``, n×m), the mobility ``M = J A⁻¹ Jᵀ`` (rows ``rm``, symmetrised)
    and the Cholesky factor (rows ``rmc``) of its damped version: when the smallest eigenvalue
    λ_min of M is below ``eps`` [1/kg], ``eps − λ_min`` is added to its diagonal (as
    ``trocar.control.decoupling.damped_task_inertia`` and ``trocar.control.opspace.task_inertia``);
    rows ``rw``: m×m scratch. Returns λ² ≥ 0, or −1 on failure."""
    rl = rows(n)[1]
    for k in range(m):
        for i in range(n):
            X[ry + i, k] = X[rj + k, i]
        _cho_solve(X, rl, n, ry, k, 1, 0)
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


# -- the eq. (15) law ---------------------------------------------------------------------------
# law constants K (float64): [0:9] K_p row-major [1/s²], [9:18] K_d row-major [1/s], [18] alpha,
# [19] singularity floor [1/kg], [20] 1 = compensated reading, [21] 1 = friction compensation,
# [22] 1 = torque limit, [23:23+n] tau_limit [N, N·m]
K_KP, K_KD, K_ALPHA, K_EPS, K_COMP, K_FRIC, K_HASLIM, K_LIM = 0, 9, 18, 19, 20, 21, 22, 23


@njit(cache=True, inline="always")
def _check_inputs(P, q, qd, x_d, xd_d, xdd_d, p_tr, pd_tr, ws, tau):
    """Status of the inputs: shapes (the kernels do not bounds-check) and finiteness."""
    n = P.shape[0] - 1
    if (
        q.shape[0] != n
        or qd.shape[0] != n
        or tau.shape[0] != n
        or x_d.shape[0] != 3
        or xd_d.shape[0] != 3
        or xdd_d.shape[0] != 3
        or p_tr.shape[0] != 3
        or pd_tr.shape[0] != 3
        or ws.shape[0] < rows2(n)[-1]
        or ws.shape[1] < LK
        or ws.shape[1] < n
        or P.shape[1] < 32
    ):
        return BAD_SHAPE
    s = 0.0
    for i in range(n):
        s += q[i] * 0.0 + qd[i] * 0.0
    for i in range(3):
        s += x_d[i] * 0.0 + xd_d[i] * 0.0 + xdd_d[i] * 0.0 + p_tr[i] * 0.0 + pd_tr[i] * 0.0
    return OK if s == 0.0 else BAD_INPUT


@njit(cache=True, inline="always")
def _finish_with(P, K, qd, tau, X, n, i_fric, i_haslim, i_lim):
    """Friction compensation, finiteness, saturation; keeps the raw torque; returns the status.
    ``i_fric``, ``i_haslim``, ``i_lim``: where the law's constant layout keeps those options."""
    ra, rl, rj, ry, rm, rmc, rv, rs, rt, total = rows(n)
    if K[i_fric] != 0.0:
        for i in range(n):
            v = qd[i]
            sg = 1.0 if v > 0.0 else (-1.0 if v < 0.0 else 0.0)
            tau[i] += P[i, C.FV] * v + P[i, C.FS] * sg
    bad = 0.0
    for i in range(n):
        bad += tau[i] * 0.0
    if bad != 0.0:
        return NONFINITE
    nsat = 0
    limited = K[i_haslim] != 0.0
    for i in range(n):
        X[rv + V_TAU_RAW, i] = tau[i]
        if limited:
            lim = K[i_lim + i]
            if tau[i] > lim:
                tau[i] = lim
                nsat += 1
            elif tau[i] < -lim:
                tau[i] = -lim
                nsat += 1
    X[rs, S_NSAT] = nsat
    return OK


@njit(cache=True, inline="always")
def _finish(P, K, qd, tau, X, n):
    """``_finish_with`` for the decoupling-law constant layout."""
    return _finish_with(P, K, qd, tau, X, n, K_FRIC, K_HASLIM, K_LIM)


@njit(cache=True)
def decoupling_step(P, K, q, qd, x_d, xd_d, xdd_d, p_tr, pd_tr, ws, tau):
    """One step of eq. (15) (docs/paper.md), both readings; torque into ``tau`` (nq,) [N, N·m].

    Literal (``K[K_COMP] = 0``): ``Γ = Jᵀ Λ (Ẍ* − J̇ q̇ − J A⁻¹ (α∇φ − b − g)) + α∇φ``.
    Compensated: ``Γ = Jᵀ Λ (Ẍ* − J̇ q̇ − J A⁻¹ α∇φ) + α∇φ + b + g``.
    ``Ẍ* = Ẍ_d + K_d (Ẋ_d − Ẋ) + K_p (X_d − X)``; ``J A⁻¹ = Yᵀ``, so no second solve.
    ``pd_tr`` (the trocar velocity) is not used by eq. (15). Returns D [m] (≥ 0), or −status on
    failure (the workspace's status cell says the same).
    """
    n = P.shape[0] - 1
    status = _check_inputs(P, q, qd, x_d, xd_d, xdd_d, p_tr, pd_tr, ws, tau)
    if status == BAD_SHAPE:
        return -float(BAD_SHAPE)
    X = ws
    ra, rl, rj, ry, rm, rmc, rv, rs, rt, total = rows(n)
    X[rs, S_STATUS] = status
    if status != OK:
        return -float(status)
    chain_terms(P, q, qd, p_tr, X)
    if not _cholesky(X, ra, rl, n):
        X[rs, S_STATUS] = NOT_PD
        return -float(NOT_PD)
    lambda2 = task_factor(X, n, 3, K[K_EPS], rj, ry, rm, rmc, rt + 4)
    if lambda2 < 0.0:
        X[rs, S_STATUS] = NOT_PD
        return -float(NOT_PD)
    X[rs, S_DAMPED] = lambda2
    alpha = K[K_ALPHA]
    comp = K[K_COMP] != 0.0
    rn = rv + V_NLE
    rg = rv + V_GRAD
    ev = (xd_d[0] - X[rs, S_XDOT], xd_d[1] - X[rs, S_XDOT + 1], xd_d[2] - X[rs, S_XDOT + 2])
    ep = (x_d[0] - X[rs, S_TIP], x_d[1] - X[rs, S_TIP + 1], x_d[2] - X[rs, S_TIP + 2])
    for a in range(3):
        xs = xdd_d[a] + _dot(_get3(K, K_KD + 3 * a), ev) + _dot(_get3(K, K_KP + 3 * a), ep)
        s = 0.0
        for i in range(n):
            w = alpha * X[rg, i] if comp else alpha * X[rg, i] - X[rn, i]
            s += X[ry + i, a] * w
        X[rt, a] = xs - X[rs, S_JDQD + a] - s
    _cho_solve(X, rmc, 3, rt, 0, 0, 1)
    f0, f1, f2 = X[rt, 0], X[rt, 1], X[rt, 2]
    for i in range(n):
        t = X[rj, i] * f0 + X[rj + 1, i] * f1 + X[rj + 2, i] * f2 + alpha * X[rg, i]
        tau[i] = t + X[rn, i] if comp else t
    status = _finish(P, K, qd, tau, X, n)
    X[rs, S_STATUS] = status
    if status != OK:
        return -float(status)
    return X[rs, S_D]


# -- entry points over one buffer at a fixed address (no argument arrays: nothing to allocate) ---
@intrinsic
def _f64_pointer(typingctx, address):
    """The integer ``address`` as a ``float64*`` (so that ``carray`` can view it)."""
    sig = types.CPointer(types.float64)(address)

    def codegen(context, builder, signature, args):
        return builder.inttoptr(args[0], context.get_value_type(types.CPointer(types.float64)))

    return sig, codegen


@njit(cache=True, inline="always")
def buffer_layout(n, nk):
    """Offsets (float64) in a law buffer for ``n`` joints and ``nk`` law constants:
    parameters P, constants K, packed state s = [q, q̇, x_d, ẋ_d, ẍ_d, p_tr, ṗ_tr], torque τ,
    workspace; and the total size."""
    o_p = 0
    o_k = o_p + (n + 1) * C.ROW
    o_s = o_k + nk
    o_t = o_s + 2 * n + 15
    o_w = o_t + n
    total = o_w + rows2(n)[-1] * max(LK, n)
    return o_p, o_k, o_s, o_t, o_w, total


@njit(cache=True, inline="always")
def _buffer_views(address, n, nk):
    o_p, o_k, o_s, o_t, o_w, total = buffer_layout(n, nk)
    P = carray(_f64_pointer(address + 8 * o_p), (n + 1, C.ROW))
    K = carray(_f64_pointer(address + 8 * o_k), (nk,))
    s = carray(_f64_pointer(address + 8 * o_s), (2 * n + 15,))
    tau = carray(_f64_pointer(address + 8 * o_t), (n,))
    ws = carray(_f64_pointer(address + 8 * o_w), (rows2(n)[-1], max(LK, n)))
    return P, K, s, tau, ws


@njit(cache=True, inline="always")
def _unpack(s, n):
    return (
        s[0:n],
        s[n : 2 * n],
        s[2 * n : 2 * n + 3],
        s[2 * n + 3 : 2 * n + 6],
        s[2 * n + 6 : 2 * n + 9],
        s[2 * n + 9 : 2 * n + 12],
        s[2 * n + 12 : 2 * n + 15],
    )


@njit(cache=True)
def decoupling_step_at(address, n, nk):
    """``decoupling_step`` on the law buffer at ``address`` (``buffer_layout``): the caller
    guarantees that ``address`` is a live, C-contiguous float64 buffer of that size."""
    P, K, s, tau, ws = _buffer_views(address, n, nk)
    q, qd, x_d, xd_d, xdd_d, p_tr, pd_tr = _unpack(s, n)
    return decoupling_step(P, K, q, qd, x_d, xd_d, xdd_d, p_tr, pd_tr, ws, tau)


# -- the trocar as a 2-D operational task (trocar.instrument.trocar_error_2d) -----------------
@njit(cache=True, inline="always")
def trocar_task_terms(P, X, n, p_tr, pd_tr):
    """The 2-D trocar error ``e = Bᵀ (x_Tr − p_a)`` (B: the first two columns of the instrument
    basis, fixed to the last link), its Jacobian ``J_e = −Bᵀ J_Tr`` into task rows 3–4 (so task
    rows 0–4 are the augmented Jacobian), ``ė = J_e q̇ + Bᵀ ẋ_Tr`` and its bias acceleration at
    q̈ = 0 (zero trocar acceleration). Needs ``chain_terms`` first."""
    ra, rl, rj, ry, rm, rmc, rv, rs, rt, total = rows(n)
    k = n - 1
    pa = _g3(X, k, L_P)
    w = _g3(X, rs, S_W)
    vo = _g3(X, rs, S_VO)
    aw = _g3(X, rs, S_AW)
    ao = _g3(X, rs, S_AO)
    va = _add(vo, _cross(w, pa))  # velocity of the last frame's origin
    a0 = _add(_add(ao, _cross(aw, pa)), _cross(w, va))  # its classical acceleration
    pt = (p_tr[0], p_tr[1], p_tr[2])
    r = _sub(pt, pa)
    dv = _sub((pd_tr[0], pd_tr[1], pd_tr[2]), va)
    norm2 = 0.0
    for i in range(2):
        o = C.BASIS
        bl = (P[n, o + i], P[n, o + 3 + i], P[n, o + 6 + i])  # column i of the basis
        b = (
            X[k, L_R + 0] * bl[0] + X[k, L_R + 1] * bl[1] + X[k, L_R + 2] * bl[2],
            X[k, L_R + 3] * bl[0] + X[k, L_R + 4] * bl[1] + X[k, L_R + 5] * bl[2],
            X[k, L_R + 6] * bl[0] + X[k, L_R + 7] * bl[1] + X[k, L_R + 8] * bl[2],
        )
        wb = _cross(w, b)
        e = _dot(b, r)
        norm2 += e * e
        X[rs, S_E2 + i] = e
        X[rs, S_ED2 + i] = _dot(wb, r) + _dot(b, dv)
        X[rs, S_BIAS2 + i] = (
            _dot(_add(_cross(aw, b), _cross(w, wb)), r) + 2.0 * _dot(wb, dv) - _dot(b, a0)
        )
        for j in range(n):
            sw = _g3(X, j, L_S)
            sv = _g3(X, j, L_S + 3)
            X[rj + 3 + i, j] = -_dot(b, _add(sv, _cross(sw, pt)))
    X[rs, S_D2] = math.sqrt(norm2)


# law constants of the trocar-task laws (float64):
# [0:3] kp [1/s²], [3:6] kd [1/s], [6:8] kp_trocar, [8:10] kd_trocar, [10] singularity floor,
# [11] friction compensation, [12] torque limit, [13] posture target, [14] alpha, [15] beta,
# [16:16+n] tau_limit, [16+n:16+2n] posture damping, [16+2n:16+3n] kp_posture,
# [16+3n:16+4n] q_posture
T_KP, T_KD, T_KPT, T_KDT, T_EPS, T_FRIC, T_HASLIM, T_HASQP, T_ALPHA, T_BETA, T_LIM = (
    0, 3, 6, 8, 10, 11, 12, 13, 14, 15, 16,
)  # fmt: skip


@njit(cache=True, inline="always")
def _trocar_law_common(P, K, q, qd, x_d, xd_d, xdd_d, p_tr, pd_tr, ws, tau):
    """Checks, model terms, trocar task, A's factor, the tip PD ẍ₁* (task row rt, 0:3), the trocar
    PD ë* (rt, 3:5) and the posture torque (vector row V_T1). Returns the status."""
    n = P.shape[0] - 1
    status = _check_inputs(P, q, qd, x_d, xd_d, xdd_d, p_tr, pd_tr, ws, tau)
    if status == BAD_SHAPE:
        return BAD_SHAPE
    X = ws
    ra, rl, rj, ry, rm, rmc, rv, rs, rt, total = rows(n)
    if status != OK:
        return status
    chain_terms(P, q, qd, p_tr, X)
    trocar_task_terms(P, X, n, p_tr, pd_tr)
    if not _cholesky(X, ra, rl, n):
        return NOT_PD
    for a in range(3):
        X[rt, a] = (
            xdd_d[a]
            + K[T_KD + a] * (xd_d[a] - X[rs, S_XDOT + a])
            + K[T_KP + a] * (x_d[a] - X[rs, S_TIP + a])
        )
    for i in range(2):
        X[rt, 3 + i] = -K[T_KPT + i] * X[rs, S_E2 + i] - K[T_KDT + i] * X[rs, S_ED2 + i]
    o_pd = T_LIM + n
    o_kq = T_LIM + 2 * n
    o_q0 = T_LIM + 3 * n
    has_qp = K[T_HASQP] != 0.0
    for j in range(n):
        v = -K[o_pd + j] * qd[j]
        if has_qp:
            v += K[o_kq + j] * (K[o_q0 + j] - q[j])
        X[rv + V_T1, j] = v
    return OK


@njit(cache=True, inline="always")
def _trocar_law_finish(P, K, qd, tau, X, n):
    """``_finish_with`` for the trocar-law constant layout."""
    return _finish_with(P, K, qd, tau, X, n, T_FRIC, T_HASLIM, T_LIM)


@njit(cache=True, inline="always")
def _torque_from_qdd(X, n, rq, tau):
    """τ = A q̈ + b + g, q̈ in vector row ``rq``."""
    ra, rl, rj, ry, rm, rmc, rv, rs, rt, total = rows(n)
    for i in range(n):
        s = X[rv + V_NLE, i]
        for j in range(n):
            s += X[ra + i, j] * X[rq, j]
        tau[i] = s


@njit(cache=True, inline="always")
def _end(X, n, status):
    rs = rows(n)[7]
    X[rs, S_STATUS] = status
    if status != OK:
        return -float(status)
    return X[rs, S_D2]


@njit(cache=True)
def augmented_step(P, K, q, qd, x_d, xd_d, xdd_d, p_tr, pd_tr, ws, tau):
    """Tip (3) and trocar error (2) as one task (``trocar.control.augmented``):
    ``q̈ = J̄_z (z̈* − J̇_z q̇) + N_z A⁻¹ Γ_posture``, ``Γ = A q̈ + b + g`` (+ friction);
    computed as ``u = A⁻¹ Γ_posture``, ``q̈ = Y Λ_z (z̈* − J̇_z q̇ − J_z u) + u``. Returns D [m]."""
    n = P.shape[0] - 1
    status = _trocar_law_common(P, K, q, qd, x_d, xd_d, xdd_d, p_tr, pd_tr, ws, tau)
    if status == BAD_SHAPE:
        return -float(BAD_SHAPE)
    X = ws
    if status != OK:
        return _end(X, n, status)
    ra, rl, rj, ry, rm, rmc, rv, rs, rt, total = rows(n)
    lambda2 = task_factor(X, n, 5, K[T_EPS], rj, ry, rm, rmc, rt + 4)
    if lambda2 < 0.0:
        return _end(X, n, NOT_PD)
    X[rs, S_DAMPED] = lambda2
    ru = rv + V_T2
    for j in range(n):
        X[ru, j] = X[rv + V_T1, j]
    _cho_solve(X, rl, n, ru, 0, 0, 1)
    for a in range(5):
        drift = X[rs, S_JDQD + a] if a < 3 else X[rs, S_BIAS2 + a - 3]
        s = 0.0
        for j in range(n):
            s += X[rj + a, j] * X[ru, j]
        X[rt + 1, a] = X[rt, a] - drift - s
    _cho_solve(X, rmc, 5, rt + 1, 0, 0, 1)
    rq = rv + V_T3
    for j in range(n):
        s = X[ru, j]
        for a in range(5):
            s += X[ry + j, a] * X[rt + 1, a]
        X[rq, j] = s
    _torque_from_qdd(X, n, rq, tau)
    return _end(X, n, _trocar_law_finish(P, K, qd, tau, X, n))


@njit(cache=True)
def hierarchical_step(P, K, q, qd, x_d, xd_d, xdd_d, p_tr, pd_tr, ws, tau):
    """Tip first, trocar second, posture third (``trocar.control.hierarchical``):
    ``q̈₁ = J̄₁ (ẍ₁* − J̇₁ q̇)``, ``J₂|₁ = J₂ N₁``,
    ``q̈ = q̈₁ + J̄₂|₁ (ë* − J̇₂ q̇ − J₂ q̈₁) + (N₁ − J̄₂|₁ J₂|₁) A⁻¹ Γ_posture``,
    ``Γ = A q̈ + b + g`` (+ friction). Returns D [m]."""
    n = P.shape[0] - 1
    status = _trocar_law_common(P, K, q, qd, x_d, xd_d, xdd_d, p_tr, pd_tr, ws, tau)
    if status == BAD_SHAPE:
        return -float(BAD_SHAPE)
    X = ws
    if status != OK:
        return _end(X, n, status)
    ra, rl, rj, ry, rm, rmc, rv, rs, rt, total = rows(n)
    rj2, ry2, rm2, rmc2, total2 = rows2(n)
    eps = K[T_EPS]
    l1 = task_factor(X, n, 3, eps, rj, ry, rm, rmc, rt + 4)
    if l1 < 0.0:
        return _end(X, n, NOT_PD)
    # q̈₁ = Y₁ Λ₁ (ẍ₁* − J̇₁ q̇)
    for a in range(3):
        X[rt + 1, a] = X[rt, a] - X[rs, S_JDQD + a]
    _cho_solve(X, rmc, 3, rt + 1, 0, 0, 1)
    rq = rv + V_T3
    for j in range(n):
        X[rq, j] = (
            X[ry + j, 0] * X[rt + 1, 0] + X[ry + j, 1] * X[rt + 1, 1] + X[ry + j, 2] * X[rt + 1, 2]
        )
    # J₂|₁ = J₂ − (J₂ Y₁) Λ₁ J₁ into the second task block
    for i in range(2):
        for a in range(3):
            s = 0.0
            for j in range(n):
                s += X[rj + 3 + i, j] * X[ry + j, a]
            X[rt + 2, a] = s
        _cho_solve(X, rmc, 3, rt + 2, 0, 0, 1)
        for j in range(n):
            X[rj2 + i, j] = X[rj + 3 + i, j] - (
                X[rt + 2, 0] * X[rj, j] + X[rt + 2, 1] * X[rj + 1, j] + X[rt + 2, 2] * X[rj + 2, j]
            )
    l2 = task_factor(X, n, 2, eps, rj2, ry2, rm2, rmc2, rt + 4)
    if l2 < 0.0:
        return _end(X, n, NOT_PD)
    X[rs, S_DAMPED] = l1
    X[rs, S_DAMPED2] = l2
    # q̈ += Y₂ Λ₂ (ë* − J̇₂ q̇ − J₂ q̈₁)
    for i in range(2):
        s = 0.0
        for j in range(n):
            s += X[rj + 3 + i, j] * X[rq, j]
        X[rt + 1, i] = X[rt, 3 + i] - X[rs, S_BIAS2 + i] - s
    _cho_solve(X, rmc2, 2, rt + 1, 0, 0, 1)
    for j in range(n):
        X[rq, j] += X[ry2 + j, 0] * X[rt + 1, 0] + X[ry2 + j, 1] * X[rt + 1, 1]
    # posture: u = A⁻¹ Γ_posture; q̈ += u − Y₁ Λ₁ J₁ u − Y₂ Λ₂ J₂|₁ u
    ru = rv + V_T2
    for j in range(n):
        X[ru, j] = X[rv + V_T1, j]
    _cho_solve(X, rl, n, ru, 0, 0, 1)
    for a in range(3):
        s = 0.0
        for j in range(n):
            s += X[rj + a, j] * X[ru, j]
        X[rt + 1, a] = s
    _cho_solve(X, rmc, 3, rt + 1, 0, 0, 1)
    for i in range(2):
        s = 0.0
        for j in range(n):
            s += X[rj2 + i, j] * X[ru, j]
        X[rt + 2, i] = s
    _cho_solve(X, rmc2, 2, rt + 2, 0, 0, 1)
    for j in range(n):
        X[rq, j] += (
            X[ru, j]
            - (
                X[ry + j, 0] * X[rt + 1, 0]
                + X[ry + j, 1] * X[rt + 1, 1]
                + X[ry + j, 2] * X[rt + 1, 2]
            )
            - (X[ry2 + j, 0] * X[rt + 2, 0] + X[ry2 + j, 1] * X[rt + 2, 1])
        )
    _torque_from_qdd(X, n, rq, tau)
    return _end(X, n, _trocar_law_finish(P, K, qd, tau, X, n))


@njit(cache=True)
def damped_posture_step(P, K, q, qd, x_d, xd_d, xdd_d, p_tr, pd_tr, ws, tau):
    """Eq. (15), compensated, with trocar-error-rate damping (``trocar.control.damped_posture``):
    ``Γ_null = 2α J_eᵀ e − β J_eᵀ ė − D_q q̇ + b + g``,
    ``Γ = J₁ᵀ Λ₁ (ẍ₁* − J̇₁ q̇ + Y₁ᵀ (b + g) − Y₁ᵀ Γ_null) + Γ_null`` (+ friction). Returns D [m]."""
    n = P.shape[0] - 1
    status = _trocar_law_common(P, K, q, qd, x_d, xd_d, xdd_d, p_tr, pd_tr, ws, tau)
    if status == BAD_SHAPE:
        return -float(BAD_SHAPE)
    X = ws
    if status != OK:
        return _end(X, n, status)
    ra, rl, rj, ry, rm, rmc, rv, rs, rt, total = rows(n)
    l1 = task_factor(X, n, 3, K[T_EPS], rj, ry, rm, rmc, rt + 4)
    if l1 < 0.0:
        return _end(X, n, NOT_PD)
    X[rs, S_DAMPED] = l1
    alpha = K[T_ALPHA]
    beta = K[T_BETA]
    rg = rv + V_T2
    e0, e1 = X[rs, S_E2], X[rs, S_E2 + 1]
    v0, v1 = X[rs, S_ED2], X[rs, S_ED2 + 1]
    for j in range(n):
        je0 = X[rj + 3, j]
        je1 = X[rj + 4, j]
        X[rg, j] = (
            alpha * 2.0 * (je0 * e0 + je1 * e1)
            - beta * (je0 * v0 + je1 * v1)
            - K[T_LIM + n + j] * qd[j]
            + X[rv + V_NLE, j]
        )
    for a in range(3):
        s = 0.0
        for j in range(n):
            s += X[ry + j, a] * (X[rv + V_NLE, j] - X[rg, j])
        X[rt + 1, a] = X[rt, a] - X[rs, S_JDQD + a] + s
    _cho_solve(X, rmc, 3, rt + 1, 0, 0, 1)
    f0, f1, f2 = X[rt + 1, 0], X[rt + 1, 1], X[rt + 1, 2]
    for j in range(n):
        tau[j] = X[rj, j] * f0 + X[rj + 1, j] * f1 + X[rj + 2, j] * f2 + X[rg, j]
    return _end(X, n, _trocar_law_finish(P, K, qd, tau, X, n))


@njit(cache=True)
def augmented_step_at(address, n, nk):
    """``augmented_step`` on the law buffer at ``address``."""
    P, K, s, tau, ws = _buffer_views(address, n, nk)
    q, qd, x_d, xd_d, xdd_d, p_tr, pd_tr = _unpack(s, n)
    return augmented_step(P, K, q, qd, x_d, xd_d, xdd_d, p_tr, pd_tr, ws, tau)


@njit(cache=True)
def hierarchical_step_at(address, n, nk):
    """``hierarchical_step`` on the law buffer at ``address``."""
    P, K, s, tau, ws = _buffer_views(address, n, nk)
    q, qd, x_d, xd_d, xdd_d, p_tr, pd_tr = _unpack(s, n)
    return hierarchical_step(P, K, q, qd, x_d, xd_d, xdd_d, p_tr, pd_tr, ws, tau)


@njit(cache=True)
def damped_posture_step_at(address, n, nk):
    """``damped_posture_step`` on the law buffer at ``address``."""
    P, K, s, tau, ws = _buffer_views(address, n, nk)
    q, qd, x_d, xd_d, xdd_d, p_tr, pd_tr = _unpack(s, n)
    return damped_posture_step(P, K, q, qd, x_d, xd_d, xdd_d, p_tr, pd_tr, ws, tau)
