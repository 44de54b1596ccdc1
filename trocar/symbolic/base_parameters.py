"""Base inertial parameters: the regrouping rules applied symbolically, finished and checked by a QR.

Γ = W(q, q̇, q̈) π is linear in the standard parameters π (13 per link, ``trocar.symbolic.chain``),
but W's columns are not independent: only the base parameters β (combinations of π) can be
identified. Khalil & Gautier's regrouping rules give most of them in closed form, from the last link
to the first:

- revolute joint j: the part of link j that is symmetric about z_j (mass M_j, first moment MZ_j,
  inertia diag(YY_j, YY_j, 0) about the origin) does not see q_j; it moves with link j−1 and is
  added to it (``transfer_inertia`` through the constant placement of frame j). Left on link j:
  XXR_j = XX_j − YY_j, XY_j, XZ_j, YZ_j, ZZ_j, MX_j, MY_j;
- prismatic joint j: the rotational inertia of link j turns with link j−1 and is added to it
  (R J Rᵀ); left on link j: MX_j, MY_j, MZ_j, M_j;
- on joint 1, what would go to the fixed base has no effect and is dropped.

The rules know nothing of the links near the base whose motion is restricted (a first vertical
prismatic axis, parallel axes) nor of the rotor inertias. What is left is finished numerically:
the columns of Pinocchio's joint-torque regressor (an independent computation) for the kept
parameters, at random states, are orthogonalised in order (QR); a zero column is a parameter with
no effect, a dependent column is folded into the parameters it depends on with its coefficients
(for example ZZR2 = ZZ2 + … + IA2 when joint 2's axis is fixed). The count of base parameters is
checked against the numerical rank of the full standard regressor.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
import scipy.linalg
import sympy as sp

from trocar.robot.protocol import Robot
from trocar.symbolic.chain import INERTIAL, STANDARD, SymbolicChain
from trocar.symbolic.models import transfer_inertia

__all__ = ["BaseParameter", "BaseParameterSet", "base_parameters", "standard_regressor"]

_PIN_ORDER = {
    "M": 0,
    "MX": 1,
    "MY": 2,
    "MZ": 3,
    "XX": 4,
    "XY": 5,
    "YY": 6,
    "XZ": 7,
    "YZ": 8,
    "ZZ": 9,
}


@dataclass(frozen=True)
class BaseParameter:
    """One base parameter: its ``name`` (SYMORO's: ``XXR4`` when regrouped, ``MY5`` when not),
    the standard parameter whose regressor column it takes (``column``: link, key), its
    ``expression`` in the standard parameters and geometric constants, and its ``value``."""

    name: str
    column: tuple[int, str]
    expression: sp.Expr
    value: float


@dataclass(frozen=True)
class BaseParameterSet:
    """The base parameters of a robot, with what the rules and the QR eliminated."""

    parameters: tuple[BaseParameter, ...]
    by_rules: tuple[tuple[int, str], ...]
    """Standard parameters regrouped away by the rules."""
    no_effect: tuple[tuple[int, str], ...]
    """Kept by the rules, but their regressor column is zero."""
    dependent: tuple[tuple[int, str], ...]
    """Kept by the rules, folded into earlier parameters by the QR."""
    numerical_rank: int
    """Rank of the standard regressor (13 per link) stacked over random states."""
    check_error: float
    """max |W_std π − W_base β| / max |W_std π| over those states."""

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(p.name for p in self.parameters)

    @property
    def values(self) -> np.ndarray:
        return np.array([p.value for p in self.parameters])

    @property
    def columns(self) -> tuple[tuple[int, str], ...]:
        return tuple(p.column for p in self.parameters)


def standard_regressor(robot: Robot, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
    """(nq, 13 nq) regressor of the standard parameters in ``STANDARD`` order per link, from
    Pinocchio's ``computeJointTorqueRegressor`` plus the rotor and friction columns."""
    n = robot.nq
    data = robot.model.createData()
    Y = pin.computeJointTorqueRegressor(robot.model, data, q, qd, qdd)
    W = np.zeros((n, 13 * n))
    for j in range(n):
        for k, key in enumerate(INERTIAL):
            W[:, 13 * j + k] = Y[:, 10 * j + _PIN_ORDER[key]]
        W[j, 13 * j + 10] = qdd[j]
        W[j, 13 * j + 11] = qd[j]
        W[j, 13 * j + 12] = np.sign(qd[j])
    return W


def _states(
    robot: Robot, count: int, seed: int
) -> Iterator[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    rng = np.random.default_rng(seed)
    lo, hi = robot.q_min, robot.q_max
    lo = np.where(np.isfinite(lo), lo, -np.pi)
    hi = np.where(np.isfinite(hi), hi, np.pi)
    for _ in range(count):
        q = rng.uniform(lo, hi)
        qd = rng.normal(size=robot.nq) * np.maximum(robot.qd_max, 0.1)
        qdd = rng.normal(size=robot.nq) * 5.0
        yield q, qd, qdd


def _regroup(chain: SymbolicChain) -> tuple[dict, list]:
    """Grouped expression of every standard parameter kept by the rules; the regrouped ones."""
    g = {(j, k): chain.parameter(k, j) for j in range(1, chain.n + 1) for k in STANDARD}
    gone: list[tuple[int, str]] = []
    zero = sp.Integer(0)
    for j in range(chain.n, 0, -1):
        joint = chain.joints[j - 1]
        if joint.prismatic:
            J = [[g[j, a], g[j, b], g[j, c]] for a, b, c in _J_ROWS]
            MS, M = [zero] * 3, zero
            moved: tuple[str, ...] = ("XX", "XY", "XZ", "YY", "YZ", "ZZ")
        else:
            yy = g[j, "YY"]
            J = [[yy, zero, zero], [zero, yy, zero], [zero, zero, zero]]
            MS, M = [zero, zero, g[j, "MZ"]], g[j, "M"]
            g[j, "XX"] = g[j, "XX"] - yy
            moved = ("YY", "MZ", "M")
        if j > 1:
            Jt, MSt, Mt = transfer_inertia(J, MS, M, joint.R0, joint.p0)
            for key, (a, b) in zip(("XX", "XY", "XZ", "YY", "YZ", "ZZ"), _J_INDEX, strict=True):
                g[j - 1, key] = g[j - 1, key] + Jt[a][b]
            for key, v in zip(("MX", "MY", "MZ"), MSt, strict=True):
                g[j - 1, key] = g[j - 1, key] + v
            g[j - 1, "M"] = g[j - 1, "M"] + Mt
        for key in moved:
            del g[j, key]
            gone.append((j, key))
    return {k: sp.expand(v) for k, v in g.items()}, gone


_J_ROWS = (("XX", "XY", "XZ"), ("XY", "YY", "YZ"), ("XZ", "YZ", "ZZ"))
_J_INDEX = ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))


