"""What every law kernel does with its inputs and its torque: check the inputs (shapes, since
the kernels do not bounds-check, and finiteness), and finish the torque (friction compensation,
finiteness, saturation, the raw torque and the saturation count kept in the workspace)."""

from __future__ import annotations

import numpy as np
from numba import njit

from trocar.fast import chain as C
from trocar.fast.kernels.layout import (
    BAD_INPUT,
    BAD_SHAPE,
    LK,
    NONFINITE,
    OK,
    S_NSAT,
    V_TAU_RAW,
    rows,
    rows2,
)


@njit(cache=True, inline="always")
def check_inputs(
    P: np.ndarray,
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
def finish_with(
    P: np.ndarray,
    K: np.ndarray,
    qd: np.ndarray,
    tau: np.ndarray,
    X: np.ndarray,
    n: int,
    i_fric: int,
    i_haslim: int,
    i_lim: int,
) -> int:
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
