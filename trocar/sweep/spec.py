"""The sweep file: which runs a sweep is made of, validated before anything runs.

A sweep file is TOML (format: ``docs/sweeps.md``)::

    [sweep]                       # what is swept and how
    robot = "d2m2"
    paths = ["line"]              # "line", "circle", "helix" or CSV waypoint files
    laws = ["decoupling-compensated"]
    sampling = "grid"             # "grid", "random" or "lhs" (for the axes given by low/high)
    samples = 32                  # points drawn for the low/high axes (random, lhs)
    replicates = 1                # runs per point, each with its own derived noise seed
    seed = 0                      # sweep seed: samples and derived noise seeds

    [fixed]                       # RunConfig fields and law options common to every run
    noise = "noisy+filter"

    [axes.alpha]                  # one table per swept parameter
    values = [-500, -2000, -8000] # or start/stop/num (+ scale), or low/high (+ scale)

    [report]
    x = "alpha"                   # axes of the summary heat maps
    tracking_bound_mm = 1.0       # the best row minimises D max with tracking error ≤ this

Every error is a ``SweepSpecError`` whose message names the file, the table and the key.
"""

from __future__ import annotations

import difflib
import hashlib
import itertools
import json
import math
import tomllib
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from trocar.errors import ConfigurationError, TrocarError
from trocar.sweep.sampling import grid_values

__all__ = [
    "Axis",
    "ReportSpec",
    "SweepRun",
    "SweepSpec",
    "SweepSpecError",
    "derive_seed",
    "load_sweep",
    "parse_sweep",
    "run_key",
]

SAMPLINGS = ("grid", "random", "lhs")
SCALES = ("linear", "log")

_SWEEP_KEYS = {"name", "robot", "paths", "laws", "sampling", "samples", "replicates", "seed", "out"}
_REPORT_KEYS = {"x", "y", "tracking_bound_mm"}
_AXIS_KEYS = {"values", "start", "stop", "num", "low", "high", "scale"}
_NOT_PARAMETERS = {
    "robot": "name the robot in [sweep] robot",
    "path": "list the paths in [sweep] paths",
    "law": "list the laws in [sweep] laws",
    "law_options": "give law options directly by name (for example kp = 3000)",
}
_TROCAR_OFFSETS = ("trocar_offset_x", "trocar_offset_y", "trocar_offset_z")

# Parameter kinds: how a value of each RunConfig field (or special axis) is checked.
_POSITIVE = "float > 0"
_NON_NEGATIVE = "float >= 0"
_REAL = "float"
_KINDS: dict[str, str] = {
    "plant_dt": _POSITIVE,
    "control_dt": _POSITIVE,
    "filter_cutoff_hz": _POSITIVE,
    "mass_scale": _POSITIVE,
    "inertia_scale": _POSITIVE,
    "duration": _POSITIVE,
    "guard_d_limit": _POSITIVE,
    "noise_sigma_scale": _NON_NEGATIVE,
    "trocar_depth": _REAL,
    "trocar_offset_x": _REAL,
    "trocar_offset_y": _REAL,
    "trocar_offset_z": _REAL,
    "seed": "int >= 0",
    "model_error_seed": "int >= 0",
    "tau_limit": "bool",
    "noise": "choice",
    "plant": "choice",
    "trocar_motion": "choice",
    "controller_robot": "str",
    "trocar": "3 floats",
}


class SweepSpecError(ConfigurationError):
    """A sweep file is malformed; the message names the file, the table and the key."""


class Axis(NamedTuple):
    """One swept parameter."""

    name: str
    """RunConfig field, law option, ``mass_scale_<j>`` / ``inertia_scale_<j>`` (link j, from 1)
    or ``trocar_offset_{x,y,z}`` [m]."""
    values: tuple | None
    """The grid values (``values`` or ``start``/``stop``/``num``); None for a sampled axis."""
    low: float | None
    """Lower bound of a sampled axis (``sampling`` random or lhs) in the parameter's unit."""
    high: float | None
    """Upper bound of a sampled axis."""
    scale: str
    """'linear' or 'log' (log-uniform samples, geometric grid)."""

    @property
    def sampled(self) -> bool:
        return self.values is None


