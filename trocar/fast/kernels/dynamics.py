"""Kinematics and dynamics of a packed chain (``trocar.fast.chain``) as compiled kernels.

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

The steps are inlined pieces (``inline="always"``): the compiled code is that of one function.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from trocar.fast import chain as C
from trocar.fast.kernels.layout import (
    L_A,
    L_F,
    L_FC,
    L_FG,
    L_I,
    L_P,
    L_R,
    L_S,
    L_V,
    S_AO,
    S_AW,
    S_D,
    S_DEPTH,
    S_E,
    S_JDQD,
    S_LEN,
    S_PA,
    S_PL,
    S_TIP,
    S_U,
    S_VO,
    S_W,
    S_XDOT,
    V_GRAD,
    V_GRAV,
    V_NLE,
    rows,
)
from trocar.fast.kernels.vec3 import (
    Rot3,
    Sym3,
    Vec3,
    Vec3Like,
    add,
    cross,
    dot,
    g3,
    g9,
    mat_mul,
    mat_mul_t,
    mat_vec,
    p3,
    scale,
    sub,
)

IDENTITY = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)
"""The base frame's rotation, row-major."""


@njit(cache=True)
def chain_terms(
    P: np.ndarray, q: np.ndarray, qd: np.ndarray, p_tr: np.ndarray, ws: np.ndarray
) -> None:
    """Fill ``ws`` with every model term at ``(q, q̇)`` and trocar point ``p_tr`` [m].

    ``P``: ``ChainParameters.rows``; ``q`` [m, rad], ``qd`` [m/s, rad/s] (nq,). Read the results
    with ``trocar.fast.workspace.Workspace``.
    """
    _chain(P, q, qd, p_tr, ws, True)


@njit(cache=True)
def chain_dynamics(P: np.ndarray, q: np.ndarray, qd: np.ndarray, ws: np.ndarray) -> None:
    """Only the joint-space dynamics of ``chain_terms``: A (rotor inertias included), b + g and
    g at ``(q, q̇)``; the tip, the Jacobians and the trocar terms are left as they were. What a
    forward dynamics needs (the plant's RK4, the observer's and the zero-order hold's
    predictions)."""
    _chain(P, q, qd, q, ws, False)


@njit(cache=True, inline="always")
def tip_and_origin(P: np.ndarray, q: np.ndarray) -> tuple[Vec3, Vec3]:
    """(tip, origin of the last joint frame) [m], base frame, as 3-tuples, at ``q``."""
    n = P.shape[0] - 1
    r = IDENTITY
    p = (0.0, 0.0, 0.0)
    for j in range(n):
        r, p, sw, sv = joint_frame(P, j, r, p, q[j])
    return tip_point(P, n, r, p), p


@njit(cache=True, inline="always")
def joint_frame(
    P: np.ndarray, j: int, r: Rot3, pp: Vec3Like, qj: float
) -> tuple[Rot3, Vec3, Vec3, Vec3]:
    """Frame of joint ``j`` at joint value ``qj`` [m, rad] from its parent's rotation ``r``
    (row-major 9-tuple) and origin ``pp`` [m]: (rotation, origin, motion subspace (angular,
    linear) about the base origin), base frame."""
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = r
    t00, t01, t02, t10, t11, t12, t20, t21, t22 = mat_mul(r, g9(P, j, C.R0))  # Rparent R0
    px, py, pz = P[j, C.P0], P[j, C.P0 + 1], P[j, C.P0 + 2]
    p = (
        pp[0] + r00 * px + r01 * py + r02 * pz,
        pp[1] + r10 * px + r11 * py + r12 * pz,
        pp[2] + r20 * px + r21 * py + r22 * pz,
    )
    z = (t02, t12, t22)
    if P[j, C.SIGMA] != 0.0:  # prismatic: a translation along z
        rt = (t00, t01, t02, t10, t11, t12, t20, t21, t22)
        return rt, add(p, scale(qj, z)), (0.0, 0.0, 0.0), z
    c = math.cos(qj)
    s = math.sin(qj)
    rotated = (
        c * t00 + s * t01,
        c * t01 - s * t00,
        t02,
        c * t10 + s * t11,
        c * t11 - s * t10,
        t12,
        c * t20 + s * t21,
        c * t21 - s * t20,
        t22,
    )
    return rotated, p, z, cross(p, z)


