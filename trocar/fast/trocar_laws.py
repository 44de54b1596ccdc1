"""The laws that treat the trocar as an operational task, as compiled kernels: the fast
twins of ``trocar.control.hierarchical.HierarchicalTrocarLaw``,
``trocar.control.augmented.AugmentedTrocarLaw`` and
``trocar.control.damped_posture.DampedPostureLaw``.

Same options (the straightforward law is built alongside and validates them), same torque to
round-off (tests/fast), same entry points as every ``trocar.fast.base.FastLaw``. The trocar
velocity ``ref.pd_tr`` (None: fixed) enters the trocar-error rate; the trocar acceleration is
taken as zero, as in the straightforward laws when the reference carries none.
"""

from __future__ import annotations

import numpy as np

from trocar.control.augmented import AugmentedTrocarLaw
from trocar.control.damped_posture import DampedPostureLaw
from trocar.control.hierarchical import HierarchicalTrocarLaw
from trocar.fast.base import FastLaw

__all__ = ["FastAugmentedLaw", "FastDampedPostureLaw", "FastHierarchicalLaw"]


def _constants(reference, k) -> np.ndarray:
    """The kernel constants (layout ``trocar.fast.kernels.T_*``) of an operational-trocar law."""
    n = reference.robot.nq
    K = np.zeros(k.T_LIM + 4 * n)
    K[k.T_KP : k.T_KP + 3] = reference.kp
    K[k.T_KD : k.T_KD + 3] = reference.kd
    K[k.T_KPT : k.T_KPT + 2] = np.broadcast_to(reference.kp_trocar, (2,))
    K[k.T_KDT : k.T_KDT + 2] = np.broadcast_to(reference.kd_trocar, (2,))
    K[k.T_EPS] = reference.singularity_damping
    K[k.T_FRIC] = 1.0 if reference.friction_compensation else 0.0
    if reference.tau_limit is not None:
        K[k.T_HASLIM] = 1.0
        K[k.T_LIM : k.T_LIM + n] = reference.tau_limit
    K[k.T_LIM + n : k.T_LIM + 2 * n] = reference.posture_damping
    K[k.T_LIM + 2 * n : k.T_LIM + 3 * n] = reference.kp_posture
    if reference.q_posture is not None:
        K[k.T_HASQP] = 1.0
        K[k.T_LIM + 3 * n : k.T_LIM + 4 * n] = reference.q_posture
    K[k.T_ALPHA] = getattr(reference, "alpha", 0.0)
    K[k.T_BETA] = getattr(reference, "beta", 0.0)
    return K


class _FastTrocarLaw(FastLaw):
    _reference_class: type
    _kernel: str

    def __init__(self, robot, **options) -> None:
        reference = self._reference_class(robot, **options)
        super().__init__(robot, tau_limit=reference.tau_limit)
        from trocar.fast import kernels as k

        self._setup(
            reference,
            _constants(reference, k),
            getattr(k, self._kernel),
            getattr(k, self._kernel + "_at"),
        )


class FastHierarchicalLaw(_FastTrocarLaw):
    """Tip first, trocar second, posture third; options as ``HierarchicalTrocarLaw``."""

    _reference_class = HierarchicalTrocarLaw
    _kernel = "hierarchical_step"


class FastAugmentedLaw(_FastTrocarLaw):
    """Tip and trocar error as one task; options as ``AugmentedTrocarLaw``."""

    _reference_class = AugmentedTrocarLaw
    _kernel = "augmented_step"


class FastDampedPostureLaw(_FastTrocarLaw):
    """Eq. (15), compensated, with trocar-rate damping; options as ``DampedPostureLaw``."""

    _reference_class = DampedPostureLaw
    _kernel = "damped_posture_step"
