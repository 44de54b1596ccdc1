"""The robot side of teleoperation: ``serve`` builds it from a ``RunConfig``, runs one session.

The parts, one concept per module: ``loop`` (``run_session``, ``SessionSettings`` and the per-tick
steps), ``commands`` (the socket through the ``SessionGate`` into the safety chain), ``torque``
(the law's torque checked, the safe hold, clipping and the slew limit), ``feedback`` (to the
master), ``recorder`` (the session log and its sidecar), ``robot_side`` (robot, law, plant,
sensor and safety chain from a ``RunConfig``), ``sockets`` (bind, drain) and ``signals`` (a clean
stop on SIGINT / SIGTERM). Their public names are importable from here too.

No packet can end the session. It ends at ``duration_s``, when ``stop`` is set (the CLI sets it
on SIGINT and SIGTERM), or when the robot itself fails (the simulated plant diverges, the backend
raises): then the log and statistics are still written, and ``SimulationDiverged`` says why.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from functools import partial

from trocar.run_config import RunConfig
from trocar.teleop.backend import Backend, Observation, SimulatedBackend
from trocar.teleop.loop import SessionSettings, run_session
from trocar.teleop.protocol import DEFAULT_TAG_SIZE, Codec
from trocar.teleop.robot_side import (
    LAW_IMPLS,
    build_robot_side,
    check_serve_options,
    ready_announcer,
    ready_line,
)
from trocar.teleop.safety import SafetyConfig, Workspace
from trocar.teleop.session import SessionGate
from trocar.teleop.signals import StopEvent, StopFlag, stop_on_signals
from trocar.teleop.sockets import (
    DEFAULT_PORT,
    DatagramSocket,
    bound_socket,
    check_port,
    drain,
    is_loopback,
    open_socket,
    resolve_host,
)
from trocar.teleop.stats import SessionStats
from trocar.teleop.torque import MAX_CONTROL_FAULT_EVENTS, TORQUE_LIMIT_TOLERANCE


def serve(
    *,
    key: bytes,
    config: RunConfig | None = None,
    law_impl: str = "auto",
    host: str = "127.0.0.1",
    port: int = DEFAULT_PORT,
    allow_remote: bool = False,
    duration_s: float = 60.0,
    feedback_hz: float = 500.0,
    start_path: str | None = None,
    safety: SafetyConfig | None = None,
    workspace: Workspace | str | None = "auto",
    max_age_s: float = 0.1,
    tag_size: int = DEFAULT_TAG_SIZE,
    rate_mode: str = "hybrid",
    k_wall: float = 500.0,
    log_path: str | os.PathLike | None = None,
    hold_through_overruns: bool = False,
    torque_step_fraction: float | None = 0.05,
    sock: DatagramSocket | None = None,
    ready: Callable[[], None] | None = None,
    announce: Callable[[str], None] | None = print,
    stop: StopFlag | None = None,
) -> SessionStats:
    """Build the robot side from a ``RunConfig`` and run one session (``run_session``).

    ``config``: what runs (None: ``trocar.run_config.served_config()``, the defaults of ``trocar
    serve``); only the fields declared ``serve`` may differ from RunConfig's defaults: ``robot``
    (the plant and the controller's model), ``law`` / ``law_options`` (a control law of
    ``trocar.control.registry``, always saturated at the robot file's ``tau_max``), ``plant`` and
    ``fast`` (``plant = "pinocchio"`` with ``fast``: its compiled RK4 twin, ``fast-chain``),
    ``plant_dt`` [s] (must divide the period), ``control_dt`` (the period, 1/rate [s]), and the
    sensor (``noise``, ``filter_cutoff_hz``, ``seed``, ``noise_sigma_scale``). ``law_impl``:
    ``"fast"`` (the compiled kernels of ``trocar.fast``), ``"python"`` (``trocar.control``), or
    ``"auto"`` (fast when numba is installed and the law has a kernel); chosen independently of
    the plant. ``start_path``: start with the tip at the start of this scenario path
    (``"helix"``...; D = 0), else at the scenario's ``q_nom``. ``safety``: the chain's options (its
    ``dt`` is set to the period). ``workspace``: ``"auto"`` (the default: the box bounding the
    scenario's reference paths, grown by 2 cm, ``scenario_workspace``), None or ``"none"`` (no
    limit), or a ``Workspace``; it overrides ``safety.workspace``. ``max_age_s``: stale-packet
    threshold [s]. ``torque_step_fraction``: the torque slew limit per tick as a fraction of
    ``tau_max`` (None or 0: none). ``sock``: an already bound socket (tests), else one bound to
    ``host:port``. ``stop``: an event that ends the session cleanly (the CLI sets it on SIGINT /
    SIGTERM). ``announce``: where the start-up lines go (None: nowhere); "ready" is announced only
    once the law and the plant are warm and the socket has been emptied.
    """
    from trocar.run_config import served_config

    config = served_config() if config is None else config
    codec = Codec(key, tag_size)
    period = check_serve_options(config, feedback_hz, max_age_s, duration_s, torque_step_fraction)
    side = build_robot_side(config, law_impl, start_path, safety, workspace)
    gate = SessionGate(
        codec, max_age_ns=int(max_age_s * 1e9), takeover_after_ns=side.takeover_after_ns
    )
    with bound_socket(sock, host, port, allow_remote=allow_remote) as sock:
        bound = sock.getsockname()
        settings = SessionSettings(
            duration_s=duration_s,
            feedback_every=max(1, int(round((1.0 / period) / feedback_hz))),
            k_wall=k_wall,
            rate_mode=rate_mode,
            log_path=log_path,
            metadata=side.metadata(bound[1], feedback_hz, max_age_s, torque_step_fraction),
            hold_through_overruns=hold_through_overruns,
            torque_step_limit=side.torque_step_limit(torque_step_fraction),
            tau_max=side.tau_max,
        )
        line = partial(ready_line, side, bound, duration_s)
        parts = (side.backend, side.law, side.safety, gate, sock, side.p_tr)
        on_ready = ready_announcer(announce, ready, line)
        return run_session(*parts, settings, ready=on_ready, stop=stop, announce=announce)


__all__ = [
    "DEFAULT_PORT",
    "LAW_IMPLS",
    "MAX_CONTROL_FAULT_EVENTS",
    "TORQUE_LIMIT_TOLERANCE",
    "Backend",
    "Observation",
    "SessionSettings",
    "SessionStats",
    "SimulatedBackend",
    "StopEvent",
    "check_port",
    "drain",
    "is_loopback",
    "open_socket",
    "resolve_host",
    "run_session",
    "serve",
    "stop_on_signals",
]
