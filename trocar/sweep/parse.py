"""Reading a sweep file into a ``SweepSpec``: every table and key checked before anything runs.

``parse_sweep`` goes table by table — [sweep] (robot, paths, laws, sampling, counts), [fixed],
[axes] (each axis in one of three forms), [report] — then checks the time steps and builds every
law at the corners of the swept options. Each step raises ``SweepSpecError`` naming the file, the
table and the key (``trocar.sweep.parameters``).
"""

from __future__ import annotations

import difflib
import itertools
from collections.abc import Iterable
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal, overload

from trocar import validate
from trocar.errors import TrocarError
from trocar.sweep.parameters import (
    SweepSpecError,
    check_value,
    declarations,
    link_of,
    not_a_parameter,
    parameter,
    place,
    where_error,
)
from trocar.sweep.sampling import grid_values
from trocar.sweep.spec import Axis, ReportSpec, SweepSpec

if TYPE_CHECKING:
    from trocar.robot.protocol import Robot
    from trocar.robot.robot import Robot as LoadedRobot
    from trocar.scenario import Scenario

__all__ = ["parse_sweep"]

SAMPLINGS = ("grid", "random", "lhs")
SCALES = ("linear", "log")

_TABLES = ("sweep", "fixed", "axes", "report")
_SWEEP_KEYS = {"name", "robot", "paths", "laws", "sampling", "samples", "replicates", "seed", "out"}
_REPORT_KEYS = {"x", "y", "tracking_bound_mm"}
_AXIS_KEYS = {"values", "start", "stop", "num", "low", "high", "scale"}
_AXIS_FORMS = (
    ("values", {"values"}),
    ("grid", {"start", "stop", "num"}),
    ("range", {"low", "high"}),
)


def parse_sweep(data: dict, source: str = "<memory>", base_dir: Path | None = None) -> SweepSpec:
    """Validate a parsed sweep file: keys, values, ranges, robot, laws, law options, paths.
    Loads the robot (to know its links and build each law once); runs nothing."""
    where = str(source)
    base_dir = Path(".") if base_dir is None else Path(base_dir)
    _check_tables(data, where)
    robot_name, head = _parse_head(data["sweep"], where, base_dir)
    robot, scenario = _load_robot(where, robot_name, base_dir)
    fixed, fixed_options = _parse_fixed(data.get("fixed", {}), where, robot.nq, base_dir)
    axes = _parse_axes(data, where, robot_name, head["sampling"], robot.nq, fixed | fixed_options)
    spec = SweepSpec(
        source=where,
        **head,
        fixed=fixed,
        fixed_law_options=fixed_options,
        axes=axes,
        report=_parse_report(data.get("report", {}), where, axes),
        nq=robot.nq,
        p_tr=(float(scenario.p_tr[0]), float(scenario.p_tr[1]), float(scenario.p_tr[2])),
    )
    _check_timing(spec)
    _check_laws(spec, robot)
    return spec


def _keys(data: dict, where: str, table: str, allowed: Iterable[str]) -> None:
    """Refuse a key of ``[table]`` not in ``allowed``, naming the closest one."""
    validate.table(data, place(where, table), optional=allowed, error=SweepSpecError)


@overload
def _number(value: object, where: str, table: str, key: str, *, integer: Literal[True]) -> int: ...
@overload
def _number(
    value: object, where: str, table: str, key: str, *, integer: Literal[False] = False
) -> float: ...
def _number(value: object, where: str, table: str, key: str, *, integer: bool = False) -> float:
    """``[table] key`` as a finite number (an int when ``integer``)."""
    return validate.number(value, place(where, table, key), integer=integer, error=SweepSpecError)


# -- [sweep] --------------------------------------------------------------------------------------


