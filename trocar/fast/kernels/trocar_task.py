"""The laws that treat the trocar as an operational task, as compiled kernels: the twins of
``trocar.control.hierarchical.HierarchicalTrocarLaw``, ``trocar.control.augmented
.AugmentedTrocarLaw`` and ``trocar.control.damped_posture.DampedPostureLaw``.

The three share one constant layout (``CONSTANTS``), the 2-D trocar task
(``trocar_task_terms``, as ``trocar.instrument.trocar_error_2d``) and the common first part of a
step (``_trocar_law_common``: checks, model terms, the tip and trocar PD, the posture torque).
The trocar velocity ``pd_tr`` enters the trocar-error rate; the trocar acceleration is taken as
zero, as in the straightforward laws when the reference carries none.
"""

from __future__ import annotations

import math

import numpy as np
from numba import cfunc, njit

from trocar.fast import chain as C
from trocar.fast.constants import JOINTS, ConstantLayout, Field
from trocar.fast.kernels.buffer import STEP_AT, buffer_arguments
from trocar.fast.kernels.dynamics import chain_terms
from trocar.fast.kernels.law_io import check_inputs, finish_with
from trocar.fast.kernels.layout import (
    BAD_SHAPE,
    L_P,
    L_R,
    L_S,
    NOT_PD,
    OK,
    S_AO,
    S_AW,
    S_BIAS2,
    S_D2,
    S_DAMPED,
    S_DAMPED2,
    S_E2,
    S_ED2,
    S_JDQD,
    S_STATUS,
    S_TIP,
    S_VO,
    S_W,
    S_XDOT,
    V_NLE,
    V_T1,
    V_T2,
    V_T3,
    rows,
    rows2,
)
from trocar.fast.kernels.linalg import (
    _cho_solve,
    _cho_solve_columns,
    _cholesky,
    mobility_factor,
    task_factor,
)
from trocar.fast.kernels.vec3 import add, cross, dot, g3, g9, mat_vec, sub

CONSTANTS = ConstantLayout(
    "TrocarTask",
    Field("kp", 3, lambda law: law.kp, "tip stiffness per axis [1/s²]"),
    Field("kd", 3, lambda law: law.kd, "tip damping per axis [1/s]"),
    Field("kp_trocar", 2, lambda law: law.kp_trocar, "trocar-error stiffness [1/s²]"),
    Field("kd_trocar", 2, lambda law: law.kd_trocar, "trocar-error damping [1/s]"),
    Field("singularity_damping", 1, lambda law: law.singularity_damping, "mobility floor [1/kg]"),
    Field("friction_compensation", 1, lambda law: law.friction_compensation, "1: on"),
    Field("has_tau_limit", 1, lambda law: law.tau_limit is not None, "1: saturate"),
    Field("has_q_posture", 1, lambda law: law.q_posture is not None, "1: posture target"),
    Field("alpha", 1, lambda law: getattr(law, "alpha", 0.0), "damped-posture α [N/m]"),
    Field("beta", 1, lambda law: getattr(law, "beta", 0.0), "damped-posture β [N·s/m]"),
    Field("tau_limit", JOINTS, lambda law: law.tau_limit, "saturation [N, N·m]"),
    Field("posture_damping", JOINTS, lambda law: law.posture_damping, "D_q [N·s/m, N·m·s/rad]"),
    Field("kp_posture", JOINTS, lambda law: law.kp_posture, "posture stiffness [N/m, N·m/rad]"),
    Field("q_posture", JOINTS, lambda law: law.q_posture, "posture target [m, rad]"),
)
"""What the trocar-task kernels read in ``K``."""
KI = CONSTANTS.index
"""Offsets into ``K`` (``KI.kp``, ...)."""


