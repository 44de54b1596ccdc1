"""The kernel workspace: one preallocated 2-D float64 array per chain whose row blocks hold every
quantity a kernel computes, at fixed rows and columns (named here), and the status codes.

Link block at row 0 (nq rows, ``LK`` columns: per link its frame, motion subspace, velocity,
acceleration, spatial inertia and forces), then A, its Cholesky factor, the task Jacobians and
mobilities, the joint-space vectors (``V_*`` rows), the scalar row (``S_*`` columns) and the task
vectors; ``rows(nq)`` and ``rows2(nq)`` give where each block starts. Read it from Python with
``trocar.fast.workspace.Workspace``.
"""

from __future__ import annotations

import numpy as np
from numba import njit

LK = 64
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
def rows(n: int) -> tuple[int, ...]:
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
def rows2(n: int) -> tuple[int, ...]:
    """First rows of the second task block (after ``rows(n)``): Jacobian (MT rows),
    Y = A⁻¹ Jᵀ (n; the hierarchical law solves u = A⁻¹ Γ_posture with it, in its column 2),
    mobility (MT), its factor (MT); and the total number of workspace rows."""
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