def _check_tables(data: dict, where: str) -> None:
    _keys(data, where, "top level", set(_TABLES))
    if "sweep" not in data:
        raise where_error(
            where, "sweep", None, "missing table (it names the robot, paths and laws)"
        )
    for t in _TABLES:
        if t in data and not isinstance(data[t], dict):
            raise where_error(where, t, None, "expected a table")


def _parse_head(sw: dict, where: str, base_dir: Path) -> tuple[str, dict]:
    """The robot's name as written, and the SweepSpec fields of the [sweep] table."""
    _keys(sw, where, "sweep", _SWEEP_KEYS)
    robot = sw.get("robot", "d2m2")
    if not isinstance(robot, str):
        raise where_error(where, "sweep", "robot", f"expected a name or a file, got {robot!r}")
    paths = _parse_paths(sw, where, base_dir)
    laws = _parse_laws(sw, where)
    sampling, samples = _parse_sampling(sw, where)
    replicates = _number(sw.get("replicates", 1), where, "sweep", "replicates", integer=True)
    if replicates < 1:
        raise where_error(where, "sweep", "replicates", f"must be >= 1, got {replicates}")
    seed = _number(sw.get("seed", 0), where, "sweep", "seed", integer=True)
    if seed < 0:
        raise where_error(where, "sweep", "seed", f"must be >= 0, got {seed}")
    out = sw.get("out")
    if out is not None and not isinstance(out, str):
        raise where_error(where, "sweep", "out", f"expected a directory name, got {out!r}")
    return robot, {
        "name": str(sw.get("name", Path(where).stem)),
        "robot": robot if not Path(robot).suffix else str(base_dir / robot),
        "paths": paths,
        "laws": laws,
        "sampling": sampling,
        "samples": int(samples) if sampling != "grid" else 1,
        "replicates": int(replicates),
        "seed": int(seed),
        "out": out,
    }


def _str_list(where: str, table: str, key: str, v: object) -> tuple[str, ...]:
    if isinstance(v, str):
        v = [v]
    if not isinstance(v, list) or not v or not all(isinstance(x, str) for x in v):
        raise where_error(where, table, key, f"expected a non-empty list of names, got {v!r}")
    if len(set(v)) != len(v):
        raise where_error(where, table, key, f"duplicate names in {v!r}")
    return tuple(v)


def _parse_paths(sw: dict, where: str, base_dir: Path) -> tuple[str, ...]:
    """The scenario's path names as given, CSV files resolved against the file's folder."""
    from trocar.scenario import PATH_NAMES

    resolved = []
    for p in _str_list(where, "sweep", "paths", sw.get("paths", ["line"])):
        if p in PATH_NAMES:
            resolved.append(p)
            continue
        f = Path(p) if Path(p).is_absolute() else base_dir / p
        if not f.is_file():
            raise where_error(
                where,
                "sweep",
                "paths",
                f"unknown path {p!r}: not one of {', '.join(PATH_NAMES)} and no such CSV file "
                f"({f})",
            )
        resolved.append(str(f))
    return tuple(resolved)


def _parse_laws(sw: dict, where: str) -> tuple[str, ...]:
    from trocar.control.registry import law_names

    laws = _str_list(where, "sweep", "laws", sw.get("laws", ["decoupling-compensated"]))
    for law in laws:
        if law not in law_names():
            close = difflib.get_close_matches(law, law_names(), n=1)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            raise where_error(
                where,
                "sweep",
                "laws",
                f"unknown law {law!r} (known: {', '.join(law_names())}){hint}",
            )
    return laws


def _parse_sampling(sw: dict, where: str) -> tuple[str, int]:
    sampling = sw.get("sampling", "grid")
    if sampling not in SAMPLINGS:
        raise where_error(
            where, "sweep", "sampling", f"{sampling!r} is not one of {', '.join(SAMPLINGS)}"
        )
    samples = _number(sw.get("samples", 1), where, "sweep", "samples", integer=True)
    if samples < 1:
        raise where_error(where, "sweep", "samples", f"must be >= 1, got {samples}")
    if sampling == "grid" and "samples" in sw:
        raise where_error(where, "sweep", "samples", "only with sampling = 'random' or 'lhs'")
    return sampling, samples


