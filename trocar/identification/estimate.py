"""From a recording to the base parameters, then to physically consistent standard parameters.

1. **Derivatives of a periodic measurement.** The excitation is periodic and recorded over whole
   periods, so positions and torques are expanded in Fourier series over the recording and only
   the first ``bins`` harmonics are kept; velocities and accelerations are the exact derivatives
   of that series (Swevers et al. 1997). The torque goes through the same filter as the positions
   (parallel filtering: no phase or gain difference between the two sides of Γ = W β).
2. **Weighted least squares** on the base parameters: Γ = W(q, q̇, q̈) β over decimated samples;
   each joint's rows are weighted by its residual standard deviation from a first ordinary fit.
   The covariance (Wᵀ Σ⁻¹ W)⁻¹ gives each parameter's relative standard deviation.
3. **Physical consistency.** The standard parameters π are parametrised per link by Pinocchio's
   log-Cholesky parameters (``pin.LogCholeskyParameters``: every value is a physically consistent
   body, Rucker & Wensing 2022), rotor inertias and friction bounded ≥ 0, and fitted by nonlinear
   least squares (``scipy.optimize.least_squares``) to the weighted-least-squares estimate, with
   its information matrix as the metric: ‖L (K π − β̂)‖², where β = K π is the base-parameter
   map of ``trocar.symbolic``. A small pull towards the prior model (the robot file's parameters,
   made consistent) fixes the directions the data cannot see.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from types import ModuleType
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin
import scipy.optimize
import sympy as sp

from trocar.errors import ConfigurationError
from trocar.robot.description import RobotDescription
from trocar.symbolic.chain import STANDARD

if TYPE_CHECKING:
    from trocar.identification.collect import Recording
    from trocar.symbolic.generate import SymbolicModel

__all__ = [
    "BaseEstimate",
    "Prepared",
    "base_map",
    "consistent_fit",
    "fit_base",
    "prepare",
    "stack",
    "standard_vector",
]

_INERTIAL = ("XX", "XY", "XZ", "YY", "YZ", "ZZ", "MX", "MY", "MZ", "M")
"""SYMORO's order of the inertial parameters."""
_PIN_ORDER = ("M", "MX", "MY", "MZ", "XX", "XY", "YY", "XZ", "YZ", "ZZ")
"""Pinocchio's order (``toDynamicParameters``)."""


@dataclass(frozen=True)
class Prepared:
    """Decimated samples for the least squares: ``q``, ``qd``, ``qdd``, ``tau`` (N, nq)."""

    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    tau: np.ndarray


def prepare(recording: Recording, period_s: float, bins: int = 40, decimate: int = 10) -> Prepared:
    """Fourier-filter and differentiate a recording of whole periods of ``period_s`` [s].

    ``bins``: harmonics of 1/period kept (40 at 10 s: up to 4 Hz). ``decimate``: keep every
    ``decimate``-th sample."""
    t = recording.t
    dt = recording.period_s
    n = len(t)
    periods = n * dt / period_s
    if abs(periods - round(periods)) > 1e-6 or round(periods) < 1:
        raise ConfigurationError(
            f"the recording ({n * dt:.4f} s) is not a whole number of excitation periods "
            f"({period_s} s): record k × {period_s} s"
        )
    k = np.fft.rfftfreq(n, d=dt)  # [Hz]
    # the harmonics of the excitation's period only (with several periods recorded, the bins in
    # between hold noise and the start-up transient, nothing periodic)
    m = round(periods)
    idx = np.arange(len(k))
    keep = (idx % m == 0) & (idx <= bins * m)
    w = 2j * np.pi * k

    # the torque of sample i acts from t_i to t_i + dt (zero-order hold): pair it with the state
    # at mid-period, a half-sample shift of the positions' series
    half = np.exp(w * dt / 2)[:, None]

    def series(x: np.ndarray, order: int, shift: np.ndarray | float) -> np.ndarray:
        X = np.fft.rfft(x, axis=0)
        X[~keep] = 0.0
        return np.fft.irfft(X * (w[:, None] ** order) * shift, n=n, axis=0)

    q = series(recording.q_measured, 0, half)
    qd = series(recording.q_measured, 1, half)
    qdd = series(recording.q_measured, 2, half)
    tau = series(recording.tau, 0, 1.0)
    sl = slice(0, n, decimate)
    return Prepared(q[sl], qd[sl], qdd[sl], tau[sl])


def stack(module: ModuleType, prepared: Prepared) -> np.ndarray:
    """The base regressor of the generated ``module`` stacked over the samples (N·nq, nb)."""
    from trocar.identification.excitation import _stack

    return _stack(module, prepared.q, prepared.qd, prepared.qdd)


