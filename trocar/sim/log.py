"""The simulation log: one documented format (NPZ, CSV export, JSON metadata).

Every field, its shape and unit is documented in ``docs/log_format.md`` and in ``FIELDS`` below
(the single source of truth: the loader validates against it). Sample k describes control tick k
at ``t[k] = k · control_dt``: the state at ``t[k]`` (true and measured), the reference at
``t[k]``, and the torque the controller computed from them and held over ``[t[k], t[k+1])``.

The log is allocated once for the whole run (``Log.allocate``) and filled in place; a run that
stops early (divergence) keeps the first ``n`` samples (``Log.truncated``).
"""

from __future__ import annotations

import csv
import json
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from trocar.errors import TrocarError

FORMAT_NAME = "trocar-log"
FORMAT_VERSION = 1


class LogFormatError(TrocarError, ValueError):
    """A log file is missing, unreadable or lacks a field; the message names the file and field."""


class FieldSpec(NamedTuple):
    """One array of the log: ``shape`` uses ``n`` (samples) and ``nq`` (joints)."""

    name: str
    shape: tuple[str, ...]
    dtype: str
    unit: str
    doc: str


FIELDS: tuple[FieldSpec, ...] = (
    FieldSpec("t", ("n",), "float64", "s", "time of the control tick, k · control_dt"),
    FieldSpec("q", ("n", "nq"), "float64", "m or rad", "true joint position (plant)"),
    FieldSpec("qd", ("n", "nq"), "float64", "m/s or rad/s", "true joint velocity (plant)"),
    FieldSpec("q_measured", ("n", "nq"), "float64", "m or rad", "joint position seen by the law"),
    FieldSpec(
        "qd_measured", ("n", "nq"), "float64", "m/s or rad/s", "joint velocity seen by the law"
    ),
    FieldSpec(
        "tau", ("n", "nq"), "float64", "N or N·m", "torque applied over [t, t+dt) (saturated)"
    ),
    FieldSpec("tau_unsaturated", ("n", "nq"), "float64", "N or N·m", "torque before saturation"),
    FieldSpec("n_saturated", ("n",), "int32", "-", "joints clipped at this tick"),
    FieldSpec("holding", ("n",), "bool", "-", "the law reported a safe hold at this tick"),
    FieldSpec("x", ("n", "3"), "float64", "m", "true tip position, base frame"),
    FieldSpec("x_measured", ("n", "3"), "float64", "m", "tip position from the measured q (law)"),
    FieldSpec("x_d", ("n", "3"), "float64", "m", "desired tip position"),
    FieldSpec("xd_d", ("n", "3"), "float64", "m/s", "desired tip velocity"),
    FieldSpec("xdd_d", ("n", "3"), "float64", "m/s²", "desired tip acceleration"),
    FieldSpec("p_tr", ("n", "3"), "float64", "m", "trocar point"),
    FieldSpec("D", ("n",), "float64", "m", "true distance trocar point → instrument line"),
    FieldSpec("D_measured", ("n",), "float64", "m", "D from the measured q (as the law saw it)"),
    FieldSpec("e", ("n",), "float64", "m", "tracking error ‖x − x_d‖ (true)"),
    FieldSpec("compute_time_s", ("n",), "float64", "s", "wall time of law.compute at this tick"),
)
FIELD_NAMES = tuple(f.name for f in FIELDS)
_SPECS = {f.name: f for f in FIELDS}


