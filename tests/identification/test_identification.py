"""Identification: each step against an independent reference (Pinocchio's RNEA, the excitation's
analytic derivatives, the truth of a simulated plant), and the file it writes."""

from __future__ import annotations

import numpy as np
import pytest

import trocar
from trocar.errors import ConfigurationError
from trocar.identification import estimate as est
from trocar.identification.collect import Recording
from trocar.identification.excitation import optimise_excitation
from trocar.identification.identify import identify, perturbed_description
from trocar.robot.inertia import check_description
from trocar.symbolic import build
from trocar.symbolic.cache import compiled_model


@pytest.fixture(scope="module")
def d2m2():
    return trocar.load_robot("d2m2")


@pytest.fixture(scope="module")
def d2m2_model(d2m2, tmp_path_factory):
    """The generated model in a cache folder of this test module only (not the user's)."""
    from trocar.symbolic import cache

    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("TROCAR_CACHE", str(tmp_path_factory.mktemp("cache")))
        mp.setattr(cache, "_LOADED", {})
        module, _ = compiled_model(d2m2)
        yield module, build(d2m2)


@pytest.fixture(scope="module")
def excitation(d2m2, d2m2_model):
    module, _ = d2m2_model
    exc, cond = optimise_excitation(d2m2, module, period_s=6.0, harmonics=4, starts=1, maxiter=40)
    return exc, cond


def test_excitation_starts_and_ends_at_rest_within_limits(d2m2, excitation):
    exc, cond = excitation
    t = np.linspace(0.0, exc.period_s, 6001)
    q, qd, qdd = exc.sample(t)
    np.testing.assert_allclose(qd[0], 0.0, atol=1e-12)
    np.testing.assert_allclose(qdd[0], 0.0, atol=1e-12)
    np.testing.assert_allclose(q[-1], q[0], atol=1e-12)  # periodic
    span = d2m2.q_max - d2m2.q_min
    assert np.all(q >= d2m2.q_min + 0.1 * span - 1e-9) and np.all(
        q <= d2m2.q_max - 0.1 * span + 1e-9
    )
    assert np.all(np.abs(qd) <= 0.8 * d2m2.qd_max + 1e-9)
    # the analytic derivatives are those of the positions (central differences)
    h = 1e-5
    qp, _, _ = exc.sample(t[:50] + h)
    qm, _, _ = exc.sample(t[:50] - h)
    np.testing.assert_allclose((qp - qm) / (2 * h), qd[:50], atol=1e-6)
    assert 1.0 < cond < 1e4


def test_fourier_derivatives_of_a_periodic_recording_are_exact(excitation):
    """prepare() on exact positions of the excitation: the series gives q, q̇, q̈ at mid-period
    (the zero-order-hold shift), compared with the analytic ones."""
    exc, _ = excitation
    dt = 1e-3
    t = np.arange(int(exc.period_s / dt)) * dt
    q, _, _ = exc.sample(t)
    rec = Recording(t, q, np.zeros_like(q), dt, 0, np.zeros(q.shape[1]))
    prep = est.prepare(rec, exc.period_s, bins=10, decimate=1)
    q_ref, qd_ref, qdd_ref = exc.sample(t + dt / 2)
    np.testing.assert_allclose(prep.q, q_ref, atol=1e-10)
    np.testing.assert_allclose(prep.qd, qd_ref, atol=1e-8)
    np.testing.assert_allclose(prep.qdd, qdd_ref, atol=1e-6)
    with pytest.raises(ConfigurationError, match="whole number of excitation periods"):
        est.prepare(Recording(t[:-7], q[:-7], q[:-7], dt, 0, np.zeros(5)), exc.period_s)


def test_weighted_least_squares_recovers_exact_base_parameters(d2m2, d2m2_model, excitation):
    """Noise-free torques from Pinocchio's RNEA (+ friction) along the excitation: the base
    parameters come back to 1e-8."""
    module, model = d2m2_model
    exc, _ = excitation
    q, qd, qdd = exc.sample(np.linspace(0, exc.period_s, 400, endpoint=False))
    tau = np.array(
        [
            d2m2.inverse_dynamics(a, b, c, with_friction=True)
            for a, b, c in zip(q, qd, qdd, strict=True)
        ]
    )
    prepared = est.Prepared(q, qd, qdd, tau)
    fit = est.fit_base(est.stack(module, prepared), tau, d2m2.nq)
    K = est.base_map(model)
    truth = K @ est.standard_vector(d2m2.description)
    np.testing.assert_allclose(fit.beta, truth, atol=1e-8 * np.abs(truth).max())
    np.testing.assert_allclose(truth, model.base.values, rtol=1e-12, atol=1e-14)


def test_consistent_fit_reaches_the_base_parameters_of_a_consistent_robot(d2m2, d2m2_model):
    """Exact base parameters of a consistent robot, a different prior: the fit returns
    consistent links whose base parameters match to 1e-6 relative (per parameter scale)."""
    _, model = d2m2_model
    K = est.base_map(model)
    truth_robot = trocar.load_robot(perturbed_description(d2m2, 4))
    beta = K @ est.standard_vector(truth_robot.description)
    fit = est.BaseEstimate(
        beta, np.diag((1e-4 * np.maximum(np.abs(beta), 1e-3)) ** 2), np.ones(5), 1.0
    )
    prior = est.standard_vector(perturbed_description(d2m2, 9))
    pi, info = est.consistent_fit(fit, K, prior, d2m2.nq)
    np.testing.assert_allclose(K @ pi, beta, atol=5e-6 * np.maximum(np.abs(beta), 1e-3).max())
    robot = trocar.load_robot(d2m2.description.with_inertias(
        [type(j.inertia)(**dict(zip(("XX", "XY", "XZ", "YY", "YZ", "ZZ", "MX", "MY", "MZ", "M", "IA", "FV", "FS"), pi[13 * k : 13 * k + 13], strict=True)))
         for k, j in enumerate(d2m2.description.joints)], "test"))  # fmt: skip
    assert all(c.consistent for c in check_description(robot.description))