@njit(cache=True, inline="always")
def tip_point(P: np.ndarray, n: int, r: Rot3, pa: Vec3Like) -> Vec3:
    """The tip [m], base frame, from the last joint frame's rotation ``r`` and origin ``pa``."""
    tl = (P[n, C.TIP], P[n, C.TIP + 1], P[n, C.TIP + 2])
    return (
        pa[0] + r[0] * tl[0] + r[1] * tl[1] + r[2] * tl[2],
        pa[1] + r[3] * tl[0] + r[4] * tl[1] + r[5] * tl[2],
        pa[2] + r[6] * tl[0] + r[7] * tl[1] + r[8] * tl[2],
    )


@njit(cache=True, inline="always")
def _chain(
    P: np.ndarray, q: np.ndarray, qd: np.ndarray, p_tr: np.ndarray, ws: np.ndarray, full: bool
) -> None:
    """The body of ``chain_terms``; ``full`` False stops after the CRBA (``chain_dynamics``)."""
    n = P.shape[0] - 1
    ra, rl, rj, ry, rm, rmc, rv, rs, rt, total = rows(n)
    X = ws
    ag = (-P[n, C.GRAVITY], -P[n, C.GRAVITY + 1], -P[n, C.GRAVITY + 2])
    r = IDENTITY
    p = (0.0, 0.0, 0.0)
    w = (0.0, 0.0, 0.0)
    vo = (0.0, 0.0, 0.0)
    aw = (0.0, 0.0, 0.0)
    ao = (0.0, 0.0, 0.0)
    for j in range(n):
        r, p, sw, sv = joint_frame(P, j, r, p, q[j])
        X[j, L_R + 0], X[j, L_R + 1], X[j, L_R + 2] = r[0], r[1], r[2]
        X[j, L_R + 3], X[j, L_R + 4], X[j, L_R + 5] = r[3], r[4], r[5]
        X[j, L_R + 6], X[j, L_R + 7], X[j, L_R + 8] = r[6], r[7], r[8]
        p3(X, j, L_P, p)
        p3(X, j, L_S, sw)
        p3(X, j, L_S + 3, sv)
        # velocity and acceleration (q̈ = 0): a += V × (S q̇)
        qdj = qd[j]
        mw = scale(qdj, sw)
        mv = scale(qdj, sv)
        w = add(w, mw)
        vo = add(vo, mv)
        aw = add(aw, cross(w, mw))
        ao = add(ao, add(cross(w, mv), cross(vo, mw)))
        p3(X, j, L_V, w)
        p3(X, j, L_V + 3, vo)
        p3(X, j, L_A, aw)
        p3(X, j, L_A + 3, ao)
        m, hw, W = _link_inertia(P, j, r, p)
        X[j, L_I] = m
        p3(X, j, L_I + 1, hw)
        X[j, L_I + 4], X[j, L_I + 5], X[j, L_I + 6] = W[0], W[1], W[2]
        X[j, L_I + 7], X[j, L_I + 8], X[j, L_I + 9] = W[3], W[4], W[5]
        fn, ff = _link_force(m, hw, W, w, vo, aw, ao)
        p3(X, j, L_F, fn)
        p3(X, j, L_F + 3, ff)
        p3(X, j, L_FG, cross(hw, ag))
        p3(X, j, L_FG + 3, scale(m, ag))
    _backward_pass(X, n, rv)
    _crba(P, X, n, ra)
    if full:
        _tip_and_trocar(P, X, n, rj, rv, rs, r, p, w, vo, aw, ao, p_tr)