# -- [fixed] --------------------------------------------------------------------------------------


def _parse_fixed(table: dict, where: str, nq: int, base_dir: Path) -> tuple[dict, dict]:
    """(RunConfig fields, law options) held fixed."""
    fixed: dict = {}
    options: dict = {}
    for key, v in table.items():
        hint = not_a_parameter(key)
        if hint:
            raise where_error(where, "fixed", key, f"not a fixed option: {hint}")
        target = parameter(key).target
        if target in ("mass_link", "inertia_link", "offset"):
            raise where_error(
                where,
                "fixed",
                key,
                "per-link factors and trocar offsets are axes; in [fixed] give mass_scale = "
                "[one factor per link] or trocar = [x, y, z] [m]",
            )
        value = check_value(where, "fixed", key, key, v, nq)
        (options if target == "law" else fixed)[key] = value
    if "controller_robot" in fixed:
        _load_robot(
            where, fixed["controller_robot"], base_dir, table="fixed", key="controller_robot"
        )
    return fixed, options


# -- [axes] ---------------------------------------------------------------------------------------


def _parse_axes(
    data: dict, where: str, robot: str, sampling: str, nq: int, fixed: dict
) -> tuple[Axis, ...]:
    """The [axes] tables, in the file's order."""
    table = data.get("axes", {})
    if "axes" in data and not table:
        raise where_error(where, "axes", None, "empty: add [axes.NAME] tables or remove [axes]")
    axes = []
    for key, axis_table in table.items():
        _check_axis_name(where, key, robot, nq, fixed)
        axes.append(_parse_axis(where, key, axis_table, sampling, nq))
    if sampling != "grid" and not any(a.sampled for a in axes):
        raise where_error(
            where,
            "sweep",
            "sampling",
            f"sampling = {sampling!r} but no axis has low/high to sample",
        )
    return tuple(axes)


def _check_axis_name(where: str, key: str, robot_name: str, nq: int, fixed: dict) -> None:
    hint = not_a_parameter(key)
    if hint:
        raise where_error(where, "axes", key, f"not an axis: {hint}")
    param = declarations().get(key)
    if param is not None and param.sweep == "fixed":
        raise where_error(where, "axes", key, param.sweep_hint)
    if parameter(key).target in ("mass_link", "inertia_link") and not 1 <= link_of(key) <= nq:
        prefix = key.rsplit("_", 1)[0]
        raise where_error(
            where, "axes", key, f"robot {robot_name!r} has {nq} links: {prefix}_1 … {prefix}_{nq}"
        )
    if key in fixed:
        raise where_error(where, "axes", key, "also in [fixed]: a parameter is fixed or swept")


def _parse_axis(where: str, name: str, table: object, sampling: str, nq: int | None) -> Axis:
    """One [axes.NAME] table: values = [...], or start/stop/num (+ scale), or low/high (+ scale)."""
    tname = f"axes.{name}"
    if not isinstance(table, dict):
        raise where_error(
            where,
            "axes",
            name,
            "each axis is a table: [axes.NAME] with values = [...], or start/stop/num, or low/high",
        )
    _keys(table, where, tname, _AXIS_KEYS)
    scale = table.get("scale", "linear")
    if scale not in SCALES:
        raise where_error(where, tname, "scale", f"{scale!r} is not one of {', '.join(SCALES)}")
    forms = [form for form, keys in _AXIS_FORMS if keys & set(table)]
    if len(forms) != 1:
        raise where_error(
            where,
            tname,
            None,
            "give exactly one of: values = [...]; start, stop, num; low, high"
            + (f" (got {' and '.join(forms)})" if forms else ""),
        )
    if forms[0] == "values":
        return _values_axis(where, tname, name, table, nq)
    if forms[0] == "grid":
        return _grid_axis(where, tname, name, table, scale, nq)
    return _range_axis(where, tname, name, table, scale, sampling, nq)


