"""What a simulated master plays: a recorded master log, or any path played forth and back.

A source has ``sample(t)`` with ``.position`` [m] (and ``.velocity`` [m/s]) in robot-base axes,
and ``total_duration`` [s] (a ``trocar.paths.Path``, a ``RecordedMaster``, a ``PingPong``).
"""

from __future__ import annotations

from pathlib import Path as FilePath
from typing import Any, NamedTuple, Protocol

import numpy as np

from trocar.errors import ConfigurationError


class MasterSample(NamedTuple):
    position: np.ndarray
    """Master position [m] (3,), robot-base axes."""
    velocity: np.ndarray
    """Master velocity [m/s] (3,)."""


class MasterSource(Protocol):
    """What a simulated master plays (see the module docstring); its duration is read by
    ``source_duration``."""

    def sample(self, t: float) -> Any: ...


class RecordedMaster:
    """A recorded master log played back: an NPZ with ``t`` [s] (n,) and ``position`` [m] (n, 3)
    (optionally ``velocity`` [m/s] (n, 3)), as written by ``stream_master(record=...)``; a trocar
    simulation log (fields ``t``, ``x_d``, ``xd_d``) is read too. Linear interpolation, held at the
    ends."""

    def __init__(self, path: str | FilePath) -> None:
        path = FilePath(path)
        try:
            with np.load(path, allow_pickle=False) as npz:
                names = set(npz.files)
                if {"t", "position"} <= names:
                    t, p = npz["t"], npz["position"]
                    v = npz["velocity"] if "velocity" in names else None
                elif {"t", "x_d"} <= names:
                    t, p = npz["t"], npz["x_d"]
                    v = npz["xd_d"] if "xd_d" in names else None
                else:
                    raise ConfigurationError(
                        f"{path}: a master log needs arrays 't' and 'position' (or 't' and 'x_d')"
                    )
        except (OSError, ValueError) as exc:
            raise ConfigurationError(f"{path}: not a readable NPZ master log ({exc})") from exc
        t = np.asarray(t, float)
        p = np.asarray(p, float)
        if t.ndim != 1 or p.shape != (t.size, 3) or t.size < 2 or np.any(np.diff(t) <= 0):
            raise ConfigurationError(
                f"{path}: 't' must be increasing (n,) and 'position' (n, 3), got {t.shape}, {p.shape}"
            )
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(p))):
            raise ConfigurationError(f"{path}: the master log holds non-finite values")
        if v is None:
            v = np.gradient(p, t, axis=0)
        self.name = path.name
        self._t = t - t[0]
        self._p = p
        self._v = np.asarray(v, float)
        self.total_duration = float(self._t[-1])

    def sample(self, t: float) -> MasterSample:
        p = np.array([np.interp(t, self._t, self._p[:, i]) for i in range(3)])
        v = np.array([np.interp(t, self._t, self._v[:, i]) for i in range(3)])
        return MasterSample(p, v)

    def describe(self) -> dict:
        return {"recorded_master": self.name, "duration_s": self.total_duration}


class PingPong:
    """Plays ``source`` forward then backward, forever: continuous for a path that starts and ends
    at rest (the paths of ``trocar.paths``), for long sessions. ``total_duration`` is infinite;
    give the streaming a duration."""

    def __init__(self, source: MasterSource) -> None:
        self.source = source
        self.period_s = source_duration(source)
        self.total_duration = float("inf")

    def sample(self, t: float) -> MasterSample:
        T = self.period_s
        k, r = divmod(t, T)
        s = self.source.sample(r if int(k) % 2 == 0 else T - r)
        v = getattr(s, "velocity", np.zeros(3))
        return MasterSample(np.asarray(s.position), np.asarray(v) * (1 if int(k) % 2 == 0 else -1))


def source_duration(source: MasterSource) -> float:
    for name in ("total_duration", "duration"):
        if hasattr(source, name):
            return float(getattr(source, name))
    raise ConfigurationError("the master source needs a total_duration (or duration) [s]")