@dataclass(frozen=True)
class BaseEstimate:
    """Weighted least-squares estimate of the base parameters."""

    beta: np.ndarray
    covariance: np.ndarray
    joint_sigma: np.ndarray
    """Residual standard deviation per joint [N, N·m] (the weights)."""
    condition: float
    """Condition number of the stacked regressor W."""

    @property
    def relative_std(self) -> np.ndarray:
        """σ(β_i) / |β_i| (inf where β_i = 0)."""
        sd = np.sqrt(np.diag(self.covariance))
        with np.errstate(divide="ignore"):
            return np.where(self.beta != 0, sd / np.abs(self.beta), np.inf)

    def information_root(self) -> np.ndarray:
        """L with Lᵀ L = covariance⁻¹ (the metric of the consistent fit)."""
        info = np.linalg.inv(self.covariance)
        info = 0.5 * (info + info.T)
        return np.linalg.cholesky(info + 1e-12 * np.trace(info) / len(info) * np.eye(len(info))).T


def fit_base(
    W: np.ndarray, tau: np.ndarray, nq: int, names: Sequence[str] | None = None
) -> BaseEstimate:
    """Two-step weighted least squares of ``tau`` (N, nq) on ``W`` (N·nq, nb). A recording that
    does not excite every base parameter is a ``ConfigurationError`` naming them (``names``)."""
    if not (np.all(np.isfinite(W)) and np.all(np.isfinite(tau))):
        raise ConfigurationError("identification data: non-finite regressor or torque samples")
    s_all = np.linalg.svd(W, compute_uv=False)
    if s_all[-1] <= 1e-10 * s_all[0]:
        _, sv, vt = np.linalg.svd(W, full_matrices=False)
        weak = np.abs(vt[-1])
        label = names if names is not None else [f"#{i}" for i in range(W.shape[1])]
        worst = [label[i] for i in np.argsort(-weak)[:4]]
        raise ConfigurationError(
            "identification data: the recording does not excite every base parameter "
            f"(regressor condition {s_all[0] / max(s_all[-1], 1e-300):.3g}; least excited: "
            f"{', '.join(worst)}); record more periods or use more harmonics"
        )
    y = tau.reshape(-1)
    beta0, *_ = np.linalg.lstsq(W, y, rcond=None)
    res = (y - W @ beta0).reshape(-1, nq)
    dof = max(len(res) - W.shape[1] / nq, 1)
    sigma = np.sqrt(np.sum(res**2, axis=0) / dof)
    sigma = np.maximum(sigma, 1e-9 * max(sigma.max(), 1e-12))
    weights = np.tile(1.0 / sigma, len(res))
    Ww = W * weights[:, None]
    beta, *_ = np.linalg.lstsq(Ww, y * weights, rcond=None)
    cov = np.linalg.pinv(Ww.T @ Ww)
    s = np.linalg.svd(W, compute_uv=False)
    return BaseEstimate(beta, cov, sigma, float(s[0] / s[-1]) if s[-1] > 0 else float("inf"))


def base_map(model: SymbolicModel) -> np.ndarray:
    """K (nb, 13 nq): β = K π for the standard parameters π in ``STANDARD`` order per link."""
    chain = model.chain
    geometry = {s: v for s, v in chain.values.items() if not _is_parameter(str(s))}
    symbols = [chain.parameter(k, j) for j in range(1, chain.n + 1) for k in STANDARD]
    K = np.zeros((len(model.base.parameters), len(symbols)))
    for i, p in enumerate(model.base.parameters):
        expr = sp.expand(p.expression.subs(geometry))
        for c, sym in enumerate(symbols):
            K[i, c] = float(expr.coeff(sym))
    return K


def _is_parameter(name: str) -> bool:
    head = name.rstrip("0123456789")
    return head in STANDARD and head != name


def standard_vector(description: RobotDescription) -> np.ndarray:
    """π (13 nq,) of a robot description, in ``STANDARD`` order per link."""
    return np.array([getattr(j.inertia, k) for j in description.joints for k in STANDARD])


def _log_cholesky_start(pi10: np.ndarray) -> np.ndarray:
    """Log-Cholesky parameters of a consistent body (SYMORO order ``_INERTIAL``), by a small
    least squares from a unit body (Pinocchio gives no inverse map)."""
    target = np.array([pi10[_INERTIAL.index(k)] for k in _PIN_ORDER])

    def res(theta: np.ndarray) -> np.ndarray:
        return pin.LogCholeskyParameters(theta).toDynamicParameters() - target

    def jac(theta: np.ndarray) -> np.ndarray:
        return pin.LogCholeskyParameters(theta).calculateJacobian()

    theta0 = np.zeros(10)
    theta0[0] = 0.5 * np.log(max(pi10[_INERTIAL.index("M")], 1e-6))
    sol = scipy.optimize.least_squares(res, theta0, jac=jac, xtol=1e-14, ftol=1e-14, gtol=1e-14)
    return sol.x