def _values_axis(where: str, tname: str, name: str, table: dict, nq: int | None) -> Axis:
    values = table["values"]
    if not isinstance(values, list) or not values:
        raise where_error(where, tname, "values", "expected a non-empty list")
    checked = [check_value(where, tname, "values", name, v, nq) for v in values]
    numbers = all(isinstance(v, int | float) and not isinstance(v, bool) for v in checked)
    if numbers and any(isinstance(v, float) for v in checked):
        checked = [float(v) for v in checked]
    seen = []
    for v in checked:
        if v in seen:
            raise where_error(where, tname, "values", f"duplicate value {v!r}")
        seen.append(v)
    if "scale" in table:
        raise where_error(where, tname, "scale", "scale applies to start/stop/num or low/high only")
    return Axis(name, tuple(checked), None, None, "linear")


def _check_log_scale(where: str, tname: str, scale: str, a: float, b: float, what: str) -> None:
    if scale == "log" and (a == 0 or b == 0 or (a > 0) != (b > 0)):
        raise where_error(
            where,
            tname,
            "scale",
            f"log scale needs {what} of the same sign, non-zero; got {a}, {b}",
        )


def _grid_axis(where: str, tname: str, name: str, table: dict, scale: str, nq: int | None) -> Axis:
    missing = {"start", "stop", "num"} - set(table)
    if missing:
        raise where_error(where, tname, sorted(missing)[0], "start, stop and num go together")
    start = float(_number(table["start"], where, tname, "start"))
    stop = float(_number(table["stop"], where, tname, "stop"))
    num = _number(table["num"], where, tname, "num", integer=True)
    if num < 1:
        raise where_error(where, tname, "num", f"must be >= 1, got {num}")
    if num > 1 and start == stop:
        raise where_error(where, tname, "stop", "equals start: an empty range")
    _check_log_scale(where, tname, scale, start, stop, "start and stop")
    values = grid_values(start, stop, num, scale)
    checked = tuple(check_value(where, tname, "start", name, float(v), nq) for v in values)
    return Axis(name, checked, None, None, scale)


def _range_axis(
    where: str, tname: str, name: str, table: dict, scale: str, sampling: str, nq: int | None
) -> Axis:
    """low/high: a sampled axis."""
    missing = {"low", "high"} - set(table)
    if missing:
        raise where_error(where, tname, sorted(missing)[0], "low and high go together")
    if sampling == "grid":
        raise where_error(
            where,
            tname,
            "low",
            "low/high make a sampled axis, but [sweep] sampling = 'grid'; set sampling = 'lhs' "
            "or 'random' (with samples = N), or give values or start/stop/num",
        )
    kind = parameter(name).kind
    if kind is not None and not kind.sampleable:
        raise where_error(where, tname, "low", f"{name} cannot be sampled in a range; give values")
    low = float(_number(table["low"], where, tname, "low"))
    high = float(_number(table["high"], where, tname, "high"))
    if not low < high:
        raise where_error(where, tname, "high", f"must be > low, got low = {low}, high = {high}")
    check_value(where, tname, "low", name, low, nq)
    check_value(where, tname, "high", name, high, nq)
    _check_log_scale(where, tname, scale, low, high, "low and high")
    return Axis(name, None, low, high, scale)


# -- [report] -------------------------------------------------------------------------------------


def _parse_report(rep: dict, where: str, axes: tuple[Axis, ...]) -> ReportSpec:
    _keys(rep, where, "report", _REPORT_KEYS)
    axis_names = [a.name for a in axes] + ["law", "path"]
    for k in ("x", "y"):
        if k in rep and rep[k] not in axis_names:
            raise where_error(
                where, "report", k, f"{rep[k]!r} is not an axis (axes: {', '.join(axis_names)})"
            )
    bound = float(_number(rep.get("tracking_bound_mm", 1.0), where, "report", "tracking_bound_mm"))
    if bound <= 0:
        raise where_error(where, "report", "tracking_bound_mm", f"must be > 0, got {bound}")
    return ReportSpec(rep.get("x"), rep.get("y"), bound * 1e-3)


