"""Fast laws by the same names as ``trocar.control.registry`` (``"decoupling-literal"``, ...):
one ``trocar.fast.spec.LawSpec`` per law.

A new fast law adds one line to ``FAST_LAWS`` (or calls ``register_fast_law`` from its own
module) next to its kernel file; see docs/adding_a_law.md. Every fast law is the twin of a
straightforward law of the same name: ``set(fast_law_names()) <= set(law_names())``, checked here.
"""

from __future__ import annotations

from functools import partial
from typing import Any

from trocar.errors import ConfigurationError
from trocar.fast.base import FastLaw
from trocar.fast.decoupling import FastDecouplingLaw
from trocar.fast.spec import LawSpec
from trocar.fast.trocar_laws import FastAugmentedLaw, FastDampedPostureLaw, FastHierarchicalLaw
from trocar.robot.protocol import Robot

__all__ = [
    "FAST_LAWS",
    "LawSpec",
    "fast_law_names",
    "fast_law_spec",
    "make_fast_law",
    "register_fast_law",
]

_DECOUPLING = "trocar.fast.kernels.decoupling:decoupling_step"
_TROCAR_TASK = "trocar.fast.kernels.trocar_task:"

FAST_LAWS: dict[str, LawSpec] = {
    spec.name: spec
    for spec in (
        LawSpec("decoupling-literal", _DECOUPLING, partial(FastDecouplingLaw, reading="literal")),
        LawSpec(
            "decoupling-compensated", _DECOUPLING, partial(FastDecouplingLaw, reading="compensated")
        ),
        LawSpec("damped-posture", _TROCAR_TASK + "damped_posture_step", FastDampedPostureLaw),
        LawSpec("hierarchical", _TROCAR_TASK + "hierarchical_step", FastHierarchicalLaw),
        LawSpec("augmented", _TROCAR_TASK + "augmented_step", FastAugmentedLaw),
    )
}
"""Name → ``LawSpec``; the same names and options as the straightforward laws."""

for _spec in FAST_LAWS.values():
    _spec.factory  # noqa: B018 - raises when a fast law has no straightforward twin


def register_fast_law(spec: LawSpec, *, replace: bool = False) -> None:
    """Add ``spec``; its straightforward law must be registered already (same name), and an
    existing fast law is kept unless ``replace``."""
    if not isinstance(spec, LawSpec):
        raise ConfigurationError(f"register_fast_law takes a LawSpec, got {type(spec).__name__}")
    spec.factory  # noqa: B018 - raises when there is no straightforward law of that name
    if spec.name in FAST_LAWS and not replace:
        raise ConfigurationError(f"a fast law named {spec.name!r} is already registered")
    FAST_LAWS[spec.name] = spec


def fast_law_names() -> tuple[str, ...]:
    """Names of the laws that have a fast implementation."""
    return tuple(FAST_LAWS)


def fast_law_spec(name: str) -> LawSpec:
    """The ``LawSpec`` of fast law ``name``."""
    try:
        return FAST_LAWS[name]
    except KeyError:
        raise ConfigurationError(
            f"no fast implementation of control law {name!r}; fast laws: "
            f"{', '.join(fast_law_names())} (use trocar.control.registry.make_law for the others)"
        ) from None


def make_fast_law(name: str, robot: Robot, **options: Any) -> FastLaw:
    """The fast implementation of law ``name`` for ``robot`` with its ``options``."""
    spec = fast_law_spec(name)
    try:
        return spec.make(robot, **options)
    except TypeError as exc:
        raise ConfigurationError(
            f"fast law {name!r}: bad options {sorted(options)}: {exc}"
        ) from exc
