"""The parameters of one run: ``RunConfig``, declared once.

``RunConfig`` names everything a run depends on (robot, path, law and gains, plant, noise, model
mismatch, trocar motion, seed). Each field declares its unit, check, command-line flag and role in
a sweep file in its metadata (``trocar.run_schema``): ``trocar run``, ``trocar serve`` and sweep
files derive their options from it. ``trocar.experiment.run_experiment`` runs one.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from trocar.errors import ConfigurationError
from trocar.run_schema import (
    BOOLEAN,
    COUNT,
    FACTORS,
    NON_NEGATIVE,
    OBSERVER_RATE,
    OPTIONS,
    POINT,
    POSITIVE,
    REAL,
    TEXT,
    UNSET,
    Choice,
    Flag,
    check_declared,
    declare,
    declared,
    non_default,
)

NOISE_CONDITIONS = ("ideal", "noisy", "noisy+filter")
"""ideal: true state; noisy: the reference encoders, finite-difference velocity; noisy+filter: the same
with a low-pass filter on the velocity (``filter_cutoff_hz``)."""
PLANTS = ("pinocchio", "mujoco")
COMPILED_PLANT = "fast-chain"
"""The name ``trocar serve`` gives the compiled RK4 twin of the 'pinocchio' plant
(``trocar.fast.plant.FastChainPlant``): ``RunConfig(plant="pinocchio", fast=True)`` builds it."""
TROCAR_MOTIONS = ("fixed", "breathing", "step")
DEFAULT_FILTER_HZ = 50.0
"""Default cut-off of the velocity filter [Hz] for the 'noisy+filter' condition."""
DEFAULT_OBSERVER_CUTOFF_HZ = 2.0
"""Default cut-off of the low-pass on the observer's estimated model error [Hz]."""

_IN_SWEEP = "sweep"  # a sweep file names it in its [sweep] table, not as a parameter