# -- the robot, time steps and laws ---------------------------------------------------------------

_ROBOT_CACHE: dict[str, LoadedRobot] = {}


def _load_robot(
    where: str, name: str, base_dir: Path, table: str = "sweep", key: str = "robot"
) -> tuple[LoadedRobot, Scenario]:
    from trocar.robot import load_robot
    from trocar.scenario import reference_scenario

    target = name if not Path(name).suffix or Path(name).is_absolute() else str(base_dir / name)
    try:
        robot = _ROBOT_CACHE.get(target) or load_robot(target)
    except (TrocarError, OSError) as exc:
        raise where_error(where, table, key, f"cannot load robot {name!r}: {exc}") from exc
    _ROBOT_CACHE[target] = robot
    try:
        scenario = reference_scenario(robot)
    except (TrocarError, OSError) as exc:
        raise where_error(
            where, table, key, f"robot {name!r} has no reference scenario: {exc}"
        ) from exc
    return robot, scenario


def _axis_values(spec: SweepSpec, name: str) -> list[Any]:
    if name in spec.fixed:
        return [spec.fixed[name]]
    for a in spec.axes:
        if a.name == name:
            return list(a.values) if a.values is not None else [a.low, a.high]
    return []


def _check_timing(spec: SweepSpec) -> None:
    from trocar.experiment import RunConfig
    from trocar.run_schema import default_of

    plant = _axis_values(spec, "plant_dt") or [default_of(RunConfig, "plant_dt")]
    control = _axis_values(spec, "control_dt") or [default_of(RunConfig, "control_dt")]
    for p, c in itertools.product(plant, control):
        ratio = c / p
        if abs(ratio - round(ratio)) > 1e-9 * max(ratio, 1.0) or round(ratio) < 1:
            table = "axes.plant_dt" if any(a.name == "plant_dt" for a in spec.axes) else "fixed"
            raise where_error(
                spec.source,
                table,
                "plant_dt",
                f"the plant step {p:g} s must divide the control period {c:g} s",
            )


def _check_laws(spec: SweepSpec, robot: Robot) -> None:
    """Build every law at the corners of the swept option values: an unknown option or a value
    the law refuses is a spec error, before any run."""
    from trocar.control.registry import make_law

    option_axes = [a for a in spec.axes if parameter(a.name).target == "law"]
    choices = [
        [a.values[0], a.values[-1]] if a.values is not None else [a.low, a.high]
        for a in option_axes
    ]
    for law in spec.laws:
        for combo in itertools.product(*choices):
            options = dict(spec.fixed_law_options)
            options.update(zip((a.name for a in option_axes), combo, strict=True))
            try:
                make_law(law, robot, **options)
            except (TrocarError, TypeError, ValueError) as exc:
                raise _refused(spec, law, options, option_axes, exc) from exc


def _refused(
    spec: SweepSpec, law: str, options: dict, option_axes: list[Axis], exc: Exception
) -> SweepSpecError:
    """The error for a law that refuses ``options``, at the option it names."""
    bad = [k for k in options if f"'{k}'" in str(exc) or f" {k} " in f" {exc} "] or sorted(options)
    table = "axes." + bad[0] if bad[0] in {a.name for a in option_axes} else "fixed"
    close = difflib.get_close_matches(bad[0], sorted(declarations()), n=1)
    hint = f"; did you mean the run option {close[0]!r}?" if close else ""
    return where_error(
        spec.source, table, bad[0], f"law {law!r} refuses options {options}: {exc}{hint}"
    )
