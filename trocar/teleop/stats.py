"""What a teleoperation session measured (``SessionStats``), and its strict-JSON form."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from trocar.teleop.protocol import RobotState
from trocar.teleop.rate import RateStats
from trocar.validate import json_safe  # noqa: F401  (re-exported: trocar.teleop.stats.json_safe)

if TYPE_CHECKING:
    from trocar.sim.log import Log
    from trocar.teleop.rate import RateKeeper
    from trocar.teleop.safety import TeleopSafety
    from trocar.teleop.session import SessionGate


def _pct(a: ArrayLike, q: float) -> float:
    x = np.asarray(a, float)
    x = x[np.isfinite(x)]
    return float(np.percentile(x, q)) if x.size else float("nan")


@dataclass
class SessionStats:
    """What a teleoperation session measured. Times [s], lengths [m], torques [N, N·m]."""

    ticks: int
    rate: RateStats
    compute_median_s: float
    """``law.compute`` wall time, median [s]."""
    compute_p99_s: float
    tick_busy_p99_s: float
    """Whole tick (receive, safety, law, plant, log, feedback), p99 [s]."""
    packets_received: int
    packets_accepted: int
    dropped: dict
    """Drop reason → count."""
    latency_median_s: float
    """Command read → torque computed from it, median [s]."""
    latency_p99_s: float
    latency_e2e_median_s: float
    """Master send → torque, median [s]; meaningful only when the master shares this machine's
    monotonic clock (loopback)."""
    latency_e2e_p99_s: float
    tracking_error_max_m: float
    tracking_error_rms_m: float
    """‖x − x_d‖ while running (true tip vs the smoothed reference) [m]."""
    trocar_distance_max_m: float
    trocar_distance_rms_m: float
    torque_step_max: list
    """Largest |τ[k] − τ[k−1]| per joint [N, N·m]."""
    saturated_ticks: int
    watchdog_trips: int
    engagements: int
    clamped_commands: int
    feedback_sent: int
    final_state: str
    torque_limited_ticks: int = 0
    """Ticks where the torque slew limit clipped the law's torque."""
    hold_events: list = field(default_factory=list)
    """Per watchdog trip: ``{"t_s", "since_last_command_s", "tip_motion_after_m"}``."""
    log_path: str | None = None
    refused_commands: int = 0
    """Commands refused: their target beyond the workspace and its margin."""
    control_faults: int = 0
    """Ticks where the law failed (raised, non-finite or beyond the torque limits) and the safe
    hold took over."""
    control_fault_events: list = field(default_factory=list)
    """The first control faults: ``{"tick", "t_s", "why"}`` (at most 20 kept)."""
    sessions: dict = field(default_factory=dict)
    """Handshake counters: HELLOs answered, sessions started, pending."""
    workspace: dict | None = None
    """The workspace the targets were held to (None: none)."""
    workspace_excursion_max_m: float = 0.0
    """Largest distance of the true tip outside the workspace (0: never left it) [m]."""
    stopped_by: str = "duration"
    """Why the session ended: ``duration``, ``SIGINT``, ``SIGTERM``, or ``failure``."""
    failure: str | None = None
    """What stopped the session early (the plant diverged, the backend failed), or None."""

    def summary(self) -> str:
        ms, mm = 1e3, 1e3
        r = self.rate
        drops = {k: v for k, v in self.dropped.items() if v}
        lines = [
            f"robot: {self.ticks} ticks, final state {self.final_state}",
            f"  loop period: median {r.period_median_s * ms:.3f} ms, p99 {r.period_p99_s * ms:.3f} "
            f"ms, max {r.period_max_s * ms:.3f} ms; |error| p99 {r.period_error_p99_s * ms:.3f} ms",
            f"  deadline misses: {r.late_ticks} ({100 * r.late_fraction:.3f} %), skipped ticks "
            f"{r.skipped_ticks}",
            f"  compute per step: law median {self.compute_median_s * ms:.3f} ms, p99 "
            f"{self.compute_p99_s * ms:.3f} ms; whole tick p99 {self.tick_busy_p99_s * ms:.3f} ms",
            f"  packets: {self.packets_received} received, {self.packets_accepted} accepted, "
            f"dropped {drops or 0}",
            f"  command → torque latency: read→torque median {self.latency_median_s * ms:.3f} ms, "
            f"p99 {self.latency_p99_s * ms:.3f} ms; send→torque (same clock) median "
            f"{self.latency_e2e_median_s * ms:.3f} ms, p99 {self.latency_e2e_p99_s * ms:.3f} ms",
            f"  tracking error (running): max {self.tracking_error_max_m * mm:.3f} mm, RMS "
            f"{self.tracking_error_rms_m * mm:.3f} mm",
            f"  trocar distance D: max {self.trocar_distance_max_m * mm:.3f} mm, RMS "
            f"{self.trocar_distance_rms_m * mm:.3f} mm",
            "  max torque step per tick: "
            + ", ".join(f"{x:.2f}" for x in self.torque_step_max)
            + f"; saturated ticks {self.saturated_ticks}, slew-limited ticks "
            f"{self.torque_limited_ticks}",
            f"  safety: engagements {self.engagements}, watchdog trips {self.watchdog_trips}, "
            f"clamped ticks {self.clamped_commands}, refused commands {self.refused_commands}, "
            f"control faults {self.control_faults}; feedback sent {self.feedback_sent}",
            f"  sessions: {self.sessions}; tip outside the workspace by at most "
            f"{self.workspace_excursion_max_m * mm:.3f} mm; ended by {self.stopped_by}",
        ]
        for ev in self.control_fault_events[:3]:
            lines.append(f"  control fault at t={ev['t_s']:.3f} s: {ev['why']}")
        for ev in self.hold_events:
            lines.append(
                f"  hold at t={ev['t_s']:.3f} s, {ev['since_last_command_s'] * ms:.1f} ms (robot "
                f"clock; wall {ev['since_last_command_wall_s'] * ms:.1f} ms) after the last command, held {ev['hold_length_s']:.3f} s; tip motion during the hold: "
                f"{ev['tip_motion_after_m'] * mm:.3f} mm"
            )
        if self.log_path:
            lines.append(f"  log: {self.log_path}")
        return "\n".join(lines).replace("nan ms", "n/a")  # undefined (e.g. no command yet)

    def as_dict(self) -> dict:
        """Plain, strict-JSON-able values (None where a number is undefined)."""
        d = {k: v for k, v in self.__dict__.items() if k != "rate"}
        d["rate"] = self.rate._asdict()
        return json_safe(d)


