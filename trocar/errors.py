"""Exceptions of trocar: one root, children that say what was wrong and how to fix it."""

from __future__ import annotations

from collections.abc import Iterable


class TrocarError(Exception):
    """Root of every error raised on purpose by trocar."""


class RobotFileError(TrocarError, ValueError):
    """A robot description file is malformed; the message names the file, the link and the field."""


class InconsistentInertiaError(TrocarError, ValueError):
    """Inertial parameters are not physically consistent and no repair was asked for."""


class ConfigurationError(TrocarError, ValueError):
    """An argument or option has a bad value (gain, time step, path parameter, ...)."""


class NotPositiveDefiniteError(ConfigurationError):
    """The joint-space inertia A(q) (or a task mobility built from it) is not positive definite
    at a configuration: the inertial parameters are not usable there. ``q`` [m, rad] is where."""

    def __init__(self, message: str, *, q: Iterable[float] | None = None) -> None:
        super().__init__(message)
        self.q: list[float] | None = None if q is None else [float(x) for x in q]

    @classmethod
    def at(
        cls,
        q: Iterable[float] | None,
        what: str = "the joint-space inertia A(q)",
        whose: str = "the inertial parameters",
    ) -> NotPositiveDefiniteError:
        """The one message: what, where, and what to do."""
        where = "at this configuration" if q is None else f"at q = {[float(x) for x in q]}"
        return cls(
            f"{what} is not positive definite {where}; {whose} are not usable there (see "
            "`trocar robot show`, or repair them)",
            q=q,
        )


class UnreachablePathError(TrocarError):
    """A path cannot be followed with the instrument through the trocar within the joint limits."""


class SimulationDiverged(TrocarError):
    """A closed-loop simulation produced NaN, a runaway joint or a limit violation.

    The partial log is still written; ``log_path`` says where, ``step`` when it stopped.
    """

    def __init__(
        self, message: str, *, step: int | None = None, log_path: str | None = None
    ) -> None:
        super().__init__(message)
        self.step = step
        self.log_path = log_path


class ProtocolError(TrocarError, ValueError):
    """A teleoperation packet is malformed or fails authentication."""