@dataclass(frozen=True)
class RunConfig:
    """Everything one run depends on. Units SI; see ``run_experiment``. Each field declares its
    unit, check, command-line flag and sweep-file role once (``trocar.run_schema``)."""

    robot: str = field(
        default="d2m2",
        metadata=declare(
            "", TEXT, Flag("--robot", "plant robot: built-in name or robot file"),
            sweep=_IN_SWEEP, sweep_hint="name the robot in [sweep] robot", serve=True,
        ),
    )  # fmt: skip
    """Built-in robot name or robot file path: the PLANT's robot (the truth)."""
    path: str = field(
        default="line",
        metadata=declare(
            "", TEXT, Flag("path", "line, circle, helix, or a CSV waypoint file", nargs="?"),
            sweep=_IN_SWEEP, sweep_hint="list the paths in [sweep] paths",
        ),
    )  # fmt: skip
    """'line', 'circle', 'helix' (reference scenario) or a CSV waypoint file."""
    law: str = field(
        default="decoupling-compensated",
        metadata=declare(
            "", TEXT,
            Flag("--law", "control law, optionally +observer or +dob, or recommended / "
                 "recommended-identified (see --list-laws)"),
            sweep=_IN_SWEEP, sweep_hint="list the laws in [sweep] laws", serve=True,
        ),
    )  # fmt: skip
    """A name of ``trocar.control.registry.law_names()``."""
    law_options: dict = field(
        default_factory=dict,
        metadata=declare(
            "", OPTIONS,
            Flag("--kp", "tip stiffness K_p [1/s²] (paper: 3000)", option="kp", kind=REAL),
            Flag("--kd", "tip damping K_d [1/s] (paper: 25)", option="kd", kind=REAL),
            Flag("--alpha", "posture gain α (< 0; paper: -4600)", option="alpha", kind=REAL),
            Flag("--friction-compensation", "add FV q̇ + FS sign(q̇) to the torque", const=True,
                 option="friction_compensation", kind=BOOLEAN),
            sweep=_IN_SWEEP, sweep_hint="give law options directly by name (for example kp = 3000)",
            serve=True,
        ),
    )  # fmt: skip
    """Gains and options of the law (kp, kd, alpha, friction_compensation, ...)."""
    plant: str = field(
        default="pinocchio",
        metadata=declare(
            "", Choice(options=PLANTS),
            Flag("--plant", "simulated plant: Pinocchio (published parameters, ABA + RK4) or "
                 "MuJoCo (repaired parameters)"),
            serve=True,
        ),
    )  # fmt: skip
    """'pinocchio' (published parameters, ABA + RK4) or 'mujoco' (repaired parameters)."""
    plant_dt: float = field(
        default=1e-4,
        metadata=declare(
            "s", POSITIVE, Flag("--plant-dt", "plant integration step; must divide the period"),
            serve=True, serve_default=1e-3,
        ),
    )  # fmt: skip
    """Plant integration step [s]; must divide ``control_dt``."""
    control_dt: float = field(
        default=1e-3,
        metadata=declare("s", POSITIVE, Flag("--control-dt", "control period"), serve=True),
    )
    """Control period [s] (1 kHz)."""
    noise: str = field(
        default="ideal",
        metadata=declare(
            "", Choice(options=NOISE_CONDITIONS),
            Flag("--noise", "encoder quantization and noise (the reference scenario)",
                 const="noisy"),
            serve=True,
        ),
    )  # fmt: skip
    """One of NOISE_CONDITIONS."""
    filter_cutoff_hz: float = field(
        default=DEFAULT_FILTER_HZ,
        metadata=declare(
            "Hz", POSITIVE,
            Flag("--filter", "low-pass the velocity at HZ (implies --noise)", metavar="HZ",
                 implies=(("noise", "noisy+filter"),)),
            serve=True,
        ),
    )  # fmt: skip
    """Velocity filter cut-off [Hz], used by the 'noisy+filter' condition."""
    seed: int = field(
        default=0, metadata=declare("", COUNT, Flag("--seed", "noise seed"), serve=True)
    )
    """Seed of the measurement noise."""
    mass_scale: float | tuple[float, ...] = field(
        default=1.0,
        metadata=declare(
            "-", FACTORS,
            Flag("--mass-scale", "plant link masses and first moments ÷ the controller's "
                 "(centres of mass kept; the inertias about the link origins follow "
                 "--inertia-scale: give both for a uniformly heavier body)"),
        ),
    )  # fmt: skip
    """Plant link masses (and first moments) = controller's × this (model mismatch) [-]: one
    factor for all links, or a tuple of one factor per link."""
    inertia_scale: float | tuple[float, ...] = field(
        default=1.0,
        metadata=declare(
            "-", FACTORS,
            Flag("--inertia-scale", "plant link inertias about their origins ÷ the controller's"),
        ),
    )  # fmt: skip
    """Plant link inertias = controller's × this (model mismatch) [-]: scalar or one per link."""
    noise_sigma_scale: float = field(
        default=1.0,
        metadata=declare(
            "-", NON_NEGATIVE,
            Flag("--noise-sigma-scale", "encoder noise σ = the reference one × this (0: "
                 "quantization only)"),
            serve=True,
        ),
    )  # fmt: skip
    """Position-noise standard deviation of the noisy conditions = the reference one (1e-4 rad revolute,
    1e-5 m prismatic) × this [-] (0: quantization only)."""
    controller_robot: str | None = field(
        default=None,
        metadata=declare(
            "", TEXT, Flag("--controller-robot", "controller's robot file, if it differs"),
            none="the plant's robot",
        ),
    )  # fmt: skip
    """The controller's robot file when it differs from the plant's (None: the same)."""
    model_error_seed: int | None = field(
        default=None,
        metadata=declare(
            "", COUNT,
            Flag("--model-error-seed", "draw a random per-link model error of the plant from "
                 "this seed", metavar="N"),
            none="no model error", added_later=True,
        ),
    )  # fmt: skip
    """Draw a random per-link model error of the PLANT from this seed (None: none): each link's
    mass, first moments and inertia about the centre of mass ±20 %, friction ±50 %, independently
    (``trocar.robot.robot.perturbed_description``: around the nearest consistent
    repair when the robot file is inconsistent, as the published D2M2). The controller keeps its
    model; ``mass_scale`` / ``inertia_scale`` apply on top."""
    trocar: tuple[float, float, float] | None = field(
        default=None,
        metadata=declare(
            "m", POINT, Flag("--trocar", "trocar point", metavar=("X", "Y", "Z"), nargs=3),
            none="the scenario's", sweep="fixed",
            sweep_hint="sweep the trocar with trocar_offset_x/_y/_z [m]",
        ),
    )  # fmt: skip
    """Trocar point [m] overriding the scenario's (the paths, placed relative to the trocar,
    move with it)."""
    trocar_depth: float = field(
        default=0.0,
        metadata=declare(
            "m", REAL,
            Flag("--trocar-depth", "raise the trocar by this, the paths kept in place (< 0: "
                 "shallower)", metavar="M"),
        ),
    )  # fmt: skip
    """Extra insertion depth [m]: the trocar is raised by this along +z of the base frame while
    the paths stay where they are in the base frame (< 0: shallower)."""
    trocar_motion: str = field(
        default="fixed",
        metadata=declare(
            "",
            Choice(options=TROCAR_MOTIONS),
            Flag(
                "--trocar-motion",
                "trocar motion: fixed, breathing (5 mm, 0.25 Hz) or step (5 mm at 1 s)",
            ),
        ),
    )
    """'fixed', 'breathing' (5 mm, 0.25 Hz, vertical) or 'step' (5 mm sideways at t = 1 s,
    100 ms ramp)."""
    tau_limit: bool = field(
        default=True,
        metadata=declare("", BOOLEAN, Flag("--no-tau-limit", "do not saturate torques")),
    )
    """Saturate torques at the robot file's limits (saturations are counted)."""
    guard_d_limit: float | None = field(
        default=None,
        metadata=declare(
            "m", POSITIVE,
            Flag("--guard", "safe hold when D exceeds MM mm", metavar="MM", factor=1e-3),
            none="no guard",
        ),
    )  # fmt: skip
    """Trocar guard limit [m] (None: no guard)."""
    observer: float | tuple[float, ...] | str | None = field(
        default=None,
        metadata=declare(
            "", OBSERVER_RATE,
            Flag("--observer", "run the law on a model-based Kalman observer (disturbance rate "
                 "[1/s²/√s]; without a value: the observer's tracking-index rule)",
                 metavar="SIGMA_D", nargs="?", const="auto"),
            none="no observer", as_written=True,
        ),
    )  # fmt: skip
    """Run the law on a model-based Kalman observer's estimates (``trocar.control.observer``);
    the value is its disturbance rate σ_d [joint unit/s²/√s], scalar or per joint, or ``"auto"``
    for the observer's default (the same tracking index on every joint); None: no observer."""
    zoh_compensation: bool = field(
        default=False,
        metadata=declare(
            "", BOOLEAN,
            Flag("--zoh-compensation", "evaluate the law at mid-period (cancels the first-order "
                 "zero-order-hold error)"),
        ),
    )  # fmt: skip
    """Evaluate the law at mid-period (``trocar.control.zoh``): cancels the first-order error of
    the zero-order hold."""
    observer_compensation: bool = field(
        default=False,
        metadata=declare(
            "", BOOLEAN,
            Flag("--observer-compensation", "with the observer, also cancel the estimated model "
                 "error (as NAME+dob)"),
        ),
    )  # fmt: skip
    """With the observer, also cancel the estimated model error (−A d̂, a disturbance observer)."""
    observer_tracking_index: float | None = field(
        default=None,
        metadata=declare(
            "-", POSITIVE,
            Flag("--observer-tracking-index", "with --observer (auto): its tracking index "
                 "λ = σ_d T²/σ_m", metavar="LAMBDA"),
            none="DEFAULT_TRACKING_INDEX of trocar.control.observer", as_written=True, added_later=True,
        ),
    )  # fmt: skip
    """With ``observer = "auto"``: the observer's tracking index λ = σ_d T²/σ_m (None: the
    default, ``trocar.control.observer.DEFAULT_TRACKING_INDEX``) [-]."""
    observer_cutoff_hz: float = field(
        default=DEFAULT_OBSERVER_CUTOFF_HZ,
        metadata=declare(
            "Hz", POSITIVE,
            Flag("--observer-cutoff", "with --observer-compensation: low-pass of the estimated "
                 "model error", metavar="HZ"),
            as_written=True, added_later=True,
        ),
    )  # fmt: skip
    """With ``observer_compensation``: cut-off of the low-pass on the estimated model error before
    it is cancelled [Hz]."""
    settle_s: float = field(
        default=0.0,
        metadata=declare(
            "s", NON_NEGATIVE,
            Flag("--settle", "engage the controller S seconds before the path starts; metrics "
                 "over the path (the law variant's: 1 s for recommended)", metavar="S"),
            as_written=True, added_later=True,
        ),
    )  # fmt: skip
    """Engage the controller this long [s] before the path starts: the tip reference is held at
    the path's start for ``settle_s``, then the path runs as usual. A moving trocar's motion is
    shifted by ``settle_s`` too (a step comes ``settle_s`` later; a breathing trocar keeps
    breathing during the settle phase, phase-shifted so the path sees the same breathing as
    without it). The log keeps the settle phase (its time axis starts at the engagement); the
    metrics cover the path only (``t ≥ settle_s``). A whole number of control periods. 0: as in the
    reference scenario, the controller is engaged at the path's start (its engagement transient
    counts)."""
    duration: float | None = field(
        default=None,
        metadata=declare(
            "s", POSITIVE, Flag("--duration", "stop after this much path time (after any --settle)"),
            none="the whole path and its hold",
        ),
    )  # fmt: skip
    """Cap on the path's simulated time [s], after the settle phase (None: the whole path and its
    hold)."""
    check_reachable: bool = field(
        default=True,
        metadata=declare(
            "", BOOLEAN,
            Flag("--no-reachability-check", "skip the check that the whole path is reachable "
                 "before the run"),
        ),
    )  # fmt: skip
    """Before the run, check that the whole path is reachable within the joint limits with the
    instrument through the trocar (``UnreachablePathError`` otherwise)."""
    fast: bool = field(
        default=False,
        metadata=declare(
            "", BOOLEAN, serve=True, serve_default=True,
            internal="the command picks the loop: trocar run --compiled, trocar sweep "
            "--straightforward (both through compiled_config), trocar serve --plant fast-chain",
        ),
    )  # fmt: skip
    """Run through ``trocar.fast.loop.simulate_fast``: the compiled law and the whole loop in one
    compiled call; the 'pinocchio' plant is then ``trocar.fast.plant.FastChainPlant`` (the same
    model and RK4, compiled). The same results to round-off; needs a law with a fast
    implementation (else ``ConfigurationError``); its observer, disturbance and zero-order-hold
    compensation and the trocar guard run compiled too. ``compiled_config`` says whether a
    configuration has a compiled loop."""

    def __post_init__(self) -> None:
        for name in ("mass_scale", "inertia_scale"):
            v = getattr(self, name)
            if isinstance(v, list | tuple | np.ndarray) and _all_numbers(v):
                object.__setattr__(self, name, tuple(float(x) for x in v))  # hashable, JSON-able
        check_declared(self)
        ticks = self.settle_s / self.control_dt
        if abs(ticks - round(ticks)) > 1e-9 * max(1.0, ticks):
            raise ConfigurationError(
                f"settle_s must be a whole number of control periods ({self.control_dt} s), "
                f"got {self.settle_s!r}"
            )
        if self.observer_tracking_index is not None and self.observer != "auto":
            raise ConfigurationError(
                "observer_tracking_index needs observer = 'auto' (a number for observer is its "
                "σ_d already; None runs no observer)"
            )
        if self.observer_cutoff_hz != DEFAULT_OBSERVER_CUTOFF_HZ and not self.observer_compensation:
            raise ConfigurationError(
                "observer_cutoff_hz is the low-pass of the disturbance compensation: it needs "
                "observer_compensation = true"
            )

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)

    def with_options(self, **options: Any) -> RunConfig:
        """A copy with law options merged in."""
        return replace(self, law_options={**self.law_options, **options})

    @property
    def label(self) -> str:
        """A short file-name-safe label: path, law, noise, mismatch."""
        parts = [Path(self.path).stem, self.law, self.noise.replace("+", "-")]
        if self.mass_scale != 1.0 or self.inertia_scale != 1.0:

            def fmt(v: float | tuple[float, ...]) -> str:
                return "x".join(f"{x:g}" for x in v) if isinstance(v, tuple) else f"{v:g}"

            parts.append(f"m{fmt(self.mass_scale)}-i{fmt(self.inertia_scale)}")
        if self.trocar_motion != "fixed":
            parts.append(self.trocar_motion)
        if self.plant != "pinocchio":
            parts.append(self.plant)
        if self.observer is not None:
            parts.append("dob" if self.observer_compensation else "observer")
        if self.zoh_compensation:
            parts.append("zoh")
        if self.settle_s:
            parts.append(f"settle{self.settle_s:g}")
        return "_".join(parts)


