"""Excitation trajectories for identification: finite Fourier series optimised for the base
parameters (Swevers, Ganseman, Tükel, De Schutter, Van Brussel 1997).

Joint j follows

    q_j(t) = q0_j + Σ_l [ a_jl / (l ω_f) sin(l ω_f t) − b_jl / (l ω_f) cos(l ω_f t) ]    l = 1..H

periodic with period T = 2π/ω_f, so the measurement can be averaged or cut anywhere. The last
harmonic's coefficients are fixed by the others so that q̇(0) = 0 and q̈(0) = 0: the robot starts
from rest at q(0) and ends at rest there after a whole number of periods. The free coefficients
minimise the condition number of the base regressor W(q, q̇, q̈) stacked along the trajectory,
with the positions kept inside the joint limits (minus a margin) and the velocities below a
fraction of their limits; the instrument moves freely (not through a trocar): an identification
is run before the instrument is inserted.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from types import ModuleType
from typing import Any

import numpy as np
import scipy.optimize
from numba import njit
from numpy.typing import ArrayLike

from trocar.errors import ConfigurationError
from trocar.robot.protocol import Robot

__all__ = ["FourierExcitation", "optimise_excitation", "regressor_condition"]

Regressor = ModuleType | Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]
"""The base regressor: a generated model module (``trocar.symbolic``: its ``regressor_into`` or
``regressor``) or a function ``(q, qd, qdd) -> W (nq, nb)``."""


@dataclass(frozen=True)
class FourierExcitation:
    """``q0`` (nq,) [m, rad], ``a``, ``b`` (nq, H) [m/s, rad/s], ``period_s`` [s]."""

    q0: np.ndarray
    a: np.ndarray
    b: np.ndarray
    period_s: float

    @property
    def harmonics(self) -> int:
        return self.a.shape[1]

    def sample(self, t: ArrayLike) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(q, qd, qdd)`` at the times ``t`` [s], each (len(t), nq)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        wf = 2 * np.pi / self.period_s
        l = np.arange(1, self.harmonics + 1)
        arg = np.outer(t, l * wf)  # (T, H)
        s, c = np.sin(arg), np.cos(arg)
        q = self.q0 + (s / (l * wf)) @ self.a.T - (c / (l * wf)) @ self.b.T
        qd = c @ self.a.T + s @ self.b.T
        qdd = (-s * (l * wf)) @ self.a.T + (c * (l * wf)) @ self.b.T
        return q, qd, qdd

    def as_dict(self) -> dict[str, Any]:
        return {
            "q0": self.q0.tolist(),
            "a": self.a.tolist(),
            "b": self.b.tolist(),
            "period_s": self.period_s,
        }


def _complete(free: np.ndarray, nq: int, H: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(q0, a, b) from the free coefficients; the last harmonic makes q̇(0) = q̈(0) = 0."""
    q0 = free[:nq]
    rest = free[nq:].reshape(2, nq, H - 1)
    a = np.zeros((nq, H))
    b = np.zeros((nq, H))
    a[:, :-1], b[:, :-1] = rest[0], rest[1]
    l = np.arange(1, H)
    a[:, -1] = -a[:, :-1].sum(axis=1)  # q̇(0) = Σ a_l = 0
    b[:, -1] = -(b[:, :-1] * l).sum(axis=1) / H  # q̈(0) ∝ Σ l b_l = 0
    return q0, a, b


def regressor_condition(
    regressor: Regressor,
    q: np.ndarray,
    qd: np.ndarray,
    qdd: np.ndarray,
    scale: np.ndarray | None = None,
) -> float:
    """Condition number of the base regressor stacked over the samples (rows q[i], qd[i], qdd[i]).

    ``scale``: divide each column by it (the parameters' magnitudes), None for the plain W."""
    W = _stack(regressor, q, qd, qdd)
    if scale is not None:
        W = W * scale
    ev = np.linalg.eigvalsh(W.T @ W)  # σ² of W, cheaper than an SVD of the tall W
    return float(np.sqrt(ev[-1] / ev[0])) if ev[0] > 0 else float("inf")


@njit  # not cached: it is specialised per generated module (one per robot and cache folder)
def _stack_into(
    regressor_into: Callable[..., None],
    q: np.ndarray,
    qd: np.ndarray,
    qdd: np.ndarray,
    W: np.ndarray,
    block: np.ndarray,
) -> None:
    n = q.shape[1]
    for i in range(q.shape[0]):
        regressor_into(q[i], qd[i], qdd[i], block)
        W[i * n : (i + 1) * n, :] = block


