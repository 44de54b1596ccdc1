"""The scenario: nominal posture, trocar point and the three reference paths.

A ``Scenario`` holds the nominal posture ``q_nom``, the trocar point ``p_tr`` [m] (base frame) and
the parameters of the line, circle and helix, their positions given **relative to the trocar**, so
that moving the trocar moves the paths with it. Every field is overridable
(``dataclasses.replace(scenario, circle_radius=0.03)``).

``reference_scenario(robot)`` loads the built-in scenario file of that robot
(``trocar/data/scenarios/<robot name>.toml``; D2M2's is the paper's setup, docs/paper.md);
``load_scenario(file, robot)``
reads any scenario file, whose trocar may be placed relative to the tip at ``q_nom`` and whose
paths may be placed relative to the trocar, to the tip at ``q_nom`` or in the base frame — so a
scenario written for one robot's geometry can be written for another (a URDF arm). Format:
``docs/paths.md``.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, field, fields, replace
from pathlib import Path as FilePath
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from trocar import validate
from trocar.errors import ConfigurationError
from trocar.paths import (
    DEFAULT_HOLD_S,
    Path,
    ReachabilityReport,
    check_path_reachable,
    circle_path,
    helix_path,
    line_path,
    solve_start_configuration,
    waypoint_path,
)
from trocar.robot.protocol import Robot
from trocar.trocar_motion import (
    BreathingTrocar,
    FixedTrocar,
    StepTrocar,
    TrocarMotion,
)

__all__ = [
    "BUILTIN_SCENARIO_DIR",
    "PATH_NAMES",
    "Scenario",
    "builtin_scenarios",
    "load_scenario",
    "reference_scenario",
]

BUILTIN_SCENARIO_DIR = FilePath(__file__).parent / "data" / "scenarios"
"""Where the built-in scenario files live (one per robot, named after it)."""

PATH_NAMES = ("line", "circle", "helix")
"""The reference paths every scenario defines."""


def _frozen_vector(value: ArrayLike, where: str, size: int | None = 3) -> np.ndarray:
    out = validate.vector(value, where, size=size)
    out.flags.writeable = False
    return out


def _default(*xyz: float) -> Any:
    """A field default: the vector ``xyz``, a new array per scenario (``__post_init__`` checks it
    and makes it read-only)."""
    return field(default_factory=lambda: np.array(xyz))


@dataclass(frozen=True, eq=False)
class Scenario:
    """Posture, trocar and reference paths. Vectors in the base frame; path positions relative to
    ``p_tr`` (``*_from_trocar``). Lengths [m], speeds [m/s], accelerations [m/s²], times [s],
    angles [rad]."""

    q_nom: np.ndarray
    """Nominal posture [m, rad] (nq,): the guess for the start configurations."""
    p_tr: np.ndarray
    """Trocar point x_Tr [m] (3,), base frame (its rest point when ``trocar_motion`` is set)."""
    hold: float = DEFAULT_HOLD_S
    """Hold at the last point of every path [s]."""
    name: str = "custom"
    robot: str | None = None
    """Name of the robot the scenario was written for (None: any)."""
    line_start_from_trocar: np.ndarray = _default(-0.06, 0.0, -0.12)
    line_direction: np.ndarray = _default(0.8, 0.0, -0.6)
    line_length: float = 0.20
    line_v_max: float = 0.16
    line_a_max: float = 0.25
    circle_center_from_trocar: np.ndarray = _default(0.0, 0.0, -0.12)
    circle_radius: float = 0.05
    circle_period: float = 4.0
    circle_normal: np.ndarray = _default(0.0, 0.0, 1.0)
    circle_start_angle: float = 0.0
    helix_center_from_trocar: np.ndarray = _default(0.0, 0.0, -0.12)
    helix_radius: float = 0.05
    helix_pitch: float = 0.02
    """Descent per turn [m]."""
    helix_turns: float = 2.0
    helix_duration: float = 8.0
    helix_normal: np.ndarray = _default(0.0, 0.0, 1.0)
    helix_start_angle: float = 0.0
    trocar_motion: TrocarMotion | None = None
    """How the trocar moves; None: fixed at ``p_tr``."""
    source: str | None = None
    """The scenario file it came from, if any."""
    description: str = ""

    def __post_init__(self) -> None:
        object.__setattr__(self, "q_nom", _frozen_vector(self.q_nom, "q_nom [m, rad]", None))
        for f in fields(self):
            if f.name == "p_tr" or f.name.endswith(("_from_trocar", "_direction", "_normal")):
                object.__setattr__(self, f.name, _frozen_vector(getattr(self, f.name), f.name))
        if self.trocar_motion is not None and not isinstance(self.trocar_motion, TrocarMotion):
            raise ConfigurationError(
                f"trocar_motion must be a TrocarMotion, got {self.trocar_motion!r}"
            )
        # Build every path once so that a bad value fails here, with the field's name.
        for name in PATH_NAMES:
            self.path(name)

    # -- positions in the base frame ---------------------------------------------------------
    @property
    def line_start(self) -> np.ndarray:
        """Line start [m], base frame."""
        return self.p_tr + self.line_start_from_trocar

    @property
    def circle_center(self) -> np.ndarray:
        """Circle centre [m], base frame."""
        return self.p_tr + self.circle_center_from_trocar

    @property
    def helix_center(self) -> np.ndarray:
        """Helix centre (at its top) [m], base frame."""
        return self.p_tr + self.helix_center_from_trocar

    # -- what the runs use -------------------------------------------------------------------
    def path(
        self,
        name: str | FilePath,
        *,
        speed: float | None = None,
        a_max: float | None = None,
        timing: str = "rest",
        relative_to: str = "base",
    ) -> Path:
        """``"line"``, ``"circle"``, ``"helix"``, or a waypoint CSV file (``speed``, ``a_max``,
        ``timing`` as in ``waypoint_path``; ``relative_to="trocar"`` adds ``p_tr`` to its points,
        ``"base"`` takes them as they are). Every path ends with a ``hold`` [s]."""
        if name == "line":
            return line_path(
                self.line_start,
                self.line_direction,
                self.line_length,
                self.line_v_max,
                self.line_a_max,
                name="line",
                hold=self.hold,
            )
        if name == "circle":
            return circle_path(
                self.circle_center,
                self.circle_radius,
                self.circle_period,
                normal=self.circle_normal,
                start_angle=self.circle_start_angle,
                name="circle",
                hold=self.hold,
            )
        if name == "helix":
            return helix_path(
                self.helix_center,
                self.helix_radius,
                self.helix_pitch,
                self.helix_turns,
                self.helix_duration,
                normal=self.helix_normal,
                start_angle=self.helix_start_angle,
                name="helix",
                hold=self.hold,
            )
        if isinstance(name, str | FilePath) and (
            str(name).lower().endswith(".csv") or FilePath(name).is_file()
        ):
            if relative_to not in ("base", "trocar"):
                raise ConfigurationError(
                    f"relative_to must be 'base' or 'trocar', got {relative_to!r}"
                )
            offset = self.p_tr if relative_to == "trocar" else np.zeros(3)
            return waypoint_path(
                name, speed=speed, a_max=a_max, timing=timing, offset=offset, hold=self.hold
            )
        raise ConfigurationError(
            f"unknown path {name!r}: use one of {', '.join(PATH_NAMES)} or a waypoint .csv file"
        )

    def trocar(self) -> TrocarMotion:
        """The trocar motion (fixed at ``p_tr`` unless ``trocar_motion`` is set)."""
        return self.trocar_motion if self.trocar_motion is not None else FixedTrocar(self.p_tr)

    def start_configuration(self, robot: Robot, path: Path, **options: Any) -> np.ndarray:
        """q [m, rad] with the tip at the path's start and D = 0 at t = 0, from ``q_nom``
        (``options``: ``tol``, ``max_iter``, ``null_gain`` of ``solve_start_configuration``)."""
        self._check_robot(robot)
        return solve_start_configuration(
            robot, path.start, self.trocar().position(0.0), self.q_nom, **options
        )

    def check(self, robot: Robot, path: Path, n_samples: int | None = None) -> ReachabilityReport:
        """Solve the start configuration and follow the whole path (``check_path_reachable``)."""
        q0 = self.start_configuration(robot, path)
        return check_path_reachable(robot, path, self.trocar(), q0, n_samples)

    def with_trocar(self, p_tr: ArrayLike) -> Scenario:
        """The same scenario with the trocar (and the paths with it) moved to ``p_tr`` [m]."""
        return replace(self, p_tr=_frozen_vector(p_tr, "p_tr"), trocar_motion=None)

    def _check_robot(self, robot: Robot) -> None:
        if robot.nq != self.q_nom.size:
            raise ConfigurationError(
                f"scenario {self.name!r} has q_nom with {self.q_nom.size} joints, robot "
                f"{robot.name!r} has {robot.nq}"
            )

    def describe(self) -> dict:
        """JSON-able record of every field, the base-frame positions and the trocar motion."""
        out = {}
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, np.ndarray):
                v = v.tolist()
            elif isinstance(v, TrocarMotion):
                v = v.describe()
            out[f.name] = v
        out["trocar_motion"] = self.trocar().describe()
        out["line_start"] = self.line_start.tolist()
        out["circle_center"] = self.circle_center.tolist()
        out["helix_center"] = self.helix_center.tolist()
        return out


# -- scenario files ---------------------------------------------------------------------------
def _table(data: dict, key: str, where: str, allowed: set[str]) -> dict:
    return validate.table(data.get(key, {}), f"{where}: [{key}]", (), allowed)


def _place(
    table: dict, key: str, section: str, where: str, frames: dict[str, np.ndarray]
) -> np.ndarray:
    """``table[key]`` expressed in the base frame, given ``relative_to`` (one of ``frames``)."""
    rel = table.get("relative_to", next(iter(frames)))
    if rel not in frames:
        raise ConfigurationError(
            f"{where}: [{section}] relative_to = {rel!r}; use one of {', '.join(frames)}"
        )
    return frames[rel] + validate.vector(table[key], f"{where}: [{section}] {key}", "3 numbers [m]")


def load_scenario(file: str | FilePath, robot: Robot) -> Scenario:
    """Read a scenario TOML file for ``robot`` (a ``Robot``; the tip at ``q_nom`` places the
    trocar when ``[trocar] relative_to = "tip"``). Errors name the file, the table and the key."""
    path = FilePath(file)
    where = str(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ConfigurationError(f"{where}: scenario file not found") from None
    except (OSError, tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ConfigurationError(f"{where}: cannot read the scenario file: {exc}") from None
    validate.table(data, where, (), {"scenario", "trocar", "line", "circle", "helix"})
    head = _table(data, "scenario", where, {"name", "robot", "description", "q_nom", "hold"})
    if "q_nom" not in head:
        raise ConfigurationError(f"{where}: [scenario] q_nom is required (the nominal posture)")
    q_nom = np.array(
        validate.number_list(head["q_nom"], f"{where}: [scenario] q_nom", item=validate.angle)
    )
    written_for = head.get("robot")
    if written_for is not None and written_for != robot.name:
        raise ConfigurationError(
            f"{where}: the scenario was written for robot {written_for!r}, not {robot.name!r} "
            "(remove [scenario] robot to use it with any robot of the same joints)"
        )
    if q_nom.size != robot.nq:
        raise ConfigurationError(
            f"{where}: [scenario] q_nom has {q_nom.size} values, robot {robot.name!r} has "
            f"{robot.nq} joints"
        )
    tip_nom = robot.tip_position(q_nom)

    tr = _table(data, "trocar", where, {"relative_to", "position", "motion"})
    if "position" not in tr:
        raise ConfigurationError(f"{where}: [trocar] position is required")
    p_tr = _place(tr, "position", "trocar", where, {"tip": tip_nom, "base": np.zeros(3)})
    kwargs: dict = {
        "q_nom": q_nom,
        "p_tr": p_tr,
        "name": head.get("name", path.stem),
        "robot": written_for,
        "description": head.get("description", ""),
        "source": where,
    }
    if "hold" in head:
        kwargs["hold"] = head["hold"]
    if "motion" in tr:
        kwargs["trocar_motion"] = _motion(tr["motion"], p_tr, where)

    frames = {"trocar": np.zeros(3), "tip": tip_nom - p_tr, "base": -p_tr}
    sections = {
        "line": ("start", {"direction", "length", "v_max", "a_max"}),
        "circle": ("center", {"radius", "period", "normal", "start_angle"}),
        "helix": ("center", {"radius", "pitch", "turns", "duration", "normal", "start_angle"}),
    }
    for section, (point, keys) in sections.items():
        table = _table(data, section, where, {"relative_to", point, *keys})
        if point in table:
            kwargs[f"{section}_{point}_from_trocar"] = _place(table, point, section, where, frames)
        for key in keys:
            if key in table:
                value = table[key]
                if key == "start_angle":
                    value = validate.angle(value, f"{where}: [{section}] {key}")
                kwargs[f"{section}_{key}"] = value
    try:
        return Scenario(**kwargs)
    except ConfigurationError as exc:
        raise ConfigurationError(f"{where}: {exc}") from None


def _motion(table: object, p_tr: np.ndarray, where: str) -> TrocarMotion:
    w = f"{where}: [trocar.motion]"
    if not isinstance(table, dict) or "kind" not in table:
        raise ConfigurationError(f"{w} must be a table with kind = 'fixed'|'breathing'|'step'")
    kind = table["kind"]
    allowed = {
        "fixed": set(),
        "breathing": {"amplitude", "frequency", "direction", "phase"},
        "step": {"offset", "t_step", "ramp"},
    }
    if kind not in allowed:
        raise ConfigurationError(f"{w} kind = {kind!r}; use 'fixed', 'breathing' or 'step'")
    args = {k: v for k, v in table.items() if k != "kind"}
    validate.table(args, f"{w} (kind {kind!r})", (), allowed[kind])
    try:
        if kind == "fixed":
            return FixedTrocar(p_tr)
        if kind == "breathing":
            return BreathingTrocar(p_tr, **args)
        return StepTrocar(p_tr, **args)
    except (ConfigurationError, TypeError) as exc:
        raise ConfigurationError(f"{w}: {exc}") from None


def builtin_scenarios() -> list[str]:
    """Names of the robots that have a built-in scenario file."""
    return sorted(p.stem for p in BUILTIN_SCENARIO_DIR.glob("*.toml"))


def reference_scenario(robot: Robot) -> Scenario:
    """The built-in reference scenario of ``robot`` (``trocar/data/scenarios/<name>.toml``);
    for D2M2 that is the paper's setup (docs/paper.md). A robot without one: write a scenario
    file and ``load_scenario``."""
    file = BUILTIN_SCENARIO_DIR / f"{robot.name}.toml"
    if not file.is_file():
        raise ConfigurationError(
            f"no built-in scenario for robot {robot.name!r} (there are: "
            f"{', '.join(builtin_scenarios()) or 'none'}); write one (docs/paths.md, 'Scenario "
            "files') and load it with trocar.scenario.load_scenario(file, robot)"
        )
    return load_scenario(file, robot)