def _all_numbers(v: Iterable[Any]) -> bool:
    """Whether every item of ``v`` converts to a float."""
    try:
        return all(isinstance(float(x), float) for x in v)
    except (TypeError, ValueError):
        return False


def served_config(**changes: Any) -> RunConfig:
    """The ``RunConfig`` of ``trocar serve`` by default (the fields' ``serve_default``: a 1 ms
    plant step on the compiled plant), with ``changes``. In a served configuration ``fast`` means
    the compiled plant only: the law's implementation is chosen separately."""
    defaults = {n: p.serve_default for n, p in declared(RunConfig).items()}
    kwargs = {n: v for n, v in defaults.items() if v is not UNSET}
    return RunConfig(**{**kwargs, **changes})


def check_served(config: RunConfig) -> None:
    """``ConfigurationError`` when ``config`` sets a field that ``trocar serve`` does not run."""
    params = declared(RunConfig)
    extra = [n for n in non_default(config) if not params[n].serve]
    if extra:
        served = ", ".join(n for n, p in params.items() if p.serve)
        raise ConfigurationError(
            f"trocar serve does not run {', '.join(extra)} (it runs {served}); leave them at "
            "their defaults"
        )


def plant_name(config: RunConfig) -> str:
    """The plant's name: ``COMPILED_PLANT`` for the compiled twin of the Pinocchio plant."""
    return COMPILED_PLANT if config.plant == "pinocchio" and config.fast else config.plant
