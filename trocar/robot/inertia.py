"""Physical consistency of SYMORO inertial parameters, and an explicit, reported repair.

A rigid body with mass ``M > 0``, centre of mass ``c`` and inertia ``I_c`` about ``c`` is physically
consistent when ``I_c`` is positive definite and its principal moments satisfy the triangle
inequality (``I1 <= I2 + I3`` ...). Equivalently the second moment of the mass distribution about the
centre of mass, ``Σ_c = ½ tr(I_c) 1 − I_c``, is positive semidefinite (Wensing, Kim, Slotine,
"Linear matrix inequalities for physically consistent inertial parameter identification", RA-L
2018); ``I_c = tr(Σ_c) 1 − Σ_c``.

The repair keeps every mass and centre of mass and changes only the inertia tensors of the
inconsistent links. By default it measures "the smallest change" where it matters, in the
joint-space inertia A(q): many inertia parameters do not act on the dynamics of a given structure
(a link that only turns about z feels ZZ alone), so the nearest consistent tensor in the Frobenius
norm (``method="nearest"``) can change A much more than needed. Nothing is ever repaired silently:
every repaired description lists the change in ``modifications``, and the ``RepairReport`` holds
the per-link changes and the measured change of A(q), b(q, q̇) and g(q).

Pinocchio has the same quantities: ``pin.PseudoInertia`` (J = [[Σ_O, h], [hᵀ, M]], consistent
exactly when J ≻ 0, Σ_c being its Schur complement) and ``pin.LogCholeskyParameters`` (a map onto
the consistent bodies, which ``trocar.identification`` fits). This module keeps its own few lines
for two reasons. The check reports more than a yes/no: the principal moments of I_c and the
triangle slack, which the error messages and ``trocar robot show`` name. And the repair is pinned:
the repaired D2M2 parameters are what every published result was computed with, and Pinocchio's
route to I_c and Σ_c rounds differently (by 1e-16 kg·m² on D2M2's link 4), which would move them.
``tests/robot/test_inertia.py`` checks both against Pinocchio (J ≻ 0 against ``check_link`` on
real and deliberately inconsistent bodies, Σ_c against J's Schur complement, log-Cholesky values).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, replace
from typing import NamedTuple

import numpy as np

from trocar.errors import ConfigurationError
from trocar.robot.description import (
    LinkInertia,
    RobotDescription,
    inertia_about_com,
    inertia_about_origin,
)
from trocar.validate import number


@dataclass(frozen=True)
class LinkConsistency:
    """Consistency of one link. Moments [kg·m²]; ``margin`` < 0 means inconsistent, by that much."""

    link: int
    name: str
    mass: float
    com: np.ndarray
    inertia_com: np.ndarray
    principal_moments: np.ndarray
    """Eigenvalues of I_c, ascending [kg·m²]."""
    triangle_slack: float
    """min over i of (I_j + I_k − I_i) [kg·m²]: negative breaks the triangle inequality."""
    margin: float
    """min(smallest principal moment, triangle slack) [kg·m²]: < 0 (or == 0) is inconsistent."""
    consistent: bool

    def describe(self) -> str:
        p = ", ".join(f"{v:+.4g}" for v in self.principal_moments)
        state = "ok" if self.consistent else "INCONSISTENT"
        why = []
        if self.principal_moments[0] <= 0:
            why.append(
                f"I_c not positive definite (smallest moment {self.principal_moments[0]:+.4g})"
            )
        if self.triangle_slack < 0:
            why.append(f"triangle inequality broken by {-self.triangle_slack:.4g} kg·m²")
        return f"link {self.link} ({self.name}): {state}; principal moments of I_c [{p}] kg·m²" + (
            "; " + "; ".join(why) if why else ""
        )


def check_link(link: LinkInertia, index: int = 0, name: str = "") -> LinkConsistency:
    """Consistency of one link's SYMORO parameters (see module docstring).

    The same verdict as a positive definite ``pin.PseudoInertia`` away from the boundary; kept for
    what it reports (principal moments, triangle slack) and for its boundary rule: a flat body
    (triangle equality, Σ_c singular) is accepted, as MuJoCo accepts it."""
    ic = inertia_about_com(link)
    ic = 0.5 * (ic + ic.T)
    eig = np.linalg.eigvalsh(ic)
    slack = float(min(eig[1] + eig[2] - eig[0], eig[0] + eig[2] - eig[1], eig[0] + eig[1] - eig[2]))
    margin = float(min(eig[0], slack))
    consistent = bool(link.M > 0 and eig[0] > 0 and slack >= 0)
    return LinkConsistency(index, name, link.M, link.com, ic, eig, slack, margin, consistent)


def check_description(description: RobotDescription) -> list[LinkConsistency]:
    """Consistency of every link (1-based link numbers, as in the DH table)."""
    return [check_link(j.inertia, k + 1, j.name) for k, j in enumerate(description.joints)]


# -- measuring a change of parameters where it acts: A(q), b(q, q̇), g(q) ---------------------


class ModelChange(NamedTuple):
    """How much the joint-space dynamics change between two descriptions (published → repaired),
    measured on ``samples`` configurations drawn within the joint limits.

    Joint units are mixed (D2M2: joint 1 in [m], the others in [rad]): A entries in [kg], [kg·m] or
    [kg·m²], b and g entries in [N] or [N·m]; norms are taken on those numbers as they are.
    """

    samples: int
    """Number of sample configurations."""
    mass_matrix: float
    """max over samples of ‖ΔA‖₂ / ‖A‖₂ (A with rotor inertias) [-]."""
    mass_matrix_diag: np.ndarray
    """(nq,) max over samples of |ΔA_ii| / A_ii [-]."""
    mass_matrix_abs: float
    """max over samples of ‖ΔA‖₂ [mixed units of A]."""
    bias: float
    """max over samples of ‖Δb‖₂ divided by max over samples of ‖b‖₂ [-]; velocities uniform
    within ±qd_max."""
    bias_abs: float
    """max over samples of ‖Δb‖₂ [N, N·m]."""
    gravity_abs: float
    """max over samples of ‖Δg‖₂ [N, N·m]; zero up to round-off when masses and centres of mass
    are kept (g does not depend on the inertia tensor)."""


def _sym(M: np.ndarray) -> np.ndarray:
    return np.triu(M) + np.triu(M, 1).T


def _dynamics_samples(
    description: RobotDescription, qs: np.ndarray, qds: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    import pinocchio as pin

    from trocar.robot.robot import build_model as build_pinocchio_model

    model = build_pinocchio_model(description)
    data = model.createData()
    zero = np.zeros(model.nv)
    A, b, g = [], [], []
    for q, qd in zip(qs, qds, strict=True):
        A.append(_sym(pin.crba(model, data, q)))
        gq = pin.computeGeneralizedGravity(model, data, q).copy()
        b.append(pin.rnea(model, data, q, qd, zero) - gq)
        g.append(gq)
    return np.array(A), np.array(b), np.array(g)


def model_change(
    published: RobotDescription, changed: RobotDescription, samples: int = 200, seed: int = 0
) -> ModelChange:
    """Measure the change of A(q), b(q, q̇) and g(q) from ``published`` to ``changed`` (Pinocchio
    CRBA and RNEA on both models, at the same seeded samples; see ``ModelChange``)."""
    if samples < 1:
        raise ConfigurationError(f"samples must be >= 1, got {samples}")
    qs = sample_configurations(published, samples, seed)
    rng = np.random.default_rng(seed + 1)
    qds = rng.uniform(-published.qd_max, published.qd_max, size=qs.shape)
    A0, b0, g0 = _dynamics_samples(published, qs, qds)
    A1, b1, g1 = _dynamics_samples(changed, qs, qds)
    dA = A1 - A0
    rel = np.linalg.norm(dA, ord=2, axis=(1, 2)) / np.linalg.norm(A0, ord=2, axis=(1, 2))
    diag0 = np.einsum("sii->si", A0)
    diag_rel = np.max(np.abs(np.einsum("sii->si", dA)) / np.abs(diag0), axis=0)
    db = np.linalg.norm(b1 - b0, axis=1)
    b_scale = float(np.max(np.linalg.norm(b0, axis=1)))
    return ModelChange(
        samples=samples,
        mass_matrix=float(rel.max()),
        mass_matrix_diag=diag_rel,
        mass_matrix_abs=float(np.linalg.norm(dA, ord=2, axis=(1, 2)).max()),
        bias=float(db.max() / b_scale) if b_scale > 0 else 0.0,
        bias_abs=float(db.max()),
        gravity_abs=float(np.linalg.norm(g1 - g0, axis=1).max()),
    )


class MassMatrixDefiniteness(NamedTuple):
    """Positive-definiteness of A(q) (rotor inertias included) at sample configurations."""

    samples: int
    min_eigenvalue: float
    """Smallest eigenvalue of A over the samples [mixed units of A]."""
    q_at_min: np.ndarray
    """The sample where it is reached [m, rad]."""
    not_positive_definite: int
    """How many samples have an eigenvalue <= 0."""


def mass_matrix_definiteness(
    description: RobotDescription, samples: int = 200, seed: int = 0
) -> MassMatrixDefiniteness:
    """Is A(q) positive definite at ``samples`` seeded configurations within the joint limits?
    (It may be for physically inconsistent links, thanks to the rotor inertias.)"""
    qs = sample_configurations(description, samples, seed)
    A, _, _ = _dynamics_samples(description, qs, np.zeros_like(qs))
    low = np.linalg.eigvalsh(A)[:, 0]
    k = int(np.argmin(low))
    return MassMatrixDefiniteness(samples, float(low[k]), qs[k].copy(), int(np.sum(low <= 0)))


# -- the repair ---------------------------------------------------------------------------------


@dataclass(frozen=True)
class LinkRepair:
    """What the repair changed on one link: ``delta_inertia_origin`` = new − old [kg·m²]."""

    link: int
    name: str
    before: LinkConsistency
    after: LinkConsistency
    delta_inertia_origin: np.ndarray

    @property
    def change_norm(self) -> float:
        """Frobenius norm of the change of the inertia tensor [kg·m²]."""
        return float(np.linalg.norm(self.delta_inertia_origin))


REPAIR_METHODS: tuple[str, ...] = ("mass-matrix", "nearest")
"""``"mass-matrix"`` (default): the consistent parameters whose A(q) is closest to the published
A(q); ``"nearest"``: the nearest consistent Σ_c in the Frobenius norm, link by link."""

_METHOD_TEXT = {
    "mass-matrix": "smallest change of A(q) over {samples} sample configurations",
    "nearest": "nearest consistent Σ_c in the Frobenius norm, link by link",
}


@dataclass(frozen=True)
class RepairReport:
    """The result of ``repair_inertias``: the repaired description and what changed."""

    description: RobotDescription
    links: tuple[LinkRepair, ...]
    """One entry per link that was changed."""
    epsilon: float
    """Smallest eigenvalue imposed on Σ_c [kg·m²]."""
    mass_matrix_change: float | None = None
    """max over sample configurations of ‖A_repaired − A_published‖₂ / ‖A_published‖₂ (filled by
    ``measure_mass_matrix_change``)."""
    mass_matrix_change_diag: np.ndarray | None = None
    """max over samples of |ΔA_ii| / A_ii per joint."""
    method: str = "mass-matrix"
    """The repair method, one of ``REPAIR_METHODS``."""
    fit_samples: int = 0
    """Configurations the ``"mass-matrix"`` method fitted A(q) on (0 for ``"nearest"``)."""
    change: ModelChange | None = None
    """The measured change of A, b and g (filled by ``measure_mass_matrix_change``)."""

    @property
    def changed(self) -> bool:
        return bool(self.links)

    def summary(self) -> str:
        """Human-readable account of the repair and of its measured effect on the dynamics."""
        if not self.links:
            return "repair: every link already consistent, nothing changed"
        how = _METHOD_TEXT.get(self.method, self.method).format(samples=self.fit_samples)
        lines = [
            f"repair [{self.method}]: {how}; Σ_c ⪰ {self.epsilon:g} kg·m²; every mass and centre "
            "of mass kept"
        ]
        for r in self.links:
            d = r.delta_inertia_origin
            entries = ", ".join(
                f"{k}{d[i, j]:+.4g}"
                for k, (i, j) in zip(_INERTIA_KEYS, _INERTIA_INDEX, strict=True)
                if abs(d[i, j]) > 0
            )
            lines.append(
                f"  link {r.link} ({r.name}): {entries} kg·m² (|Δ|_F = {r.change_norm:.4g}); "
                f"I_c principal moments now [{', '.join(f'{v:.4g}' for v in r.after.principal_moments)}]"
            )
        c = self.change
        if c is not None:
            lines.append(
                f"  measured on {c.samples} configurations within the joint limits: "
                f"max ‖ΔA‖₂/‖A‖₂ = {c.mass_matrix:.3%} (max ‖ΔA‖₂ = {c.mass_matrix_abs:.3g})"
            )
            lines.append(
                "  max |ΔA_ii|/A_ii per joint: "
                + ", ".join(
                    f"{j.name} {v:.3%}"
                    for j, v in zip(self.description.joints, c.mass_matrix_diag, strict=True)
                )
            )
            lines.append(
                f"  b(q, q̇): max ‖Δb‖₂ = {c.bias_abs:.3g} ({c.bias:.3%} of max ‖b‖₂, q̇ within "
                f"±qd_max); g(q): max ‖Δg‖₂ = {c.gravity_abs:.2g} (masses and centres of mass kept)"
            )
        elif self.mass_matrix_change is not None:
            lines.append(
                f"  change of A(q): max relative ‖ΔA‖₂/‖A‖₂ = {self.mass_matrix_change:.3%}"
            )
        return "\n".join(lines)


_INERTIA_KEYS = ("XX", "XY", "XZ", "YY", "YZ", "ZZ")
_INERTIA_INDEX = ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))
# columns of Pinocchio's dynamic parameters (m, mc, Ixx, Ixy, Iyy, Ixz, Iyz, Izz) in our order
_PIN_COLUMNS = np.array([4, 5, 7, 6, 8, 9])


def _inertia_vector(inertia: np.ndarray) -> np.ndarray:
    return np.array([inertia[i, j] for i, j in _INERTIA_INDEX])


def _sigma_com(link: LinkInertia) -> np.ndarray:
    ic = inertia_about_com(link)
    ic = 0.5 * (ic + ic.T)
    return 0.5 * np.trace(ic) * np.eye(3) - ic


def _origin_from_sigma(link: LinkInertia, sigma: np.ndarray) -> np.ndarray:
    ic = np.trace(sigma) * np.eye(3) - sigma
    io = inertia_about_origin(link.M, link.com, ic)
    return 0.5 * (io + io.T)


def _keep_exact(link: LinkInertia, io_new: np.ndarray, tol: float = 1e-15) -> np.ndarray:
    """Keep published entries exactly where the change is round-off."""
    io_old = link.inertia_origin
    same = np.abs(io_new - io_old) < tol
    out = io_new.copy()
    out[same] = io_old[same]
    return out


def repair_link(link: LinkInertia, epsilon: float = 1e-5) -> LinkInertia:
    """The nearest consistent link (Σ_c eigenvalues clipped to ``epsilon`` [kg·m²], Frobenius
    norm); M and c kept. A consistent link, or a massless one (it has no centre of mass to keep;
    the consistency report still flags it), is returned unchanged."""
    if link.M <= 0 or check_link(link).consistent:
        return link
    w, v = np.linalg.eigh(_sigma_com(link))
    sigma_new = (v * np.maximum(w, epsilon)) @ v.T
    return link.with_inertia_origin(_keep_exact(link, _origin_from_sigma(link, sigma_new)))


def mass_matrix_inertia_regressor(description: RobotDescription, qs: np.ndarray) -> np.ndarray:
    """∂A/∂(inertia about the origin), shape (S, nq, nq, nq_links, 6) with the parameters in the
    order XX XY XZ YY YZ ZZ of each link: A(q) is linear in them (Pinocchio's joint torque
    regressor at q̇ = 0, q̈ = e_i, without gravity, gives column i of A)."""
    import pinocchio as pin

    from trocar.robot.robot import build_model as build_pinocchio_model

    model = build_pinocchio_model(description)
    model.gravity = pin.Motion.Zero()
    data = model.createData()
    n = model.nv
    zero = np.zeros(n)
    out = np.empty((len(qs), n, n, n, 6))
    cols = (10 * np.arange(n)[:, None] + _PIN_COLUMNS[None, :]).ravel()
    for s, q in enumerate(qs):
        for i in range(n):
            e = np.zeros(n)
            e[i] = 1.0
            Y = pin.computeJointTorqueRegressor(model, data, q, zero, e)
            out[s, :, i] = Y[:, cols].reshape(n, n, 6)
    return out


# symmetric basis of 3×3 matrices in the order (00, 01, 02, 11, 12, 22)
def _symmetric_basis() -> np.ndarray:
    basis = []
    for i, j in _INERTIA_INDEX:
        E = np.zeros((3, 3))
        E[i, j] = E[j, i] = 1.0
        basis.append(E)
    return np.array(basis)


_BASIS = _symmetric_basis()
# Δ(inertia) = tr(ΔΣ) 1 − ΔΣ, in the same order: a fixed linear map of the 6 entries
_SIGMA_TO_INERTIA = np.array([_inertia_vector(np.trace(E) * np.eye(3) - E) for E in _BASIS]).T


def _sym3(x: np.ndarray) -> np.ndarray:
    return np.einsum("k,kij->ij", x, _BASIS)


def _barrier_qp(
    Q: np.ndarray, x_ref: np.ndarray, x_start: np.ndarray, epsilon: float, gap: float = 1e-16
) -> np.ndarray:
    """min (x − x_ref)ᵀ Q (x − x_ref) subject to Σ_k(x) ⪰ ε 1 for each block of 6 entries.

    A convex quadratic over positive semidefinite cones: log-det barrier and damped Newton steps
    (Boyd & Vandenberghe, Convex Optimization, §11.3), from the strictly feasible ``x_start``,
    until the duality gap 3·(blocks)/t is below ``gap`` [objective units]. Deterministic, and
    affine invariant, so the tiny regularisation that makes Q ill-conditioned does not slow it.
    """
    nb = len(x_ref) // 6
    m = 3.0 * nb

    eye = epsilon * np.eye(3)

    def barrier(
        x: np.ndarray, derivatives: bool = True
    ) -> tuple[float, np.ndarray | None, np.ndarray | None]:
        S = np.einsum("bk,kij->bij", x.reshape(nb, 6), _BASIS) - eye
        w, v = np.linalg.eigh(S)
        if w[:, 0].min() <= 0:
            return math.inf, None, None
        val = -float(np.log(w).sum())
        if not derivatives:
            return val, None, None
        Si = np.einsum("bij,bj,bkj->bik", v, 1.0 / w, v)
        grad = -np.einsum("bij,kij->bk", Si, _BASIS).ravel()
        SEi = np.einsum("bij,kjl->bkil", Si, _BASIS)  # S⁻¹ E_k per block
        blocks = np.einsum("bpij,bqji->bpq", SEi, SEi)
        hess = np.zeros((6 * nb, 6 * nb))
        for k in range(nb):
            hess[6 * k : 6 * k + 6, 6 * k : 6 * k + 6] = blocks[k]
        return val, grad, hess

    def objective(x: np.ndarray) -> float:
        d = x - x_ref
        return float(d @ Q @ d)

    x = x_start.copy()
    t = m / max(objective(x), 1e-300)
    while True:
        for _ in range(50):  # centering
            val, bg, bh = barrier(x)
            if bg is None or bh is None:  # x_start is strictly feasible, the line search keeps it
                raise RuntimeError("barrier QP: the iterate left the strictly feasible set")
            grad = 2.0 * t * Q @ (x - x_ref) + bg
            hess = 2.0 * t * Q + bh
            step = -np.linalg.solve(hess, grad)
            decrement = float(-grad @ step)
            if decrement < 1e-10:
                break
            f0 = t * objective(x) + val
            s = 1.0
            while s > 1e-9:
                xn = x + s * step
                fn = t * objective(xn) + barrier(xn, derivatives=False)[0]
                if fn <= f0 - 0.25 * s * decrement:
                    break
                s *= 0.5
            else:
                break  # no more progress in double precision: as centred as it gets
            x = xn
        if m / t < gap:
            return x
        t *= 10.0


def _repair_mass_matrix(
    description: RobotDescription,
    epsilon: float,
    samples: int,
    seed: int,
    regularization: float,
) -> list[LinkInertia]:
    """Minimise mean_s ‖A_repaired(q_s) − A_published(q_s)‖_F² + regularization·‖Δπ‖² over the
    inertia tensors π of the inconsistent links, subject to Σ_c ⪰ ε 1 on each. With the masses and
    centres of mass kept, Δπ = tr(ΔΣ_c) 1 − ΔΣ_c is linear in Σ_c and A is linear in π: a convex
    problem, solved to its global optimum (``_barrier_qp``)."""
    links = [j.inertia for j in description.joints]
    todo = [k for k, link in enumerate(links) if link.M > 0 and not check_link(link).consistent]
    if not todo:
        return links
    qs = sample_configurations(description, samples, seed)
    T = mass_matrix_inertia_regressor(description, qs)[:, :, :, todo, :]
    Y = T.reshape(-1, 6 * len(todo))
    H = Y.T @ Y / samples + regularization * np.eye(Y.shape[1])  # in Δπ
    B = np.kron(np.eye(len(todo)), _SIGMA_TO_INERTIA)  # Δπ = B ΔΣ
    Q = B.T @ H @ B / regularization  # unit weight on ‖Δπ‖²: the gap is in [kg·m²]²
    x_ref = np.concatenate([_inertia_vector(_sigma_com(links[k])) for k in todo])
    x_start = []
    for k in todo:  # the nearest consistent Σ_c, pushed strictly inside
        w, v = np.linalg.eigh(_sigma_com(links[k]))
        w = np.maximum(w, epsilon) + 1e-2 * max(float(np.abs(w).max()), epsilon)
        x_start.append(_inertia_vector((v * w) @ v.T))
    x = _barrier_qp(Q, x_ref, np.concatenate(x_start), epsilon)
    out = list(links)
    for m, k in enumerate(todo):
        io = _origin_from_sigma(links[k], _sym3(x[6 * m : 6 * m + 6]))
        cleaned = links[k].with_inertia_origin(_keep_exact(links[k], io, tol=1e-10))
        fixed = links[k].with_inertia_origin(io)
        out[k] = cleaned if check_link(cleaned).consistent else fixed
    return out


def repair_inertias(
    description: RobotDescription,
    epsilon: float = 1e-5,
    *,
    method: str = "mass-matrix",
    samples: int = 64,
    seed: int = 1,
    regularization: float = 1e-6,
    measure_samples: int = 200,
) -> RepairReport:
    """Repair every inconsistent link, keeping every mass and centre of mass; consistent links
    are left as they are. Nothing is silent: the returned description lists the change in
    ``modifications`` and the report holds the per-link changes and the measured change of A, b, g.

    ``method="mass-matrix"`` (default) chooses, over the inconsistent links together, the
    consistent inertias (Σ_c = L Lᵀ + ε 1) whose A(q) is closest to the published one at
    ``samples`` configurations (``seed``) within the joint limits, plus ``regularization`` ×
    ‖Δ inertia‖² [kg·m²]² so that the parameters that do not act on A (XX2 of a link that only
    turns about z ...) change as little as possible, deterministically. ``method="nearest"`` clips
    the eigenvalues of each Σ_c (nearest in the Frobenius norm, blind to which parameters act).
    ``epsilon`` [kg·m²] is the margin kept inside the consistent set (Σ_c ⪰ ε 1, so every principal
    moment and triangle slack of I_c is >= 2ε) so that MuJoCo accepts the bodies.
    ``measure_samples`` configurations (seed 0) measure the change (0 skips it).
    """
    if method not in REPAIR_METHODS:
        raise ConfigurationError(
            f"repair method {method!r} unknown; choose one of {list(REPAIR_METHODS)}"
        )
    epsilon = number(epsilon, "repair epsilon [kg·m²]", positive=True)
    if method == "mass-matrix" and samples < 1:
        raise ConfigurationError(f"repair samples must be >= 1, got {samples}")
    return _repair_cached(
        description, float(epsilon), method, int(samples), int(seed), float(regularization),
        int(measure_samples),
    )  # fmt: skip


@functools.lru_cache(maxsize=32)
def _repair_cached(
    description: RobotDescription,
    epsilon: float,
    method: str,
    samples: int,
    seed: int,
    regularization: float,
    measure_samples: int,
) -> RepairReport:
    """``repair_inertias`` after validation; deterministic, so cached per (immutable) description
    (plants and exports rebuild the same repair many times)."""
    if method == "nearest":
        new_links = [repair_link(j.inertia, epsilon) for j in description.joints]
        fit_samples = 0
    else:
        new_links = _repair_mass_matrix(description, epsilon, samples, seed, regularization)
        fit_samples = samples
    changes = []
    for k, (joint, fixed) in enumerate(zip(description.joints, new_links, strict=True)):
        delta = fixed.inertia_origin - joint.inertia.inertia_origin
        if np.any(delta != 0):
            before = check_link(joint.inertia, k + 1, joint.name)
            after = check_link(fixed, k + 1, joint.name)
            for a in (delta, before.com, before.inertia_com, before.principal_moments,
                      after.com, after.inertia_com, after.principal_moments):  # fmt: skip
                a.flags.writeable = False  # the report is cached and shared
            changes.append(LinkRepair(k + 1, joint.name, before, after, delta))
    if not changes:
        return RepairReport(description, (), epsilon, method=method, fit_samples=fit_samples)
    names = ", ".join(f"link {c.link}" for c in changes)
    repaired = description.with_inertias(
        new_links,
        f"inertia repaired for physical consistency ({names}; method {method}; "
        f"Σ_c ⪰ {epsilon:g} kg·m²; masses and centres of mass kept)",
    )
    report = RepairReport(repaired, tuple(changes), epsilon, method=method, fit_samples=fit_samples)
    if measure_samples:
        report = measure_mass_matrix_change(description, report, samples=measure_samples)
    return report


def measure_mass_matrix_change(
    published: RobotDescription, repaired: RepairReport, samples: int = 200, seed: int = 0
) -> RepairReport:
    """``repaired`` with ``mass_matrix_change``, ``mass_matrix_change_diag`` and ``change`` filled:
    the change of A(q) (and b, g) from ``published`` to ``repaired.description`` at ``samples``
    seeded configurations within the joint limits (see ``model_change``)."""
    c = model_change(published, repaired.description, samples=samples, seed=seed)
    c.mass_matrix_diag.flags.writeable = False
    return replace(
        repaired,
        mass_matrix_change=c.mass_matrix,
        mass_matrix_change_diag=c.mass_matrix_diag,
        change=c,
    )


def sample_configurations(description: RobotDescription, n: int, seed: int = 0) -> np.ndarray:
    """``n`` configurations drawn uniformly within the joint limits (n × nq) [m, rad]."""
    rng = np.random.default_rng(seed)
    return rng.uniform(description.q_min, description.q_max, size=(n, description.nq))