@dataclass
class Log:
    """The arrays of ``FIELDS`` (as attributes) plus ``metadata`` (a JSON-serialisable dict)."""

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    q_measured: np.ndarray
    qd_measured: np.ndarray
    tau: np.ndarray
    tau_unsaturated: np.ndarray
    n_saturated: np.ndarray
    holding: np.ndarray
    x: np.ndarray
    x_measured: np.ndarray
    x_d: np.ndarray
    xd_d: np.ndarray
    xdd_d: np.ndarray
    p_tr: np.ndarray
    D: np.ndarray
    D_measured: np.ndarray
    e: np.ndarray
    compute_time_s: np.ndarray
    metadata: dict = field(default_factory=dict)

    # -- construction -------------------------------------------------------------------------
    @classmethod
    def allocate(cls, n: int, nq: int, metadata: dict | None = None) -> Log:
        """A log of ``n`` samples for ``nq`` joints, float fields filled with NaN."""
        arrays = {}
        for spec in FIELDS:
            shape = tuple(n if s == "n" else nq if s == "nq" else int(s) for s in spec.shape)
            if spec.dtype == "float64":
                arrays[spec.name] = np.full(shape, np.nan)
            else:
                arrays[spec.name] = np.zeros(shape, dtype=spec.dtype)
        return cls(**arrays, metadata=dict(metadata or {}))

    @property
    def n(self) -> int:
        """Number of samples."""
        return int(self.t.shape[0])

    @property
    def nq(self) -> int:
        return int(self.q.shape[1])

    def arrays(self) -> dict[str, np.ndarray]:
        """Field name → array, in ``FIELDS`` order."""
        return {name: getattr(self, name) for name in FIELD_NAMES}

    def truncated(self, n: int) -> Log:
        """A log holding the first ``n`` samples (views, no copy)."""
        return Log(**{k: v[:n] for k, v in self.arrays().items()}, metadata=self.metadata)

    def validate(self, where: str = "<log>") -> None:
        """Check that every field is present with a consistent shape; raises ``LogFormatError``."""
        n = self.t.shape[0] if self.t.ndim == 1 else None
        if n is None:
            raise LogFormatError(f"{where}: field 't' must be 1-D, got shape {self.t.shape}")
        nq = self.q.shape[1] if self.q.ndim == 2 else None
        if nq is None:
            raise LogFormatError(f"{where}: field 'q' must be (n, nq), got shape {self.q.shape}")
        for spec in FIELDS:
            a = getattr(self, spec.name)
            want = tuple(n if s == "n" else nq if s == "nq" else int(s) for s in spec.shape)
            if a.shape != want:
                raise LogFormatError(
                    f"{where}: field {spec.name!r} has shape {a.shape}, expected {want} "
                    f"({' × '.join(spec.shape)})"
                )

    # -- files --------------------------------------------------------------------------------
    def save(self, path: str | Path, *, compress: bool = False) -> Path:
        """Write the log as an NPZ file (arrays + ``metadata`` JSON string); returns the path."""
        path = Path(path)
        if path.suffix != ".npz":
            path = path.with_name(path.name + ".npz")
        path.parent.mkdir(parents=True, exist_ok=True)
        meta = dict(self.metadata)
        meta["format"] = FORMAT_NAME
        meta["format_version"] = FORMAT_VERSION
        payload: dict[str, Any] = self.arrays()
        payload["metadata"] = np.array(json.dumps(meta, default=_json_default, sort_keys=True))
        (np.savez_compressed if compress else np.savez)(path, **payload)
        return path

    def to_csv(self, path: str | Path) -> Path:
        """Export the arrays as one CSV row per sample (``q_1 … q_nq``, ``x_x x_y x_z`` columns).

        The metadata goes into a sibling JSON file ``<path>.meta.json``; returns the CSV path.
        """
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        columns: list[str] = []
        blocks: list[np.ndarray] = []
        for spec in FIELDS:
            a = getattr(self, spec.name)
            if a.ndim == 1:
                columns.append(spec.name)
                blocks.append(a.reshape(-1, 1).astype(float))
            else:
                suffixes = ("x", "y", "z") if spec.shape[1] == "3" else range(1, a.shape[1] + 1)
                columns.extend(f"{spec.name}_{s}" for s in suffixes)
                blocks.append(a.astype(float))
        table = np.hstack(blocks) if blocks else np.zeros((0, 0))
        with open(path, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(columns)
            for row in table:
                w.writerow([repr(float(v)) for v in row])
        meta_path = path.with_name(path.name + ".meta.json")
        meta_path.write_text(json.dumps(self.metadata, default=_json_default, indent=2))
        return path


def _json_default(obj: object) -> Any:
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, Path):
        return str(obj)
    return repr(obj)


def load_log(path: str | Path) -> Log:
    """Read an NPZ log written by ``Log.save``; raises ``LogFormatError`` naming the file and the
    missing or malformed field."""
    path = Path(path)
    if not path.exists():
        raise LogFormatError(f"{path}: no such log file")
    try:
        npz = np.load(path, allow_pickle=False)
    except (OSError, ValueError, zipfile.BadZipFile) as exc:
        raise LogFormatError(f"{path}: not a readable NPZ log ({exc})") from exc
    with npz:
        names = set(npz.files)
        if "metadata" not in names:
            raise LogFormatError(f"{path}: missing field 'metadata' (the JSON record)")
        try:
            metadata = json.loads(str(npz["metadata"]))
        except json.JSONDecodeError as exc:
            raise LogFormatError(f"{path}: field 'metadata' is not valid JSON ({exc})") from exc
        if metadata.get("format") != FORMAT_NAME:
            raise LogFormatError(
                f"{path}: metadata 'format' is {metadata.get('format')!r}, expected {FORMAT_NAME!r}"
            )
        if int(metadata.get("format_version", -1)) > FORMAT_VERSION:
            raise LogFormatError(
                f"{path}: log format version {metadata.get('format_version')} is newer than this "
                f"trocar reads ({FORMAT_VERSION}); upgrade trocar"
            )
        missing = [n for n in FIELD_NAMES if n not in names]
        if missing:
            raise LogFormatError(
                f"{path}: missing field(s) {', '.join(repr(m) for m in missing)} "
                "(see docs/log_format.md)"
            )
        arrays = {n: npz[n] for n in FIELD_NAMES}
    log = Log(**arrays, metadata=metadata)
    log.validate(str(path))
    return log