@njit(cache=True)
def augmented_step(
    P: np.ndarray,
    K: np.ndarray,
    q: np.ndarray,
    qd: np.ndarray,
    x_d: np.ndarray,
    xd_d: np.ndarray,
    xdd_d: np.ndarray,
    p_tr: np.ndarray,
    pd_tr: np.ndarray,
    ws: np.ndarray,
    tau: np.ndarray,
) -> float:
    """Tip (3) and trocar error (2) as one task (``trocar.control.augmented``):
    ``q̈ = J̄_z (z̈* − J̇_z q̇) + N_z A⁻¹ Γ_posture``, ``Γ = A q̈ + b + g`` (+ friction);
    computed as ``u = A⁻¹ Γ_posture``, ``q̈ = Y Λ_z (z̈* − J̇_z q̇ − J_z u) + u``. Returns D [m]."""
    status = _trocar_law_common(P, K, q, qd, x_d, xd_d, xdd_d, p_tr, pd_tr, ws, tau)
    if status == OK:
        status = _augmented_torque(P, K, qd, ws, tau)
    return _end(ws, P.shape[0] - 1, status)


@njit(cache=True)
def hierarchical_step(
    P: np.ndarray,
    K: np.ndarray,
    q: np.ndarray,
    qd: np.ndarray,
    x_d: np.ndarray,
    xd_d: np.ndarray,
    xdd_d: np.ndarray,
    p_tr: np.ndarray,
    pd_tr: np.ndarray,
    ws: np.ndarray,
    tau: np.ndarray,
) -> float:
    """Tip first, trocar second, posture third (``trocar.control.hierarchical``):
    ``q̈₁ = J̄₁ (ẍ₁* − J̇₁ q̇)``, ``J₂|₁ = J₂ N₁``,
    ``q̈ = q̈₁ + J̄₂|₁ (ë* − J̇₂ q̇ − J₂ q̈₁) + (N₁ − J̄₂|₁ J₂|₁) A⁻¹ Γ_posture``,
    ``Γ = A q̈ + b + g`` (+ friction). Returns D [m]."""
    status = _trocar_law_common(P, K, q, qd, x_d, xd_d, xdd_d, p_tr, pd_tr, ws, tau)
    if status == OK:
        status = _hierarchical_torque(P, K, qd, ws, tau)
    return _end(ws, P.shape[0] - 1, status)


@njit(cache=True)
def damped_posture_step(
    P: np.ndarray,
    K: np.ndarray,
    q: np.ndarray,
    qd: np.ndarray,
    x_d: np.ndarray,
    xd_d: np.ndarray,
    xdd_d: np.ndarray,
    p_tr: np.ndarray,
    pd_tr: np.ndarray,
    ws: np.ndarray,
    tau: np.ndarray,
) -> float:
    """Eq. (15), compensated, with trocar-error-rate damping (``trocar.control.damped_posture``):
    ``Γ_null = 2α J_eᵀ e − β J_eᵀ ė − D_q q̇ + b + g``,
    ``Γ = J₁ᵀ Λ₁ (ẍ₁* − J̇₁ q̇ + Y₁ᵀ (b + g) − Y₁ᵀ Γ_null) + Γ_null`` (+ friction). Returns D [m]."""
    status = _trocar_law_common(P, K, q, qd, x_d, xd_d, xdd_d, p_tr, pd_tr, ws, tau)
    if status == OK:
        status = _damped_posture_torque(P, K, qd, ws, tau)
    return _end(ws, P.shape[0] - 1, status)


