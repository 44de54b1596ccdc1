"""Physical consistency and repair of the inertial parameters.

References: hand computations from the paper's numbers, solid boxes built by hand, MuJoCo's
compiler (which refuses inconsistent bodies) and Pinocchio's CRBA on the repaired models.
"""

from __future__ import annotations

import dataclasses
import math

import mujoco
import numpy as np
import pinocchio as pin
import pytest

import trocar
from tests.robot.conftest import BOXES
from trocar.errors import ConfigurationError
from trocar.robot.description import LinkInertia
from trocar.robot.inertia import (
    check_description,
    check_link,
    inertia_about_com,
    inertia_about_origin,
    mass_matrix_definiteness,
    mass_matrix_inertia_regressor,
    measure_mass_matrix_change,
    model_change,
    repair_inertias,
    sample_configurations,
)

EPS = 1e-5
# the paper's Fig. 5, link 2
M2, MX2, ZZ2 = 7.726, 1.684, 0.359
CX2 = MX2 / M2


def _mujoco_accepts(link: LinkInertia) -> bool:
    """Does MuJoCo's compiler accept a body with this link's mass, com and I_c?"""
    ic = inertia_about_com(link)
    full = " ".join(
        repr(float(v)) for v in (ic[0, 0], ic[1, 1], ic[2, 2], ic[0, 1], ic[0, 2], ic[1, 2])
    )
    com = " ".join(repr(float(v)) for v in link.com)
    xml = (
        "<mujoco><worldbody><body><joint type='ball'/>"
        f"<inertial pos='{com}' mass='{link.M!r}' fullinertia='{full}'/>"
        "</body></worldbody></mujoco>"
    )
    try:
        mujoco.MjModel.from_xml_string(xml)
    except ValueError:
        return False
    return True


def _mass_matrices(description, qs):
    robot = trocar.load_robot(description)
    return np.array([robot.mass_matrix(q) for q in qs])


# -- the consistency check ---------------------------------------------------------------------


def test_d2m2_link2_inertia_about_com_by_hand(d2m2):
    # I_c = I_O − M(|c|² 1 − c cᵀ) with c = (MX2/M2, 0, 0): only the yy and zz entries change
    expected = np.diag([0.0, -M2 * CX2**2, ZZ2 - M2 * CX2**2])
    link = d2m2.joints[1].inertia
    np.testing.assert_allclose(inertia_about_com(link), expected, atol=1e-15)
    c = check_link(link, 2, "q2")
    assert not c.consistent
    np.testing.assert_allclose(c.principal_moments, np.sort(np.diag(expected)), atol=1e-15)
    assert c.principal_moments[0] == pytest.approx(-0.36706, abs=1e-5)
    assert c.principal_moments[1] == pytest.approx(-0.00806, abs=1e-5)
    # sorted moments e0 <= e1 <= e2: the worst triangle slack is e0 + e1 − e2
    assert c.triangle_slack == pytest.approx(-M2 * CX2**2 + ZZ2 - M2 * CX2**2, abs=1e-14)
    assert "link 2 (q2): INCONSISTENT" in c.describe()


def test_d2m2_which_links_fail(d2m2):
    checks = check_description(d2m2)
    # link 1 has I_c = 0 (a point mass), links 2-5 have negative principal moments
    assert [c.consistent for c in checks] == [False] * 5
    assert np.all(checks[0].principal_moments == 0)
    for c in checks[1:]:
        assert c.principal_moments[0] < 0


def test_consistent_box_link_passes(d2m2, box_d2m2):
    for k, (joint, size) in enumerate(zip(box_d2m2.joints, BOXES, strict=True)):
        a, b, c = size
        m = joint.inertia.M
        box = np.sort(m / 12 * np.array([b * b + c * c, a * a + c * c, a * a + b * b]))
        check = check_link(joint.inertia, k + 1, joint.name)
        assert check.consistent
        assert check.margin > 0
        np.testing.assert_allclose(check.principal_moments, box, rtol=1e-10, atol=1e-13)
        assert _mujoco_accepts(joint.inertia)


