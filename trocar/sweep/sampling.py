"""Points of a sweep's continuous axes: grids, uniform random and Latin-hypercube samples.

All draws come from the sweep seed alone (``numpy.random.default_rng(seed)``), so the same sweep
file gives the same points on every machine, before any run starts.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["grid_values", "scale_unit", "unit_samples"]


def grid_values(start: float, stop: float, num: int, scale: str = "linear") -> np.ndarray:
    """``num`` values from ``start`` to ``stop`` (both included): evenly spaced, or evenly spaced
    in log |value| for ``scale="log"`` (start and stop of the same sign, non-zero)."""
    if scale == "log":
        return np.geomspace(start, stop, num)
    return np.linspace(start, stop, num)


def unit_samples(method: str, n: int, d: int, seed: int) -> np.ndarray:
    """(n, d) points in [0, 1)^d: ``"random"`` (independent uniform) or ``"lhs"`` (a Latin
    hypercube of ``scipy.stats.qmc``: one point in each of the n slices of every axis)."""
    rng = np.random.default_rng(seed)
    if method == "lhs":
        from scipy.stats import qmc

        try:
            return qmc.LatinHypercube(d=d, rng=rng).random(n)
        except TypeError:  # scipy < 1.15 names it seed
            return qmc.LatinHypercube(d=d, seed=rng).random(n)
    if method == "random":
        return rng.random((n, d))
    raise ValueError(f"unknown sampling method {method!r}")


def scale_unit(u: np.ndarray, low: float, high: float, scale: str = "linear") -> np.ndarray:
    """Map ``u`` in [0, 1) to [low, high): linearly, or log-uniformly in |value| (``"log"``,
    low and high of the same sign, non-zero)."""
    if scale == "log":
        sign = math.copysign(1.0, low)
        lo, hi = math.log(abs(low)), math.log(abs(high))
        return sign * np.exp(lo + u * (hi - lo))
    return low + u * (high - low)
