"""Metrics of a run, from its log: the numbers of the paper's tables and the CLI's table.

All statistics are over the samples of the log (one per control tick). RMS is the root mean
square, ``sqrt(mean(v²))``. The torque increment of joint j is ``τ_j[k] − τ_j[k−1]`` (k ≥ 1): its
RMS is what the paper calls the torque "oscillation" (noise-driven chatter; it grows with |α|).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING

import numpy as np

from trocar.errors import ConfigurationError
from trocar.validate import number

if TYPE_CHECKING:
    from trocar.sim.log import Log


@dataclass(frozen=True)
class Metrics:
    """Summary of a run. Units in the field names' docs."""

    n_samples: int
    """Number of control ticks in the log."""
    duration_s: float
    """Simulated time covered, t[-1] − t[0] + control_dt [s]."""
    tracking_error_max_m: float
    """max over samples of ‖x − x_d‖ [m]."""
    tracking_error_rms_m: float
    """RMS of ‖x − x_d‖ [m]."""
    trocar_distance_max_m: float
    """max of D [m]."""
    trocar_distance_rms_m: float
    """RMS of D [m]."""
    peak_torque: tuple[float, ...]
    """max |τ_j| per joint [N, N·m] (applied, saturated torque)."""
    torque_increment_rms: tuple[float, ...]
    """RMS of τ_j[k] − τ_j[k−1] per joint [N, N·m] (the paper's "oscillation")."""
    saturation_count: int
    """Sum over ticks of the number of clipped joints [joint·ticks]."""
    saturated_ticks: int
    """Ticks at which at least one joint was clipped."""
    compute_time_median_s: float
    """Median wall time of one law.compute [s]."""
    compute_time_p99_s: float
    """99th percentile of the wall time of one law.compute [s]."""

    def as_dict(self) -> dict:
        """JSON-serialisable dict (tuples as lists)."""
        d = asdict(self)
        return {k: list(v) if isinstance(v, tuple) else v for k, v in d.items()}


def _rms(v: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(v)))) if v.size else float("nan")


def _max(v: np.ndarray) -> float:
    return float(np.max(v)) if v.size else float("nan")


def compute_metrics(log: Log, from_s: float | None = None) -> Metrics:
    """Metrics of ``log`` (a ``trocar.sim.log.Log``); raises ``ConfigurationError`` when empty.
    ``from_s`` [s]: only the ticks at ``t ≥ from_s``; None: the log's own ``metrics_from_s``
    (the end of a run's settle phase, ``RunConfig.settle_s``; 0 without one)."""
    n = log.n
    if n == 0:
        raise ConfigurationError("cannot compute metrics of an empty log (0 samples)")
    t = np.asarray(log.t, dtype=float)
    dt = float(log.metadata.get("control_dt_s", t[1] - t[0] if n > 1 else 0.0))
    keep = slice(None)
    if from_s is None:
        from_s = float(log.metadata.get("metrics_from_s", 0.0) or 0.0)
    if from_s:
        from_s = number(from_s, "metrics from_s [s]")
        first = int(np.searchsorted(t, from_s - 1e-9))
        if first >= n:
            raise ConfigurationError(
                f"no tick at or after t = {from_s} s in the log (it ends at {t[-1]:.4f} s)"
            )
        keep = slice(first, None)
        t = t[keep]
        n = t.size
    e, D = np.asarray(log.e)[keep], np.asarray(log.D)[keep]
    tau = np.asarray(log.tau, dtype=float)[keep]
    dtau = np.diff(tau, axis=0)
    ct = np.asarray(log.compute_time_s, dtype=float)[keep]
    n_sat = np.asarray(log.n_saturated)[keep]
    return Metrics(
        n_samples=n,
        duration_s=float(t[-1] - t[0] + dt),
        tracking_error_max_m=_max(e),
        tracking_error_rms_m=_rms(e),
        trocar_distance_max_m=_max(D),
        trocar_distance_rms_m=_rms(D),
        peak_torque=tuple(float(v) for v in np.max(np.abs(tau), axis=0)),
        torque_increment_rms=tuple(
            float(v) for v in (np.sqrt(np.mean(dtau**2, axis=0)) if n > 1 else np.zeros(log.nq))
        ),
        saturation_count=int(np.sum(n_sat)),
        saturated_ticks=int(np.count_nonzero(n_sat)),
        compute_time_median_s=float(np.median(ct)),
        compute_time_p99_s=float(np.percentile(ct, 99)),
    )


def path_metrics(log: Log) -> Metrics | None:
    """``compute_metrics(log)`` over the log's path part (after its ``metrics_from_s``); None
    when no tick reached it (an empty log, or a run stopped during its settle phase)."""
    if log.n == 0:
        return None
    start = float(log.metadata.get("metrics_from_s", 0.0) or 0.0)
    if float(np.asarray(log.t)[-1]) < start - 1e-9:
        return None
    return compute_metrics(log)


def format_metrics(
    metrics: Metrics, joint_names: Iterable[str] | None = None, title: str | None = None
) -> str:
    """A plain-text table of ``metrics`` (mm, µs, N/N·m) for the terminal."""
    nq = len(metrics.peak_torque)
    names = list(joint_names) if joint_names is not None else [f"q{j + 1}" for j in range(nq)]
    rows = [
        ("duration", f"{metrics.duration_s:.3f} s ({metrics.n_samples} ticks)"),
        (
            "tracking error max / RMS",
            f"{metrics.tracking_error_max_m * 1e3:.4f} / {metrics.tracking_error_rms_m * 1e3:.4f} mm",
        ),
        (
            "trocar distance D max / RMS",
            f"{metrics.trocar_distance_max_m * 1e3:.4f} / "
            f"{metrics.trocar_distance_rms_m * 1e3:.4f} mm",
        ),
        (
            "saturation",
            f"{metrics.saturation_count} joint·ticks ({metrics.saturated_ticks} ticks)",
        ),
        (
            "compute time median / p99",
            f"{metrics.compute_time_median_s * 1e6:.1f} / {metrics.compute_time_p99_s * 1e6:.1f} µs",
        ),
    ]
    width = max(len(r[0]) for r in rows)
    lines = [title] if title else []
    lines += [f"{k:<{width}}  {v}" for k, v in rows]
    head = f"{'joint':<6}{'peak |τ|':>14}{'RMS Δτ':>14}"
    lines += ["", head, "-" * len(head)]
    for name, peak, inc in zip(
        names, metrics.peak_torque, metrics.torque_increment_rms, strict=True
    ):
        lines.append(f"{name:<6}{peak:>14.4g}{inc:>14.4g}")
    lines.append("(N for prismatic joints, N·m for revolute joints)")
    return "\n".join(lines)
