"""``identify``: excitation, recording, estimation, consistent model, validation, robot file.

The plant robot stands for the real one: the estimation sees only its measured joint positions
and the commanded torques (``trocar.identification.collect``). The nominal robot gives what one
knows beforehand: the geometry (the regressor is generated from it, ``trocar.symbolic``), the
limits, and the prior of the consistent fit. The report compares the estimate with the plant's
true base parameters (known here because the plant is simulated) and predicts the torques of a
second, different excitation (validation).
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from types import ModuleType
from typing import TYPE_CHECKING, Any

import numpy as np

from trocar.errors import ConfigurationError
from trocar.identification import estimate as est
from trocar.identification.collect import record_excitation
from trocar.identification.excitation import FourierExcitation, optimise_excitation
from trocar.identification.robot_file import identified_robot_text
from trocar.robot.robot import Robot, consistent_robot, perturbed_description

if TYPE_CHECKING:
    from trocar.symbolic.generate import SymbolicModel

__all__ = ["WELL_IDENTIFIED", "IdentificationResult", "identify", "perturbed_description"]

WELL_IDENTIFIED = 0.01
"""A base parameter is called well identified when its relative standard deviation is below this
(1 %): the condition of the data allows comparing it with the truth in relative terms."""


@dataclass
class IdentificationResult:
    """What ``identify`` found; ``summary()`` is the JSON report."""

    names: tuple[str, ...]
    beta_wls: np.ndarray
    beta_consistent: np.ndarray
    beta_truth: np.ndarray
    beta_nominal: np.ndarray
    relative_std: np.ndarray
    condition: float
    standard: np.ndarray
    """Consistent standard parameters (13 per link)."""
    validation: dict
    consistent_links: list[bool]
    robot_text: str
    info: dict = field(default_factory=dict)

    def well_identified(self) -> np.ndarray:
        return self.relative_std < WELL_IDENTIFIED

    def summary(self) -> dict:
        good = self.well_identified()
        rel_err = np.abs(self.beta_consistent - self.beta_truth) / np.maximum(
            np.abs(self.beta_truth), 1e-300
        )
        return {
            **self.info,
            "condition_number": self.condition,
            "base_parameters": [
                {
                    "name": n,
                    "wls": float(b),
                    "consistent": float(c),
                    "truth": float(t),
                    "nominal": float(m),
                    "relative_std": float(r) if np.isfinite(r) else None,
                    "well_identified": bool(g),
                }
                for n, b, c, t, m, r, g in zip(
                    self.names,
                    self.beta_wls,
                    self.beta_consistent,
                    self.beta_truth,
                    self.beta_nominal,
                    self.relative_std,
                    good,
                    strict=True,
                )  # fmt: skip
            ],
            "well_identified": int(good.sum()),
            "worst_relative_error_well_identified": float(rel_err[good].max())
            if good.any()
            else None,
            "validation": self.validation,
            "physically_consistent": all(self.consistent_links),
        }


_BUILT: dict[str, SymbolicModel] = {}


def _symbolic_model(robot: Robot, generated: SymbolicModel | None = None) -> SymbolicModel:
    """The ``SymbolicModel`` of ``robot``, built once per process (a campaign identifies many
    plants of one nominal model; building takes seconds)."""
    from trocar.symbolic import build

    key = repr(robot.description)
    if key not in _BUILT:
        _BUILT[key] = generated or build(robot)
    return _BUILT[key]


def _check_same_geometry(model: Robot, plant: Robot) -> None:
    if model.nq != plant.nq:
        raise ConfigurationError(
            f"the plant robot {plant.name!r} has {plant.nq} joints, the nominal {model.name!r} "
            f"{model.nq}: identification needs the same chain"
        )
    rng = np.random.default_rng(0)
    for _ in range(5):
        q = rng.uniform(model.q_min, model.q_max)
        if not np.allclose(model.tip_position(q), plant.tip_position(q), atol=1e-9):
            raise ConfigurationError(
                f"the plant robot {plant.name!r} and the nominal {model.name!r} have different "
                "geometry (tip positions differ): the regressor is the nominal's, identify a "
                "plant with the nominal's kinematics"
            )


def _prior(model: Robot) -> Robot:
    """The nominal parameters, made physically consistent if they are not (the fit's start)."""
    return consistent_robot(model)


def _validation(
    module: ModuleType, prepared: est.Prepared, betas: dict[str, np.ndarray]
) -> dict[str, dict[str, Any]]:
    W = est.stack(module, prepared)
    y = prepared.tau.reshape(-1)
    # a joint that needs no torque at all (none here) would divide by 0: its error is then
    # relative to the largest joint's RMS torque
    rms_tau = np.sqrt(np.mean(prepared.tau**2, axis=0))
    rms_tau = np.maximum(rms_tau, 1e-12 * max(rms_tau.max(), 1e-300))
    out: dict[str, dict[str, Any]] = {}
    for label, beta in betas.items():
        e = (y - W @ beta).reshape(-1, prepared.tau.shape[1])
        per_joint = np.sqrt(np.mean(e**2, axis=0)) / rms_tau
        total = float(np.sqrt(np.mean(e**2)) / np.sqrt(np.mean(prepared.tau**2)))
        out[label] = {
            "total": total,
            "per_joint": per_joint.tolist(),
            "worst_joint": float(per_joint.max()),
        }
    return out


def identify(
    model: Robot,
    plant_robot: Robot,
    *,
    plant: str = "pinocchio",
    noise: bool = True,
    seed: int = 0,
    period_s: float = 10.0,
    periods: int = 1,
    harmonics: int = 5,
    excitation: FourierExcitation | None = None,
    name: str | None = None,
) -> IdentificationResult:
    """Identify ``plant_robot`` (a ``Robot``: the truth) starting from ``model`` (the nominal
    ``Robot``): ``periods`` × ``period_s`` seconds of excitation on the ``plant`` simulator with
    the reference encoders when ``noise``. ``excitation``: reuse one (``FourierExcitation``)
    instead of optimising a new one (the regressor does not depend on the parameters, so one
    excitation serves every plant of the same geometry)."""
    _check_same_geometry(model, plant_robot)
    timings: dict[str, float] = {}
    t0 = time.perf_counter()
    with _timed(timings, "model_s"):
        module, symbolic = _regressor_model(model)
        K = est.base_map(symbolic)
    with _timed(timings, "excitation_s"):
        if excitation is None:
            excitation = _optimised_excitation(model, module, period_s, harmonics, seed)
        period_s, harmonics = excitation.period_s, excitation.harmonics  # a given one's own
    with _timed(timings, "estimate_s"):
        rec = record_excitation(
            excitation, plant_robot, model, duration_s=periods * period_s, plant=plant,
            noise=noise, seed=seed,
        )  # fmt: skip
        fit = _fit_base(module, symbolic, model.nq, est.prepare(rec, excitation.period_s))
    with _timed(timings, "consistent_fit_s"):
        pi, fit_info, repaired = _consistent_fit(fit, K, model)
    beta_c = K @ pi
    beta_nominal = K @ est.standard_vector(model.description)
    val = _validate_on_another_excitation(
        model, module, plant_robot, plant, noise, seed, period_s, harmonics,
        {"wls": fit.beta, "consistent": beta_c, "nominal": beta_nominal},
    )  # fmt: skip
    notes = _notes(model, plant_robot, plant, noise, seed, periods * period_s, fit.condition,
                   repaired=repaired)  # fmt: skip
    text = identified_robot_text(model, pi, name or f"{model.name}-identified", notes)
    consistent_links = _consistent_links(pi, model.nq)
    timings["total_s"] = time.perf_counter() - t0
    info = {
        "nominal": model.name,
        "plant_robot": plant_robot.name,
        "plant": plant,
        "noise": noise,
        "seed": seed,
        "excitation_s": periods * period_s,
        "excitation": excitation.as_dict(),
        "instrument": "free (not through a trocar): run before insertion",
        "saturated_ticks": rec.saturated,
        "tracking_rms": rec.tracking_rms.tolist(),
        "consistent_fit": fit_info,
        "prior_repaired": repaired,
        "timings": timings,
    }
    # MuJoCo simulates the nearest consistent repair of an inconsistent file: that is its truth
    truth = consistent_robot(plant_robot) if plant == "mujoco" else plant_robot
    return IdentificationResult(
        names=symbolic.base.names,
        beta_wls=fit.beta,
        beta_consistent=beta_c,
        beta_truth=K @ est.standard_vector(truth.description),
        beta_nominal=beta_nominal,
        relative_std=fit.relative_std,
        condition=fit.condition,
        standard=pi,
        validation=val,
        consistent_links=consistent_links,
        robot_text=text,
        info=info,
    )


def _regressor_model(model: Robot) -> tuple[ModuleType, SymbolicModel]:
    """The compiled regressor of ``model`` and its symbolic model, checked to agree."""
    from trocar.symbolic.cache import compiled_model

    module, symbolic = compiled_model(model)
    symbolic = _symbolic_model(model, symbolic)
    if tuple(module.BASE_PARAMETER_NAMES) != symbolic.base.names:
        raise ConfigurationError(
            f"the cached model of {model.name!r} ({module.__file__}) has other base parameters "
            "than the generator gives now; delete that folder (it is regenerated)"
        )
    return module, symbolic


@contextmanager
def _timed(timings: dict[str, float], key: str) -> Iterator[None]:
    """Record the wall time of the block [s] as ``timings[key]``."""
    t = time.perf_counter()
    yield
    timings[key] = time.perf_counter() - t


def _consistent_fit(
    fit: est.BaseEstimate, K: np.ndarray, model: Robot
) -> tuple[np.ndarray, dict[str, Any], bool]:
    """The consistent standard parameters of the fit, from the nominal ones (made consistent if
    they are not) as the prior; the fit's report; whether the prior needed that repair."""
    prior_robot = _prior(model)
    pi, info = est.consistent_fit(fit, K, est.standard_vector(prior_robot.description), model.nq)
    return pi, info, prior_robot is not model


def _optimised_excitation(
    model: Robot, module: ModuleType, period_s: float, harmonics: int, seed: int
) -> FourierExcitation:
    """An excitation of ``period_s`` [s] and ``harmonics`` optimised on the base regressor."""
    return optimise_excitation(model, module, period_s=period_s, harmonics=harmonics, seed=seed)[0]


def _fit_base(
    module: ModuleType, symbolic: SymbolicModel, nq: int, prepared: est.Prepared
) -> est.BaseEstimate:
    """Weighted least squares of the base parameters on a prepared recording."""
    W = est.stack(module, prepared)
    return est.fit_base(W, prepared.tau, nq, names=symbolic.base.names)


def _validate_on_another_excitation(
    model: Robot,
    module: ModuleType,
    plant_robot: Robot,
    plant: str,
    noise: bool,
    seed: int,
    period_s: float,
    harmonics: int,
    betas: dict[str, np.ndarray],
) -> dict[str, dict[str, Any]]:
    """The torque prediction errors of ``betas`` on another excitation (another seed, a few
    optimiser steps) of the same plant."""
    val_exc, _ = optimise_excitation(
        model, module, period_s=period_s, harmonics=harmonics, seed=seed + 1000, starts=1,
        maxiter=10,
    )  # fmt: skip
    val_rec = record_excitation(
        val_exc, plant_robot, model, plant=plant, noise=noise, seed=seed + 1000
    )
    return _validation(module, est.prepare(val_rec, val_exc.period_s), betas)


def _notes(
    model: Robot,
    plant_robot: Robot,
    plant: str,
    noise: bool,
    seed: int,
    excitation_s: float,
    condition: float,
    *,
    repaired: bool,
) -> list[str]:
    """The notes of the identified robot file: how it was identified."""
    return [
        f"Identified by trocar identify from {excitation_s:g} s of excitation on the "
        f"{plant!r} plant of {plant_robot.name!r} ({'reference encoders' if noise else 'exact measurements'}), "
        f"seed {seed}; base-regressor condition number {condition:.1f}.",
        "Inertial parameters physically consistent by construction (log-Cholesky fit); the "
        "directions the data cannot see come from the nominal file"
        + (" (its nearest consistent repair)" if repaired else "")
        + ".",
    ]


def _consistent_links(pi: np.ndarray, nq: int) -> list[bool]:
    """Whether each link's 13 standard parameters of ``pi`` are physically consistent."""
    from trocar.robot.description import LinkInertia
    from trocar.robot.inertia import check_link
    from trocar.symbolic.chain import STANDARD

    links = [
        check_link(LinkInertia(**dict(zip(STANDARD, pi[13 * j : 13 * j + 13], strict=True))), j)
        for j in range(nq)
    ]
    return [link.consistent for link in links]
