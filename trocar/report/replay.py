"""A 3-D replay of a run as one self-contained HTML file (three.js inlined; no network needed).

The page animates the robot's links (segments between the joint-frame origins, from Pinocchio
forward kinematics of the logged ``q``), the instrument (frame-5 origin to the tip), the trocar
point (per sample), the desired path and the real tip trace, with play/pause, a time slider, a
speed control and a readout of t [s], tracking error [mm] and D [mm]. See ``docs/replay.md``.
"""

from __future__ import annotations

import html
import json
import math
import re
from importlib import resources
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import pinocchio as pin

from trocar.errors import ConfigurationError
from trocar.report import log_array, log_metadata, robot_name_for_log
from trocar.robot.protocol import Robot
from trocar.validate import number

THREE_VERSION = "187"
THREE_ASSET = "three-r187-trocar.min.js"
TEMPLATE_ASSET = "replay.html"
QUANTUM_M = 1e-6
"""Positions are stored in the page as integers of this many metres (1 µm)."""


class ReplayInfo(NamedTuple):
    """What ``write_replay_html`` wrote."""

    path: Path
    """The HTML file."""
    size_bytes: int
    """Its size [bytes] (three.js is about 570 kB of it)."""
    frames: int
    """Animation frames stored (the log subsampled to about ``fps`` per second of run time)."""


def frame_indices(t_s: np.ndarray, fps: float) -> np.ndarray:
    """Indices of the log samples shown as frames: the first sample at or after each multiple of
    ``1/fps`` [s] from the start, plus the last sample (so the end of the run is always shown)."""
    t_s = np.asarray(t_s, dtype=float)
    if t_s.ndim != 1 or t_s.size == 0:
        raise ConfigurationError(f"the log's t must be a non-empty 1-D array, got {t_s.shape}")
    fps = number(
        fps, "fps [frames/s]", "give a positive number of frames per second", positive=True
    )
    duration = float(t_s[-1] - t_s[0])
    n = int(math.floor(duration * fps + 1e-9)) + 1
    targets = t_s[0] + np.arange(n) / fps
    idx = np.searchsorted(t_s, targets - 1e-12, side="left")
    idx = np.unique(np.clip(idx, 0, t_s.size - 1))
    if idx[-1] != t_s.size - 1:
        idx = np.append(idx, t_s.size - 1)
    return idx


def _quantised(points: np.ndarray) -> list[int]:
    """Flattened positions [m] as integers of ``QUANTUM_M``."""
    return (
        np.rint(np.asarray(points, dtype=float).reshape(-1) / QUANTUM_M).astype(np.int64).tolist()
    )


def _mm(values: np.ndarray | None, n: int) -> list[float | None]:
    """Values [m] as mm rounded to 0.1 µm; NaN / missing become null (the page shows '–')."""
    if values is None:
        return [None] * n
    out = np.round(np.asarray(values, dtype=float) * 1e3, 4)
    return [float(v) if math.isfinite(v) else None for v in out]


def replay_data(
    log: Any, robot: Robot, fps: float = 50.0, title: str | None = None
) -> dict[str, Any]:
    """The animation data of a run: frames subsampled from the log, joint origins by FK [m].

    Only samples whose ``t``, ``q``, ``x``, ``x_d`` and ``p_tr`` are finite are shown (a diverged run is
    replayed up to its last finite sample).
    """
    t, q, x, x_d, p_tr = _checked_arrays(log, robot)
    n = t.shape[0]
    e = log_array(log, "e", required=False)
    if e is None:
        e = np.linalg.norm(x - x_d, axis=1)
    D = log_array(log, "D", required=False)

    finite = (
        np.isfinite(t)
        & np.all(np.isfinite(q), axis=1)
        & np.all(np.isfinite(np.hstack([x, x_d, p_tr])), axis=1)
    )
    if not finite.any():
        raise ConfigurationError("the log has no sample with finite q, x, x_d and p_tr to replay")
    keep = np.flatnonzero(finite)
    idx = keep[frame_indices(t[keep], fps)]
    origins, tip = _frames(robot, q[idx])
    return {
        "title": title or "trocar replay",
        "subtitle": _subtitle(log, robot, f"{t[keep[-1]] - t[keep[0]]:.3f} s, {n} samples"),
        "quantum_m": QUANTUM_M,
        "frames": int(idx.size),
        "origins_per_frame": int(origins.shape[1]),
        "t_s": [round(float(v), 4) for v in t[idx]],
        "e_mm": _mm(e[idx], idx.size),
        "D_mm": _mm(None if D is None else D[idx], idx.size),
        "origins": _quantised(origins),
        "tip": _quantised(tip),
        "x": _quantised(x[idx]),
        "x_d": _quantised(x_d[idx]),
        "p_tr": _quantised(p_tr[idx]),
    }


