"""Fast laws by the same names as ``trocar.control.registry`` (``"decoupling-literal"``, ...)."""

from __future__ import annotations

from collections.abc import Callable
from functools import partial

from trocar.control.law import ControlLaw
from trocar.errors import ConfigurationError
from trocar.fast.decoupling import FastDecouplingLaw
from trocar.fast.trocar_laws import FastAugmentedLaw, FastDampedPostureLaw, FastHierarchicalLaw

__all__ = ["FAST_LAWS", "fast_law_names", "make_fast_law"]

FAST_LAWS: dict[str, Callable[..., ControlLaw]] = {
    "decoupling-literal": partial(FastDecouplingLaw, reading="literal"),
    "decoupling-compensated": partial(FastDecouplingLaw, reading="compensated"),
    "damped-posture": FastDampedPostureLaw,
    "hierarchical": FastHierarchicalLaw,
    "augmented": FastAugmentedLaw,
}
"""Name → factory ``(robot, **options) -> ControlLaw``; the same names and options as the
straightforward laws."""


def fast_law_names() -> tuple[str, ...]:
    """Names of the laws that have a fast implementation."""
    return tuple(FAST_LAWS)


def make_fast_law(name: str, robot, **options) -> ControlLaw:
    """The fast implementation of law ``name`` for ``robot`` with its ``options``."""
    try:
        factory = FAST_LAWS[name]
    except KeyError:
        raise ConfigurationError(
            f"no fast implementation of control law {name!r}; fast laws: "
            f"{', '.join(fast_law_names())} (use trocar.control.registry.make_law for the others)"
        ) from None
    try:
        return factory(robot, **options)
    except TypeError as exc:
        raise ConfigurationError(
            f"fast law {name!r}: bad options {sorted(options)}: {exc}"
        ) from exc
