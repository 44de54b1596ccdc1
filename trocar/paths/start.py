"""The start-configuration solver: a joint configuration with the tip on a target and the
instrument through the trocar (D = 0), within the joint limits."""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Literal, NamedTuple, overload

import numpy as np
from numpy.typing import ArrayLike

from trocar.errors import UnreachablePathError
from trocar.instrument import TrocarGeometry, trocar_distance, trocar_geometry
from trocar.paths.base import _fmt
from trocar.robot.protocol import Robot
from trocar.validate import vector


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """3-vector cross product (np.cross is slow on single vectors)."""
    return np.array(
        [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
    )


def _perp_basis(u: np.ndarray) -> np.ndarray:
    """(3, 2) orthonormal basis of the plane ⟂ u."""
    ref = np.zeros(3)
    ref[int(np.argmin(np.abs(u)))] = 1.0
    b1 = _cross(u, ref)
    b1 /= math.sqrt(b1 @ b1)
    return np.column_stack([b1, _cross(u, b1)])


def _residual(
    robot: Robot, q: np.ndarray, tip_target: np.ndarray, p_tr: np.ndarray
) -> tuple[np.ndarray, np.ndarray, TrocarGeometry]:
    """The 5-D residual [tip − target (3); Bᵀ(x_Tr − p_l) (2)] [m] and its 5×nq Jacobian."""
    tip = robot.tip_position(q)
    g = trocar_geometry(robot, q, p_tr)
    B = _perp_basis(g.direction_in_base)
    r = np.concatenate([tip - tip_target, B.T @ g.error_in_base])
    # With B frozen: d(Bᵀe) = −Bᵀ(dp_a + depth·du) = −Bᵀ J_l dq exactly (J_l: the link point at p_l).
    J = np.vstack([robot.tip_jacobian(q), -B.T @ g.jacobian])
    return r, J, g


class StartConfiguration(NamedTuple):
    """Diagnostics of ``solve_start_configuration`` (``solve_start_configuration(...,
    full_output=True)``)."""

    q: np.ndarray
    """Joint configuration [m, rad] (nq,)."""
    tip_error: float
    """|tip(q) − target| [m]."""
    trocar_distance: float
    """D at q [m]."""
    depth: float
    """Position of the trocar along the instrument from the frame-5 origin [m]."""
    iterations: int
    """Gauss–Newton iterations used."""


def _joint_names(robot: Robot) -> list[str]:
    try:
        return [j.name for j in robot.description.joints]
    except AttributeError:
        return [f"q{k + 1}" for k in range(robot.nq)]


def _revolute(robot: Robot) -> np.ndarray:
    try:
        return np.array([not j.is_prismatic for j in robot.description.joints], dtype=bool)
    except AttributeError:
        return np.zeros(robot.nq, dtype=bool)


def _unit_of(robot: Robot, k: int) -> str:
    return "rad" if _revolute(robot)[k] else "m"


def _wrap_into_limits(robot: Robot, q: np.ndarray, q_ref: np.ndarray) -> np.ndarray:
    """Revolute joints shifted by multiples of 2π (same pose) into their limits if possible,
    otherwise nearest to ``q_ref``."""
    q = q.copy()
    rev = _revolute(robot)
    for k in np.flatnonzero(rev):
        candidates = q[k] + 2.0 * math.pi * np.arange(-3, 4)
        inside = candidates[(candidates >= robot.q_min[k]) & (candidates <= robot.q_max[k])]
        pool = inside if inside.size else candidates
        q[k] = pool[np.argmin(np.abs(pool - q_ref[k]))]
    return q


def _limit_violation(robot: Robot, q: np.ndarray) -> tuple[int, float, str] | None:
    """The worst joint out of its limits: (index, amount, 'lower'|'upper'), or None."""
    below = robot.q_min - q
    above = q - robot.q_max
    worst = np.maximum(below, above)
    k = int(np.argmax(worst))
    if worst[k] <= 0.0:
        return None
    return k, float(worst[k]), "lower" if below[k] > above[k] else "upper"


def _describe_violation(robot: Robot, q: np.ndarray, k: int, amount: float, side: str) -> str:
    unit = _unit_of(robot, k)
    limit = robot.q_min[k] if side == "lower" else robot.q_max[k]
    return (
        f"joint {_joint_names(robot)[k]} = {q[k]:.4f} {unit} is beyond its {side} limit "
        f"{limit:.4f} {unit} by {amount:.4f} {unit}"
    )


def _unreachable(message: str, **info: object) -> UnreachablePathError:
    err = UnreachablePathError(message)
    for key, value in info.items():
        setattr(err, key, value)
    return err


_Converged = tuple[np.ndarray, float, int, TrocarGeometry]
"""What a solver step returns: q [m, rad], |residual| [m], iterations, the geometry at q."""


def _lm(
    robot: Robot,
    tip_target: np.ndarray,
    p_tr: np.ndarray,
    q0: np.ndarray,
    *,
    tol: float,
    max_iter: int,
) -> _Converged:
    """Levenberg–Marquardt on the 5-D residual with the minimum-norm damped step
    ``−Jᵀ(JJᵀ + λI)⁻¹ r``, stopped at |r| < ``tol`` [m]. Returns (q, |r| [m], iterations,
    geometry)."""
    q = q0.copy()
    r, J, g = _residual(robot, q, tip_target, p_tr)
    cost = float(r @ r)
    lam = 1e-6
    it = 0
    while it < max_iter and math.sqrt(cost) >= tol:
        it += 1
        step = -J.T @ np.linalg.solve(J @ J.T + lam * np.eye(len(r)), r)
        r_new, J_new, g_new = _residual(robot, q + step, tip_target, p_tr)
        cost_new = float(r_new @ r_new)
        if np.isfinite(cost_new) and cost_new < cost:
            q, r, J, g, cost = q + step, r_new, J_new, g_new, cost_new
            lam = max(lam / 3.0, 1e-12)
        else:
            lam *= 8.0
            if lam > 1e6:
                break
    return q, math.sqrt(cost), it, g


def _solve(
    robot: Robot,
    tip_target: np.ndarray,
    p_tr: np.ndarray,
    q0: np.ndarray,
    q_guess: np.ndarray,
    *,
    tol: float,
    max_iter: int,
    null_gain: float,
    null_iters: int,
    converge: Callable[..., _Converged] = _lm,
) -> _Converged:
    """``converge`` from ``q0``; then, for nq > 5, up to ``null_iters`` null-space steps
    ``(I − J⁺J)·null_gain·(q_guess − q)`` each followed by ``converge`` again, so the answer moves
    toward ``q_guess`` on the solution set (minimum-norm solution for ``null_gain = 1``).
    ``converge(robot, tip_target, p_tr, q0, tol=..., max_iter=...) -> (q, |r|, iterations,
    geometry)`` (another solver is compared through the same steps in
    ``benchmarks/start_solver.py``)."""
    q, res, it, g = converge(robot, tip_target, p_tr, q0, tol=tol, max_iter=max_iter)
    if robot.nq <= 5 or null_gain <= 0.0 or res >= tol:
        return q, res, it, g
    for _ in range(null_iters):
        _, J, _ = _residual(robot, q, tip_target, p_tr)
        N = np.eye(robot.nq) - np.linalg.pinv(J, rcond=1e-10) @ J
        dq = N @ (null_gain * (q_guess - q))
        if float(np.linalg.norm(dq)) < 1e-10:
            break
        q_try, res_try, it_try, g_try = converge(
            robot, tip_target, p_tr, q + dq, tol=tol, max_iter=max_iter
        )
        it += it_try
        if res_try >= tol:
            break
        q, res, g = q_try, res_try, g_try
    return q, res, it, g


@overload
def solve_start_configuration(
    robot: Robot,
    tip_target: ArrayLike,
    p_tr: ArrayLike,
    q_guess: ArrayLike,
    *,
    tol: float = ...,
    max_iter: int = ...,
    null_gain: float = ...,
    full_output: Literal[False] = ...,
) -> np.ndarray: ...
@overload
def solve_start_configuration(
    robot: Robot,
    tip_target: ArrayLike,
    p_tr: ArrayLike,
    q_guess: ArrayLike,
    *,
    tol: float = ...,
    max_iter: int = ...,
    null_gain: float = ...,
    full_output: Literal[True],
) -> StartConfiguration: ...
@overload
def solve_start_configuration(
    robot: Robot,
    tip_target: ArrayLike,
    p_tr: ArrayLike,
    q_guess: ArrayLike,
    *,
    tol: float = ...,
    max_iter: int = ...,
    null_gain: float = ...,
    full_output: bool,
) -> np.ndarray | StartConfiguration: ...
def solve_start_configuration(
    robot: Robot,
    tip_target: ArrayLike,
    p_tr: ArrayLike,
    q_guess: ArrayLike,
    *,
    tol: float = 1e-12,
    max_iter: int = 100,
    null_gain: float = 0.5,
    full_output: bool = False,
) -> np.ndarray | StartConfiguration:
    """A configuration with the tip at ``tip_target`` [m] and the instrument through ``p_tr`` [m]
    (D = 0), within the joint limits, found from ``q_guess`` [m, rad].

    Damped Gauss–Newton (Levenberg–Marquardt) on the 5-D residual ``[tip − target;
    Bᵀ(x_Tr − p_l)]`` with the analytic Jacobians (``tip_jacobian``; the point Jacobian of the
    projection ``p_l``, projected on the plane ⟂ the instrument spanned by ``B``). With nq > 5 the
    step is the minimum-norm one plus a pull toward ``q_guess`` in the null space. Revolute joints
    are shifted by 2π into their limits when that helps. (``scipy.optimize.least_squares`` was
    measured against it: ``benchmarks/start_solver.py``, ``docs/paths.md``.)

    Raises ``UnreachablePathError`` (attributes ``reason``, ``residual``, ``q``) when the solver
    does not converge to ``tol`` [m], when a joint is out of its limits, or when the trocar is not
    between the frame-5 origin and the tip along the instrument ("trocar beyond the tip": the tip
    target is on the wrong side of the trocar). Returns q, or a ``StartConfiguration`` with
    ``full_output=True``.
    """
    tip_target = vector(tip_target, "tip target [m]")
    p_tr = vector(p_tr, "trocar point [m]")
    q_guess = vector(q_guess, "q_guess", size=robot.nq)
    where = f"tip target {_fmt(tip_target)} m, trocar {_fmt(p_tr)} m"
    L = robot.instrument_length
    dist = float(np.linalg.norm(tip_target - p_tr))
    if dist >= L:
        raise _unreachable(
            f"{where}: the tip target is {dist:.4f} m from the trocar, not less than the "
            f"instrument length {L:.4f} m: the trocar would be behind the frame-5 origin",
            reason="too far from the trocar",
            residual=float("nan"),
            q=None,
        )
    q, res, it, g = _solve(
        robot,
        tip_target,
        p_tr,
        q_guess,
        q_guess,
        tol=tol,
        max_iter=max_iter,
        null_gain=null_gain,
        null_iters=200,
    )
    q = _validate_solution(robot, q, q_guess, res, it, g, tol, where)
    if full_output:
        tip_err = float(np.linalg.norm(robot.tip_position(q) - tip_target))
        return StartConfiguration(q, tip_err, trocar_distance(robot, q, p_tr), g.depth, it)
    return q


def _validate_solution(
    robot: Robot,
    q: np.ndarray,
    q_ref: np.ndarray,
    res: float,
    it: int,
    g: TrocarGeometry,
    tol: float,
    where: str,
) -> np.ndarray:
    if not np.all(np.isfinite(q)) or res > max(tol, 1e-12) * 10.0:
        raise _unreachable(
            f"{where}: the solver failed: residual {res:.3e} m after {it} iterations (the target "
            "is out of the workspace with the instrument through the trocar, or the guess is too "
            "far)",
            reason="solver failed",
            residual=res,
            q=q,
        )
    if g.depth > g.instrument_length:
        raise _unreachable(
            f"{where}: trocar beyond the tip: it lies {g.depth - g.instrument_length:.4f} m past the tip "
            "along the instrument (the tip target is above/behind the trocar; the tip must be "
            "inside, past the trocar)",
            reason="trocar beyond the tip",
            residual=res,
            q=q,
        )
    if g.depth < 0.0:
        raise _unreachable(
            f"{where}: the trocar lies {-g.depth:.4f} m behind the frame-5 origin (on the wrong "
            "side of the instrument)",
            reason="trocar behind the instrument origin",
            residual=res,
            q=q,
        )
    q = _wrap_into_limits(robot, q, q_ref)
    bad = _limit_violation(robot, q)
    if bad is not None:
        raise _unreachable(
            f"{where}: {_describe_violation(robot, q, *bad)}",
            reason="joint limit",
            residual=res,
            q=q,
            joint=bad[0],
            excess=bad[1],
        )
    return q
