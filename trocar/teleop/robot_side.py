"""The robot side built from a ``RunConfig`` (what ``serve`` runs): the options checked, the
robot, its scenario, the control law, the simulated plant and its sensor behind a
``SimulatedBackend``, the safety chain, the log's metadata and the start-up announcement."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any

import numpy as np

from trocar.errors import ConfigurationError
from trocar.run_config import RunConfig, check_served, plant_name
from trocar.teleop.backend import SimulatedBackend
from trocar.teleop.safety import SafetyConfig, TeleopSafety, Workspace, parse_workspace

if TYPE_CHECKING:
    from trocar.control.law import ControlLaw
    from trocar.robot.protocol import Robot
    from trocar.scenario import Scenario

LAW_IMPLS = ("auto", "fast", "python")
"""Implementations of the control law: compiled (``trocar.fast``), Python (``trocar.control``),
or the compiled one when numba is installed and the law has a kernel."""


def check_serve_options(
    config: RunConfig,
    feedback_hz: float,
    max_age_s: float,
    duration_s: float,
    torque_step_fraction: float | None,
) -> float:
    """The control period ``config.control_dt`` [s]; ``ConfigurationError`` for a field of
    ``config`` that ``serve`` does not run (``check_served``), or naming the flag for an option out
    of its range or a ``plant_dt`` [s] that does not divide the period."""
    from trocar.sim.plant import substep_count

    check_served(config)
    period, rate_hz = config.control_dt, 1.0 / config.control_dt
    if not np.isfinite(feedback_hz) or feedback_hz <= 0:
        raise ConfigurationError(f"--feedback-rate must be > 0 [Hz], got {feedback_hz}")
    if feedback_hz > rate_hz:
        raise ConfigurationError(
            f"--feedback-rate must be in (0, {rate_hz:g}] Hz (at most the control rate), "
            f"got {feedback_hz:g}"
        )
    if not np.isfinite(max_age_s) or max_age_s <= 0:
        raise ConfigurationError(f"--max-age-ms must be > 0, got {max_age_s * 1e3:g}")
    if not np.isfinite(duration_s) or duration_s <= 0:
        raise ConfigurationError(f"--duration must be > 0 [s], got {duration_s:g}")
    if torque_step_fraction is not None and not 0 <= torque_step_fraction <= 1:
        raise ConfigurationError(
            f"--torque-step must be in [0, 1] (a fraction of tau_max per tick; 0: no slew "
            f"limit), got {torque_step_fraction:g}"
        )
    try:
        substep_count(period, config.plant_dt)
    except ConfigurationError as exc:
        raise ConfigurationError(
            f"--plant-dt {config.plant_dt:g}: must divide the control period 1/--rate = "
            f"{period:g} s ({exc})"
        ) from None
    return period


def build_controller(config: RunConfig, robot: Robot, impl: str) -> tuple[ControlLaw, str]:
    """The law of ``config`` and the implementation used (``"fast"`` or ``"python"``). The plant
    is chosen elsewhere: ``config.fast`` is ignored here."""
    from trocar.experiment import build_law

    if impl not in LAW_IMPLS:
        raise ConfigurationError(f"--law-impl must be one of {LAW_IMPLS}, got {impl!r}")
    if impl in ("auto", "fast"):
        try:
            import numba  # noqa: F401

            from trocar.fast import fast_law_names, make_fast_law
        except ImportError as exc:
            if impl == "fast":
                raise ConfigurationError(
                    f"--law-impl fast needs numba ({exc}): pip install numba, or use python"
                ) from exc
        else:
            if config.law in fast_law_names():
                options = dict(config.law_options)
                if config.tau_limit and "tau_limit" not in options:
                    options["tau_limit"] = robot.tau_max
                return make_fast_law(config.law, robot, **options), "fast"
            if impl == "fast":
                raise ConfigurationError(
                    f"--law-impl fast: no compiled implementation of {config.law!r}; compiled "
                    f"laws: {', '.join(fast_law_names())}"
                )
    return build_law(replace(config, fast=False), robot), "python"


@dataclass(frozen=True, eq=False)
class RobotSide:
    """What ``serve`` drives: the parts of ``run_session`` and what the log says about them."""

    config: RunConfig
    """What runs: robot, law, plant, plant step, control period, sensor."""
    robot: Robot
    """The robot (a ``trocar.Robot``): the plant's and the controller's model."""
    scenario: Scenario
    """Its reference scenario: the trocar point, the start configurations, the workspace."""
    law: ControlLaw
    law_impl: str
    """``"fast"`` or ``"python"``."""
    backend: SimulatedBackend
    safety: TeleopSafety
    q0: np.ndarray
    """Start configuration [m, rad] (nq,)."""
    start_path: str | None

    @property
    def p_tr(self) -> np.ndarray:
        """The trocar point [m]."""
        return self.scenario.p_tr

    @property
    def tau_max(self) -> np.ndarray:
        """Joint torque limits [N, N·m] (nq,)."""
        return np.asarray(self.robot.tau_max, float)

    @property
    def workspace(self) -> Workspace | None:
        return self.safety.config.workspace

    def torque_step_limit(self, fraction: float | None) -> np.ndarray | None:
        """The slew limit per tick [N, N·m] (nq,): ``fraction`` of ``tau_max`` (None or 0: none)."""
        return fraction * self.tau_max if fraction else None

    @property
    def takeover_after_ns(self) -> int:
        """How long the active master must be silent before another takes over: the watchdog
        time [ns]."""
        return int(self.safety.config.watchdog_s * 1e9)

    def metadata(
        self, port: int, feedback_hz: float, max_age_s: float, torque_step_fraction: float | None
    ) -> dict[str, Any]:
        """What the log records of the robot side and of the link (``port``, feedback rate
        [Hz], stale-packet threshold [s], slew limit as a fraction of ``tau_max``)."""
        return {
            "scenario": self.scenario.describe(),
            "start_path": self.start_path,
            "law_impl": self.law_impl,
            "q0": self.q0.tolist(),
            "robot": self.robot.name,
            "teleop": {
                "port": port,
                "protocol_version": 2,
                "feedback_hz": feedback_hz,
                "max_age_s": max_age_s,
                "torque_step_fraction": torque_step_fraction,
            },
        }


def build_robot_side(
    config: RunConfig,
    law_impl: str,
    start_path: str | None,
    safety: SafetyConfig | None,
    workspace: Workspace | str | None,
) -> RobotSide:
    """The robot, law, plant (``plant_name(config)``), sensor and safety chain of ``serve`` at
    the control period ``config.control_dt`` (``serve``'s docstring says what each option
    means)."""
    from trocar.experiment import build_plant, build_sensor
    from trocar.robot import load_robot
    from trocar.scenario import reference_scenario

    period_s = config.control_dt
    rob = load_robot(config.robot)
    scenario = reference_scenario(rob)
    controller, impl = build_controller(config, rob, law_impl)
    plant_obj = build_plant(config, rob)
    if start_path:
        q0 = scenario.start_configuration(rob, scenario.path(start_path))
    else:
        q0 = np.array(scenario.q_nom, dtype=float)
    sensor = build_sensor(config, rob)
    backend = SimulatedBackend(plant_obj, q0, period_s=period_s, sensor=sensor)
    chain = _safety_chain(rob, scenario, q0, safety, workspace, period_s)
    return RobotSide(config, rob, scenario, controller, impl, backend, chain, q0, start_path)


def _safety_chain(
    rob: Robot,
    scenario: Scenario,
    q0: np.ndarray,
    safety: SafetyConfig | None,
    workspace: Workspace | str | None,
    period_s: float,
) -> TeleopSafety:
    """The safety chain at the control period, with its workspace (``"auto"``, ``"none"``... or
    a ``Workspace``: it overrides ``safety.workspace``), which must hold the start tip."""
    config = replace(safety or SafetyConfig(), dt=period_s)
    if isinstance(workspace, str):
        workspace = parse_workspace(workspace, scenario)
    config = replace(config, workspace=workspace)
    start_tip = rob.tip_position(q0)
    if workspace is not None and not workspace.contains(start_tip):
        raise ConfigurationError(
            f"the start tip {np.round(start_tip, 4).tolist()} m lies outside the workspace "
            f"({workspace.summary()}): widen --workspace or choose another --start-at"
        )
    return TeleopSafety(config, start_tip)


def ready_announcer(
    announce: Callable[[str], None] | None,
    ready: Callable[[], None] | None,
    line: Callable[[], str],
) -> Callable[[], None]:
    """What ``run_session`` calls once ready: ``line()`` through ``announce`` (None: nowhere),
    then ``ready()`` (None: nothing)."""

    def on_ready() -> None:
        if announce:
            announce(line())
        if ready is not None:
            ready()

    return on_ready


def ready_line(side: RobotSide, bound: tuple[str, int], duration_s: float) -> str:
    """The start-up line: where the robot listens, at what rate, with what law and plant."""
    workspace, config = side.workspace, side.config
    return (
        f"trocar serve: ready on {bound[0]}:{bound[1]} (UDP, protocol 2), "
        f"{1.0 / config.control_dt:g} Hz, {duration_s:g} s, law {side.law.name} "
        f"({side.law_impl}), plant {plant_name(config)} dt {config.plant_dt:g} s\n  workspace: "
        + ("none" if workspace is None else workspace.summary())
    )