def _checked_arrays(log: Any, robot: Robot) -> tuple[np.ndarray, ...]:
    """The log's t, q, x, x_d and p_tr, their shapes checked against each other and ``robot``."""
    t = log_array(log, "t")
    q = log_array(log, "q")
    n = t.shape[0]
    if q.ndim != 2 or q.shape[0] != n:
        raise ConfigurationError(f"the log's q must have shape ({n}, nq), got {q.shape}")
    if q.shape[1] != robot.nq:
        raise ConfigurationError(
            f"the log has nq = {q.shape[1]} but robot {robot.name!r} has nq = {robot.nq}; "
            "give the robot the log was run with (--robot NAME|FILE)"
        )
    x = log_array(log, "x")
    x_d = log_array(log, "x_d")
    p_tr = log_array(log, "p_tr")
    for name, arr in (("x", x), ("x_d", x_d), ("p_tr", p_tr)):
        if arr.shape != (n, 3):
            raise ConfigurationError(f"the log's {name} must have shape ({n}, 3), got {arr.shape}")
    return t, q, x, x_d, p_tr


def _frames(robot: Robot, q_frames: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per frame, the joint origins (the base origin, then one per joint) and the tip, in the base
    frame [m]: (frames, njoints, 3) and (frames, 3)."""
    model = robot.model
    data = robot.new_data()
    tip_id = robot.tip_frame_id
    n_origins = model.njoints  # the base (universe) origin, then one per joint
    origins = np.empty((len(q_frames), n_origins, 3))
    tip = np.empty((len(q_frames), 3))
    for k, q in enumerate(q_frames):
        pin.framesForwardKinematics(model, data, q)
        for j in range(n_origins):
            origins[k, j] = data.oMi[j].translation
        tip[k] = data.oMf[tip_id].translation
    return origins, tip


def _subtitle(log: Any, robot: Robot, extent: str) -> str:
    """'robot NAME · law NAME · path NAME · extent', from the log's metadata."""
    meta = log_metadata(log)
    law = meta.get("law")
    law_name = law.get("name", "") if isinstance(law, dict) else (law or "")
    path = meta.get("path")
    path_name = path.get("name", "") if isinstance(path, dict) else (path or "")
    robot_name = robot_name_for_log(log) or robot.name
    parts = (
        f"robot {robot_name}",
        f"law {law_name}" if law_name else "",
        f"path {path_name}" if path_name else "",
        extent,
    )
    return " · ".join(s for s in parts if s)


def _asset(name: str) -> str:
    return resources.files("trocar.report").joinpath("assets", name).read_text(encoding="utf-8")


def replay_html(
    log: Any, robot: Robot, fps: float = 50.0, title: str | None = None
) -> tuple[str, int]:
    """The replay page as a string, and the number of frames in it."""
    from trocar import __version__

    data = replay_data(log, robot, fps=fps, title=title)
    # "<" never appears in numbers; escaping it keeps "</script>" out of the JSON block.
    data_json = json.dumps(data, separators=(",", ":"), allow_nan=False).replace("<", "\\u003c")
    three_js = _asset(THREE_ASSET)
    if "</script" in three_js.lower():
        raise ConfigurationError(f"{THREE_ASSET} contains '</script' and cannot be inlined")
    fields = {
        "DATA": data_json,
        "THREE_JS": three_js,
        "TITLE": html.escape(data["title"]),
        "TROCAR_VERSION": html.escape(__version__),
        "THREE_VERSION": THREE_VERSION,
    }
    page = re.sub(r"@@([A-Z_]+)@@", lambda m: fields[m.group(1)], _asset(TEMPLATE_ASSET))
    return page, data["frames"]


def write_replay_html(
    log: Any, robot: Robot, path: str | Path, fps: float = 50.0, title: str | None = None
) -> ReplayInfo:
    """Write the replay of ``log`` (run with ``robot``) to ``path``: one HTML file, ~0.6 MB.

    ``fps``: frames per second of run time stored in the page [1/s] (the log is subsampled).
    """
    path = Path(path)
    page, frames = replay_html(log, robot, fps=fps, title=title or f"trocar replay: {path.stem}")
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(page, encoding="utf-8")
    return ReplayInfo(path, path.stat().st_size, frames)
