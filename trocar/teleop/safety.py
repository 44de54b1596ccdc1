"""The robot-side safety chain between the latest master command and the control law's reference.

``master position → scale and clutch (MotionMapping) → workspace clamp (Workspace) →
second-order rate limiter (Smoother) → Reference``, and a watchdog over it all
(``TeleopSafety``). The reference given to the law is the smoother's state, so it never steps:
its speed and acceleration stay within the configured limits, whatever the network does.

State machine (``TeleopSafety.state``), with the robot-state codes of the wire protocol:

- ``WAITING`` at start: hold the start tip until a command with ``enable`` set arrives.
- ``RUNNING``: follow the master. A rising edge of ``enable`` anchors the mapping.
- ``HOLDING``: decelerate the reference to rest within ``a_max`` and stay there. Entered when the
  master clears ``enable`` (fault ``DISABLED``), holds the clutch (fault ``NONE``), falls silent
  for ``watchdog_s`` (fault ``WATCHDOG``), sends a target beyond the workspace and its margin
  (fault ``WORKSPACE``), or when the control law fails (fault ``CONTROL``, raised by the loop
  through ``control_fault``). After any fault the robot resumes only on a new rising edge of
  ``enable`` (a valid command with ``enable`` cleared, then one with it set), which re-anchors
  the mapping where the robot stands; releasing the clutch re-anchors and resumes. A new master
  session (``new_session``) also needs that edge.

Every input is bounded before it gets here (the protocol's ``MAX_POSITION_M`` and
``MAX_SPEED_M_S``), and every option is bounded by ``SafetyConfig``, so no arithmetic of the chain
can overflow: the reference is finite whatever the packets.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from trocar.errors import ConfigurationError
from trocar.teleop.protocol import CommandPacket, FaultCode, RobotState
from trocar.validate import number, vector

if TYPE_CHECKING:
    from trocar.scenario import Scenario


def _clip_norm(v: np.ndarray, limit: float) -> np.ndarray:
    n = float(np.linalg.norm(v))
    return v * (limit / n) if n > limit else v


# -- workspace --------------------------------------------------------------------------------


@dataclass(frozen=True)
class Workspace:
    """Where the tip target may go, in the base frame: a box (``lower``/``upper`` [m]) or a
    sphere (``center`` [m], ``radius`` [m]). Build with ``Workspace.box`` or ``Workspace.sphere``."""

    lower: np.ndarray | None = None
    upper: np.ndarray | None = None
    center: np.ndarray | None = None
    radius: float | None = None

    @staticmethod
    def box(lower: ArrayLike, upper: ArrayLike) -> Workspace:
        lo, hi = vector(lower, "lower"), vector(upper, "upper")
        if np.any(lo >= hi):
            raise ConfigurationError(f"workspace box needs lower < upper, got {lo} and {hi}")
        return Workspace(lower=lo, upper=hi)

    @staticmethod
    def sphere(center: ArrayLike, radius: float) -> Workspace:
        radius = number(radius, "workspace radius [m]", positive=True)
        return Workspace(center=vector(center, "center"), radius=radius)

    def _box(self) -> tuple[np.ndarray, np.ndarray] | None:
        """(lower, upper) of a box, None for a sphere."""
        return None if self.lower is None or self.upper is None else (self.lower, self.upper)

    def _sphere(self) -> tuple[np.ndarray, float]:
        """(center, radius) of a sphere."""
        if self.center is None or self.radius is None:
            raise ConfigurationError(
                "a Workspace is a box or a sphere: build it with Workspace.box or Workspace.sphere"
            )
        return self.center, self.radius

    def distance_outside(self, p: np.ndarray) -> float:
        """How far ``p`` lies outside the workspace (0 inside) [m]."""
        box = self._box()
        if box is not None:
            return float(np.linalg.norm(p - np.clip(p, *box)))
        center, radius = self._sphere()
        return max(0.0, float(np.linalg.norm(p - center)) - radius)

    def contains(self, p: ArrayLike) -> bool:
        return self.distance_outside(np.asarray(p, float)) == 0.0

    def clamp(self, p: np.ndarray) -> tuple[np.ndarray, bool]:
        """The nearest point of the workspace to ``p`` [m], and whether ``p`` was outside."""
        box = self._box()
        if box is not None:
            q = np.clip(p, *box)
            return q, bool(np.any(q != p))
        center, radius = self._sphere()
        d = p - center
        n = float(np.linalg.norm(d))
        if n > radius:
            return center + d * (radius / n), True
        return p, False

    def describe(self) -> dict:
        box = self._box()
        if box is not None:
            return {"box": [box[0].tolist(), box[1].tolist()]}
        center, radius = self._sphere()
        return {"sphere": {"center": center.tolist(), "radius": radius}}

    def summary(self) -> str:
        """One line in millimetres, for the start-up message."""
        box = self._box()
        if box is not None:
            lo, hi = (np.round(1e3 * v, 1).tolist() for v in box)
            return f"box {lo} .. {hi} mm (base frame)"
        center, radius = self._sphere()
        c = np.round(1e3 * center, 1).tolist()
        return f"sphere centre {c} mm, radius {1e3 * radius:.1f} mm (base frame)"


# -- smoother ---------------------------------------------------------------------------------


BRAKING_FRACTION = 0.7
"""Share of ``a_max`` the smoother plans its braking with [-]."""


class SmootherState(NamedTuple):
    position: np.ndarray
    """Reference tip position [m] (3,)."""
    velocity: np.ndarray
    """Reference tip velocity [m/s] (3,)."""
    acceleration: np.ndarray
    """Reference tip acceleration over the last tick [m/s²] (3,)."""


class Smoother:
    """A second-order rate limiter: the output follows a target with |v| ≤ ``v_max`` [m/s] and
    |a| ≤ ``a_max`` [m/s²] (Euclidean norms), optionally |ȧ| ≤ ``j_max`` [m/s³].

    Cascade: desired velocity = target velocity + a correction toward the target that is linear
    near it (gain ``k_position`` [1/s]) and the braking curve √(2 · 0.7 a_max · |e|) far from it
    (planned at 70 % of ``a_max``: the margin absorbs the velocity loop's lag, so a static target is
    reached without overshoot), clipped to ``v_max``; acceleration = ``k_velocity`` [1/s] · (desired − current velocity), clipped to
    ``a_max`` (and the jerk limit). The default gains make the small-error dynamics critically
    damped (k_velocity = 4 k_position). Integrated exactly over each tick of ``dt`` [s]. At the
    speed limit the jerk bound yields to the speed bound (the velocity is projected back).
    """

    def __init__(
        self,
        dt: float,
        v_max: float = 0.25,
        a_max: float = 3.0,
        j_max: float | None = None,
        k_position: float = 50.0,
        k_velocity: float | None = None,
    ) -> None:
        for name, v in (("dt", dt), ("v_max", v_max), ("a_max", a_max), ("k_position", k_position)):
            number(v, f"smoother {name}", positive=True)
        if j_max is not None:
            number(j_max, "smoother j_max [m/s³]", "or None for no jerk limit", positive=True)
        self.dt = float(dt)
        self.v_max = float(v_max)
        self.a_max = float(a_max)
        self.j_max = None if j_max is None else float(j_max)
        self.k_position = float(k_position)
        self.k_velocity = 4.0 * self.k_position if k_velocity is None else float(k_velocity)
        if self.k_velocity * self.dt > 1.0:
            raise ConfigurationError(
                f"smoother k_velocity·dt must be ≤ 1 (got {self.k_velocity * self.dt:.3g}); "
                "lower k_position or the tick"
            )
        self.reset(np.zeros(3))

    def reset(self, position: ArrayLike, velocity: ArrayLike | None = None) -> None:
        self.x = vector(position, "position")
        self.v = np.zeros(3) if velocity is None else vector(velocity, "velocity")
        self.a = np.zeros(3)

    @property
    def state(self) -> SmootherState:
        return SmootherState(self.x.copy(), self.v.copy(), self.a.copy())

    @property
    def at_rest(self) -> bool:
        return float(np.linalg.norm(self.v)) < 1e-9

    def _advance(self, v_des: np.ndarray) -> SmootherState:
        v_des = _clip_norm(v_des, self.v_max)
        a = _clip_norm(self.k_velocity * (v_des - self.v), self.a_max)
        if self.j_max is not None:
            a = self.a + _clip_norm(a - self.a, self.j_max * self.dt)
        dt = self.dt
        v_new = self.v + a * dt
        n = float(np.linalg.norm(v_new))
        if n > self.v_max:  # jerk limiting may overshoot v_des: project back, |Δv| only shrinks
            v_new = v_new * (self.v_max / n)
            a = (v_new - self.v) / dt
        self.x = self.x + self.v * dt + 0.5 * a * dt * dt
        self.v = v_new
        self.a = a
        return self.state

    def step(
        self, target_position: ArrayLike, target_velocity: ArrayLike | None = None
    ) -> SmootherState:
        """One tick toward ``target_position`` [m], moving at ``target_velocity`` [m/s] if given."""
        e = np.asarray(target_position, dtype=float) - self.x
        n = float(np.linalg.norm(e))
        v_des = np.zeros(3) if target_velocity is None else np.asarray(target_velocity, float)
        if n > 0:
            speed = min(self.k_position * n, np.sqrt(2.0 * BRAKING_FRACTION * self.a_max * n))
            v_des = v_des + e * (speed / n)
        return self._advance(v_des)

    def brake(self) -> SmootherState:
        """One tick of decelerating to rest (within ``a_max``); stays at rest once there."""
        if float(np.linalg.norm(self.v)) <= self.a_max * self.dt:
            # the last bit of speed: stop exactly rather than creep forever
            a = -self.v / self.dt
            self.x = self.x + 0.5 * self.v * self.dt
            self.v = np.zeros(3)
            self.a = a
            return self.state
        return self._advance(np.zeros(3))


# -- mapping ----------------------------------------------------------------------------------


class MotionMapping:
    """Master position → robot target: ``x = x_anchor + scale · (p − p_anchor)``.

    ``anchor(x_robot, p_master)`` is called on an engage and on a clutch release, so the robot never
    jumps to wherever the master was moved meanwhile. ``scale``: motion scaling [-] (0.5 means the
    robot moves half of the master's motion).
    """

    def __init__(self, scale: float = 1.0) -> None:
        self.scale = number(scale, "motion scale", positive=True)
        self.x_anchor = np.zeros(3)
        self.p_anchor = np.zeros(3)

    def anchor(self, x_robot: ArrayLike, p_master: ArrayLike) -> None:
        self.x_anchor = np.array(x_robot, dtype=float)
        self.p_anchor = np.array(p_master, dtype=float)

    def position(self, p_master: ArrayLike) -> np.ndarray:
        return self.x_anchor + self.scale * (np.asarray(p_master, float) - self.p_anchor)

    def velocity(self, v_master: ArrayLike) -> np.ndarray:
        return self.scale * np.asarray(v_master, float)


# -- the chain and the watchdog --------------------------------------------------------------


@dataclass(frozen=True)
class SafetyConfig:
    """Options of the safety chain. Times in [s], speeds [m/s], accelerations [m/s²]."""

    dt: float = 1e-3
    """Control period [s]."""
    scale: float = 1.0
    """Motion scaling master → robot [-]."""
    v_max: float = 0.25
    a_max: float = 3.0
    j_max: float | None = None
    watchdog_s: float = 0.030
    """No valid command for this long → hold [s]."""
    extrapolation_s: float = 0.005
    """With ``velocity_valid``, the target is extrapolated this long after the last command at most
    (covers a few lost packets) [s]; then it waits."""
    workspace: Workspace | None = None
    """Where the target may go; None: anywhere (``trocar serve --workspace none``)."""
    workspace_margin: float = 0.05
    """A target up to this far outside the workspace is clamped to it; farther, the command is
    refused and the robot holds (fault ``WORKSPACE``) [m]."""

    def __post_init__(self) -> None:
        for name, low, high, unit in _CONFIG_BOUNDS:
            v = getattr(self, name)
            if v is None and name == "j_max":
                continue
            if not (isinstance(v, int | float) and np.isfinite(v) and low < v <= high):
                raise ConfigurationError(
                    f"safety option {name} must be in ({low:g}, {high:g}] {unit}, got {v!r}"
                )
        if not np.isfinite(self.extrapolation_s) or not 0 <= self.extrapolation_s <= 0.1:
            raise ConfigurationError(
                f"extrapolation_s must be in [0, 0.1] [s], got {self.extrapolation_s}"
            )
        if not np.isfinite(self.workspace_margin) or not 0 <= self.workspace_margin <= 1.0:
            raise ConfigurationError(
                f"workspace_margin must be in [0, 1] [m], got {self.workspace_margin}"
            )


_CONFIG_BOUNDS = (
    ("dt", 0.0, 0.1, "[s]"),
    ("scale", 0.0, 10.0, "[-]"),
    ("v_max", 0.0, 2.0, "[m/s]"),
    ("a_max", 0.0, 100.0, "[m/s²]"),
    ("j_max", 0.0, 1e5, "[m/s³]"),
    ("watchdog_s", 0.0, 1.0, "[s]"),
)
"""(option, exclusive lower bound, upper bound, unit) of ``SafetyConfig``: what a surgical
teleoperation can sensibly ask for, and what keeps the chain's arithmetic far from overflow."""


class SafeReference(NamedTuple):
    """What the safety chain gives the control loop at one tick."""

    position: np.ndarray
    """Tip reference [m] (3,), base frame."""
    velocity: np.ndarray
    """[m/s] (3,)."""
    acceleration: np.ndarray
    """[m/s²] (3,)."""
    state: RobotState
    fault: FaultCode
    command_sequence: int
    """Sequence of the newest command taken into account (0 before any)."""


class TeleopSafety:
    """The whole chain: feed accepted commands with ``on_command``, call ``step`` once per tick."""

    def __init__(self, config: SafetyConfig, start_tip_in_base: ArrayLike) -> None:
        self.config = config
        self.smoother = Smoother(config.dt, config.v_max, config.a_max, config.j_max)
        self.mapping = MotionMapping(config.scale)
        self.start_tip_in_base = vector(start_tip_in_base, "start_tip_in_base")
        self.reset()

    def reset(self) -> None:
        self.smoother.reset(self.start_tip_in_base)
        self.state = RobotState.WAITING
        self.fault = FaultCode.NONE
        self.last_command: CommandPacket | None = None
        self.last_command_time_s: float | None = None
        self._last_enable = False
        self._clutched = False
        self._rebase = False
        self.measured_tip_in_base: np.ndarray | None = None
        """The loop's latest measured tip [m]; a re-engage after a control fault starts there."""
        self.watchdog_trips = 0
        self.engagements = 0
        self.clamped_commands = 0
        self.refused_commands = 0
        self.control_faults = 0
        self.sessions = 0
        self.hold_started_s: float | None = None
        """Time of the last entry into HOLDING by the watchdog [s]."""

    # -- events -----------------------------------------------------------------------------
    def _engage(self, cmd: CommandPacket) -> None:
        if self._rebase and self.measured_tip_in_base is not None:
            # after a control fault the reference starts where the robot is, at rest
            self.smoother.reset(self.measured_tip_in_base)
        self._rebase = False
        self.mapping.anchor(self.smoother.x, cmd.position_in_base)
        self.state = RobotState.RUNNING
        self.fault = FaultCode.NONE
        self.engagements += 1

    def _fault_hold(self, fault: FaultCode) -> None:
        """Hold on a fault: resume only on a new rising edge of ``enable``."""
        self.state, self.fault = RobotState.HOLDING, fault
        self._last_enable = True

    def new_session(self) -> None:
        """A new master session took over: hold (if moving) and demand an enable edge."""
        self.sessions += 1
        if self.state is RobotState.RUNNING:
            self.state, self.fault = RobotState.HOLDING, FaultCode.DISABLED
        self._last_enable = True
        self._clutched = False

    def control_fault(self) -> None:
        """The law failed: safe hold (fault ``CONTROL``); the next engage restarts the reference at
        the measured tip."""
        self.control_faults += 1
        self._rebase = True
        self.smoother.reset(self.smoother.x)  # the reference stops where it is
        self._fault_hold(FaultCode.CONTROL)

    def _outside(self, cmd: CommandPacket) -> bool:
        """Whether the command's target lies beyond the workspace and its margin."""
        ws = self.config.workspace
        if ws is None or self.state is not RobotState.RUNNING:
            return False
        x = self.mapping.position(cmd.position_in_base)
        return ws.distance_outside(x) > self.config.workspace_margin

    def on_command(self, cmd: CommandPacket, receive_time_s: float) -> bool:
        """Take a newly accepted command, read at ``receive_time_s`` (the loop's clock) [s].

        Returns False when the command was refused (its target beyond the workspace and its
        margin): the robot then holds with fault ``WORKSPACE`` until re-enabled."""
        rising = cmd.enable and not self._last_enable
        if cmd.enable and not rising and not cmd.clutch and self._outside(cmd):
            self.refused_commands += 1
            self._fault_hold(FaultCode.WORKSPACE)
            return False
        self.last_command = cmd
        self.last_command_time_s = receive_time_s
        self._last_enable = cmd.enable
        if not cmd.enable:
            if self.state is RobotState.RUNNING or (
                self.state is RobotState.HOLDING and self.fault is FaultCode.NONE
            ):
                self.state, self.fault = RobotState.HOLDING, FaultCode.DISABLED
            self._clutched = cmd.clutch
            return True
        if rising:
            self._clutched = cmd.clutch
            self._engage(cmd)
            if cmd.clutch:
                self.state = RobotState.HOLDING
            return True
        if self.state is RobotState.RUNNING and cmd.clutch and not self._clutched:
            self.state, self.fault = RobotState.HOLDING, FaultCode.NONE
        elif (
            self.state is RobotState.HOLDING
            and self.fault is FaultCode.NONE
            and self._clutched
            and not cmd.clutch
        ):
            self._engage(cmd)  # clutch released: re-anchor where the robot stands
        self._clutched = cmd.clutch
        return True

    def _target(self, now_s: float) -> tuple[np.ndarray, np.ndarray]:
        cmd, t_cmd = self.last_command, self.last_command_time_s
        if cmd is None or t_cmd is None:  # RUNNING follows an accepted command
            raise RuntimeError("TeleopSafety: running without a command")
        p = np.asarray(cmd.position_in_base, float)
        v_master = np.zeros(3)
        if cmd.velocity_valid:
            age = max(0.0, now_s - t_cmd)
            v_master = np.asarray(cmd.velocity_in_base, float)
            if age < self.config.extrapolation_s:
                p = p + v_master * age
            else:
                p = p + v_master * self.config.extrapolation_s
                v_master = np.zeros(3)
        x = self.mapping.position(p)
        v = self.mapping.velocity(v_master)
        if self.config.workspace is not None:
            x, clamped = self.config.workspace.clamp(x)
            if clamped:
                self.clamped_commands += 1
                v = np.zeros(3)
        return x, v

    def step(self, now_s: float, periods: int = 1) -> SafeReference:
        """The reference for the tick at ``now_s`` (the loop's clock) [s]; ``periods`` > 1 when
        the loop skipped late ticks: the smoother then advances over all of them."""
        engaged = self.state is RobotState.RUNNING or (
            self.state is RobotState.HOLDING and self.fault is FaultCode.NONE
        )  # following, or holding on the clutch
        t_cmd = self.last_command_time_s  # set whenever engaged (by an accepted command)
        if engaged and t_cmd is not None and now_s - t_cmd > self.config.watchdog_s:
            self.state, self.fault = RobotState.HOLDING, FaultCode.WATCHDOG
            self.watchdog_trips += 1
            self.hold_started_s = now_s
            self._last_enable = True  # demand enable off → on before resuming
        for i in range(max(1, int(periods)) - 1, -1, -1):
            if self.state is RobotState.RUNNING:
                s = self.smoother.step(*self._target(now_s - i * self.config.dt))
            else:
                s = self.smoother.brake()
        seq = 0 if self.last_command is None else self.last_command.sequence
        return SafeReference(s.position, s.velocity, s.acceleration, self.state, self.fault, seq)

    def counters(self) -> dict[str, int]:
        return {
            "watchdog_trips": self.watchdog_trips,
            "engagements": self.engagements,
            "clamped_commands": self.clamped_commands,
            "refused_commands": self.refused_commands,
            "control_faults": self.control_faults,
            "sessions": self.sessions,
        }


def scenario_workspace(scenario: Scenario, margin: float = 0.02, n_samples: int = 200) -> Workspace:
    """The default workspace of ``trocar serve``: the box that bounds the scenario's reference
    paths (line, circle, helix: positions the robot reaches with the instrument through the
    trocar), grown by ``margin`` [m] on every side. ``tests/teleop/test_workspace.py`` checks, for
    the built-in robots, that every corner and face centre of the box is reachable with the
    instrument through the trocar within the joint limits."""
    from trocar.scenario import PATH_NAMES

    number(margin, "workspace margin [m]", nonnegative=True)
    points = []
    for name in PATH_NAMES:
        path = scenario.path(name)
        t = np.linspace(0.0, path.total_duration, int(n_samples))
        points.append(path.sample_many(t).position)
    p = np.concatenate(points)
    return Workspace.box(p.min(axis=0) - margin, p.max(axis=0) + margin)


def parse_workspace(text: str, scenario: Scenario | None = None) -> Workspace | None:
    """``--workspace`` of ``trocar serve``: ``auto`` (``scenario_workspace``), ``none``,
    ``sphere:X,Y,Z,R`` or ``box:X0,Y0,Z0,X1,Y1,Z1`` (base frame, metres)."""
    t = text.strip().lower()
    if t == "none":
        return None
    if t == "auto":
        if scenario is None:
            raise ConfigurationError("--workspace auto needs the robot's scenario")
        return scenario_workspace(scenario)
    kind, _, rest = t.partition(":")
    try:
        values = [float(v) for v in rest.split(",")] if rest else []
    except ValueError:
        values = None
    if kind == "sphere" and values is not None and len(values) == 4:
        return Workspace.sphere(values[:3], values[3])
    if kind == "box" and values is not None and len(values) == 6:
        return Workspace.box(values[:3], values[3:])
    raise ConfigurationError(
        f"--workspace {text!r}: give auto, none, sphere:X,Y,Z,R or box:X0,Y0,Z0,X1,Y1,Z1 "
        "(base frame, metres)"
    )
