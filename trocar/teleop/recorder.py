"""The session log: the standard log of ``trocar.sim.log`` plus the teleoperation sidecar.

Preallocated for the planned ticks (nothing is allocated in the loop); written at the end, cut to
the ticks done, as ``<log>.npz`` and ``<log>.teleop.npz`` (``tick_time_s``, ``lateness_s``,
``state``, ``fault``, ``command_sequence``, ``latency_s``, ``latency_e2e_s``, ``tick_busy_s``).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from trocar.teleop.protocol import Accepted, CommandPacket, RobotState
from trocar.teleop.safety import SafeReference, SafetyConfig, TeleopSafety

if TYPE_CHECKING:
    from trocar.control.law import ControlLaw, ControlOutput
    from trocar.robot.protocol import Robot
    from trocar.sim.log import Log
    from trocar.teleop.backend import Backend, Observation


def sidecar_arrays(n: int) -> dict[str, np.ndarray]:
    """The teleoperation sidecar's arrays for ``n`` ticks (NaN / 0 until written)."""
    return {
        "tick_time_s": np.full(n, np.nan),
        "lateness_s": np.full(n, np.nan),
        "state": np.zeros(n, np.int8),
        "fault": np.zeros(n, np.int8),
        "command_sequence": np.zeros(n, np.uint64),
        "latency_s": np.full(n, np.nan),
        "latency_e2e_s": np.full(n, np.nan),
        "tick_busy_s": np.full(n, np.nan),
    }


def session_metadata(
    backend: Backend,
    law: ControlLaw,
    safety: TeleopSafety,
    p_tr: np.ndarray,
    rate_mode: str,
    hold_through: bool,
    n: int,
    extra: dict[str, Any] | None,
) -> dict[str, Any]:
    """The log's metadata: the loop, the law and its parameters, the backend, the safety chain;
    ``extra`` (what ``serve`` knows: scenario, robot, port...) is merged in."""
    meta = {
        "kind": "teleoperation",
        "control_dt_s": backend.period_s,
        "n_ticks_planned": n,
        "law": {"name": getattr(law, "name", type(law).__name__), **_params(law)},
        "backend": backend.describe(),
        "safety": safety_record(safety.config),
        "p_tr": p_tr.tolist(),
        "rate_mode": rate_mode,
        "hold_through_overruns": hold_through,
        "time_note": "t is the robot (plant) time: k·control_dt, plus the periods of skipped late "
        "ticks when hold_through_overruns (the previous torque held over them)",
    }
    meta.update(extra or {})
    return meta


def _params(law: ControlLaw) -> dict[str, Any]:
    try:
        return dict(law.parameters())
    except Exception:  # noqa: BLE001 — metadata only
        return {}


def safety_record(c: SafetyConfig) -> dict:
    """The safety chain's options, with units in the keys."""
    return {
        "dt_s": c.dt,
        "scale": c.scale,
        "v_max_m_s": c.v_max,
        "a_max_m_s2": c.a_max,
        "j_max_m_s3": c.j_max,
        "watchdog_s": c.watchdog_s,
        "extrapolation_s": c.extrapolation_s,
        "workspace": None if c.workspace is None else c.workspace.describe(),
        "workspace_margin_m": c.workspace_margin,
    }


class SessionRecorder:
    """Writes one row of the log and the sidecar per tick; tracks the tip's workspace excursion."""

    def __init__(
        self, n: int, kinematics: Robot, safety: TeleopSafety, p_tr: np.ndarray, meta: dict
    ) -> None:
        from trocar.sim.log import Log

        self.kin, self.safety, self.p_tr = kinematics, safety, p_tr
        self.log = Log.allocate(n, kinematics.nq, meta)
        self.ext = sidecar_arrays(n)
        self.workspace_excursion = 0.0
        """Largest distance of the true tip outside the workspace [m]."""

    def latency(self, k: int, tau_ns: int, newest: Accepted[CommandPacket] | None) -> None:
        """Command read → torque, and master send → torque, for the tick's newest command."""
        if newest is not None:
            self.ext["latency_s"][k] = (tau_ns - newest.receive_time_ns) * 1e-9
            self.ext["latency_e2e_s"][k] = (tau_ns - newest.packet.master_time_ns) * 1e-9

    def record(
        self,
        k: int,
        t_robot: float,
        obs: Observation,
        ref: SafeReference,
        out: ControlOutput | None,
        tau: np.ndarray,
        compute_s: float,
        tick_s: float,
        lateness_s: float,
    ) -> None:
        """Row ``k``: the state, the torque applied, the reference, the true tip and D."""
        log, p_tr = self.log, self.p_tr
        line = self.kin.instrument_line(obs.q)
        log.t[k] = t_robot
        log.q[k] = obs.q
        log.qd[k] = obs.qd
        log.q_measured[k] = obs.q_measured
        log.qd_measured[k] = obs.qd_measured
        log.tau[k] = tau
        log.tau_unsaturated[k] = tau if out is None else out.tau_unsaturated
        log.n_saturated[k] = 0 if out is None else out.n_saturated
        log.holding[k] = ref.state is not RobotState.RUNNING
        log.x[k] = line.tip_in_base
        log.x_measured[k] = line.tip_in_base if out is None else out.tip_in_base
        log.x_d[k] = ref.position
        log.xd_d[k] = ref.velocity
        log.xdd_d[k] = ref.acceleration
        log.p_tr[k] = p_tr
        u = line.direction_in_base
        w = p_tr - line.origin_in_base
        log.D[k] = float(np.linalg.norm(w - (w @ u) * u))
        log.D_measured[k] = log.D[k] if out is None else out.trocar_distance
        log.e[k] = float(np.linalg.norm(line.tip_in_base - ref.position))
        log.compute_time_s[k] = compute_s
        self._record_sidecar(k, ref, tick_s, lateness_s)
        ws = self.safety.config.workspace
        if ws is not None:
            self.workspace_excursion = max(
                self.workspace_excursion, ws.distance_outside(line.tip_in_base)
            )

    def _record_sidecar(self, k: int, ref: SafeReference, tick_s: float, lateness_s: float) -> None:
        ext = self.ext
        ext["tick_time_s"][k] = tick_s
        ext["lateness_s"][k] = lateness_s
        ext["state"][k] = int(self.safety.state)
        ext["fault"][k] = int(self.safety.fault)
        ext["command_sequence"][k] = ref.command_sequence

    def write(
        self, done: int, failure: str | None, stopped_by: str, log_path: str | os.PathLike | None
    ) -> tuple[Log, Path | None]:
        """The log cut to the ``done`` ticks, with how the session ended in its metadata, and the
        path it was saved to (with its sidecar) or None when ``log_path`` is None."""
        used = self.log.truncated(done)
        used.metadata["ticks_done"] = done
        used.metadata["failure"] = failure
        used.metadata["stopped_by"] = stopped_by
        written: Path | None = None
        if log_path is not None:
            written = used.save(Path(log_path))
            side = written.with_name(written.name[: -len(".npz")] + ".teleop.npz")
            arrays: dict[str, Any] = {k: v[:done] for k, v in self.ext.items()}
            np.savez(side, **arrays)
        return used, written
