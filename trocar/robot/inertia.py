"""Physical consistency of SYMORO inertial parameters, and an explicit, reported repair.

A rigid body with mass ``M > 0``, centre of mass ``c`` and inertia ``I_c`` about ``c`` is physically
consistent when ``I_c`` is positive definite and its principal moments satisfy the triangle
inequality (``I1 <= I2 + I3`` ...). Equivalently the second moment of the mass distribution about the
centre of mass, ``Σ_c = ½ tr(I_c) 1 − I_c``, is positive semidefinite (Wensing, Kim, Slotine,
"Linear matrix inequalities for physically consistent inertial parameter identification", RA-L
2018). The repair keeps M and c, projects ``Σ_c`` onto ``{Σ ⪰ ε 1}`` (the nearest such matrix in the
Frobenius norm: clip its eigenvalues) and maps back, ``I_c = tr(Σ_c) 1 − Σ_c``. Nothing is ever
repaired silently: every repaired description lists the change in ``modifications``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from trocar.robot.description import LinkInertia, RobotDescription


def inertia_about_com(link: LinkInertia) -> np.ndarray:
    """``I_c = I_O − M (|c|² 1 − c cᵀ)`` [kg·m²]."""
    c = link.com
    return link.inertia_origin - link.M * (float(c @ c) * np.eye(3) - np.outer(c, c))


def inertia_about_origin(mass: float, com: np.ndarray, inertia_com: np.ndarray) -> np.ndarray:
    """Parallel-axis theorem: ``I_O = I_c + M (|c|² 1 − c cᵀ)`` [kg·m²]."""
    c = np.asarray(com, dtype=float)
    return inertia_com + mass * (float(c @ c) * np.eye(3) - np.outer(c, c))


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
            why.append(f"I_c not positive definite (smallest moment {self.principal_moments[0]:+.4g})")
        if self.triangle_slack < 0:
            why.append(f"triangle inequality broken by {-self.triangle_slack:.4g} kg·m²")
        return f"link {self.link} ({self.name}): {state}; principal moments of I_c [{p}] kg·m²" + (
            "; " + "; ".join(why) if why else ""
        )


def check_link(link: LinkInertia, index: int = 0, name: str = "") -> LinkConsistency:
    """Consistency of one link's SYMORO parameters (see module docstring)."""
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

    @property
    def changed(self) -> bool:
        return bool(self.links)

    def summary(self) -> str:
        if not self.links:
            return "repair: every link already consistent, nothing changed"
        lines = [
            f"repair (nearest consistent Σ_c ⪰ {self.epsilon:g} kg·m², mass and centre of mass kept):"
        ]
        for r in self.links:
            d = r.delta_inertia_origin
            entries = ", ".join(
                f"{k}{d[i, j]:+.4g}"
                for k, (i, j) in zip(
                    ("XX", "XY", "XZ", "YY", "YZ", "ZZ"),
                    ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2)),
                    strict=True,
                )
                if abs(d[i, j]) > 0
            )
            lines.append(f"  link {r.link} ({r.name}): {entries} kg·m² (|Δ| = {r.change_norm:.4g})")
        if self.mass_matrix_change is not None:
            lines.append(
                f"  change of A(q): max relative ‖ΔA‖₂/‖A‖₂ = {self.mass_matrix_change:.3%}; "
                "per diagonal entry: "
                + ", ".join(f"{v:.3%}" for v in self.mass_matrix_change_diag)
            )
        return "\n".join(lines)


def repair_link(link: LinkInertia, epsilon: float = 1e-5) -> LinkInertia:
    """The nearest consistent link (Σ_c eigenvalues clipped to ``epsilon``); M and c kept.

    A massless link has no centre of mass to keep and is returned unchanged (the consistency
    report still flags it).
    """
    if link.M <= 0:
        return link
    ic = inertia_about_com(link)
    ic = 0.5 * (ic + ic.T)
    sigma = 0.5 * np.trace(ic) * np.eye(3) - ic
    w, v = np.linalg.eigh(sigma)
    if w.min() >= epsilon:
        return link
    w = np.maximum(w, epsilon)
    sigma_new = (v * w) @ v.T
    ic_new = np.trace(sigma_new) * np.eye(3) - sigma_new
    io_new = inertia_about_origin(link.M, link.com, ic_new)
    # keep exact zeros exact where the change is round-off
    io_new[np.abs(io_new - link.inertia_origin) < 1e-15] = link.inertia_origin[
        np.abs(io_new - link.inertia_origin) < 1e-15
    ]
    return link.with_inertia_origin(0.5 * (io_new + io_new.T))


def repair_inertias(description: RobotDescription, epsilon: float = 1e-5) -> RepairReport:
    """Repair every inconsistent link (see ``repair_link``); returns the new description and the
    per-link changes. ``epsilon`` [kg·m²] is the margin kept inside the consistent set, so that
    engines that test the triangle inequality with a tolerance (MuJoCo) accept the bodies."""
    new_links = []
    changes = []
    for k, joint in enumerate(description.joints):
        before = check_link(joint.inertia, k + 1, joint.name)
        fixed = repair_link(joint.inertia, epsilon)
        new_links.append(fixed)
        delta = fixed.inertia_origin - joint.inertia.inertia_origin
        if np.any(delta != 0):
            after = check_link(fixed, k + 1, joint.name)
            changes.append(LinkRepair(k + 1, joint.name, before, after, delta))
    if not changes:
        return RepairReport(description, (), epsilon)
    names = ", ".join(f"link {c.link}" for c in changes)
    repaired = description.with_inertias(
        new_links, f"inertia repaired for physical consistency ({names}; Σ_c ⪰ {epsilon:g} kg·m²)"
    )
    return RepairReport(repaired, tuple(changes), epsilon)


def sample_configurations(description: RobotDescription, n: int, seed: int = 0) -> np.ndarray:
    """``n`` configurations drawn uniformly within the joint limits (n × nq)."""
    rng = np.random.default_rng(seed)
    return rng.uniform(description.q_min, description.q_max, size=(n, description.nq))
