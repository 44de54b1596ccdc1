"""The laws that treat the trocar as an operational task, as compiled kernels: the fast
twins of ``trocar.control.hierarchical.HierarchicalTrocarLaw``,
``trocar.control.augmented.AugmentedTrocarLaw`` and
``trocar.control.damped_posture.DampedPostureLaw``.

Same options (the straightforward law is built alongside and validates them), same torque to
round-off (tests/fast), same entry points as every ``trocar.fast.base.FastLaw``; the kernels are
in ``trocar.fast.kernels.trocar_task``, named by the registry's ``LawSpec`` of each law.
"""

from __future__ import annotations

from trocar.fast.base import FastLaw

__all__ = ["FastAugmentedLaw", "FastDampedPostureLaw", "FastHierarchicalLaw"]


class FastHierarchicalLaw(FastLaw):
    """Tip first, trocar second, posture third; options as ``HierarchicalTrocarLaw``."""

    law_name = "hierarchical"


class FastAugmentedLaw(FastLaw):
    """Tip and trocar error as one task; options as ``AugmentedTrocarLaw``."""

    law_name = "augmented"


class FastDampedPostureLaw(FastLaw):
    """Eq. (15), compensated, with trocar-rate damping; options as ``DampedPostureLaw``."""

    law_name = "damped-posture"