def _nice(x: float) -> sp.Expr:
    r = round(x)
    if abs(x - r) < 1e-9 * max(1.0, abs(x)):
        return sp.Integer(r)
    return sp.Float(x, 17)


def base_parameters(
    robot: Robot, chain: SymbolicChain, states: int = 60, seed: int = 0
) -> BaseParameterSet:
    """The ``BaseParameterSet`` of ``robot`` (its symbolic ``chain``)."""
    grouped, by_rules = _regroup(chain)
    n = chain.n
    order = [(j, k) for j in range(1, n + 1) for k in STANDARD]
    index = {c: i for i, c in enumerate(order)}
    W = np.vstack([standard_regressor(robot, *s) for s in _states(robot, states, seed)])
    norms = np.linalg.norm(W, axis=0)
    scale = norms.max()
    live = norms > 1e-10 * scale
    Wn = W[:, live] / norms[live]
    numerical_rank = int(np.linalg.matrix_rank(Wn, tol=1e-9 * np.sqrt(Wn.shape[0])))

    kept = [c for c in order if c in grouped]
    no_effect = [c for c in kept if not live[index[c]]]
    candidates = [c for c in kept if live[index[c]]]
    Wc = W[:, [index[c] for c in candidates]] / norms[[index[c] for c in candidates]]
    _, R = scipy.linalg.qr(Wc, mode="economic")
    independent = [c for i, c in enumerate(candidates) if abs(R[i, i]) > 1e-8]
    dependent = [c for c in candidates if c not in independent]
    expressions = {c: grouped[c] for c in independent}
    if dependent:
        Wi = W[:, [index[c] for c in independent]]
        Wd = W[:, [index[c] for c in dependent]]
        K, *_ = np.linalg.lstsq(Wi, Wd, rcond=None)
        for col_d, d in enumerate(dependent):
            for col_i, c in enumerate(independent):
                k = K[col_i, col_d]
                if abs(k) > 1e-9:
                    expressions[c] = expressions[c] + _nice(float(k)) * grouped[d]
    values = chain.values
    params = []
    for c in independent:
        expr = sp.expand(expressions[c])
        j, key = c
        plain = expr == chain.parameter(key, j)
        name = f"{key}{j}" if plain else f"{key}R{j}"
        params.append(BaseParameter(name, c, expr, float(expr.subs(values))))
    # the check: the standard regressor times the file's parameters against the base model
    pi = np.array([values[chain.parameter(k, j)] for j, k in order])
    beta = np.array([p.value for p in params])
    lhs = W @ pi
    rhs = W[:, [index[c] for c in independent]] @ beta
    err = float(np.max(np.abs(lhs - rhs)) / max(np.max(np.abs(lhs)), 1e-300))
    if len(params) != numerical_rank:
        import warnings

        warnings.warn(
            f"{chain.name}: {len(params)} base parameters but the standard regressor's numerical "
            f"rank is {numerical_rank} (nearly dependent columns); the regressor is still exact "
            "(W·β = RNEA), but check the base set before identifying with it",
            stacklevel=2,
        )
    return BaseParameterSet(
        tuple(params), tuple(by_rules), tuple(no_effect), tuple(dependent), numerical_rank, err
    )
