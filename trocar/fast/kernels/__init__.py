"""Compiled kernels (numba, cached on disk) for a serial chain of z-axis joints.

Importing this package imports numba; ``trocar.fast`` imports it only when a fast law or plant is
built, so ``import trocar`` and ``trocar --help`` stay fast. ``cache=True``: the machine code is
written next to each file (or under ``NUMBA_CACHE_DIR``) on the first build and reused by every
later process. numba keys that cache on each kernel's own file, and kernels inline functions of
other files: ``trocar.fast.kernel_cache.refresh`` (run here, before any kernel module loads)
invalidates every cached kernel when any source of ``trocar.fast`` changed.

One concept per module:

- ``layout``: the workspace (row blocks, ``V_*`` rows, ``S_*`` columns), the status codes;
- ``vec3``: 3-vector and 3×3 algebra on tuples (in registers);
- ``dynamics``: kinematics, CRBA, RNEA, the tip, the instrument line and the trocar terms
  (``chain_terms``, ``chain_dynamics``, ``tip_and_origin``);
- ``linalg``: Cholesky, solves, the smallest eigenvalue, the damped task mobility;
- ``buffer``: a fast law's one buffer and the laws' common entry point over it (``STEP_AT``);
- ``law_io``: input checks and the torque's finish (friction, saturation), for every law kernel;
- the law kernels, one module per law family, each with its ``CONSTANTS`` layout:
  ``decoupling`` (eq. 15), ``trocar_task`` (hierarchical, augmented, damped posture). They are
  imported by the fast-law registry (``trocar.fast.registry``) when a law is built, not here.

No kernel allocates or creates array views in the loop: scratch space is one preallocated 2-D
float64 array ``ws`` whose row blocks (``rows(nq)``) hold each quantity, indexed directly.
"""

from __future__ import annotations

from trocar.fast import kernel_cache

kernel_cache.refresh()  # before any kernel module loads its cached machine code

from trocar.fast.kernels.buffer import (  # noqa: E402
    ENTRY_WORDS,
    STEP_AT,
    _buffer_views,
    buffer_arguments,
    buffer_layout,
    call_step_at,
    run_step_at,
    uncounted_view,
)
from trocar.fast.kernels.dynamics import (  # noqa: E402
    chain_dynamics,
    chain_terms,
    tip_and_origin,
)
from trocar.fast.kernels.layout import (  # noqa: E402
    BAD_INPUT,
    BAD_SHAPE,
    L_A,
    L_F,
    L_FC,
    L_FG,
    L_I,
    L_P,
    L_R,
    L_S,
    L_V,
    LK,
    MT,
    NONFINITE,
    NOT_PD,
    NV,
    OK,
    S_AO,
    S_AW,
    S_BIAS2,
    S_D,
    S_D2,
    S_DAMPED,
    S_DAMPED2,
    S_DEPTH,
    S_E,
    S_E2,
    S_ED2,
    S_JDQD,
    S_LEN,
    S_NSAT,
    S_PA,
    S_PL,
    S_STATUS,
    S_TIP,
    S_U,
    S_VO,
    S_W,
    S_XDOT,
    V_GRAD,
    V_GRAV,
    V_NLE,
    V_T0,
    V_T1,
    V_T2,
    V_T3,
    V_T4,
    V_T5,
    V_T6,
    V_T7,
    V_TAU_RAW,
    rows,
    rows2,
    workspace,
    workspace_shape,
)
from trocar.fast.kernels.linalg import (  # noqa: E402
    _cho_back,
    _cho_solve,
    _cho_solve_columns,
    _cho_solve_pair,
    _cholesky,
    _cholesky_forward,
    min_eigenvalue,
    mobility_factor,
    task_factor,
)

__all__ = [
    "BAD_INPUT",
    "ENTRY_WORDS",
    "BAD_SHAPE",
    "L_A",
    "L_F",
    "L_FC",
    "L_FG",
    "L_I",
    "L_P",
    "L_R",
    "L_S",
    "L_V",
    "LK",
    "MT",
    "NONFINITE",
    "NOT_PD",
    "NV",
    "OK",
    "S_AO",
    "S_AW",
    "S_BIAS2",
    "S_D",
    "S_D2",
    "S_DAMPED",
    "S_DAMPED2",
    "S_DEPTH",
    "S_E",
    "S_E2",
    "S_ED2",
    "S_JDQD",
    "S_LEN",
    "S_NSAT",
    "S_PA",
    "S_PL",
    "S_STATUS",
    "S_TIP",
    "S_U",
    "S_VO",
    "S_W",
    "S_XDOT",
    "STEP_AT",
    "V_GRAD",
    "V_GRAV",
    "V_NLE",
    "V_T0",
    "V_T1",
    "V_T2",
    "V_T3",
    "V_T4",
    "V_T5",
    "V_T6",
    "V_T7",
    "V_TAU_RAW",
    "_buffer_views",
    "_cho_solve",
    "_cho_solve_columns",
    "_cho_solve_pair",
    "_cho_back",
    "_cholesky",
    "_cholesky_forward",
    "buffer_arguments",
    "buffer_layout",
    "call_step_at",
    "chain_dynamics",
    "chain_terms",
    "min_eigenvalue",
    "mobility_factor",
    "rows",
    "rows2",
    "run_step_at",
    "task_factor",
    "tip_and_origin",
    "uncounted_view",
    "workspace",
    "workspace_shape",
]