def hold_events(log: Log, marks: list[tuple[int, float, float]], state: np.ndarray) -> list:
    """Per watchdog trip: when, how long after the last command (robot clock, and wall clock),
    and how far the true tip moved from the trip until the hold ended (re-enable) or the session
    did [m]."""
    events = []
    holding = int(RobotState.HOLDING)
    for k, since, wall_gap in marks:
        if k >= log.n:
            continue
        end = k
        while end < log.n and state[end] == holding:
            end += 1
        seg = log.x[k : max(end, k + 1)]
        motion = float(np.max(np.linalg.norm(seg - seg[0], axis=1)))
        events.append(
            {
                "t_s": float(log.t[k]),
                "since_last_command_s": since,
                "since_last_command_wall_s": wall_gap,
                "tip_motion_after_m": motion,
                "hold_length_s": float(log.t[end - 1] - log.t[k]) if end > k else 0.0,
            }
        )
    return events


def session_stats(
    log: Log,
    ext: dict[str, np.ndarray],
    done: int,
    rk: RateKeeper,
    gate: SessionGate,
    received: int,
    safety: TeleopSafety,
    dtau_max: np.ndarray,
    fb_sent: int,
) -> SessionStats:
    running = ext["state"][:done] == int(RobotState.RUNNING)
    e = log.e[running] if np.any(running) else np.array([np.nan])
    D = log.D if log.n else np.array([np.nan])
    lat = ext["latency_s"][:done]
    e2e = ext["latency_e2e_s"][:done]
    return SessionStats(
        ticks=done,
        rate=rk.stats(),
        compute_median_s=_pct(log.compute_time_s, 50),
        compute_p99_s=_pct(log.compute_time_s, 99),
        tick_busy_p99_s=_pct(ext["tick_busy_s"][:done], 99),
        packets_received=received,
        packets_accepted=gate.accepted,
        dropped=gate.drop_counts(),
        latency_median_s=_pct(lat, 50),
        latency_p99_s=_pct(lat, 99),
        latency_e2e_median_s=_pct(e2e, 50),
        latency_e2e_p99_s=_pct(e2e, 99),
        tracking_error_max_m=float(np.nanmax(e)) if np.any(np.isfinite(e)) else float("nan"),
        tracking_error_rms_m=float(np.sqrt(np.nanmean(e**2)))
        if np.any(np.isfinite(e))
        else float("nan"),
        trocar_distance_max_m=float(np.nanmax(D)) if np.any(np.isfinite(D)) else float("nan"),
        trocar_distance_rms_m=float(np.sqrt(np.nanmean(D**2)))
        if np.any(np.isfinite(D))
        else float("nan"),
        torque_step_max=[float(x) for x in dtau_max],
        saturated_ticks=int(np.count_nonzero(log.n_saturated)),
        watchdog_trips=safety.watchdog_trips,
        engagements=safety.engagements,
        clamped_commands=safety.clamped_commands,
        feedback_sent=fb_sent,
        final_state=safety.state.name.lower(),
        refused_commands=safety.refused_commands,
        control_faults=safety.control_faults,
        sessions=gate.counters(),
    )