# -- the trocar as a 2-D operational task (trocar.instrument.trocar_error_2d) -----------------
@njit(cache=True, inline="always")
def trocar_task_terms(
    P: np.ndarray, X: np.ndarray, n: int, p_tr: np.ndarray, pd_tr: np.ndarray
) -> None:
    """The 2-D trocar error ``e = Bᵀ (x_Tr − p_a)`` (B: the first two columns of the instrument
    basis, fixed to the last link), its Jacobian ``J_e = −Bᵀ J_Tr`` into task rows 3–4 (so task
    rows 0–4 are the augmented Jacobian), ``ė = J_e q̇ + Bᵀ ẋ_Tr`` and its bias acceleration at
    q̈ = 0 (zero trocar acceleration). Needs ``chain_terms`` first."""
    ra, rl, rj, ry, rm, rmc, rv, rs, rt, total = rows(n)
    k = n - 1
    pa = g3(X, k, L_P)
    w = g3(X, rs, S_W)
    vo = g3(X, rs, S_VO)
    aw = g3(X, rs, S_AW)
    ao = g3(X, rs, S_AO)
    va = add(vo, cross(w, pa))  # velocity of the last frame's origin
    a0 = add(add(ao, cross(aw, pa)), cross(w, va))  # its classical acceleration
    pt = (p_tr[0], p_tr[1], p_tr[2])
    r = sub(pt, pa)
    dv = sub((pd_tr[0], pd_tr[1], pd_tr[2]), va)
    norm2 = 0.0
    rk = g9(X, k, L_R)  # the last joint frame's rotation
    for i in range(2):
        o = C.BASIS
        bl = (P[n, o + i], P[n, o + 3 + i], P[n, o + 6 + i])  # column i of the basis
        b = mat_vec(rk, bl)
        wb = cross(w, b)
        e = dot(b, r)
        norm2 += e * e
        X[rs, S_E2 + i] = e
        X[rs, S_ED2 + i] = dot(wb, r) + dot(b, dv)
        X[rs, S_BIAS2 + i] = (
            dot(add(cross(aw, b), cross(w, wb)), r) + 2.0 * dot(wb, dv) - dot(b, a0)
        )
        for j in range(n):
            sw = g3(X, j, L_S)
            sv = g3(X, j, L_S + 3)
            X[rj + 3 + i, j] = -dot(b, add(sv, cross(sw, pt)))
    X[rs, S_D2] = math.sqrt(norm2)


# -- the steps' common parts ------------------------------------------------------------------
@njit(cache=True, inline="always")
def _trocar_law_common(
    P: np.ndarray,
    K: np.ndarray,
    q: np.ndarray,
    qd: np.ndarray,
    x_d: np.ndarray,
    xd_d: np.ndarray,
    xdd_d: np.ndarray,
    p_tr: np.ndarray,
    pd_tr: np.ndarray,
    ws: np.ndarray,
    tau: np.ndarray,
) -> int:
    """Checks, model terms, trocar task, A's factor, the tip PD ẍ₁* (task row rt, 0:3), the trocar
    PD ë* (rt, 3:5) and the posture torque (vector row V_T1). Returns the status."""
    n = P.shape[0] - 1
    status = check_inputs(P, q, qd, x_d, xd_d, xdd_d, p_tr, pd_tr, ws, tau)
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
            + K[KI.kd + a] * (xd_d[a] - X[rs, S_XDOT + a])
            + K[KI.kp + a] * (x_d[a] - X[rs, S_TIP + a])
        )
    for i in range(2):
        X[rt, 3 + i] = (
            -K[KI.kp_trocar + i] * X[rs, S_E2 + i] - K[KI.kd_trocar + i] * X[rs, S_ED2 + i]
        )
    o_pd = KI.joints + KI.posture_damping * n
    o_kq = KI.joints + KI.kp_posture * n
    o_q0 = KI.joints + KI.q_posture * n
    has_qp = K[KI.has_q_posture] != 0.0
    for j in range(n):
        v = -K[o_pd + j] * qd[j]
        if has_qp:
            v += K[o_kq + j] * (K[o_q0 + j] - q[j])
        X[rv + V_T1, j] = v
    return OK


@njit(cache=True, inline="always")
def _trocar_law_finish(
    P: np.ndarray, K: np.ndarray, qd: np.ndarray, tau: np.ndarray, X: np.ndarray, n: int
) -> int:
    """``finish_with`` for the trocar-law constant layout."""
    return finish_with(
        P,
        K,
        qd,
        tau,
        X,
        n,
        KI.friction_compensation,
        KI.has_tau_limit,
        KI.joints + KI.tau_limit * n,
    )


@njit(cache=True, inline="always")
def _torque_from_qdd(X: np.ndarray, n: int, rq: int, tau: np.ndarray) -> None:
    """τ = A q̈ + b + g, q̈ in vector row ``rq``."""
    ra, rl, rj, ry, rm, rmc, rv, rs, rt, total = rows(n)
    for i in range(n):
        s = X[rv + V_NLE, i]
        for j in range(n):
            s += X[ra + i, j] * X[rq, j]
        tau[i] = s