def test_triangle_inequality_alone_is_caught():
    # I_c = diag(1, 1, 2.5) is positive definite but 1 + 1 < 2.5: no mass distribution has it
    link = LinkInertia(XX=1.0, YY=1.0, ZZ=2.5, M=2.0)
    c = check_link(link)
    assert np.all(c.principal_moments > 0)
    assert c.triangle_slack == pytest.approx(-0.5)
    assert not c.consistent
    assert "triangle inequality broken by 0.5" in c.describe()
    assert not _mujoco_accepts(link)
    assert _mujoco_accepts(dataclasses.replace(link, ZZ=1.9))


# -- the repair --------------------------------------------------------------------------------


@pytest.mark.parametrize("which", ["repair_mass_matrix", "repair_nearest"])
def test_repair_yields_consistent_links_mujoco_accepts(request, d2m2, which):
    report = request.getfixturevalue(which)
    assert report.changed and len(report.links) == 5
    for k, joint in enumerate(report.description.joints):
        assert not _mujoco_accepts(d2m2.joints[k].inertia)
        assert _mujoco_accepts(joint.inertia), f"MuJoCo refuses repaired link {k + 1}"
        ic = inertia_about_com(joint.inertia)
        w = np.linalg.eigvalsh(0.5 * (ic + ic.T))
        assert w[0] >= 2 * EPS * (1 - 1e-6)  # Σ_c ⪰ ε 1  ⇒  every moment >= 2ε
        assert w[0] + w[1] - w[2] >= 2 * EPS * (1 - 1e-6)  # and every triangle slack >= 2ε
    assert report.description.modifications[-1].startswith("inertia repaired")


@pytest.mark.parametrize("which", ["repair_mass_matrix", "repair_nearest"])
def test_repair_keeps_mass_com_rotor_friction(request, d2m2, which):
    report = request.getfixturevalue(which)
    for old, new in zip(d2m2.joints, report.description.joints, strict=True):
        for key in ("M", "MX", "MY", "MZ", "IA", "FV", "FS"):
            assert getattr(new.inertia, key) == getattr(old.inertia, key), key
    # g does not depend on the inertia tensor: unchanged
    assert report.change.gravity_abs < 1e-12


def test_link2_repair_changes_zz2_by_what_is_needed(d2m2, repair_mass_matrix, repair_nearest):
    # link 2 only turns about z: of its inertia only ZZ2 acts, and consistency needs
    # I_c,zz = ZZ2 − M2 cx² >= 2ε, i.e. ZZ2 up by M2 cx² − ZZ2 + 2ε ≈ 0.00807 kg·m²
    needed = M2 * CX2**2 - ZZ2 + 2 * EPS
    new = repair_mass_matrix.description.joints[1].inertia
    assert new.ZZ - ZZ2 == pytest.approx(needed, abs=1e-8)
    nearest = repair_nearest.description.joints[1].inertia
    assert nearest.ZZ - ZZ2 > 20 * needed  # the Frobenius projection: +0.19


def test_repair_changes_a_less_than_the_frobenius_projection(
    d2m2, repair_mass_matrix, repair_nearest
):
    # measured with Pinocchio's CRBA at configurations the repair was not fitted on
    qs = sample_configurations(d2m2, 40, seed=7)
    A0 = _mass_matrices(d2m2, qs)
    dA_mm = _mass_matrices(repair_mass_matrix.description, qs) - A0
    dA_fro = _mass_matrices(repair_nearest.description, qs) - A0
    assert np.sum(dA_mm**2) < 0.1 * np.sum(dA_fro**2)
    rel = lambda dA: np.max(np.linalg.norm(dA, 2, axis=(1, 2)) / np.linalg.norm(A0, 2, axis=(1, 2)))  # noqa: E731
    assert rel(dA_mm) < rel(dA_fro)
    assert repair_mass_matrix.mass_matrix_change < repair_nearest.mass_matrix_change
    assert np.all(
        repair_mass_matrix.mass_matrix_change_diag <= repair_nearest.mass_matrix_change_diag + 1e-12
    )
    assert repair_mass_matrix.mass_matrix_change == pytest.approx(rel(dA_mm), rel=0.5)