@njit(cache=True, inline="always")
def _link_inertia(P: np.ndarray, j: int, r: Rot3, e: Vec3Like) -> tuple[float, Vec3, Sym3]:
    """Link j's spatial inertia about the base origin, base axes, from its frame (rotation ``r``,
    origin ``e`` [m]): mass [kg], first moment [kg·m] and the rotational inertia's upper triangle
    ``(w00, w01, w02, w11, w12, w22)`` [kg·m²]."""
    m = P[j, C.MASS]
    h = mat_vec(r, (P[j, C.FIRST], P[j, C.FIRST + 1], P[j, C.FIRST + 2]))  # about p_j, base axes
    rir = mat_mul_t(mat_mul(r, g9(P, j, C.INERTIA)), r)  # R I Rᵀ
    w00, w01, w02, w11, w12, w22 = rir[0], rir[1], rir[2], rir[4], rir[5], rir[8]
    # shift from p_j to the base origin: + (2 h·e + m|e|²) 1 − h eᵀ − e hᵀ − m e eᵀ, e = p_j
    dd = 2.0 * dot(h, e) + m * dot(e, e)
    w00 += dd - 2.0 * h[0] * e[0] - m * e[0] * e[0]
    w11 += dd - 2.0 * h[1] * e[1] - m * e[1] * e[1]
    w22 += dd - 2.0 * h[2] * e[2] - m * e[2] * e[2]
    w01 += -h[0] * e[1] - e[0] * h[1] - m * e[0] * e[1]
    w02 += -h[0] * e[2] - e[0] * h[2] - m * e[0] * e[2]
    w12 += -h[1] * e[2] - e[1] * h[2] - m * e[1] * e[2]
    hw = add(h, scale(m, e))  # first moment about the base origin
    return m, hw, (w00, w01, w02, w11, w12, w22)


@njit(cache=True, inline="always")
def _link_force(
    m: float, hw: Vec3Like, W: Sym3, w: Vec3Like, vo: Vec3Like, aw: Vec3Like, ao: Vec3Like
) -> tuple[Vec3, Vec3]:
    """Newton–Euler force ``F = I a + V ×* (I V)`` (moment, force) of a link of inertia
    ``(m, hw, W)`` (``_link_inertia``) at velocity ``(w, vo)`` and acceleration ``(aw, ao)``."""
    n_a, f_a = _inertia_times(m, hw, W, aw, ao)
    n_v, f_v = _inertia_times(m, hw, W, w, vo)
    # V ×* (n, f) = (ω × n + v × f, ω × f)
    return add(n_a, add(cross(w, n_v), cross(vo, f_v))), add(f_a, cross(w, f_v))


@njit(cache=True, inline="always")
def _inertia_times(
    m: float, h: Vec3Like, W: Sym3, ang: Vec3Like, lin: Vec3Like
) -> tuple[Vec3, Vec3]:
    """A spatial inertia (mass ``m``, first moment ``h``, rotational inertia's upper triangle
    ``W``, all about the base origin) times the motion ``(ang, lin)``:
    ``(I_O ω + h × v, m v − h × ω)`` (moment, force)."""
    w00, w01, w02, w11, w12, w22 = W
    moment = (
        w00 * ang[0] + w01 * ang[1] + w02 * ang[2],
        w01 * ang[0] + w11 * ang[1] + w12 * ang[2],
        w02 * ang[0] + w12 * ang[1] + w22 * ang[2],
    )
    return add(moment, cross(h, lin)), sub(scale(m, lin), cross(h, ang))