def consistent_fit(
    estimate: BaseEstimate,
    K: np.ndarray,
    prior: np.ndarray,
    nq: int,
    prior_weight: float = 1e-2,
) -> tuple[np.ndarray, dict[str, Any]]:
    """Physically consistent standard parameters π (13 nq,) whose base parameters match the
    estimate; ``prior`` (13 nq,): a consistent model the fit is pulled towards.

    The data term is in units of the estimate's standard deviations (one per base parameter at
    the truth); the prior term is ``prior_weight`` × Σ ((π − prior) / |prior|)², so a 20 % change
    of every parameter costs ≈ 0.04 × ``prior_weight`` per parameter: the prior decides only what
    the data leaves free."""
    L = estimate.information_root()
    n_inertial = 10 * nq
    theta0 = np.concatenate([_log_cholesky_start(prior[13 * j : 13 * j + 10]) for j in range(nq)])
    extra0 = np.concatenate([prior[13 * j + 10 : 13 * j + 13] for j in range(nq)])
    # rotor inertias and friction as squares (>= 0 without bounds, so Levenberg-Marquardt runs)
    x0 = np.concatenate([theta0, np.sqrt(np.maximum(extra0, 0.0)) + 1e-6])
    scale = np.maximum(np.abs(prior), 1e-3 * max(np.abs(prior).max(), 1e-12))
    w_prior = np.sqrt(prior_weight)

    def pi_of(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        pi = np.empty(13 * nq)
        J = np.zeros((13 * nq, len(x)))
        for j in range(nq):
            lc = pin.LogCholeskyParameters(x[10 * j : 10 * j + 10])
            dyn = lc.toDynamicParameters()
            dj = lc.calculateJacobian()
            for k, key in enumerate(_INERTIAL):
                row = _PIN_ORDER.index(key)
                pi[13 * j + k] = dyn[row]
                J[13 * j + k, 10 * j : 10 * j + 10] = dj[row]
            for k in range(3):
                v = x[n_inertial + 3 * j + k]
                pi[13 * j + 10 + k] = v * v
                J[13 * j + 10 + k, n_inertial + 3 * j + k] = 2.0 * v
        return pi, J

    def residual(x: np.ndarray) -> np.ndarray:
        with np.errstate(over="ignore", invalid="ignore"):
            pi, _ = pi_of(x)
            r = np.concatenate([L @ (K @ pi - estimate.beta), w_prior * (pi - prior) / scale])
        # a trial step far out (exp of a large log-Cholesky parameter) is a bad step, not a NaN
        return np.where(np.isfinite(r), r, 1e100)

    def jacobian(x: np.ndarray) -> np.ndarray:
        with np.errstate(over="ignore", invalid="ignore"):
            _, J = pi_of(x)
            out = np.vstack([L @ K @ J, w_prior * J / scale[:, None]])
        return np.where(np.isfinite(out), out, 0.0)

    sol = scipy.optimize.least_squares(
        residual, x0, jac=jacobian, method="lm", x_scale="jac", xtol=1e-12, ftol=1e-12,
        max_nfev=5000,
    )  # fmt: skip
    pi, _ = pi_of(sol.x)
    repaired = _off_the_boundary(pi, nq)
    return pi, {
        "cost": float(sol.cost),
        "nfev": int(sol.nfev),
        "status": int(sol.status),
        "moved_off_the_boundary": repaired,
    }


BOUNDARY_EPSILON = 1e-9
"""[kg·m²] Smallest second moment about the centre of mass kept after the fit (see below)."""


def _off_the_boundary(pi: np.ndarray, nq: int) -> list[int]:
    """Links the fit left on the boundary of consistency (a rod or a point mass: a second moment
    at 0 to round-off, which the consistency check may read as −1e-17) moved to the nearest body
    with every second moment ≥ ``BOUNDARY_EPSILON``; changes A(q) by ~1e-9. In place; the
    1-based links moved."""
    from trocar.robot.description import LinkInertia
    from trocar.robot.inertia import check_link, repair_link

    moved = []
    for j in range(nq):
        values = dict(zip(STANDARD, (float(x) for x in pi[13 * j : 13 * j + 13]), strict=True))
        link = LinkInertia(**values)
        if check_link(link).margin >= BOUNDARY_EPSILON:
            continue
        fixed = repair_link(link, epsilon=BOUNDARY_EPSILON)
        pi[13 * j : 13 * j + 13] = [getattr(fixed, k) for k in STANDARD]
        moved.append(j + 1)
    return moved