def _stack(regressor: Regressor, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
    """W stacked over the samples; ``regressor`` is a generated module (its compiled
    ``regressor_into`` fills W in one compiled loop) or a function ``(q, qd, qdd) -> (nq, nb)``."""
    if isinstance(regressor, ModuleType) and hasattr(
        getattr(regressor, "regressor_into", None), "py_func"
    ):
        nb = len(regressor.BASE_PARAMETER_NAMES)
        n = q.shape[1]
        W = np.empty((len(q) * n, nb))
        _stack_into(
            regressor.regressor_into,
            np.ascontiguousarray(q),
            np.ascontiguousarray(qd),
            np.ascontiguousarray(qdd),
            W,
            np.empty((n, nb)),
        )
        return W
    fn = regressor.regressor if isinstance(regressor, ModuleType) else regressor
    n = q.shape[1]
    first = fn(q[0], qd[0], qdd[0])
    W = np.empty((len(q) * n, first.shape[1]))
    W[:n] = first
    for i in range(1, len(q)):
        W[i * n : (i + 1) * n] = fn(q[i], qd[i], qdd[i])
    return W


def optimise_excitation(
    robot: Robot,
    regressor: Regressor,
    *,
    period_s: float = 10.0,
    harmonics: int = 5,
    margin: float = 0.1,
    velocity_fraction: float = 0.8,
    samples: int = 120,
    starts: int = 3,
    seed: int = 0,
    maxiter: int = 150,
) -> tuple[FourierExcitation, float]:
    """The excitation of ``robot`` with the smallest condition number of ``regressor`` (a function
    ``(q, qd, qdd) -> (nq, nb)``, the base regressor, or a generated model module) found from ``starts`` random starts.

    Positions stay within the joint limits shrunk by ``margin`` × range on each side, velocities
    within ``velocity_fraction`` × ``qd_max``; the constraint is enforced exactly at the end (the
    oscillating part is scaled down until it holds on a fine time grid). Returns the excitation
    and its condition number (plain regressor, ``samples`` points per period)."""
    if harmonics < 2:
        raise ConfigurationError(f"harmonics: need at least 2 (got {harmonics})")
    if not 0 <= margin < 0.5:
        raise ConfigurationError(f"margin: a fraction of the joint range in [0, 0.5), got {margin}")
    nq = robot.nq
    lo = robot.q_min + margin * (robot.q_max - robot.q_min)
    hi = robot.q_max - margin * (robot.q_max - robot.q_min)
    vmax = velocity_fraction * robot.qd_max
    t = np.linspace(0.0, period_s, samples, endpoint=False)
    t_fine = np.linspace(0.0, period_s, 50 * samples, endpoint=False)
    wf = 2 * np.pi / period_s
    rng = np.random.default_rng(seed)

    def build(x: np.ndarray) -> FourierExcitation:
        q0, a, b = _complete(x, nq, harmonics)
        return FourierExcitation(q0, a, b, period_s)

    def cost(x: np.ndarray) -> float:
        exc = build(x)
        q, qd, qdd = exc.sample(t)
        over = np.maximum(q - hi, 0) + np.maximum(lo - q, 0)
        vover = np.maximum(np.abs(qd) - vmax, 0)
        penalty = 1e3 * (np.sum((over / (hi - lo)) ** 2) + np.sum((vover / vmax) ** 2))
        cond = regressor_condition(regressor, q, qd, qdd)
        return float(np.log(cond) + penalty) if np.isfinite(cond) else 1e6 + penalty

    best: tuple[FourierExcitation, float] | None = None
    for _ in range(starts):
        q0 = rng.uniform(lo + 0.25 * (hi - lo), hi - 0.25 * (hi - lo))
        amp = 0.3 * np.minimum(vmax, (hi - lo) * wf) / harmonics
        coeffs = rng.normal(size=(2, nq, harmonics - 1)) * amp[None, :, None]
        x0 = np.concatenate([q0, coeffs.ravel()])
        res = scipy.optimize.minimize(cost, x0, method="L-BFGS-B", options={"maxiter": maxiter})
        exc = _feasible(build(res.x), lo, hi, vmax, t_fine)
        q, qd, qdd = exc.sample(t)
        cond = regressor_condition(regressor, q, qd, qdd)
        if best is None or cond < best[1]:
            best = (exc, cond)
    if best is None:
        raise ConfigurationError(f"starts: need at least 1 (got {starts})")
    return best


def _feasible(
    exc: FourierExcitation, lo: np.ndarray, hi: np.ndarray, vmax: np.ndarray, t: np.ndarray
) -> FourierExcitation:
    """``exc`` with q0 clipped inside [lo, hi] and its oscillation scaled down until positions
    and velocities hold on ``t``."""
    q0 = np.clip(exc.q0, lo, hi)
    exc = FourierExcitation(q0, exc.a, exc.b, exc.period_s)
    q, qd, _ = exc.sample(t)
    osc = q - q0
    scale = np.ones(len(q0))
    with np.errstate(divide="ignore", invalid="ignore"):
        up = np.where(osc.max(axis=0) > 0, (hi - q0) / osc.max(axis=0), np.inf)
        down = np.where(osc.min(axis=0) < 0, (lo - q0) / osc.min(axis=0), np.inf)
        vel = np.where(np.abs(qd).max(axis=0) > 0, vmax / np.abs(qd).max(axis=0), np.inf)
    scale = np.minimum.reduce([scale, up, down, vel]) * (1 - 1e-3)  # the grid misses peaks
    return FourierExcitation(q0, exc.a * scale[:, None], exc.b * scale[:, None], exc.period_s)