@njit(cache=True, inline="always")
def _backward_pass(X: np.ndarray, n: int, rv: int) -> None:
    """b + g and g (vector rows ``V_NLE``, ``V_GRAV``) and the composite inertias' CRBA columns
    ``IC_j S_j`` (link block, ``L_FC``), from the link forces of the forward pass."""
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
        fn = add(fn, g3(X, j, L_F))
        ff = add(ff, g3(X, j, L_F + 3))
        gn = add(gn, g3(X, j, L_FG))
        gf = add(gf, g3(X, j, L_FG + 3))
        sw = g3(X, j, L_S)
        sv = g3(X, j, L_S + 3)
        X[rg, j] = dot(sw, gn) + dot(sv, gf)
        X[rn, j] = dot(sw, fn) + dot(sv, ff) + X[rg, j]
        cm += X[j, L_I]
        ch = add(ch, g3(X, j, L_I + 1))
        c00 += X[j, L_I + 4]
        c01 += X[j, L_I + 5]
        c02 += X[j, L_I + 6]
        c11 += X[j, L_I + 7]
        c12 += X[j, L_I + 8]
        c22 += X[j, L_I + 9]
        cn, cf = _inertia_times(cm, ch, (c00, c01, c02, c11, c12, c22), sw, sv)
        p3(X, j, L_FC, cn)
        p3(X, j, L_FC + 3, cf)


@njit(cache=True, inline="always")
def _crba(P: np.ndarray, X: np.ndarray, n: int, ra: int) -> None:
    """A (rows ``ra``) from the composite-inertia columns, rotor inertias on the diagonal."""
    for j in range(n):
        cn = g3(X, j, L_FC)
        cf = g3(X, j, L_FC + 3)
        for i in range(j + 1):
            val = dot(g3(X, i, L_S), cn) + dot(g3(X, i, L_S + 3), cf)
            X[ra + i, j] = val
            X[ra + j, i] = val
        X[ra + j, j] += P[j, C.ARMATURE]


@njit(cache=True, inline="always")
def _tip_and_trocar(
    P: np.ndarray,
    X: np.ndarray,
    n: int,
    rj: int,
    rv: int,
    rs: int,
    r: Rot3,
    pa: Vec3Like,
    w: Vec3Like,
    vo: Vec3Like,
    aw: Vec3Like,
    ao: Vec3Like,
    p_tr: np.ndarray,
) -> None:
    """The tip (position, velocity, J̇ q̇, Jacobian), the last link's motion, the instrument
    line, the trocar's projection, D and ∇φ, from the last joint frame (rotation ``r``, origin
    ``pa``) and velocity ``(w, vo)`` / acceleration ``(aw, ao)`` of the forward pass."""
    x = tip_point(P, n, r, pa)
    vx = add(vo, cross(w, x))
    jdqd = add(add(ao, cross(aw, x)), cross(w, vx))
    p3(X, rs, S_TIP, x)
    p3(X, rs, S_XDOT, vx)
    p3(X, rs, S_JDQD, jdqd)
    p3(X, rs, S_W, w)
    p3(X, rs, S_VO, vo)
    p3(X, rs, S_AW, aw)
    p3(X, rs, S_AO, ao)
    # instrument line and trocar
    dv = sub(x, pa)
    length = math.sqrt(dot(dv, dv))
    u = scale(1.0 / length, dv)
    pt = (p_tr[0], p_tr[1], p_tr[2])
    depth = dot(sub(pt, pa), u)
    pl = add(pa, scale(depth, u))
    err = sub(pt, pl)
    p3(X, rs, S_PA, pa)
    p3(X, rs, S_U, u)
    p3(X, rs, S_PL, pl)
    p3(X, rs, S_E, err)
    X[rs, S_D] = math.sqrt(dot(err, err))
    X[rs, S_DEPTH] = depth
    X[rs, S_LEN] = length
    for j in range(n):
        sw = g3(X, j, L_S)
        sv = g3(X, j, L_S + 3)
        # tip Jacobian column: v + ω × x; point of link n at p_l: v + ω × p_l
        jt = add(sv, cross(sw, x))
        X[rj + 0, j] = jt[0]
        X[rj + 1, j] = jt[1]
        X[rj + 2, j] = jt[2]
        jl = add(sv, cross(sw, pl))
        X[rv + V_GRAD, j] = -2.0 * dot(jl, err)