@njit(cache=True, inline="always")
def _end(X: np.ndarray, n: int, status: int) -> float:
    """The kernel's return value for ``status`` (D [m] when OK), the status into the workspace
    (unless its shape is wrong)."""
    if status == BAD_SHAPE:
        return -float(BAD_SHAPE)
    rs = rows(n)[7]
    X[rs, S_STATUS] = status
    if status != OK:
        return -float(status)
    return X[rs, S_D2]


@njit(cache=True, inline="always")
def _factor_first_task(X: np.ndarray, K: np.ndarray, n: int, m: int) -> bool:
    """``task_factor`` of the task Jacobian's first ``m`` rows, its damping λ² into the
    workspace; False when the (damped) mobility has no Cholesky factor."""
    ra, rl, rj, ry, rm, rmc, rv, rs, rt, total = rows(n)
    lambda2 = task_factor(X, n, m, K[KI.singularity_damping], rj, ry, rm, rmc, rt + 4)
    if lambda2 < 0.0:
        return False
    X[rs, S_DAMPED] = lambda2
    return True


# -- the augmented task ---------------------------------------------------------------------------
@njit(cache=True, inline="always")
def _augmented_torque(
    P: np.ndarray, K: np.ndarray, qd: np.ndarray, X: np.ndarray, tau: np.ndarray
) -> int:
    """The torque of ``augmented_step`` after ``_trocar_law_common``; returns the status."""
    n = P.shape[0] - 1
    ra, rl, rj, ry, rm, rmc, rv, rs, rt, total = rows(n)
    if not _factor_first_task(X, K, n, 5):
        return NOT_PD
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
    return _trocar_law_finish(P, K, qd, tau, X, n)


# -- the hierarchy: tip, trocar, posture ----------------------------------------------------------
@njit(cache=True, inline="always")
def _hierarchical_torque(
    P: np.ndarray, K: np.ndarray, qd: np.ndarray, X: np.ndarray, tau: np.ndarray
) -> int:
    """The torque of ``hierarchical_step`` after ``_trocar_law_common``; returns the status."""
    n = P.shape[0] - 1
    ra, rl, rj, ry, rm, rmc, rv, rs, rt, total = rows(n)
    rj2, ry2, rm2, rmc2, total2 = rows2(n)
    eps = K[KI.singularity_damping]
    l1 = task_factor(X, n, 3, eps, rj, ry, rm, rmc, rt + 4)
    if l1 < 0.0:
        return NOT_PD
    rq = rv + V_T3
    _primary_qdd(X, n, rq)
    _restricted_second_task(X, n, rj2)
    # Y₂ = A⁻¹ J₂|₁ᵀ (columns 0, 1 of rows ry2) and u = A⁻¹ Γ_posture (column 2) in one solve
    for i in range(2):
        for j in range(n):
            X[ry2 + j, i] = X[rj2 + i, j]
    for j in range(n):
        X[ry2 + j, 2] = X[rv + V_T1, j]
    _cho_solve_columns(X, rl, n, ry2, 0, 3)
    l2 = mobility_factor(X, n, 2, eps, rj2, ry2, rm2, rmc2, rt + 4)
    if l2 < 0.0:
        return NOT_PD
    X[rs, S_DAMPED] = l1
    X[rs, S_DAMPED2] = l2
    _add_second_task_qdd(X, n, rq)
    _add_posture_qdd(X, n, rq)
    _torque_from_qdd(X, n, rq, tau)
    return _trocar_law_finish(P, K, qd, tau, X, n)


@njit(cache=True, inline="always")
def _primary_qdd(X: np.ndarray, n: int, rq: int) -> None:
    """``q̈₁ = Y₁ Λ₁ (ẍ₁* − J̇₁ q̇)`` into vector row ``rq``."""
    ra, rl, rj, ry, rm, rmc, rv, rs, rt, total = rows(n)
    for a in range(3):
        X[rt + 1, a] = X[rt, a] - X[rs, S_JDQD + a]
    _cho_solve(X, rmc, 3, rt + 1, 0, 0, 1)
    for j in range(n):
        X[rq, j] = (
            X[ry + j, 0] * X[rt + 1, 0] + X[ry + j, 1] * X[rt + 1, 1] + X[ry + j, 2] * X[rt + 1, 2]
        )


