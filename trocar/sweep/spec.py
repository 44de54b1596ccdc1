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

Every error is a ``SweepSpecError`` whose message names the file, the table and the key. This module
holds the records and the expansion into runs; ``trocar.sweep.parse`` reads a file,
``trocar.sweep.parameters`` says what may be fixed or swept (from the ``RunConfig`` declarations),
``trocar.sweep.keys`` gives each run its stable key and seed.
"""

from __future__ import annotations

import itertools
import math
import tomllib
from collections.abc import Iterator
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, NamedTuple, cast

import numpy as np

from trocar.errors import TrocarError
from trocar.sweep.keys import derive_seed, run_key
from trocar.sweep.parameters import TROCAR_OFFSETS, SweepSpecError, link_of, parameter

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

    index: int  # type: ignore[assignment]  # the field shadows tuple.index, as it always did
    """Position in the sweep's expansion order (laws, paths, grid, samples, replicates)."""
    key: str
    """``run_key(config)``: stable hash of every parameter of the run (resume looks it up)."""
    config: Any
    """The ``trocar.experiment.RunConfig``."""
    params: dict
    """Sweep-level parameters not in RunConfig: ``trocar_offset_{x,y,z}`` [m], ``replicate``, and
    ``axes``: the value of each swept axis as the sweep file gave it."""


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
        n = math.prod(len(a.values or ()) for a in self.grid_axes)
        return n * (self.samples if self.sampled_axes else 1)

    @property
    def n_runs(self) -> int:
        return len(self.laws) * len(self.paths) * self.n_points * self.replicates

    def describe(self) -> str:
        """One line of how the run count comes about."""
        parts = [f"{len(self.laws)} law(s)", f"{len(self.paths)} path(s)"]
        for a in self.grid_axes:
            parts.append(f"{len(a.values or ())} {a.name}")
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
        names += [
            a.name for a in self.axes if parameter(a.name).target == "law" and a.name not in names
        ]
        return tuple(names)

    def sample_points(self) -> np.ndarray:
        """The sampled axes' values, (samples, n sampled axes), from the sweep seed."""
        from trocar.sweep.sampling import scale_unit, unit_samples

        axes = self.sampled_axes
        if not axes:
            return np.zeros((1, 0))
        u = unit_samples(self.sampling, self.samples, len(axes), self.seed)
        # a sampled axis has both bounds (parse checks it)
        return np.column_stack(
            [
                scale_unit(u[:, j], cast(float, a.low), cast(float, a.high), a.scale)
                for j, a in enumerate(axes)
            ]
        )

    def runs(self) -> list[SweepRun]:
        """Every run, in a fixed order; seeds derived from the sweep seed and the parameters."""
        runs: list[SweepRun] = []
        keys: dict[str, int] = {}
        for law, path, values in self._points():
            for rep in range(self.replicates):
                run = self._run(len(runs), law, path, values, rep)
                if run.key in keys:
                    raise SweepSpecError(
                        f"{self.source}: runs {keys[run.key]} and {run.index} have the same "
                        f"parameters ({values}); remove duplicate axis values or give "
                        "replicates derived seeds (leave seed out of [fixed] and [axes])"
                    )
                keys[run.key] = run.index
                runs.append(run)
        return runs

    def _points(self) -> Iterator[tuple[str, str, dict[str, Any]]]:
        """(law, path, {axis: value}) of every parameter point, in the expansion order."""
        grid = [a.values or () for a in self.grid_axes]
        grid_names = [a.name for a in self.grid_axes]
        sampled_names = [a.name for a in self.sampled_axes]
        points = self.sample_points()
        for law, path in itertools.product(self.laws, self.paths):
            for combo in itertools.product(*grid):
                for sample in points:
                    values = dict(zip(grid_names, combo, strict=True))
                    values.update(zip(sampled_names, (float(v) for v in sample), strict=True))
                    yield law, path, values

    def _run(self, index: int, law: str, path: str, values: dict, rep: int) -> SweepRun:
        """Run ``index``: replicate ``rep`` of the point ``values``."""
        from trocar.experiment import RunConfig

        kwargs, params = self._config_kwargs(law, path, values)
        try:
            config = RunConfig(**kwargs)
        except TrocarError as exc:
            raise SweepSpecError(f"{self.source}: run {law}/{path} {values}: {exc}") from exc
        if "seed" not in self.fixed and "seed" not in values:
            config = replace(config, seed=derive_seed(self.seed, config, rep))
        params["replicate"] = rep
        params["axes"] = dict(values)
        return SweepRun(index, run_key(config), config, params)

    def _config_kwargs(self, law: str, path: str, values: dict) -> tuple[dict, dict]:
        """RunConfig keyword arguments of the point ``values`` and its sweep-only parameters."""
        kwargs = dict(self.fixed)
        options = dict(self.fixed_law_options)
        factors = _LinkFactors.of(kwargs, self.nq)
        offset = np.zeros(3)
        for name, v in values.items():
            target = parameter(name).target
            if target == "law":
                options[name] = v
            elif target in ("mass_link", "inertia_link") or name in _LinkFactors.NAMES:
                factors.apply(name, target, v)
            elif target == "offset":
                offset[TROCAR_OFFSETS.index(name)] = v
            else:
                kwargs[name] = v
        kwargs.update(factors.as_kwargs())
        params = {n: float(offset[i]) for i, n in enumerate(TROCAR_OFFSETS)}
        if np.any(offset != 0.0):
            base = np.asarray(kwargs.get("trocar") or self.p_tr, dtype=float)
            kwargs["trocar"] = tuple(float(x) for x in base + offset)
        kwargs.update(robot=self.robot, path=path, law=law, law_options=options)
        return kwargs, params


class _LinkFactors:
    """The plant's mass and inertia factors of a run, one per link, and whether each is given
    per link (a tuple in RunConfig) or for all links at once (a float)."""

    NAMES = ("mass_scale", "inertia_scale")

    def __init__(self, mass: np.ndarray, inertia: np.ndarray, per_link: dict[str, bool]) -> None:
        self.values = {"mass_scale": mass, "inertia_scale": inertia}
        self.per_link = per_link

    @classmethod
    def of(cls, kwargs: dict, nq: int) -> _LinkFactors:
        """From the fixed ``kwargs`` (their factors popped)."""
        per_link = {n: n in kwargs and np.ndim(kwargs[n]) > 0 for n in cls.NAMES}
        mass, inertia = (
            np.broadcast_to(np.asarray(kwargs.pop(n, 1.0), float), (nq,)).copy() for n in cls.NAMES
        )
        return cls(mass, inertia, per_link)

    def apply(self, name: str, target: str, v: float) -> None:
        """Multiply by an axis value: ``mass_scale`` (all links) or ``mass_scale_<j>`` (one)."""
        if name in self.NAMES:
            self.values[name] *= v
            return
        which = "mass_scale" if target == "mass_link" else "inertia_scale"
        self.values[which][link_of(name) - 1] *= v
        self.per_link[which] = True

    def as_kwargs(self) -> dict:
        return {
            n: tuple(float(m) for m in a) if self.per_link[n] else float(a[0])
            for n, a in self.values.items()
        }


def parse_sweep(data: dict, source: str = "<memory>", base_dir: Path | None = None) -> SweepSpec:
    """Validate a parsed sweep file (``trocar.sweep.parse.parse_sweep``): keys, values, ranges,
    robot, laws, law options, paths. Loads the robot; runs nothing."""
    from trocar.sweep.parse import parse_sweep as parse

    return parse(data, source=source, base_dir=base_dir)


def load_sweep(path: str | Path) -> SweepSpec:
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