class ReportSpec(NamedTuple):
    """What the summary shows."""

    x: str | None
    """Axis (or 'law', 'path') of the heat maps' horizontal axis; None: the first swept axis."""
    y: str | None
    """Axis of the vertical axis; None: the second swept axis (or a 1-D plot)."""
    tracking_bound_m: float
    """The best row minimises D max among the rows with tracking error max ≤ this [m]."""


class SweepRun(NamedTuple):
    """One run of an expanded sweep."""

    index: int
    """Position in the sweep's expansion order (laws, paths, grid, samples, replicates)."""
    key: str
    """``run_key(config)``: stable hash of every parameter of the run (resume looks it up)."""
    config: Any
    """The ``trocar.experiment.RunConfig``."""
    params: dict
    """Sweep-level parameters not in RunConfig: ``trocar_offset_{x,y,z}`` [m], ``replicate``, and
    ``axes``: the value of each swept axis as the sweep file gave it."""


def _canonical(obj):
    if isinstance(obj, dict):
        return {str(k): _canonical(v) for k, v in sorted(obj.items())}
    if isinstance(obj, list | tuple):
        return [_canonical(v) for v in obj]
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, float) and obj.is_integer() and abs(obj) < 2**53:
        return float(obj)
    return obj


_ADDED_LATER = {
    "settle_s": 0.0,
    "observer_tracking_index": None,
    "observer_cutoff_hz": 2.0,
    "model_error_seed": None,
}
"""RunConfig fields added after sweeps were first written, with their defaults: left out of the
key and the seed while at the default, so the keys and seeds of older sweep files do not change."""


def _config_dict(config) -> dict:
    d = config.as_dict()
    for name, default in _ADDED_LATER.items():
        if name in d and d[name] == default:
            del d[name]
    return d