@njit(cache=True, inline="always")
def _restricted_second_task(X: np.ndarray, n: int, rj2: int) -> None:
    """``J₂|₁ = J₂ − (J₂ Y₁) Λ₁ J₁`` (the trocar task in the tip's null space) into rows ``rj2``."""
    ra, rl, rj, ry, rm, rmc, rv, rs, rt, total = rows(n)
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


@njit(cache=True, inline="always")
def _add_second_task_qdd(X: np.ndarray, n: int, rq: int) -> None:
    """``q̈ += Y₂ Λ₂ (ë* − J̇₂ q̇ − J₂ q̈₁)`` (vector row ``rq``)."""
    ra, rl, rj, ry, rm, rmc, rv, rs, rt, total = rows(n)
    rj2, ry2, rm2, rmc2, total2 = rows2(n)
    for i in range(2):
        s = 0.0
        for j in range(n):
            s += X[rj + 3 + i, j] * X[rq, j]
        X[rt + 1, i] = X[rt, 3 + i] - X[rs, S_BIAS2 + i] - s
    _cho_solve(X, rmc2, 2, rt + 1, 0, 0, 1)
    for j in range(n):
        X[rq, j] += X[ry2 + j, 0] * X[rt + 1, 0] + X[ry2 + j, 1] * X[rt + 1, 1]


@njit(cache=True, inline="always")
def _add_posture_qdd(X: np.ndarray, n: int, rq: int) -> None:
    """Posture in both null spaces: ``u = A⁻¹ Γ_posture`` (column 2 of rows ``ry2``, solved with
    Y₂); ``q̈ += u − Y₁ Λ₁ J₁ u − Y₂ Λ₂ J₂|₁ u`` (vector row ``rq``)."""
    ra, rl, rj, ry, rm, rmc, rv, rs, rt, total = rows(n)
    rj2, ry2, rm2, rmc2, total2 = rows2(n)
    ru = rv + V_T2
    for j in range(n):
        X[ru, j] = X[ry2 + j, 2]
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


# -- eq. (15) with trocar-rate damping --------------------------------------------------------
@njit(cache=True, inline="always")
def _damped_posture_torque(
    P: np.ndarray, K: np.ndarray, qd: np.ndarray, X: np.ndarray, tau: np.ndarray
) -> int:
    """The torque of ``damped_posture_step`` after ``_trocar_law_common``; returns the status."""
    n = P.shape[0] - 1
    ra, rl, rj, ry, rm, rmc, rv, rs, rt, total = rows(n)
    if not _factor_first_task(X, K, n, 3):
        return NOT_PD
    alpha = K[KI.alpha]
    beta = K[KI.beta]
    o_pd = KI.joints + KI.posture_damping * n
    rg = rv + V_T2
    e0, e1 = X[rs, S_E2], X[rs, S_E2 + 1]
    v0, v1 = X[rs, S_ED2], X[rs, S_ED2 + 1]
    for j in range(n):
        je0 = X[rj + 3, j]
        je1 = X[rj + 4, j]
        X[rg, j] = (
            alpha * 2.0 * (je0 * e0 + je1 * e1)
            - beta * (je0 * v0 + je1 * v1)
            - K[o_pd + j] * qd[j]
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
    return _trocar_law_finish(P, K, qd, tau, X, n)


# -- the entry points on the law buffer (cfuncs compile at import: they come last) -------------
@cfunc(STEP_AT, cache=True)
def augmented_step_at(address: int, n: int, nk: int) -> float:
    """``augmented_step`` on the law buffer at ``address`` (``trocar.fast.kernels.buffer``)."""
    return augmented_step(*buffer_arguments(address, n, nk))


@cfunc(STEP_AT, cache=True)
def hierarchical_step_at(address: int, n: int, nk: int) -> float:
    """``hierarchical_step`` on the law buffer at ``address``."""
    return hierarchical_step(*buffer_arguments(address, n, nk))


@cfunc(STEP_AT, cache=True)
def damped_posture_step_at(address: int, n: int, nk: int) -> float:
    """``damped_posture_step`` on the law buffer at ``address``."""
    return damped_posture_step(*buffer_arguments(address, n, nk))
