"""Eq. (15), both readings, as one compiled kernel: the twin of
``trocar.control.decoupling.DecouplingLaw``.

Per step: forward kinematics, the tip Jacobian and J̇ q̇, A (CRBA), b + g (RNEA), ∇φ, a Cholesky
of A and of the (damped) mobility J A⁻¹ Jᵀ, and the torque written into a preallocated array: no
Pinocchio call, no NumPy temporaries.
"""

from __future__ import annotations

import numpy as np
from numba import cfunc, njit

from trocar.fast.constants import JOINTS, ConstantLayout, Field
from trocar.fast.kernels.buffer import STEP_AT, buffer_arguments
from trocar.fast.kernels.dynamics import chain_terms
from trocar.fast.kernels.law_io import check_inputs, finish_with
from trocar.fast.kernels.layout import (
    BAD_SHAPE,
    NOT_PD,
    OK,
    S_D,
    S_DAMPED,
    S_JDQD,
    S_STATUS,
    S_TIP,
    S_XDOT,
    V_GRAD,
    V_NLE,
    rows,
)
from trocar.fast.kernels.linalg import _cho_solve, _cholesky, task_factor
from trocar.fast.kernels.vec3 import dot, get3

CONSTANTS = ConstantLayout(
    "Decoupling",
    Field("kp", 9, lambda law: law.kp.ravel(), "K_p, row-major [1/s²]"),
    Field("kd", 9, lambda law: law.kd.ravel(), "K_d, row-major [1/s]"),
    Field("alpha", 1, lambda law: law.alpha, "α ≤ 0, gain of the trocar gradient"),
    Field("singularity_damping", 1, lambda law: law.singularity_damping, "mobility floor [1/kg]"),
    Field("compensated", 1, lambda law: law.compensates_null_space, "1: compensated reading"),
    Field("friction_compensation", 1, lambda law: law.friction_compensation, "1: on"),
    Field("has_tau_limit", 1, lambda law: law.tau_limit is not None, "1: saturate"),
    Field("tau_limit", JOINTS, lambda law: law.tau_limit, "saturation [N, N·m]"),
)
"""What ``decoupling_step`` reads in ``K``."""
KI = CONSTANTS.index
"""Offsets into ``K`` (``KI.alpha``, ...)."""


@njit(cache=True)
def decoupling_step(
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
    """One step of eq. (15) (docs/paper.md), both readings; torque into ``tau`` (nq,) [N, N·m].

    Literal (``compensated`` 0): ``Γ = Jᵀ Λ (Ẍ* − J̇ q̇ − J A⁻¹ (α∇φ − b − g)) + α∇φ``.
    Compensated: ``Γ = Jᵀ Λ (Ẍ* − J̇ q̇ − J A⁻¹ α∇φ) + α∇φ + b + g``.
    ``Ẍ* = Ẍ_d + K_d (Ẋ_d − Ẋ) + K_p (X_d − X)``; ``J A⁻¹ = Yᵀ``, so no second solve.
    ``pd_tr`` (the trocar velocity) is not used by eq. (15). Returns D [m] (≥ 0), or −status on
    failure (the workspace's status cell says the same).
    """
    n = P.shape[0] - 1
    status = check_inputs(P, q, qd, x_d, xd_d, xdd_d, p_tr, pd_tr, ws, tau)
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
    lambda2 = task_factor(X, n, 3, K[KI.singularity_damping], rj, ry, rm, rmc, rt + 4)
    if lambda2 < 0.0:
        X[rs, S_STATUS] = NOT_PD
        return -float(NOT_PD)
    X[rs, S_DAMPED] = lambda2
    alpha = K[KI.alpha]
    comp = K[KI.compensated] != 0.0
    rn = rv + V_NLE
    rg = rv + V_GRAD
    ev = (xd_d[0] - X[rs, S_XDOT], xd_d[1] - X[rs, S_XDOT + 1], xd_d[2] - X[rs, S_XDOT + 2])
    ep = (x_d[0] - X[rs, S_TIP], x_d[1] - X[rs, S_TIP + 1], x_d[2] - X[rs, S_TIP + 2])
    for a in range(3):
        xs = xdd_d[a] + dot(get3(K, KI.kd + 3 * a), ev) + dot(get3(K, KI.kp + 3 * a), ep)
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
    status = finish_with(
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
    X[rs, S_STATUS] = status
    if status != OK:
        return -float(status)
    return X[rs, S_D]


@cfunc(STEP_AT, cache=True)
def decoupling_step_at(address: int, n: int, nk: int) -> float:
    """``decoupling_step`` on the law buffer at ``address`` (``trocar.fast.kernels.buffer``)."""
    return decoupling_step(*buffer_arguments(address, n, nk))
