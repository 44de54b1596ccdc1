"""Compiled pieces of the fast closed loop (numba, cached on disk; imported on first use).

- ``chain_rk4``: RK4 sub-steps of the forward dynamics (``trocar.fast.plant``), A and b + g from the
  chain kernels or the robot's generated model (``_forward_dynamics``, ``trocar.fast.generated``);
- ``run_loop``: the whole closed loop of ``trocar.fast.loop.simulate_fast`` in one call: state,
  divergence check, sensor, fast law step (the law kernel's buffer twin, called by its address on
  the law's buffer), logging (the true tip through ``tip_and_origin``, the law kernels' forward kinematics), and the plant step —
  MuJoCo's C ``mj_step`` called through its function pointer on the ``mjModel``/``mjData``
  addresses, or ``chain_rk4``. No Python runs between ticks.

Foreign calls go through intrinsics that cast an integer address to a C function pointer
(``void mj_step(const mjModel*, mjData*)``, ``int clock_gettime(clockid_t, struct timespec*)``,
the generated ``void dynamics_terms_at(double*, double*, double*)``),
so the machine code holds no process-specific address and can be cached.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.core import cgutils
from numba.core.extending import intrinsic

from trocar.fast import chain as C
from trocar.fast import kernels as K
from trocar.fast.kernels import tip_and_origin

# divergence kinds (info[2]) and plant kinds
DIV_NONE, DIV_NONFINITE_STATE, DIV_NONFINITE_TORQUE, DIV_RUNAWAY, DIV_LIMIT = 0, 1, 2, 3, 4
PLANT_MUJOCO, PLANT_CHAIN = 0, 1
SENSOR_IDEAL, SENSOR_FD, SENSOR_TRUE_VELOCITY = 0, 1, 2
# info[...] slots
I_DONE, I_DIV_TICK, I_DIV_KIND, I_DIV_JOINT, I_LAW_STATUS, I_PLANT_STATUS = range(6)
INFO_SIZE = 6


if TYPE_CHECKING:
    # What compiled code calls. The intrinsics themselves (below) are typed by numba: their
    # parameters are numba types and they return (signature, codegen).

    def _call_mj_step(fn: int, m: int, d: int) -> None:
        """``mj_step`` at address ``fn`` on the ``mjModel`` / ``mjData`` at ``m`` / ``d``."""
        ...

    def _monotonic_ns(fn: int) -> int:
        """``clock_gettime(CLOCK_MONOTONIC)`` [ns] through the function at ``fn``."""
        ...

else:

    @intrinsic
    def _call_mj_step(typingctx: Any, fn: Any, m: Any, d: Any) -> Any:
        """``((void (*)(void*, void*)) fn)(m, d)``: all three integers (addresses)."""
        if not all(isinstance(t, types.Integer) for t in (fn, m, d)):
            return None
        sig = types.void(fn, m, d)

        def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
            i8p = ir.IntType(8).as_pointer()
            fnty = ir.FunctionType(ir.VoidType(), [i8p, i8p])
            f = builder.inttoptr(args[0], fnty.as_pointer())
            builder.call(f, [builder.inttoptr(args[1], i8p), builder.inttoptr(args[2], i8p)])
            return context.get_dummy_value()

        return sig, codegen

    @intrinsic
    def _monotonic_ns(typingctx: Any, fn: Any) -> Any:
        """``clock_gettime(CLOCK_MONOTONIC)`` [ns] through the function pointer ``fn`` (what
        ``time.perf_counter_ns`` reads on Linux)."""
        if not isinstance(fn, types.Integer):
            return None
        sig = types.int64(fn)

        def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
            i64 = ir.IntType(64)
            i32 = ir.IntType(32)
            ts_t = ir.LiteralStructType([i64, i64])
            ts = cgutils.alloca_once(builder, ts_t)
            fnty = ir.FunctionType(i32, [i32, ts_t.as_pointer()])
            f = builder.inttoptr(args[0], fnty.as_pointer())
            builder.call(f, [ir.Constant(i32, 1), ts])  # CLOCK_MONOTONIC = 1 on Linux
            sec = builder.load(builder.gep(ts, [ir.Constant(i32, 0), ir.Constant(i32, 0)]))
            nsec = builder.load(builder.gep(ts, [ir.Constant(i32, 0), ir.Constant(i32, 1)]))
            return builder.add(builder.mul(sec, ir.Constant(i64, 1_000_000_000)), nsec)

        return sig, codegen


if TYPE_CHECKING:

    def _call_terms(fn: int, q: int, qd: int, out: int) -> None:
        """The generated ``dynamics_terms_at`` at address ``fn`` on the arrays at ``q``, ``qd``,
        ``out`` (``trocar.fast.generated``)."""
        ...

else:

    @intrinsic
    def _call_terms(typingctx: Any, fn: Any, q: Any, qd: Any, out: Any) -> Any:
        """``((void (*)(double*, double*, double*)) fn)(q, qd, out)``: all four integers
        (addresses)."""
        if not all(isinstance(t, types.Integer) for t in (fn, q, qd, out)):
            return None
        sig = types.void(fn, q, qd, out)

        def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
            dp = ir.DoubleType().as_pointer()
            fnty = ir.FunctionType(ir.VoidType(), [dp, dp, dp])
            f = builder.inttoptr(args[0], fnty.as_pointer())
            builder.call(f, [builder.inttoptr(a, dp) for a in args[1:]])
            return context.get_dummy_value()

        return sig, codegen


@njit(cache=True, inline="always")
def _friction(P: np.ndarray, i: int, v: float, vc: float) -> float:
    """Friction force of joint ``i`` at velocity ``v``: ``FV v + FS tanh(v / v_c)``, or
    ``FV v + FS sign(v)`` when ``vc`` is 0 (the model's ``Robot.friction``) [N, N·m]."""
    f = P[i, C.FV] * v
    fs = P[i, C.FS]
    if fs != 0.0:
        if vc > 0.0:
            f += fs * math.tanh(v / vc)
        else:
            f += fs * (1.0 if v > 0.0 else (-1.0 if v < 0.0 else 0.0))
    return f


@njit(cache=True, inline="always")
def _forward_dynamics(
    P: np.ndarray,
    X: np.ndarray,
    q: np.ndarray,
    qd: np.ndarray,
    tau: np.ndarray,
    friction: bool,
    vc: float,
    row_out: int,
    terms_fn: int,
    terms: np.ndarray,
) -> bool:
    """q̈ = A⁻¹ (τ − friction(q̇) − (b + g)) [m/s², rad/s²] into workspace row ``row_out``
    (``friction`` False: without it; ``vc``: see ``_friction``; 0 gives
    ``Robot.forward_dynamics``). A and b + g from the generated model at address ``terms_fn``
    (written into ``terms``, (nq + 1, nq): A stays there, b + g is copied into ``X``'s ``V_NLE``
    row), or from the chain kernels on ``P`` into ``X`` when it is 0. The Cholesky factor goes
    into ``X``'s rows ``rl`` (what the observer's reuse solves with), factored from wherever A
    is, with the forward substitution done as its rows complete. False when A is not positive
    definite."""
    n = P.shape[0] - 1
    ra, rl, rj, ry, rm, rmc, rv, rs, rt, total = K.rows(n)
    if terms_fn != 0:
        _call_terms(terms_fn, q.ctypes.data, qd.ctypes.data, terms.ctypes.data)
        for i in range(n):
            X[rv + K.V_NLE, i] = terms[n, i]
    else:
        K.chain_dynamics(P, q, qd, X)  # only A and b + g are used
    for i in range(n):
        f = _friction(P, i, qd[i], vc) if friction else 0.0
        X[row_out, i] = tau[i] - f - X[rv + K.V_NLE, i]
    A, a0 = (terms, 0) if terms_fn != 0 else (X, ra)
    if not K._cholesky_forward(A, a0, X, rl, n, row_out):
        return False
    K._cho_back(X, rl, n, row_out, 0, 0, 1)
    return True


@njit(cache=True, inline="always")
def _saturate_raw(
    ws: np.ndarray, tau: np.ndarray, limit: np.ndarray, has_limit: bool, n: int
) -> bool:
    """``tau`` = the raw torque of ``ws`` (its ``V_TAU_RAW`` row) clipped to ±``limit``; the
    saturation count into ``ws``. Returns False when the raw torque is not finite."""
    ra, rl, rj, ry, rm, rmc, rv, rs, rt, total = K.rows(n)
    nsat = 0
    bad = 0.0
    for i in range(n):
        t = ws[rv + K.V_TAU_RAW, i]
        bad += t * 0.0
        if has_limit:
            if t > limit[i]:
                t = limit[i]
                nsat += 1
            elif t < -limit[i]:
                t = -limit[i]
                nsat += 1
        tau[i] = t
    ws[rs, K.S_NSAT] = nsat
    return bad == 0.0


# observer state rows (``obs_state``): estimates, disturbance, its low-pass, and scratch
O_Q, O_QD, O_D, O_DF, O_QP, O_QDP, O_QM, O_QDM, O_A0 = range(9)
OBS_ROWS = 9
# observer options (``obs_opts``)
OO_PERIOD, OO_FRICTION, OO_MIDPOINT, OO_BLEND, OO_HASLIM, OO_REUSE = range(6)
OBS_NONE, OBS_OBSERVER, OBS_DOB = 0, 1, 2
# trocar guard options (``guard_opts``) and record (``guard_out``)
GO_ON, GO_DLIM, GO_W, GO_ZETA, GO_HASLIM = range(5)
GR_TRIPPED, GR_TICK, GR_D = range(3)


@njit(cache=True, inline="always")
def guard_hold(
    P: np.ndarray,
    X: np.ndarray,
    q: np.ndarray,
    qd: np.ndarray,
    q_hold: np.ndarray,
    p_tr: np.ndarray,
    tau: np.ndarray,
    w: float,
    zeta: float,
    limit: np.ndarray,
    has_limit: bool,
    n: int,
) -> float:
    """``TrocarGuard``'s safe hold on the measured state: ``τ = b + g + A (ω² (q_hold − q) −
    2 ζ ω q̇)``, saturated; A, b + g, the tip and D (at ``p_tr``) from the model ``P`` into
    ``X``, the raw torque and the saturation count too. Returns D [m], NaN for a non-finite
    torque."""
    ra, rl, rj, ry, rm, rmc, rv, rs, rt, total = K.rows(n)
    K.chain_terms(P, q, qd, p_tr, X)
    for i in range(n):
        t = X[rv + K.V_NLE, i]
        for j in range(n):
            t += X[ra + i, j] * (w * w * (q_hold[j] - q[j]) - 2.0 * zeta * w * qd[j])
        X[rv + K.V_TAU_RAW, i] = t
    return X[rs, K.S_D] if _saturate_raw(X, tau, limit, has_limit, n) else math.nan


# zero-order-hold options (``zoh_opts``)
ZO_ON, ZO_HALF, ZO_FRICTION = range(3)


@njit(cache=True, inline="always")
def zoh_predict(
    P: np.ndarray,
    X: np.ndarray,
    st: np.ndarray,
    s: np.ndarray,
    tau_prev: np.ndarray,
    h: float,
    friction: bool,
    first: bool,
    n: int,
    terms_fn: int,
    terms: np.ndarray,
) -> bool:
    """``ZohCompensated``: the state and the reference at mid-period, written over the law's
    input ``s`` = [q, q̇, x_d, ẋ_d, ẍ_d, p_tr, ṗ_tr]; q̈ from the model (``P``) under the torque
    being applied (zero on the ``first`` tick). At the unshifted state: A in ``terms`` (in
    ``X``'s A rows on the chain kernels; the disturbance compensation uses that A), its factor
    and b + g in ``X``; the shifted state also into the observer state ``st`` (rows ``O_QM``,
    ``O_QDM``: where the observer takes its next midpoint acceleration; a dummy without an
    observer). ``terms_fn``, ``terms``: see
    ``_forward_dynamics``. False when A is not positive definite."""
    rv = K.rows(n)[6]
    r0 = rv + K.V_T2
    if not _forward_dynamics(
        P, X, s[:n], s[n : 2 * n], tau_prev, friction, 0.0, r0, terms_fn, terms
    ):
        return False
    for j in range(n):
        a = 0.0 if first else X[r0, j]
        q, qd = s[j], s[n + j]
        s[j] = q + h * qd + 0.5 * h * h * a
        s[n + j] = qd + h * a
        st[O_QM, j] = s[j]
        st[O_QDM, j] = s[n + j]
    o = 2 * n
    for c in range(3):
        x, v, acc = s[o + c], s[o + 3 + c], s[o + 6 + c]
        s[o + c] = x + h * v + 0.5 * h * h * acc
        s[o + 3 + c] = v + h * acc
        s[o + 9 + c] = s[o + 9 + c] + h * s[o + 12 + c]
    return True


@njit(cache=True, inline="always")
def _solve_factored(
    P: np.ndarray,
    Xf: np.ndarray,
    V: np.ndarray,
    rqd: int,
    tau: np.ndarray,
    friction: bool,
    row: int,
    n: int,
) -> None:
    """q̈ = A⁻¹ (τ − friction(q̇) − (b + g)) [m/s², rad/s²] into row ``row`` of ``Xf``, a
    workspace whose rows ``rl`` already hold A's Cholesky factor and whose ``V_NLE`` row holds
    b + g, of the model ``P`` at a state of velocity q̇ = ``V[rqd]`` (a row index rather than a
    row view: no reference counting per call): one solve."""
    _factored_rhs(P, Xf, V, rqd, tau, friction, row, n)
    K._cho_solve(Xf, K.rows(n)[1], n, row, 0, 0, 1)


@njit(cache=True, inline="always")
def _factored_rhs(
    P: np.ndarray,
    Xf: np.ndarray,
    V: np.ndarray,
    rqd: int,
    tau: np.ndarray,
    friction: bool,
    row: int,
    n: int,
) -> None:
    """τ − friction(q̇) − (b + g) into row ``row`` of ``Xf`` (``_solve_factored``'s right-hand
    side; q̇ = ``V[rqd]``, b + g in ``Xf``'s ``V_NLE`` row)."""
    rv = K.rows(n)[6]
    for i in range(n):
        f = _friction(P, i, V[rqd, i], 0.0) if friction else 0.0
        Xf[row, i] = tau[i] - f - Xf[rv + K.V_NLE, i]


@njit(cache=True, inline="always")
def _solve_factored_pair(
    P: np.ndarray,
    Xa: np.ndarray,
    rqa: int,
    Xb: np.ndarray,
    rqb: int,
    V: np.ndarray,
    tau: np.ndarray,
    friction: bool,
    row: int,
    n: int,
) -> None:
    """``_solve_factored`` on two workspaces at once (velocities ``V[rqa]``, ``V[rqb]``, the same
    torque; ``Xa`` is not ``Xb``): the two substitutions are independent, and running them in
    one loop lets the processor overlap their chains of dependent operations. The same
    operations, in the same order, as two ``_solve_factored`` calls: the same numbers (numba
    compiles without fast-math, so nothing is reassociated or contracted)."""
    _factored_rhs(P, Xa, V, rqa, tau, friction, row, n)
    _factored_rhs(P, Xb, V, rqb, tau, friction, row, n)
    K._cho_solve_pair(Xa, Xb, K.rows(n)[1], n, row)


@njit(cache=True)
def observer_update(
    P: np.ndarray,
    X: np.ndarray,
    st: np.ndarray,
    gain: np.ndarray,
    q_meas: np.ndarray,
    tau_prev: np.ndarray,
    T: float,
    friction: bool,
    midpoint: bool,
    Xprev: np.ndarray,
    reuse: bool,
    terms_fn: int,
    terms: np.ndarray,
    zoh_mid: bool,
    Xmid: np.ndarray,
) -> bool:
    """One period of ``trocar.control.observer.ModelObserver.update``: predict with the model
    (``P``, the controller's) under ``tau_prev``, correct with ``q_meas``. ``st``: the
    ``O_*`` rows; ``gain`` (n, 3) the Kalman gains. ``reuse``: ``Xprev`` already holds A's Cholesky
    factor and b + g of this model at the estimate the prediction starts from (the
    law's, or the zero-order-hold prediction's, workspace of the previous tick), so the first
    forward dynamics is one solve. ``zoh_mid`` (around the zero-order-hold compensation): ``st``'s
    rows ``O_QM``, ``O_QDM`` already hold the state the law ran at on the previous tick, where the
    midpoint acceleration is taken (``ObservedLaw``), with ``reuse`` solved with the law's
    workspace ``Xmid``, which holds A's factor and b + g there (the two solves in one
    interleaved pass, ``_solve_factored_pair``). ``terms_fn``, ``terms``: see
    ``_forward_dynamics``. False when A(q) is not positive definite."""
    n = P.shape[0] - 1
    ra, rl, rj, ry, rm, rmc, rv, rs, rt, total = K.rows(n)
    rr = rv + K.V_T3
    pair = midpoint and zoh_mid and reuse
    if pair:  # both accelerations are solves with known factors: one interleaved pass
        _solve_factored_pair(P, Xprev, O_QD, Xmid, O_QDM, st, tau_prev, friction, rr, n)
        for i in range(n):
            st[O_A0, i] = Xprev[rr, i]
    elif reuse:
        _solve_factored(P, Xprev, st, O_QD, tau_prev, friction, rr, n)
        for i in range(n):
            st[O_A0, i] = Xprev[rr, i]
    else:
        r0 = rv + K.V_T0
        if not _forward_dynamics(
            P, X, st[O_Q], st[O_QD], tau_prev, friction, 0.0, r0, terms_fn, terms
        ):
            return False
        for i in range(n):
            st[O_A0, i] = X[r0, i]
    if midpoint:  # exact for a constant jerk (see ModelObserver)
        r1 = rv + K.V_T1
        if not zoh_mid:
            for i in range(n):
                a0 = st[O_A0, i]
                st[O_QM, i] = st[O_Q, i] + 0.5 * T * st[O_QD, i] + 0.125 * T * T * (a0 + st[O_D, i])
                st[O_QDM, i] = st[O_QD, i] + 0.5 * T * (a0 + st[O_D, i])
        if pair:
            for i in range(n):
                X[r1, i] = Xmid[rr, i]
        elif not _forward_dynamics(
            P, X, st[O_QM], st[O_QDM], tau_prev, friction, 0.0, r1, terms_fn, terms
        ):
            return False
        for i in range(n):
            am = X[r1, i]
            a0 = st[O_A0, i]
            st[O_QP, i] = (
                st[O_Q, i] + T * st[O_QD, i] + T * T * ((a0 + 2.0 * am) / 6.0 + 0.5 * st[O_D, i])
            )
            st[O_QDP, i] = st[O_QD, i] + T * (am + st[O_D, i])
    else:
        for i in range(n):
            a = st[O_A0, i] + st[O_D, i]
            st[O_QP, i] = st[O_Q, i] + T * st[O_QD, i] + 0.5 * T * T * a
            st[O_QDP, i] = st[O_QD, i] + T * a
    for i in range(n):
        nu = q_meas[i] - st[O_QP, i]
        st[O_Q, i] = st[O_QP, i] + gain[i, 0] * nu
        st[O_QD, i] = st[O_QDP, i] + gain[i, 1] * nu
        st[O_D, i] = st[O_D, i] + gain[i, 2] * nu
    return True


@njit(cache=True, inline="always")
def dob_compensate(
    ws: np.ndarray,
    wa: np.ndarray,
    wa0: int,
    st: np.ndarray,
    tau: np.ndarray,
    limit: np.ndarray,
    has_limit: bool,
    blend: float,
    n: int,
) -> bool:
    """``ObservedLaw``'s disturbance compensation after the law's step: low-pass the disturbance
    estimate, ``τ = τ_unsaturated − A(q̂) d_f``, saturate at ``limit``. ``wa``: an array whose
    rows from ``wa0`` hold A(q̂) (the law's workspace when it ran at q̂; the zero-order-hold
    prediction's generated terms, or its workspace on the chain kernels, otherwise); the raw
    torque and the saturation count of ``ws`` are updated as the law does.
    Returns False when the compensated torque is not finite."""
    ra, rl, rj, ry, rm, rmc, rv, rs, rt, total = K.rows(n)
    for i in range(n):
        st[O_DF, i] += blend * (st[O_D, i] - st[O_DF, i])
    for i in range(n):
        acc = 0.0
        for j in range(n):
            acc += wa[wa0 + i, j] * st[O_DF, j]
        ws[rv + K.V_TAU_RAW, i] -= acc
    return _saturate_raw(ws, tau, limit, has_limit, n)


@njit(cache=True)
def chain_rk4(
    P: np.ndarray,
    X: np.ndarray,
    q: np.ndarray,
    qd: np.ndarray,
    tau: np.ndarray,
    h: float,
    nstep: int,
    vc: float,
    terms_fn: int,
    terms: np.ndarray,
) -> int:
    """``nstep`` classical RK4 steps of ``h`` [s] under ``tau`` [N, N·m] held constant; ``q``,
    ``qd`` updated in place (the stages of ``PinocchioPlant``). ``X``: a workspace
    (``kernels.workspace(nq)``) used as scratch; ``vc``: Coulomb smoothing velocity; ``terms_fn``,
    ``terms``: see ``_forward_dynamics``. Returns
    ``kernels.OK``, or ``kernels.NOT_PD`` when A(q) is not positive definite."""
    n = P.shape[0] - 1
    rv = K.rows(n)[6]
    r1, r2, r3, r4 = rv + K.V_T0, rv + K.V_T1, rv + K.V_T2, rv + K.V_T3
    rq, rw, rv2, rv3 = rv + K.V_T4, rv + K.V_T5, rv + K.V_T6, rv + K.V_T7
    qs = X[rq, :n]
    vs = X[rw, :n]
    hh = 0.5 * h
    h6 = h / 6.0
    for _ in range(nstep):
        if not _forward_dynamics(P, X, q, qd, tau, True, vc, r1, terms_fn, terms):
            return K.NOT_PD
        for i in range(n):
            X[rv2, i] = qd[i] + hh * X[r1, i]
            qs[i] = q[i] + hh * qd[i]
            vs[i] = X[rv2, i]
        if not _forward_dynamics(P, X, qs, vs, tau, True, vc, r2, terms_fn, terms):
            return K.NOT_PD
        for i in range(n):
            X[rv3, i] = qd[i] + hh * X[r2, i]
            qs[i] = q[i] + hh * X[rv2, i]
            vs[i] = X[rv3, i]
        if not _forward_dynamics(P, X, qs, vs, tau, True, vc, r3, terms_fn, terms):
            return K.NOT_PD
        for i in range(n):
            vs[i] = qd[i] + h * X[r3, i]
            qs[i] = q[i] + h * X[rv3, i]
        if not _forward_dynamics(P, X, qs, vs, tau, True, vc, r4, terms_fn, terms):
            return K.NOT_PD
        for i in range(n):
            q[i] += h6 * (qd[i] + 2.0 * (X[rv2, i] + X[rv3, i]) + vs[i])
            qd[i] += h6 * (X[r1, i] + 2.0 * (X[r2, i] + X[r3, i]) + X[r4, i])
    return K.OK


# A numba kernel kept whole on purpose (over 200 lines): the whole closed loop is one compiled
# call, with no Python between ticks; its steps are the inline="always" helpers above, and the
# ~70 arrays of its state are passed once here rather than again at every tick to a smaller
# kernel. Each part is tested against the Python loop (tests/fast).
@njit(cache=True)
def run_loop(
    n_ticks: int, law_step_at: int, law_address: int, nk: int,
    plant_kind: int, mj_step_fn: int, m_address: int, d_address: int, qpos: np.ndarray, qvel: np.ndarray, actuation: np.ndarray, qpos_adr: np.ndarray, dof_adr: np.ndarray,
    act_idx: np.ndarray, nstep: int, plant_P: np.ndarray, plant_ws: np.ndarray, plant_q: np.ndarray, plant_qd: np.ndarray, plant_h: float, plant_vc: float, plant_terms_fn: int, plant_terms: np.ndarray,
    kin_P: np.ndarray,
    sensor_kind: int, sigma: np.ndarray, quant_step: np.ndarray, quantized: np.ndarray, noise: np.ndarray, noisy: bool, has_filter: bool, fb: np.ndarray, fa: np.ndarray, z1: np.ndarray, z2: np.ndarray, qd0: np.ndarray,
    q_prev: np.ndarray, period: float,
    ref: np.ndarray, lo: np.ndarray, hi: np.ndarray, qd_lim: np.ndarray, stop_on_divergence: bool, clock_fn: int,
    log_q: np.ndarray, log_qd: np.ndarray, log_qm: np.ndarray, log_qdm: np.ndarray, log_tau: np.ndarray, log_tau_u: np.ndarray, log_nsat: np.ndarray, log_x: np.ndarray, log_xm: np.ndarray, log_D: np.ndarray, log_Dm: np.ndarray,
    log_e: np.ndarray, log_ct: np.ndarray,
    info: np.ndarray,
    obs_kind: int, obs_P: np.ndarray, obs_ws: np.ndarray, obs_terms_fn: int, obs_terms: np.ndarray, obs_state: np.ndarray, obs_gain: np.ndarray, obs_tau_prev: np.ndarray, obs_limit: np.ndarray, obs_opts: np.ndarray,
    zoh_opts: np.ndarray, zoh_P: np.ndarray, zoh_ws: np.ndarray, zoh_terms_fn: int, zoh_terms: np.ndarray, zoh_tau_prev: np.ndarray,
    guard_opts: np.ndarray, guard_P: np.ndarray, guard_ws: np.ndarray, guard_qhold: np.ndarray, guard_limit: np.ndarray, guard_out: np.ndarray, log_holding: np.ndarray,
) -> int:  # fmt: skip
    """The closed loop of ``simulate_fast`` for ``n_ticks`` ticks (see ``trocar.sim.loop`` for
    the meaning of each step). ``law_step_at``: the address of the law kernel's buffer twin
    (``FastLaw.step_at_address``), called on the law buffer at ``law_address`` with ``nk``
    constants. ``ref`` (n, 15): [x_d, ẋ_d, ẍ_d, p_tr, ṗ_tr] per tick. Writes
    ``info`` (``I_*``): completed ticks, the first divergence (tick, kind, joint), the status of a
    failed law step and of the plant. Returns the completed ticks."""
    n = kin_P.shape[0] - 1
    P_law, K_law, s, tau, ws = K._buffer_views(law_address, n, nk)
    ra, rl, rj, ry, rm, rmc, rv, rs, rt, total = K.rows(n)
    info[I_DONE] = 0
    info[I_DIV_TICK] = -1
    info[I_DIV_KIND] = DIV_NONE
    info[I_DIV_JOINT] = -1
    info[I_LAW_STATUS] = 0
    info[I_PLANT_STATUS] = 0
    b0, b1, b2 = fb[0], fb[1], fb[2]
    a1, a2 = fa[0], fa[1]
    # what the wrappers' calls take (observer_update; chain_dynamics without a generated model),
    # as views numba does not reference-count: a counted array argument costs an atomic increment
    # and decrement per call
    obs_P, obs_ws = K.uncounted_view(obs_P), K.uncounted_view(obs_ws)
    obs_state, obs_gain = K.uncounted_view(obs_state), K.uncounted_view(obs_gain)
    obs_tau_prev, obs_terms = K.uncounted_view(obs_tau_prev), K.uncounted_view(obs_terms)
    zoh_P, zoh_ws = K.uncounted_view(zoh_P), K.uncounted_view(zoh_ws)
    for k in range(n_ticks):
        # 1. true state
        for j in range(n):
            if plant_kind == PLANT_MUJOCO:
                qj = qpos[qpos_adr[j]]
                vj = qvel[dof_adr[j]]
            else:
                qj = plant_q[j]
                vj = plant_qd[j]
            log_q[k, j] = qj
            log_qd[k, j] = vj
        # divergence: the test of trocar.sim.loop._check_state (NaN fails every comparison)
        ok = True
        for j in range(n):
            if not (abs(log_qd[k, j]) <= qd_lim[j] and log_q[k, j] >= lo[j]
                    and log_q[k, j] <= hi[j]):  # fmt: skip
                ok = False
        if not ok:
            finite = True
            for j in range(n):
                if not (math.isfinite(log_q[k, j]) and math.isfinite(log_qd[k, j])):
                    finite = False
            kind = DIV_NONE
            joint = -1
            if not finite:
                kind = DIV_NONFINITE_STATE
            else:
                worst = -1.0
                for j in range(n):
                    if abs(log_qd[k, j]) > qd_lim[j]:
                        r = abs(log_qd[k, j]) / qd_lim[j]
                        if r > worst:
                            worst = r
                            joint = j
                if joint >= 0:
                    kind = DIV_RUNAWAY
                else:
                    for j in range(n):
                        if log_q[k, j] < lo[j] or log_q[k, j] > hi[j]:
                            kind = DIV_LIMIT
                            joint = j
                            break
            if kind != DIV_NONE:
                if info[I_DIV_TICK] < 0:
                    info[I_DIV_TICK] = k
                    info[I_DIV_KIND] = kind
                    info[I_DIV_JOINT] = joint
                if stop_on_divergence or kind == DIV_NONFINITE_STATE:
                    break
        # 2. sensor, straight into the law's input buffer s = [q, q̇, x_d, ẋ_d, ẍ_d, p_tr, ṗ_tr]
        for j in range(n):
            qt = log_q[k, j]
            if sensor_kind == SENSOR_IDEAL:
                qm = qt
                vm = log_qd[k, j]
            else:
                qm = qt
                if noisy:
                    qm = qm + sigma[j] * noise[k, j]
                if quantized[j]:
                    qm = np.rint(qm / quant_step[j]) * quant_step[j]  # as np.round
                if sensor_kind == SENSOR_TRUE_VELOCITY:
                    vm = log_qd[k, j]
                else:
                    if k == 0:
                        vm = qd0[j]
                    else:
                        vm = (qm - q_prev[j]) / period
                    if has_filter:
                        y = b0 * vm + z1[j]
                        z1[j] = b1 * vm - a1 * y + z2[j]
                        z2[j] = b2 * vm - a2 * y
                        vm = y
                q_prev[j] = qm
            s[j] = qm
            s[n + j] = vm
            log_qm[k, j] = qm
            log_qdm[k, j] = vm
        for c in range(15):
            s[2 * n + c] = ref[k, c]
        # 3. the law (on the observer's estimates when there is one)
        t0 = _monotonic_ns(clock_fn) if clock_fn != 0 else 0
        guard = guard_opts[GO_ON] != 0.0
        held = guard and guard_out[GR_TRIPPED] != 0.0
        zoh = zoh_opts[ZO_ON] != 0.0
        if not held:
            if obs_kind != OBS_NONE:
                if k == 0:  # the first call starts the estimate at the measurement
                    for j in range(n):
                        obs_state[O_Q, j] = s[j]
                        obs_state[O_QD, j] = s[n + j]
                else:
                    # with the zero-order hold, obs_state's O_QM, O_QDM rows hold where the law
                    # ran on the previous tick (zoh_predict wrote them): the midpoint there
                    prev = zoh_ws if zoh else ws
                    ok_obs = observer_update(
                        obs_P, obs_ws, obs_state, obs_gain, s[:n], obs_tau_prev,
                        obs_opts[OO_PERIOD], obs_opts[OO_FRICTION] != 0.0,
                        obs_opts[OO_MIDPOINT] != 0.0, prev, obs_opts[OO_REUSE] != 0.0,
                        obs_terms_fn, obs_terms, zoh, ws,
                    )  # fmt: skip
                    if not ok_obs:
                        info[I_LAW_STATUS] = K.NOT_PD
                        break
                for j in range(n):
                    s[j] = obs_state[O_Q, j]
                    s[n + j] = obs_state[O_QD, j]
            if zoh:
                ok_zoh = zoh_predict(zoh_P, zoh_ws, obs_state, s, zoh_tau_prev, zoh_opts[ZO_HALF],
                                     zoh_opts[ZO_FRICTION] != 0.0, k == 0, n, zoh_terms_fn,
                                     zoh_terms)  # fmt: skip
                if not ok_zoh:
                    info[I_LAW_STATUS] = K.NOT_PD
                    break
            D = K.call_step_at(law_step_at, law_address, n, nk)
            if zoh:
                for j in range(n):
                    zoh_tau_prev[j] = tau[j]
            if obs_kind == OBS_DOB and D >= 0.0:
                if zoh and zoh_terms_fn != 0:  # A(q̂) where the prediction's model wrote it
                    wa, wa0 = zoh_terms, 0
                else:
                    wa, wa0 = (zoh_ws if zoh else ws), ra
                if not dob_compensate(ws, wa, wa0, obs_state, tau, obs_limit,
                                      obs_opts[OO_HASLIM] != 0.0, obs_opts[OO_BLEND], n):  # fmt: skip
                    D = math.nan  # a non-finite compensated torque: the law's non-finite path
            if obs_kind != OBS_NONE:
                for j in range(n):
                    obs_tau_prev[j] = tau[j]
            if guard and D >= 0.0 and D > guard_opts[GO_DLIM]:
                held = True  # latches: the measured configuration is held from now on
                guard_out[GR_TRIPPED] = 1.0
                guard_out[GR_TICK] = k
                guard_out[GR_D] = D
                for j in range(n):
                    guard_qhold[j] = log_qm[k, j]
        lw = ws
        if held:
            D = guard_hold(guard_P, guard_ws, log_qm[k], log_qdm[k], guard_qhold, ref[k, 9:12],
                           tau, guard_opts[GO_W], guard_opts[GO_ZETA], guard_limit,
                           guard_opts[GO_HASLIM] != 0.0, n)  # fmt: skip
            lw = guard_ws
        log_holding[k] = held
        t1 = _monotonic_ns(clock_fn) if clock_fn != 0 else 0
        if not D >= 0.0:
            status = K.NONFINITE if D != D else int(-D)
            if status == K.NONFINITE:
                info[I_DIV_TICK] = k
                info[I_DIV_KIND] = DIV_NONFINITE_TORQUE
                info[I_DIV_JOINT] = -1
            else:
                info[I_LAW_STATUS] = status
            break
        # 4. log (true tip and D from the plant's kinematics)
        tip, org = tip_and_origin(kin_P, log_q[k])
        for j in range(n):
            log_tau[k, j] = tau[j]
            log_tau_u[k, j] = lw[rv + K.V_TAU_RAW, j]
        log_nsat[k] = int(lw[rs, K.S_NSAT])
        ux, uy, uz = tip[0] - org[0], tip[1] - org[1], tip[2] - org[2]
        inv = 1.0 / math.sqrt(ux * ux + uy * uy + uz * uz)
        ux, uy, uz = ux * inv, uy * inv, uz * inv
        rx, ry_, rz = ref[k, 9] - org[0], ref[k, 10] - org[1], ref[k, 11] - org[2]
        dot = rx * ux + ry_ * uy + rz * uz
        dx, dy, dz = rx - dot * ux, ry_ - dot * uy, rz - dot * uz
        log_D[k] = math.sqrt(dx * dx + dy * dy + dz * dz)
        ex, ey, ez = tip[0] - ref[k, 0], tip[1] - ref[k, 1], tip[2] - ref[k, 2]
        log_e[k] = math.sqrt(ex * ex + ey * ey + ez * ez)
        for c in range(3):
            log_x[k, c] = tip[c]
            log_xm[k, c] = lw[rs, K.S_TIP + c]
        log_Dm[k] = D
        log_ct[k] = (t1 - t0) * 1e-9 if clock_fn != 0 else math.nan
        # 5. the plant, torque held for the period
        if plant_kind == PLANT_MUJOCO:
            for j in range(n):
                actuation[act_idx[j]] = tau[j]
            for _ in range(nstep):
                _call_mj_step(mj_step_fn, m_address, d_address)
        else:
            st = chain_rk4(plant_P, plant_ws, plant_q, plant_qd, tau, plant_h, nstep, plant_vc,
                            plant_terms_fn, plant_terms)  # fmt: skip
            if st != K.OK:
                info[I_PLANT_STATUS] = st
                break
        info[I_DONE] = k + 1
    return info[I_DONE]
