"""Eq. (15), both readings, as one compiled kernel: the fast twin of
``trocar.control.decoupling.DecouplingLaw``.

Same options, same validation (the straightforward law is built alongside and checks them), same
torque to round-off (tests/fast check 1e-9 relative), same ``ControlLaw`` interface, plus the
zero-allocation entry points of ``trocar.fast.base.FastLaw``. The kernel is
``trocar.fast.kernels.decoupling.decoupling_step`` (its constants: ``CONSTANTS`` there).
"""

from __future__ import annotations

from numpy.typing import ArrayLike

from trocar.control.decoupling import (
    DEFAULT_ALPHA,
    DEFAULT_KD,
    DEFAULT_KP,
    DEFAULT_SINGULARITY_DAMPING,
    DecouplingLaw,
)
from trocar.fast.base import FastLaw
from trocar.robot.protocol import Robot

__all__ = ["FastDecouplingLaw"]


class FastDecouplingLaw(FastLaw):
    """Eq. (15) (``reading`` ``"literal"`` or ``"compensated"``) in one compiled kernel.

    Options as ``DecouplingLaw``: ``kp`` [1/s²], ``kd`` [1/s] (scalar, 3-vector or 3×3),
    ``alpha`` ≤ 0, ``friction_compensation``, ``tau_limit`` [N, N·m] (None, scalar, nq-vector or
    ``"robot"``), ``singularity_damping`` [1/kg]. The first construction in a fresh environment
    compiles the kernel (tens of seconds) and caches it on disk; later ones load it (≪ 1 s).
    """

    def __init__(
        self,
        robot: Robot,
        reading: str = "compensated",
        *,
        kp: ArrayLike = DEFAULT_KP,
        kd: ArrayLike = DEFAULT_KD,
        alpha: float = DEFAULT_ALPHA,
        friction_compensation: bool = False,
        tau_limit: ArrayLike | None = None,
        singularity_damping: float = DEFAULT_SINGULARITY_DAMPING,
    ) -> None:
        from trocar.fast.registry import fast_law_spec

        reference = DecouplingLaw(
            robot,
            reading,
            kp=kp,
            kd=kd,
            alpha=alpha,
            friction_compensation=friction_compensation,
            tau_limit=tau_limit,
            singularity_damping=singularity_damping,
        )
        self._build(reference, fast_law_spec(reference.name).kernels())
        self.reading = reference.reading