def run_key(config) -> str:
    """16 hex digits of SHA-256 of the canonical JSON of ``config.as_dict()``: the same
    parameters give the same key on every machine and in every order."""
    text = json.dumps(_canonical(_config_dict(config)), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def derive_seed(sweep_seed: int, config, replicate: int) -> int:
    """The noise seed of a run: a hash of the sweep seed, the run's parameters (its seed left out)
    and its replicate number, in [0, 2³²). Never depends on the order runs execute in."""
    d = _config_dict(config)
    d.pop("seed", None)
    text = json.dumps(
        [int(sweep_seed), _canonical(d), int(replicate)], sort_keys=True, separators=(",", ":")
    )
    return int.from_bytes(hashlib.sha256(text.encode()).digest()[:4], "little")


@dataclass(frozen=True)
class SweepSpec:
    """A validated sweep file (see the module docstring)."""

    source: str
    """The file it was read from (for messages)."""
    name: str
    robot: str
    paths: tuple[str, ...]
    laws: tuple[str, ...]
    sampling: str
    samples: int
    replicates: int
    seed: int
    fixed: dict = field(default_factory=dict)
    """RunConfig fields held fixed (besides robot, path, law)."""
    fixed_law_options: dict = field(default_factory=dict)
    """Law options held fixed."""
    axes: tuple[Axis, ...] = ()
    report: ReportSpec = ReportSpec(None, None, 1e-3)
    out: str | None = None
    """Results directory from the file (relative to the file), None for the default."""
    nq: int = 0
    """Number of joints of the robot (for the per-link factors and the table's columns)."""
    p_tr: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """The scenario's trocar point [m] (the trocar offsets are added to it)."""

    # -- shape of the sweep ---------------------------------------------------------------------
    @property
    def grid_axes(self) -> tuple[Axis, ...]:
        return tuple(a for a in self.axes if not a.sampled)

    @property
    def sampled_axes(self) -> tuple[Axis, ...]:
        return tuple(a for a in self.axes if a.sampled)

    @property
    def n_points(self) -> int:
        """Parameter points per law and path: grid size × samples."""
        n = math.prod(len(a.values) for a in self.grid_axes)
        return n * (self.samples if self.sampled_axes else 1)

    @property
    def n_runs(self) -> int:
        return len(self.laws) * len(self.paths) * self.n_points * self.replicates

    def describe(self) -> str:
        """One line of how the run count comes about."""
        parts = [f"{len(self.laws)} law(s)", f"{len(self.paths)} path(s)"]
        for a in self.grid_axes:
            parts.append(f"{len(a.values)} {a.name}")
        if self.sampled_axes:
            names = ", ".join(a.name for a in self.sampled_axes)
            parts.append(f"{self.samples} {self.sampling} samples of ({names})")
        if self.replicates > 1:
            parts.append(f"{self.replicates} replicates")
        return f"{self.n_runs} runs = " + " × ".join(parts)

    @property
    def law_option_names(self) -> tuple[str, ...]:
        """Every law option of the sweep (fixed or swept), in order of appearance."""
        names = list(self.fixed_law_options)
        names += [a.name for a in self.axes if _target(a.name) == "law" and a.name not in names]
        return tuple(names)

    def sample_points(self) -> np.ndarray:
        """The sampled axes' values, (samples, n sampled axes), from the sweep seed."""
        from trocar.sweep.sampling import scale_unit, unit_samples

        axes = self.sampled_axes
        if not axes:
            return np.zeros((1, 0))
        u = unit_samples(self.sampling, self.samples, len(axes), self.seed)
        return np.column_stack(
            [scale_unit(u[:, j], a.low, a.high, a.scale) for j, a in enumerate(axes)]
        )

    def runs(self) -> list[SweepRun]:
        """Every run, in a fixed order; seeds derived from the sweep seed and the parameters."""
        from trocar.experiment import RunConfig

        grid = [a.values for a in self.grid_axes]
        points = self.sample_points()
        runs: list[SweepRun] = []
        keys: dict[str, int] = {}
        for law, path in itertools.product(self.laws, self.paths):
            for combo in itertools.product(*grid):
                for sample in points:
                    values = dict(zip((a.name for a in self.grid_axes), combo, strict=True))
                    values.update(
                        zip(
                            (a.name for a in self.sampled_axes),
                            (float(v) for v in sample),
                            strict=True,
                        )
                    )
                    for rep in range(self.replicates):
                        kwargs, params = self._config_kwargs(law, path, values)
                        try:
                            config = RunConfig(**kwargs)
                        except TrocarError as exc:
                            raise SweepSpecError(
                                f"{self.source}: run {law}/{path} {values}: {exc}"
                            ) from exc
                        if "seed" not in self.fixed and "seed" not in values:
                            config = replace(config, seed=derive_seed(self.seed, config, rep))
                        params["replicate"] = rep
                        params["axes"] = dict(values)
                        key = run_key(config)
                        if key in keys:
                            raise SweepSpecError(
                                f"{self.source}: runs {keys[key]} and {len(runs)} have the same "
                                f"parameters ({values}); remove duplicate axis values or give "
                                "replicates derived seeds (leave seed out of [fixed] and [axes])"
                            )
                        keys[key] = len(runs)
                        runs.append(SweepRun(len(runs), key, config, params))
        return runs

    def _config_kwargs(self, law: str, path: str, values: dict) -> tuple[dict, dict]:
        kwargs = dict(self.fixed)
        options = dict(self.fixed_law_options)
        mass = np.broadcast_to(np.asarray(kwargs.pop("mass_scale", 1.0), float), (self.nq,))
        inertia = np.broadcast_to(np.asarray(kwargs.pop("inertia_scale", 1.0), float), (self.nq,))
        mass, inertia = mass.copy(), inertia.copy()
        per_link = "mass_scale" in self.fixed and np.ndim(self.fixed["mass_scale"]) > 0
        per_link_i = "inertia_scale" in self.fixed and np.ndim(self.fixed["inertia_scale"]) > 0
        offset = np.zeros(3)
        for name, v in values.items():
            target = _target(name)
            if target == "law":
                options[name] = v
            elif target == "mass_link":
                mass[_link(name) - 1] *= v
                per_link = True
            elif target == "inertia_link":
                inertia[_link(name) - 1] *= v
                per_link_i = True
            elif target == "offset":
                offset[_TROCAR_OFFSETS.index(name)] = v
            elif name == "mass_scale":
                mass *= v
            elif name == "inertia_scale":
                inertia *= v
            else:
                kwargs[name] = v
        kwargs["mass_scale"] = tuple(float(m) for m in mass) if per_link else float(mass[0])
        kwargs["inertia_scale"] = (
            tuple(float(m) for m in inertia) if per_link_i else float(inertia[0])
        )
        params = {n: float(offset[i]) for i, n in enumerate(_TROCAR_OFFSETS)}
        if np.any(offset != 0.0):
            base = np.asarray(kwargs.get("trocar") or self.p_tr, dtype=float)
            kwargs["trocar"] = tuple(float(x) for x in base + offset)
        kwargs.update(robot=self.robot, path=path, law=law, law_options=options)
        return kwargs, params


# -- parsing ------------------------------------------------------------------------------------


def _target(name: str) -> str:
    if name.startswith("mass_scale_") and name[11:].isdigit():
        return "mass_link"
    if name.startswith("inertia_scale_") and name[14:].isdigit():
        return "inertia_link"
    if name in _TROCAR_OFFSETS:
        return "offset"
    if name in _config_fields():
        return "config"
    return "law"


def _link(name: str) -> int:
    return int(name.rsplit("_", 1)[1])


def _config_fields() -> set[str]:
    from trocar.experiment import RunConfig

    return {f.name for f in fields(RunConfig)}


def _err(where: str, table: str, key: str | None, message: str) -> SweepSpecError:
    at = f"[{table}]" + (f" {key}" if key else "")
    return SweepSpecError(f"{where}: {at}: {message}")


def _check_keys(data: dict, where: str, table: str, allowed: set[str]) -> None:
    for key in data:
        if key not in allowed:
            close = difflib.get_close_matches(key, sorted(allowed), n=1)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            raise _err(
                where,
                table,
                key,
                f"unknown key (allowed: {', '.join(sorted(allowed))}){hint}",
            )


def _number(where, table, key, v, *, integer=False) -> float | int:
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise _err(where, table, key, f"expected a number, got {v!r}")
    if not math.isfinite(v):
        raise _err(where, table, key, f"expected a finite number, got {v!r}")
    if integer and (not float(v).is_integer()):
        raise _err(where, table, key, f"expected an integer, got {v!r}")
    return int(v) if integer else v


def _check_value(where: str, table: str, key: str, name: str, v, robot_nq: int | None):
    """Check one value of parameter ``name``; returns it normalised (floats as float)."""
    from trocar.experiment import NOISE_CONDITIONS, PLANTS, TROCAR_MOTIONS

    kind = _KINDS.get(name)
    if _target(name) in ("mass_link", "inertia_link"):
        kind = _POSITIVE
    if name in ("mass_scale", "inertia_scale") and isinstance(v, list) and table == "fixed":
        if robot_nq is not None and len(v) != robot_nq:
            raise _err(
                where, table, key, f"expected 1 factor or {robot_nq} (one per link), got {len(v)}"
            )
        return [_check_value(where, table, key, name, x, robot_nq) for x in v]
    if kind in (_POSITIVE, _NON_NEGATIVE, _REAL):
        x = float(_number(where, table, key, v))
        if kind == _POSITIVE and x <= 0:
            raise _err(where, table, key, f"must be > 0, got {v!r}")
        if kind == _NON_NEGATIVE and x < 0:
            raise _err(where, table, key, f"must be >= 0, got {v!r}")
        return x
    if kind == "int >= 0":
        x = _number(where, table, key, v, integer=True)
        if x < 0:
            raise _err(where, table, key, f"must be >= 0, got {v!r}")
        return x
    if kind == "bool":
        if not isinstance(v, bool):
            raise _err(where, table, key, f"expected true or false, got {v!r}")
        return v
    if kind == "choice":
        choices = {"noise": NOISE_CONDITIONS, "plant": PLANTS, "trocar_motion": TROCAR_MOTIONS}[
            name
        ]
        if v not in choices:
            raise _err(where, table, key, f"{v!r} is not one of {', '.join(choices)}")
        return v
    if kind == "str":
        if not isinstance(v, str):
            raise _err(where, table, key, f"expected a string, got {v!r}")
        return v
    if kind == "3 floats":
        if not isinstance(v, list) or len(v) != 3:
            raise _err(where, table, key, f"expected [x, y, z] in m, got {v!r}")
        return tuple(float(_number(where, table, key, x)) for x in v)
    # a law option: any TOML scalar, checked when the law is built
    if isinstance(v, dict):
        raise _err(where, table, key, "a law option must be a value, not a table")
    return v


def _parse_axis(where: str, name: str, table, sampling: str, nq: int | None) -> Axis:
    tname = f"axes.{name}"
    if not isinstance(table, dict):
        raise _err(
            where,
            "axes",
            name,
            "each axis is a table: [axes.NAME] with values = [...], or start/stop/num, or low/high",
        )
    _check_keys(table, where, tname, _AXIS_KEYS)
    scale = table.get("scale", "linear")
    if scale not in SCALES:
        raise _err(where, tname, "scale", f"{scale!r} is not one of {', '.join(SCALES)}")
    forms = [
        k
        for k, keys in (
            ("values", {"values"}),
            ("grid", {"start", "stop", "num"}),
            ("range", {"low", "high"}),
        )
        if keys & set(table)
    ]
    if len(forms) != 1:
        raise _err(
            where,
            tname,
            None,
            "give exactly one of: values = [...]; start, stop, num; low, high"
            + (f" (got {' and '.join(forms)})" if forms else ""),
        )
    form = forms[0]
    if form == "values":
        values = table["values"]
        if not isinstance(values, list) or not values:
            raise _err(where, tname, "values", "expected a non-empty list")
        checked = [_check_value(where, tname, "values", name, v, nq) for v in values]
        if all(isinstance(v, int | float) and not isinstance(v, bool) for v in checked) and any(
            isinstance(v, float) for v in checked
        ):
            checked = [float(v) for v in checked]
        seen = []
        for v in checked:
            if v in seen:
                raise _err(where, tname, "values", f"duplicate value {v!r}")
            seen.append(v)
        if "scale" in table:
            raise _err(where, tname, "scale", "scale applies to start/stop/num or low/high only")
        return Axis(name, tuple(checked), None, None, "linear")
    if form == "grid":
        missing = {"start", "stop", "num"} - set(table)
        if missing:
            raise _err(where, tname, sorted(missing)[0], "start, stop and num go together")
        start = float(_number(where, tname, "start", table["start"]))
        stop = float(_number(where, tname, "stop", table["stop"]))
        num = _number(where, tname, "num", table["num"], integer=True)
        if num < 1:
            raise _err(where, tname, "num", f"must be >= 1, got {num}")
        if num > 1 and start == stop:
            raise _err(where, tname, "stop", "equals start: an empty range")
        if scale == "log" and (start == 0 or stop == 0 or (start > 0) != (stop > 0)):
            raise _err(
                where,
                tname,
                "scale",
                f"log scale needs start and stop of the same sign, non-zero; got {start}, {stop}",
            )
        values = grid_values(start, stop, num, scale)
        checked = tuple(_check_value(where, tname, "start", name, float(v), nq) for v in values)
        return Axis(name, checked, None, None, scale)
    # low/high: a sampled axis
    missing = {"low", "high"} - set(table)
    if missing:
        raise _err(where, tname, sorted(missing)[0], "low and high go together")
    if sampling == "grid":
        raise _err(
            where,
            tname,
            "low",
            "low/high make a sampled axis, but [sweep] sampling = 'grid'; set sampling = 'lhs' "
            "or 'random' (with samples = N), or give values or start/stop/num",
        )
    if _KINDS.get(name) in ("int >= 0", "bool", "choice", "str", "3 floats"):
        raise _err(where, tname, "low", f"{name} cannot be sampled in a range; give values")
    low = float(_number(where, tname, "low", table["low"]))
    high = float(_number(where, tname, "high", table["high"]))
    if not low < high:
        raise _err(where, tname, "high", f"must be > low, got low = {low}, high = {high}")
    _check_value(where, tname, "low", name, low, nq)
    _check_value(where, tname, "high", name, high, nq)
    if scale == "log" and (low == 0 or high == 0 or (low > 0) != (high > 0)):
        raise _err(
            where,
            tname,
            "scale",
            f"log scale needs low and high of the same sign, non-zero; got {low}, {high}",
        )
    return Axis(name, None, low, high, scale)


def _str_list(where, table, key, v) -> tuple[str, ...]:
    if isinstance(v, str):
        v = [v]
    if not isinstance(v, list) or not v or not all(isinstance(x, str) for x in v):
        raise _err(where, table, key, f"expected a non-empty list of names, got {v!r}")
    if len(set(v)) != len(v):
        raise _err(where, table, key, f"duplicate names in {v!r}")
    return tuple(v)


def parse_sweep(data: dict, source: str = "<memory>", base_dir: Path | None = None) -> SweepSpec:
    """Validate a parsed sweep file: keys, values, ranges, robot, laws, law options, paths.
    Loads the robot (to know its links and build each law once); runs nothing."""
    from trocar.control.registry import law_names
    from trocar.scenario import PATH_NAMES

    where = source
    base_dir = Path(".") if base_dir is None else Path(base_dir)
    _check_keys(data, where, "top level", {"sweep", "fixed", "axes", "report"})
    if "sweep" not in data:
        raise _err(where, "sweep", None, "missing table (it names the robot, paths and laws)")
    for t in ("sweep", "fixed", "axes", "report"):
        if t in data and not isinstance(data[t], dict):
            raise _err(where, t, None, "expected a table")
    sw = data["sweep"]
    _check_keys(sw, where, "sweep", _SWEEP_KEYS)
    name = sw.get("name", Path(source).stem)
    robot_name = sw.get("robot", "d2m2")
    if not isinstance(robot_name, str):
        raise _err(where, "sweep", "robot", f"expected a name or a file, got {robot_name!r}")
    paths = _str_list(where, "sweep", "paths", sw.get("paths", ["line"]))
    resolved_paths = []
    for p in paths:
        if p in PATH_NAMES:
            resolved_paths.append(p)
            continue
        f = Path(p) if Path(p).is_absolute() else base_dir / p
        if not f.is_file():
            raise _err(
                where,
                "sweep",
                "paths",
                f"unknown path {p!r}: not one of {', '.join(PATH_NAMES)} and no such CSV file "
                f"({f})",
            )
        resolved_paths.append(str(f))
    laws = _str_list(where, "sweep", "laws", sw.get("laws", ["decoupling-compensated"]))
    for law in laws:
        if law not in law_names():
            close = difflib.get_close_matches(law, law_names(), n=1)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            raise _err(
                where,
                "sweep",
                "laws",
                f"unknown law {law!r} (known: {', '.join(law_names())}){hint}",
            )
    sampling = sw.get("sampling", "grid")
    if sampling not in SAMPLINGS:
        raise _err(where, "sweep", "sampling", f"{sampling!r} is not one of {', '.join(SAMPLINGS)}")
    samples = _number(where, "sweep", "samples", sw.get("samples", 1), integer=True)
    if samples < 1:
        raise _err(where, "sweep", "samples", f"must be >= 1, got {samples}")
    if sampling == "grid" and "samples" in sw:
        raise _err(where, "sweep", "samples", "only with sampling = 'random' or 'lhs'")
    replicates = _number(where, "sweep", "replicates", sw.get("replicates", 1), integer=True)
    if replicates < 1:
        raise _err(where, "sweep", "replicates", f"must be >= 1, got {replicates}")
    seed = _number(where, "sweep", "seed", sw.get("seed", 0), integer=True)
    if seed < 0:
        raise _err(where, "sweep", "seed", f"must be >= 0, got {seed}")
    out = sw.get("out")
    if out is not None and not isinstance(out, str):
        raise _err(where, "sweep", "out", f"expected a directory name, got {out!r}")

    robot, scenario = _load_robot(where, robot_name, base_dir)
    nq = robot.nq

    fixed: dict = {}
    fixed_options: dict = {}
    for key, v in data.get("fixed", {}).items():
        if key in _NOT_PARAMETERS:
            raise _err(where, "fixed", key, f"not a fixed option: {_NOT_PARAMETERS[key]}")
        if _target(key) in ("mass_link", "inertia_link", "offset"):
            raise _err(
                where,
                "fixed",
                key,
                "per-link factors and trocar offsets are axes; in [fixed] give mass_scale = "
                "[one factor per link] or trocar = [x, y, z] [m]",
            )
        value = _check_value(where, "fixed", key, key, v, nq)
        if _target(key) == "law":
            fixed_options[key] = value
        else:
            fixed[key] = value
    if "controller_robot" in fixed:
        _load_robot(
            where, fixed["controller_robot"], base_dir, table="fixed", key="controller_robot"
        )

    axes_table = data.get("axes", {})
    if "axes" in data and not axes_table:
        raise _err(where, "axes", None, "empty: add [axes.NAME] tables or remove [axes]")
    axes = []
    for key, table in axes_table.items():
        if key in _NOT_PARAMETERS:
            raise _err(where, "axes", key, f"not an axis: {_NOT_PARAMETERS[key]}")
        if key in ("trocar",):
            raise _err(where, "axes", key, "sweep the trocar with trocar_offset_x/_y/_z [m]")
        if _target(key) in ("mass_link", "inertia_link") and not 1 <= _link(key) <= nq:
            prefix = key.rsplit("_", 1)[0]
            raise _err(
                where,
                "axes",
                key,
                f"robot {robot_name!r} has {nq} links: {prefix}_1 … {prefix}_{nq}",
            )
        if key in fixed or key in fixed_options:
            raise _err(where, "axes", key, "also in [fixed]: a parameter is fixed or swept")
        axes.append(_parse_axis(where, key, table, sampling, nq))
    if sampling != "grid" and not any(a.sampled for a in axes):
        raise _err(
            where,
            "sweep",
            "sampling",
            f"sampling = {sampling!r} but no axis has low/high to sample",
        )

    rep = data.get("report", {})
    _check_keys(rep, where, "report", _REPORT_KEYS)
    axis_names = [a.name for a in axes] + ["law", "path"]
    for k in ("x", "y"):
        if k in rep and rep[k] not in axis_names:
            raise _err(
                where, "report", k, f"{rep[k]!r} is not an axis (axes: {', '.join(axis_names)})"
            )
    bound = float(_number(where, "report", "tracking_bound_mm", rep.get("tracking_bound_mm", 1.0)))
    if bound <= 0:
        raise _err(where, "report", "tracking_bound_mm", f"must be > 0, got {bound}")
    spec = SweepSpec(
        source=str(source),
        name=str(name),
        robot=robot_name if not Path(robot_name).suffix else str(base_dir / robot_name),
        paths=tuple(resolved_paths),
        laws=laws,
        sampling=sampling,
        samples=int(samples) if sampling != "grid" else 1,
        replicates=int(replicates),
        seed=int(seed),
        fixed=fixed,
        fixed_law_options=fixed_options,
        axes=tuple(axes),
        report=ReportSpec(rep.get("x"), rep.get("y"), bound * 1e-3),
        out=out,
        nq=nq,
        p_tr=tuple(float(x) for x in scenario.p_tr),
    )
    _check_timing(spec)
    _check_laws(spec, robot)
    return spec


def _load_robot(where, name, base_dir, table="sweep", key="robot"):
    from trocar.robot import load_robot
    from trocar.scenario import reference_scenario

    target = name if not Path(name).suffix or Path(name).is_absolute() else str(base_dir / name)
    try:
        robot = _ROBOT_CACHE.get(target) or load_robot(target)
    except (TrocarError, OSError) as exc:
        raise _err(where, table, key, f"cannot load robot {name!r}: {exc}") from exc
    _ROBOT_CACHE[target] = robot
    try:
        scenario = reference_scenario(robot)
    except (TrocarError, OSError) as exc:
        raise _err(where, table, key, f"robot {name!r} has no reference scenario: {exc}") from exc
    return robot, scenario


_ROBOT_CACHE: dict = {}


def _axis_values(spec: SweepSpec, name: str):
    if name in spec.fixed:
        return [spec.fixed[name]]
    for a in spec.axes:
        if a.name == name:
            return list(a.values) if a.values is not None else [a.low, a.high]
    return []


def _check_timing(spec: SweepSpec) -> None:
    from trocar.experiment import RunConfig

    defaults = RunConfig()
    plant = _axis_values(spec, "plant_dt") or [defaults.plant_dt]
    control = _axis_values(spec, "control_dt") or [defaults.control_dt]
    for p, c in itertools.product(plant, control):
        ratio = c / p
        if abs(ratio - round(ratio)) > 1e-9 * max(ratio, 1.0) or round(ratio) < 1:
            table = "axes.plant_dt" if any(a.name == "plant_dt" for a in spec.axes) else "fixed"
            raise _err(
                spec.source,
                table,
                "plant_dt",
                f"the plant step {p:g} s must divide the control period {c:g} s",
            )


def _check_laws(spec: SweepSpec, robot) -> None:
    """Build every law at the corners of the swept option values: an unknown option or a value
    the law refuses is a spec error, before any run."""
    from trocar.control.registry import make_law

    option_axes = [a for a in spec.axes if _target(a.name) == "law"]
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
                bad = [
                    k for k in options if f"'{k}'" in str(exc) or f" {k} " in f" {exc} "
                ] or sorted(options)
                table = "axes." + bad[0] if bad[0] in {a.name for a in option_axes} else "fixed"
                close = difflib.get_close_matches(bad[0], sorted(_config_fields()), n=1)
                hint = f"; did you mean the run option {close[0]!r}?" if close else ""
                raise _err(
                    spec.source,
                    table,
                    bad[0],
                    f"law {law!r} refuses options {options}: {exc}{hint}",
                ) from exc


def load_sweep(path) -> SweepSpec:
    """Read and validate the sweep file ``path`` (errors: ``SweepSpecError``)."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise SweepSpecError(f"{path}: cannot read the sweep file: {exc}") from exc
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SweepSpecError(f"{path}: not valid TOML: {exc}") from exc
    return parse_sweep(data, source=str(path), base_dir=path.parent)
