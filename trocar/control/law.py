"""The control-law interface: given the measured state and the reference, return a joint torque.

A law knows only its maths: no simulator, logging or plotting inside,
so the same object drives a simulated plant and a real robot. Laws are built once, outside the
loop, from a ``Robot`` (the controller's model, which may differ from the plant's) and their gains.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from trocar.errors import ConfigurationError
from trocar.robot.protocol import Robot
from trocar.validate import vector

INPUT_FIX = (
    "check the sensor, filter or reference that produced it (the controller refuses to compute a "
    "torque from it)"
)
"""The fix named by a refused input of ``ControlLaw.check_inputs``."""


class Reference(NamedTuple):
    """What the law is asked to do at one control tick. All in the base frame."""

    x_d: np.ndarray
    """Desired tip position [m] (3,)."""
    xd_d: np.ndarray
    """Desired tip velocity [m/s] (3,)."""
    xdd_d: np.ndarray
    """Desired tip acceleration [m/s²] (3,)."""
    p_tr: np.ndarray
    """Trocar point [m] (3,); it may move (breathing, relocation)."""
    pd_tr: np.ndarray | None = None
    """Trocar velocity [m/s] (3,), None when the trocar is fixed or its velocity is unknown."""

    @staticmethod
    def fixed(
        x_d: ArrayLike,
        p_tr: ArrayLike,
        xd_d: ArrayLike | None = None,
        xdd_d: ArrayLike | None = None,
    ) -> Reference:
        """A reference with zero desired velocity/acceleration unless given."""
        z = np.zeros(3)
        return Reference(
            np.asarray(x_d, float),
            z if xd_d is None else np.asarray(xd_d, float),
            z if xdd_d is None else np.asarray(xdd_d, float),
            np.asarray(p_tr, float),
        )


class ControlOutput(NamedTuple):
    """The result of one control step."""

    tau: np.ndarray
    """Joint torque to apply, after saturation [N, N·m] (nq,)."""
    tau_unsaturated: np.ndarray
    """Joint torque before saturation [N, N·m] (nq,)."""
    n_saturated: int
    """Number of joints whose torque was clipped at this step."""
    tip_in_base: np.ndarray
    """Tip position computed from the measured q [m] (3,)."""
    trocar_distance: float
    """D: distance from the trocar point to the instrument line, from the measured q [m]."""
    holding: bool = False
    """True when a guard has switched the law to a safe hold."""


class ControlLaw(ABC):
    """Base class of every control law. Subclasses implement ``compute``.

    ``name``: a short identifier used in logs, CLI options and tables (``"decoupling-literal"``).
    ``robot``: the controller's model. ``tau_limit``: per-joint saturation [N, N·m] or None.
    """

    name: str = "law"

    def __init__(self, robot: Robot, tau_limit: ArrayLike | None = None) -> None:
        self.robot = robot
        self.nq = robot.nq
        if isinstance(tau_limit, str):
            if tau_limit != "robot":
                raise ConfigurationError(
                    f"tau_limit must be None, a number, one number per joint or 'robot', "
                    f"got {tau_limit!r}"
                )
            tau_limit = robot.tau_max
        if tau_limit is None:
            self.tau_limit: np.ndarray | None = None
        else:
            self.tau_limit = vector(
                tau_limit, "tau_limit [N, N·m]", size=robot.nq, scalar=True, positive=True
            )

    @abstractmethod
    def compute(self, q: np.ndarray, qd: np.ndarray, ref: Reference) -> ControlOutput:
        """Torque for measured joint position ``q`` [m, rad] and velocity ``qd`` [m/s, rad/s]."""

    def check_inputs(
        self, q: ArrayLike, qd: ArrayLike, ref: Reference
    ) -> tuple[np.ndarray, np.ndarray, Reference]:
        """(q, q̇, reference) as float arrays of their shapes (q, q̇: nq; the reference: 3-vectors),
        all finite; otherwise ``ConfigurationError`` naming the bad input. One finiteness test
        for all (this runs at every control tick); the names are looked at only on failure."""
        named: dict[str, tuple[ArrayLike, int]] = {
            "measured joint position q": (q, self.nq),
            "measured joint velocity qd": (qd, self.nq),
            "reference tip position x_d": (ref.x_d, 3),
            "reference tip velocity xd_d": (ref.xd_d, 3),
            "reference tip acceleration xdd_d": (ref.xdd_d, 3),
            "reference trocar point p_tr": (ref.p_tr, 3),
        }
        if ref.pd_tr is not None:
            named["reference trocar velocity pd_tr"] = (ref.pd_tr, 3)
        arrays = []
        for what, (value, size) in named.items():
            v = np.asarray(value, dtype=float)
            if v.shape != (size,):
                raise ConfigurationError(f"{what} must have shape {(size,)}, got {v.shape}")
            arrays.append(v)
        if not np.isfinite(np.concatenate(arrays)).all():
            for what, v in zip(named, arrays, strict=True):
                vector(v, what, INPUT_FIX, size=v.size)
        q, qd, *fields = arrays
        return q, qd, Reference(*fields)

    def reset(self) -> None:  # noqa: B027 - optional hook, most laws have no state
        """Forget any internal state (filters, guard latch) before a new run."""

    def parameters(self) -> dict[str, Any]:
        """Gains and options, JSON-serialisable, for the log's metadata."""
        return {"name": self.name}

    def saturate(self, tau: np.ndarray) -> tuple[np.ndarray, int]:
        """Clip ``tau`` to ``tau_limit``; returns the clipped torque and the number of clipped joints."""
        if self.tau_limit is None:
            return tau, 0
        clipped = np.clip(tau, -self.tau_limit, self.tau_limit)
        return clipped, int(np.count_nonzero(clipped != tau))
