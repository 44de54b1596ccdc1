"""The control laws by name, for the CLI, the comparison and the logs.

``make_law("decoupling-compensated", robot, alpha=-2000)`` builds a law; ``law_names()`` lists them.
A new law adds one line to ``LAWS`` (or calls ``register_law`` from its own module).
"""

from __future__ import annotations

from collections.abc import Callable
from functools import partial

from trocar.control.augmented import AugmentedTrocarLaw
from trocar.control.damped_posture import DampedPostureLaw
from trocar.control.decoupling import DecouplingLaw
from trocar.control.hierarchical import HierarchicalTrocarLaw
from trocar.control.law import ControlLaw
from trocar.errors import ConfigurationError

__all__ = ["LAWS", "law_names", "make_law", "register_law"]

LawFactory = Callable[..., ControlLaw]

LAWS: dict[str, LawFactory] = {
    # Eq. (15) as printed: Γ_null = α∇φ (null-space gravity and Coriolis not compensated).
    "decoupling-literal": partial(DecouplingLaw, reading="literal"),
    # Eq. (15) with Γ_null = α∇φ + b + g: the null-space acceleration is (I − J̄J) A⁻¹ α∇φ.
    "decoupling-compensated": partial(DecouplingLaw, reading="compensated"),
    # Beyond the paper: the trocar as an operational task, or a better posture law.
    "damped-posture": DampedPostureLaw,
    "hierarchical": HierarchicalTrocarLaw,
    "augmented": AugmentedTrocarLaw,
}
"""Name → factory ``(robot, **options) -> ControlLaw``."""


def register_law(name: str, factory: LawFactory, *, replace: bool = False) -> None:
    """Add a law under ``name``; refuses to overwrite an existing one unless ``replace``."""
    if name in LAWS and not replace:
        raise ConfigurationError(f"a control law named {name!r} is already registered")
    LAWS[name] = factory


def law_names() -> tuple[str, ...]:
    """Names of the registered laws, in registration order (the paper's two first)."""
    return tuple(LAWS)


def make_law(name: str, robot, **options) -> ControlLaw:
    """Build the law ``name`` for ``robot`` (the controller's model) with its ``options``
    (for the decoupling laws: kp, kd, alpha, friction_compensation, tau_limit,
    singularity_damping)."""
    try:
        factory = LAWS[name]
    except KeyError:
        raise ConfigurationError(
            f"unknown control law {name!r}; known laws: {', '.join(law_names())}"
        ) from None
    try:
        return factory(robot, **options)
    except TypeError as exc:
        raise ConfigurationError(
            f"control law {name!r}: bad options {sorted(options)}: {exc}"
        ) from exc


RECOMMENDED = {
    "law": "hierarchical",
    "config": {
        "observer": "auto",
        "observer_compensation": True,
        "observer_tracking_index": 1.5,
        "observer_cutoff_hz": 0.7,
        "settle_s": 1.0,
    },
    "options": {
        "friction_compensation": True,
        "kd": [60.0, 60.0, 60.0],
        "kp_trocar": [5000.0, 5000.0],
        "kd_trocar": [60.0, 60.0],
    },
}
"""What ``--law recommended`` runs (``trocar.experiment.law_variant``): the hierarchical law with
the model-based observer and its disturbance compensation (``+dob``), a faster observer (tracking
index 1.5, compensation low-pass 0.7 Hz), a better damped task (kd 60 instead of 25, ζ ≈ 0.55) and
a stiffer trocar task (kp 5000, kd 60), engaged 1 s before the path (the hold lets the observer
settle on the model error). Tuned on seeds 0–1 of the campaign's noise conditions (both plants,
fixed and breathing trocars), then measured on seeds it was not tuned on
(docs/results/campaign/recommended.md): under the reference noise with the velocity filter, over
20 seeds × both plants × 5 trocar placements × fixed/breathing × the three paths, p99 of max(e, D)
and the worst are quoted there; with per-link model errors (±20 %, friction ±50 %) and the
nominal model, worst 0.27 mm on 12 runs (the tuning check). Against the defaults
(``hierarchical+observer``: median 0.108 mm, worst 0.17 mm on the tuning set)."""