def test_perturbed_draw_is_reproducible_bounded_and_keeps_consistency(d2m2):
    # the published D2M2 is inconsistent: the draw starts from its repair, recorded first
    assert any("repaired" in m for m in perturbed_description(d2m2, 0).modifications[:-1])
    a = perturbed_description(d2m2, 7)
    b = perturbed_description(d2m2, 7)
    assert a == b and a != perturbed_description(d2m2, 8)
    assert "perturbed: seed 7" in a.modifications[-1]
    assert all(c.consistent for c in check_description(a))
    ref = perturbed_description(d2m2, 7, mass=0.0, first_moment=0.0, inertia=0.0, friction=0.0)
    for j0, j1 in zip(ref.joints, a.joints, strict=True):
        assert 0.8 - 1e-12 <= j1.inertia.M / j0.inertia.M <= 1.2 + 1e-12
        if j0.inertia.FV:
            assert 0.5 - 1e-12 <= j1.inertia.FV / j0.inertia.FV <= 1.5 + 1e-12
    with pytest.raises(ConfigurationError, match="mass"):
        d2m2.description.perturbed(0, mass=1.5)
    with pytest.raises(ConfigurationError, match="seed"):
        d2m2.description.perturbed(-1)


def test_identify_pipeline_on_a_perturbed_plant_writes_a_consistent_robot_file(
    d2m2, d2m2_model, excitation, tmp_path
):
    """The whole pipeline on a drawn plant with the reference encoders: the well-identified base
    parameters within 2 % of the plant's truth, the validation torques within 2 % per joint, a
    file that loads, is consistent and carries the identified base parameters."""
    exc, _ = excitation
    plant = trocar.load_robot(perturbed_description(d2m2, 11))
    result = identify(d2m2, plant, noise=True, seed=3, excitation=exc)  # its own period
    summary = result.summary()
    assert summary["well_identified"] >= 10
    assert summary["worst_relative_error_well_identified"] < 0.02
    assert summary["validation"]["consistent"]["worst_joint"] < 0.02
    assert summary["validation"]["nominal"]["worst_joint"] > 0.05  # the model error was real
    path = tmp_path / "identified.toml"
    path.write_text(result.robot_text)
    identified = trocar.load_robot(path)
    assert all(c.consistent for c in check_description(identified.description))
    _, model = d2m2_model
    K = est.base_map(model)
    np.testing.assert_allclose(
        K @ est.standard_vector(identified.description),
        result.beta_consistent,
        rtol=1e-12,
        atol=1e-12,
    )


def test_identify_refuses_a_plant_with_another_geometry(d2m2, tmp_path):
    panda = trocar.load_robot("panda")
    with pytest.raises(ConfigurationError, match="joints"):
        identify(d2m2, panda)


def test_a_recording_that_excites_nothing_names_the_parameters(d2m2_model):
    """A robot held still: the regressor cannot see the inertias; a clear error, not a
    LinAlgError."""
    module, model = d2m2_model
    q = np.tile(np.array([0.0, 0.3, -0.5, 0.2, 0.1]), (50, 1))
    zeros = np.zeros_like(q)
    prepared = est.Prepared(q, zeros, zeros, zeros)
    with pytest.raises(ConfigurationError, match="does not excite every base parameter"):
        est.fit_base(est.stack(module, prepared), zeros, 5, names=model.base.names)


def test_urdf_inertial_overrides_replace_the_body_and_must_be_complete(tmp_path):
    """What trocar identify writes for a URDF robot: [joints.NAME] with all ten inertial
    parameters replaces the body's; a partial set is refused, naming the joint."""
    import tomllib
    from pathlib import Path

    from trocar.errors import RobotFileError
    from trocar.identification.robot_file import dumps_toml

    panda = trocar.load_robot("panda")
    data = tomllib.loads(Path(panda.description.source).read_text())
    last = panda.description.joints[-1]
    keys = ("XX", "XY", "XZ", "YY", "YZ", "ZZ", "MX", "MY", "MZ", "M")
    new = {k: float(getattr(last.inertia, k)) * (1.1 if k == "M" else 1.0) for k in keys}
    data.setdefault("joints", {})[last.name] = dict(new)
    path = tmp_path / "panda_override.toml"
    path.write_text(dumps_toml(data))
    loaded = trocar.load_robot(path)
    assert loaded.description.joints[-1].inertia.M == pytest.approx(new["M"], rel=1e-15)
    assert loaded.description.joints[-1].inertia.ZZ == pytest.approx(new["ZZ"], rel=1e-15)
    data["joints"][last.name] = {"M": new["M"]}
    path.write_text(dumps_toml(data))
    with pytest.raises(RobotFileError, match=f"joints.{last.name}.*missing"):
        trocar.load_robot(path)
