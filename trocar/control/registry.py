"""The control laws by name, for the CLI, the comparison and the logs.

``make_law("decoupling-compensated", robot, alpha=-2000)`` builds a law; ``law_names()`` lists them.
A new law adds one line to ``LAWS`` (or calls ``register_law`` from its own module); its compiled
twin, if it has one, is registered under the same name in ``trocar.fast.registry``
(docs/adding_a_law.md).
"""

from __future__ import annotations

from collections.abc import Callable
from functools import partial
from typing import Any

from trocar.control.augmented import AugmentedTrocarLaw
from trocar.control.damped_posture import DampedPostureLaw
from trocar.control.decoupling import DecouplingLaw
from trocar.control.hierarchical import HierarchicalTrocarLaw
from trocar.control.law import ControlLaw
from trocar.errors import ConfigurationError
from trocar.robot.protocol import Robot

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


def make_law(name: str, robot: Robot, **options: Any) -> ControlLaw:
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