def test_repair_is_optimal_among_feasible_perturbations(d2m2, repair_mass_matrix):
    # no consistent perturbation of the repaired tensors reduces the fitted ΔA objective:
    # ΔΣ_c symmetric (PSD, or of any sign when it stays consistent), ΔI = tr(ΔΣ) 1 − ΔΣ
    qs = sample_configurations(d2m2, 64, seed=1)  # the repair's fit samples
    A0 = _mass_matrices(d2m2, qs)
    best = np.sum((_mass_matrices(repair_mass_matrix.description, qs) - A0) ** 2)
    rng = np.random.default_rng(3)
    tried = 0
    for n in range(12):
        links = []
        for joint in repair_mass_matrix.description.joints:
            W = rng.normal(size=(3, 3)) * 3e-3
            S = W @ W.T if n % 2 == 0 else 1e-3 * (W + W.T)
            dI = np.trace(S) * np.eye(3) - S
            links.append(joint.inertia.with_inertia_origin(joint.inertia.inertia_origin + dI))
        trial = d2m2.with_inertias(links, "test perturbation")
        if not all(c.consistent for c in check_description(trial)):
            continue
        tried += 1
        assert np.sum((_mass_matrices(trial, qs) - A0) ** 2) >= best * (1 - 1e-9)
    assert tried >= 6


@pytest.mark.parametrize("method", ["mass-matrix", "nearest"])
def test_repair_of_a_consistent_robot_changes_nothing(box_d2m2, method, no_warnings):
    report = repair_inertias(box_d2m2, method=method)
    assert not report.changed
    assert report.description == box_d2m2
    assert "nothing changed" in report.summary()


def test_repair_is_deterministic(d2m2, repair_mass_matrix):
    again = repair_inertias(d2m2, measure_samples=0, seed=1, samples=64)
    for a, b in zip(again.description.joints, repair_mass_matrix.description.joints, strict=True):
        np.testing.assert_allclose(a.inertia.inertia_origin, b.inertia.inertia_origin, atol=1e-12)


def test_bad_repair_options_raise():
    d = trocar.load_robot("d2m2").description
    with pytest.raises(ConfigurationError, match="method 'frobenius' unknown"):
        repair_inertias(d, method="frobenius")
    with pytest.raises(ConfigurationError, match="epsilon"):
        repair_inertias(d, epsilon=0.0)


def test_summary_states_the_measured_change(repair_mass_matrix):
    text = repair_mass_matrix.summary()
    assert "mass-matrix" in text
    assert "link 2 (q2): XX+2e-05, YY+0.3671, ZZ+0.008074" in text
    assert f"{repair_mass_matrix.mass_matrix_change:.3%}" in text
    assert "max |ΔA_ii|/A_ii per joint" in text
    assert "Δb" in text and "Δg" in text


# -- measuring the change ----------------------------------------------------------------------


def test_measured_change_of_a_known_shift(d2m2):
    # ZZ2 + δ adds δ to A22 alone (link 2 turns about z0 only): ‖ΔA‖₂ = δ, b and g unchanged
    delta = 0.01
    links = [j.inertia for j in d2m2.joints]
    links[1] = dataclasses.replace(links[1], ZZ=links[1].ZZ + delta)
    shifted = d2m2.with_inertias(links, "test: ZZ2 + 0.01")
    c = model_change(d2m2, shifted, samples=30, seed=0)
    A0 = _mass_matrices(d2m2, sample_configurations(d2m2, 30, seed=0))
    assert c.mass_matrix_abs == pytest.approx(delta, rel=1e-9)
    assert c.mass_matrix == pytest.approx(
        np.max(delta / np.linalg.norm(A0, 2, axis=(1, 2))), rel=1e-9
    )
    np.testing.assert_allclose(
        c.mass_matrix_diag, [0, np.max(delta / A0[:, 1, 1]), 0, 0, 0], atol=1e-12
    )
    assert c.bias_abs < 1e-12 and c.gravity_abs < 1e-12
    report = measure_mass_matrix_change(
        d2m2, repair_inertias(shifted, measure_samples=0), samples=5
    )
    assert report.mass_matrix_change is not None and report.change.samples == 5


def test_mass_matrix_regressor_matches_crba(d2m2, repair_nearest):
    # A(q) is linear in the inertia tensors: ΔA = Y Δπ, Y from Pinocchio's torque regressor,
    # ΔA from two CRBA runs
    qs = sample_configurations(d2m2, 4, seed=5)
    Y = mass_matrix_inertia_regressor(d2m2, qs)
    dpi = np.array(
        [
            [
                r.delta_inertia_origin[i, j]
                for i, j in ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))
            ]
            for r in repair_nearest.links
        ]
    )
    dA = _mass_matrices(repair_nearest.description, qs) - _mass_matrices(d2m2, qs)
    np.testing.assert_allclose(np.einsum("sijkp,kp->sij", Y, dpi), dA, atol=1e-12)


def test_published_mass_matrix_is_positive_definite(d2m2):
    d = mass_matrix_definiteness(d2m2, samples=50)
    assert d.not_positive_definite == 0 and d.min_eigenvalue > 0
    # and the check can fail: a negative rotor-less ZZ3 makes A33 negative
    links = [j.inertia for j in d2m2.joints]
    links[2] = dataclasses.replace(links[2], ZZ=-1.0, IA=0.0)
    bad = mass_matrix_definiteness(d2m2.with_inertias(links, "test: ZZ3 = -1"), samples=50)
    assert bad.not_positive_definite == 50 and bad.min_eigenvalue < 0
    assert math.isfinite(bad.min_eigenvalue)


# -- cross-checks against Pinocchio's pseudo-inertia and log-Cholesky parameters ---------------
_SYMORO_IN_PIN_ORDER = ("M", "MX", "MY", "MZ", "XX", "XY", "YY", "XZ", "YZ", "ZZ")


def _pin_pseudo_inertia(link: LinkInertia) -> np.ndarray:
    """The 4×4 pseudo-inertia J = [[Σ_O, h], [hᵀ, M]] of Pinocchio, from the SYMORO parameters."""
    pi = np.array([getattr(link, k) for k in _SYMORO_IN_PIN_ORDER])
    return pin.PseudoInertia.FromDynamicParameters(pi).toMatrix()


def _random_rotation(rng) -> np.ndarray:
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q = q @ np.diag(np.sign(np.diag(r)))
    return q if np.linalg.det(q) > 0 else -q


def _link_from(mass: float, com: np.ndarray, inertia_com: np.ndarray) -> LinkInertia:
    io = inertia_about_origin(mass, com, inertia_com)
    link = LinkInertia(MX=mass * com[0], MY=mass * com[1], MZ=mass * com[2], M=mass)
    return link.with_inertia_origin(io)


def _random_bodies(seed: int, n: int) -> list[LinkInertia]:
    """Half of them real mass distributions (point clouds: consistent), half with principal moments
    drawn at random around the triangle inequality and the positivity limits (often inconsistent),
    each at a random orientation and centre of mass, plus D2M2's published links (inconsistent)."""
    rng = np.random.default_rng(seed)
    out = []
    for k in range(n):
        mass = rng.uniform(0.1, 10.0)
        com = rng.normal(scale=0.2, size=3)
        R = _random_rotation(rng)
        if k % 2 == 0:
            pts = rng.normal(scale=rng.uniform(0.01, 0.3, size=3), size=(20, 3))
            pts -= pts.mean(axis=0)
            sigma = mass / len(pts) * pts.T @ pts
            ic = np.trace(sigma) * np.eye(3) - sigma
        else:
            moments = rng.uniform(-0.2, 1.0, size=3)
            moments[2] = moments[0] + moments[1] + rng.uniform(-0.3, 0.3)  # near the triangle
            ic = R @ np.diag(rng.permutation(moments)) @ R.T
        out.append(_link_from(mass, com, R @ ic @ R.T if k % 2 == 0 else ic))
    return out + [j.inertia for j in trocar.load_robot("d2m2").description.joints]


def test_consistency_is_a_positive_definite_pseudo_inertia():
    """Wensing et al.: a body is physically consistent exactly when its pseudo-inertia J is
    positive definite. trocar's check (principal moments of I_c and triangle slack, which it
    reports) agrees with Pinocchio's J on real and deliberately inconsistent bodies."""
    bodies = _random_bodies(seed=3, n=400)
    verdicts = []
    for link in bodies:
        c = check_link(link)
        if abs(c.margin) < 1e-9:  # on the boundary to round-off: either answer is right
            continue
        pd = bool(np.linalg.eigvalsh(_pin_pseudo_inertia(link))[0] > 0)
        assert c.consistent == pd, c.describe()
        verdicts.append(pd)
    assert 100 < sum(verdicts) < len(verdicts) - 100  # both kinds, many of each


def test_sigma_about_the_centre_of_mass_matches_pinocchio(d2m2, repair_mass_matrix):
    """The Σ_c the repair works on is the Schur complement of Pinocchio's pseudo-inertia,
    Σ_O − h hᵀ / M; after the repair it is ⪰ ε 1 (so J is positive definite)."""
    from trocar.robot.inertia import _sigma_com

    for link in _random_bodies(seed=4, n=50) + [j.inertia for j in d2m2.joints]:
        J = _pin_pseudo_inertia(link)
        schur = J[:3, :3] - np.outer(J[:3, 3], J[:3, 3]) / J[3, 3]
        np.testing.assert_allclose(_sigma_com(link), schur, rtol=0, atol=1e-12)
    for joint in repair_mass_matrix.description.joints:
        J = _pin_pseudo_inertia(joint.inertia)
        assert np.linalg.eigvalsh(J)[0] > 0
        assert np.linalg.eigvalsh(_sigma_com(joint.inertia))[0] >= EPS * (1 - 1e-6)


def test_every_log_cholesky_value_passes_trocars_check():
    """Pinocchio's log-Cholesky parameters (what identification fits) give consistent bodies
    only: trocar's check accepts every one, and their pseudo-inertia is the one trocar's
    parameters give."""
    rng = np.random.default_rng(5)
    for _ in range(200):
        theta = rng.normal(scale=0.5, size=10)
        lc = pin.LogCholeskyParameters(theta)
        link = LinkInertia(**dict(zip(_SYMORO_IN_PIN_ORDER, lc.toDynamicParameters(), strict=True)))
        assert check_link(link).consistent
        np.testing.assert_allclose(
            _pin_pseudo_inertia(link), lc.toPseudoInertia().toMatrix(), rtol=1e-12, atol=1e-14
        )


def test_log_cholesky_round_trip_against_pinocchio():
    """Pinocchio maps log-Cholesky parameters to a body and gives no inverse; identification's
    inverse (a small least squares), then Pinocchio's map, gives the body back."""
    from trocar.identification.estimate import _INERTIAL, _log_cholesky_start

    bodies = [b for b in _random_bodies(seed=6, n=40) if check_link(b).margin > 1e-6]
    assert len(bodies) > 20
    for link in bodies:
        theta = _log_cholesky_start(np.array([getattr(link, k) for k in _INERTIAL]))
        back = pin.LogCholeskyParameters(theta).toDynamicParameters()
        expected = np.array([getattr(link, k) for k in _SYMORO_IN_PIN_ORDER])
        np.testing.assert_allclose(back, expected, rtol=1e-9, atol=1e-12)


def test_a_flat_body_is_consistent_though_its_pseudo_inertia_is_singular():
    """The boundary rule ``check_link`` keeps: a flat body (I_zz = I_xx + I_yy, all its mass in a
    plane) is a real body, MuJoCo accepts it; its pseudo-inertia is singular, not positive
    definite. A body past that boundary is refused by all three."""
    flat = LinkInertia(XX=1.0, YY=1.0, ZZ=2.0, M=2.0)
    assert check_link(flat).consistent and _mujoco_accepts(flat)
    assert np.linalg.eigvalsh(_pin_pseudo_inertia(flat))[0] == pytest.approx(0.0, abs=1e-12)
    beyond = dataclasses.replace(flat, ZZ=2.0 + 1e-6)
    assert not check_link(beyond).consistent and not _mujoco_accepts(beyond)
    assert np.linalg.eigvalsh(_pin_pseudo_inertia(beyond))[0] < 0
