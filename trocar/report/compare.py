"""``trocar compare``: every law × the three paths × every condition, one table.

Conditions (all with the reference scenario, Pinocchio plant, friction compensated in EVERY law so
that the comparison is about the trocar, not about friction):

- ``ideal``: true state;
- ``noisy``: the reference scenario encoders, finite-difference velocity;
- ``noisy+filter``: the same, velocity low-pass filtered;
- ``mass+20%`` / ``mass-20%``: noisy+filter, and the PLANT's link masses and inertias 20 % above /
  below the controller's model;
- ``breathing`` / ``relocation``: noisy+filter on the circle with a moving trocar (5 mm at 0.25 Hz
  vertically; a 5 mm sideways step at t = 1 s with a 100 ms ramp).

The paper's two readings are the baseline columns. Writes ``compare.md``, ``compare.json``,
``compare.png`` and every run's log into ``--out``.
"""

from __future__ import annotations

import functools
import json
from collections.abc import Iterable, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from trocar.experiment import RunConfig, law_variant
from trocar.report.batch import Row, run_batch

PATHS = ("line", "circle", "helix")
CONDITIONS: dict[str, dict[str, Any]] = {
    "ideal": dict(noise="ideal"),
    "noisy": dict(noise="noisy"),
    "noisy+filter": dict(noise="noisy+filter"),
    "mass+20%": dict(noise="noisy+filter", mass_scale=1.2, inertia_scale=1.2),
    "mass-20%": dict(noise="noisy+filter", mass_scale=0.8, inertia_scale=0.8),
}
MOVING: dict[str, dict[str, Any]] = {
    "breathing": dict(noise="noisy+filter", trocar_motion="breathing"),
    "relocation": dict(noise="noisy+filter", trocar_motion="step"),
}
DEFAULT_LAWS = (
    "decoupling-literal",
    "decoupling-compensated",
    "damped-posture",
    "hierarchical",
    "augmented",
    "decoupling-compensated+observer",
    "hierarchical+observer",
    "hierarchical+dob",
)
"""Law specs: a registered law, optionally ``+observer`` (run on the model-based observer's
estimates) or ``+dob`` (observer and disturbance compensation); see
``trocar.experiment.law_variant``."""
TARGETS = {
    "noisy+filter": (0.1e-3, 0.1e-3),
    "mass+20%": (1e-3, 1e-3),
    "mass-20%": (1e-3, 1e-3),
}
"""condition → (tracking max, D max) accuracy targets [m] (docs/laws.md, "Beyond the paper")."""


def plan(
    laws: Iterable[str] = DEFAULT_LAWS,
    paths: Iterable[str] = PATHS,
    duration: float | None = None,
    base: RunConfig | None = None,
    robot: str = "d2m2",
) -> list[tuple[str, str, RunConfig]]:
    """(law spec, condition name, RunConfig) for every run of the comparison."""
    base = RunConfig(robot=robot, duration=duration) if base is None else base
    runs: list[tuple[str, str, RunConfig]] = []
    paths = tuple(paths)
    for spec in laws:
        variant = law_variant(spec)
        for path in paths:
            for cond, opts in CONDITIONS.items():
                c = replace(base, path=path, **variant, **opts).with_options(
                    friction_compensation=True
                )
                runs.append((spec, cond, c))
        for cond, opts in MOVING.items():
            c = replace(base, path="circle", **variant, **opts).with_options(
                friction_compensation=True
            )
            runs.append((spec, cond, c))
    return runs


def compare(
    out: str | Path,
    laws: Iterable[str] = DEFAULT_LAWS,
    paths: Iterable[str] = PATHS,
    workers: int | None = None,
    progress: bool = True,
    duration: float | None = None,
    robot: str = "d2m2",
    settle_s: float = 0.0,
    prefer_compiled: bool = True,
) -> dict[str, Any]:
    """Run the comparison on ``robot``; write the table (Markdown, JSON), the figure and the
    logs. ``settle_s``: engage every controller this long before its path (``RunConfig``).
    ``prefer_compiled``: the compiled loop wherever a configuration has one (``run_batch``)."""
    out = Path(out)
    (out / "logs").mkdir(parents=True, exist_ok=True)
    base = RunConfig(robot=robot, duration=duration, settle_s=settle_s)
    runs = plan(laws, paths, duration, base=base)
    logs = [
        str(out / "logs" / f"{c.path}_{spec.replace('+', '-')}_{cond.replace('%', 'pct')}.npz")
        for spec, cond, c in runs
    ]
    rows = run_batch(
        [c for _, _, c in runs],
        workers=workers,
        progress=progress,
        log_paths=logs,
        prefer_compiled=prefer_compiled,
    )
    for (spec, cond, _), row in zip(runs, rows, strict=True):
        row["condition"] = cond
        row["law"] = spec
    table = summarise(rows)
    (out / "compare.json").write_text(json.dumps({"rows": rows, "summary": table}, indent=1))
    (out / "compare.md").write_text(render_markdown(rows, table))
    write_figure(rows, out / "compare.png")
    return {"out": str(out), "rows": rows, "summary": table}


def _metric(row: Row, key: str) -> float:
    m = row.get("metrics")
    return float("nan") if not m else float(m[key])


@functools.lru_cache(maxsize=16)
def robot_tau_max(robot_name: str) -> np.ndarray:
    """Torque limits of a robot by name or file [N, N·m] (cached)."""
    from trocar.robot import load_robot

    return load_robot(robot_name).tau_max


def relative_increment(row: Row, tau_max: np.ndarray) -> float:
    """Σ_j RMS Δτ_j / τ_max,j [-]: the torque increment with every joint on the same footing (a
    plain sum would add N on the carriage to N·m on the wrist)."""
    m = row.get("metrics")
    if not m:
        return float("nan")
    return float(np.sum(np.asarray(m["torque_increment_rms"]) / tau_max))


def summarise(rows: Sequence[Row]) -> dict[str, dict[str, Any]]:
    """Per law and condition, the worst over the paths (NaN-safe; a condition whose runs did not
    all finish is flagged ``all_finished = False`` and cannot meet a target), the targets met, and
    the torque increment under noise + filter beside eq. (15) compensated's: relative sum
    (``relative_increment``) and joint by joint."""
    laws = sorted(
        {r["law"] for r in rows},
        key=lambda n: DEFAULT_LAWS.index(n) if n in DEFAULT_LAWS else 99,
    )
    tau_max = {name: robot_tau_max(name) for name in {r["config"]["robot"] for r in rows}}
    out: dict[str, dict[str, Any]] = {}
    for law in laws:
        per: dict[str, Any] = {}
        for cond in [*CONDITIONS, *MOVING]:
            sel = [r for r in rows if r["law"] == law and r["condition"] == cond]
            if not sel:
                continue
            ok = all(r["status"] == "ok" for r in sel)
            done = [r for r in sel if r.get("metrics")]
            joint_inc = (
                np.max([r["metrics"]["torque_increment_rms"] for r in done], axis=0).tolist()
                if done
                else None
            )
            per[cond] = {
                "all_finished": ok,
                "statuses": sorted({r["status"] for r in sel}),
                "tracking_max_m": float(
                    np.nanmax([_metric(r, "tracking_error_max_m") for r in sel])
                ),
                "D_max_m": float(np.nanmax([_metric(r, "trocar_distance_max_m") for r in sel])),
                "torque_increment_rms_sum": float(
                    np.nanmax([np.sum(r["metrics"]["torque_increment_rms"]) for r in done])
                )
                if done
                else float("nan"),
                "torque_increment_relative": float(
                    np.nanmax([relative_increment(r, tau_max[r["config"]["robot"]]) for r in done])
                )
                if done
                else float("nan"),
                "torque_increment_rms_per_joint": joint_inc,
            }
            if cond in TARGETS:
                t_lim, d_lim = TARGETS[cond]
                per[cond]["target_met"] = bool(
                    ok and per[cond]["tracking_max_m"] <= t_lim and per[cond]["D_max_m"] <= d_lim
                )
        out[law] = per
    ref = out.get("decoupling-compensated", {}).get("noisy+filter")
    for per in out.values():
        mine = per.get("noisy+filter")
        if ref is None or mine is None or mine["torque_increment_rms_per_joint"] is None:
            per["increment_not_above_eq15"] = None
            per["increment_not_above_eq15_every_joint"] = None
        else:
            per["increment_not_above_eq15"] = bool(
                mine["torque_increment_relative"] <= ref["torque_increment_relative"]
            )
            per["increment_not_above_eq15_every_joint"] = bool(
                np.all(
                    np.asarray(mine["torque_increment_rms_per_joint"])
                    <= np.asarray(ref["torque_increment_rms_per_joint"])
                )
            )
        per["all_targets_met"] = bool(
            all(per.get(c, {}).get("target_met", False) for c in TARGETS)
            and per["increment_not_above_eq15"]
        )
    return out


def _mm(v: float | None) -> str:
    return "—" if v is None or not np.isfinite(v) else f"{v * 1e3:.3g}"


def loop_words(rows: Sequence[Row]) -> str:
    """Which loop ran the rows, in words (the compute times depend on it)."""
    loops = {r.get("loop") for r in rows if r.get("metrics")}
    if loops == {"compiled"}:
        return "the compiled kernel, every run on the compiled loop"
    if loops == {"python"}:
        return "straightforward Python implementation"
    n = sum(r.get("loop") == "compiled" for r in rows)
    return (
        f"the compiled kernel for the {n} runs on the compiled loop, straightforward Python for "
        "the others; each row's `loop` in the JSON says which"
    )


def render_markdown(rows: Sequence[Row], summary: dict[str, dict[str, Any]]) -> str:
    robots = sorted({r["config"]["robot"] for r in rows})
    lines = [
        f"# trocar compare — {', '.join(robots)}",
        "",
        "Reference scenario of the robot (docs/paper.md for D2M2), Pinocchio plant "
        "(published parameters, FV friction), 1 kHz, "
        "friction compensated in every law. Conditions: see `trocar/report/compare.py`. Lengths in "
        "mm; Σ RMS Δτ = sum over joints of the RMS torque increment [N + N·m, dominated by the "
        "carriage]; Σ RMS Δτ/τ_max: the same with each joint divided by its torque limit [-], the "
        "criterion of the torque target; compute = median µs per step of the law "
        f"({loop_words(rows)}).",
        "",
    ]
    settles = sorted({float(r["config"].get("settle_s", 0.0)) for r in rows})
    if any(settles):
        lines += [
            f"**Settle phase: every controller engaged {', '.join(f'{x:g}' for x in settles)} s "
            "before its path** (`RunConfig.settle_s`); the metrics cover the path only, so the "
            "engagement transient is not in them (the reference scenario engages at the path's start).",
            "",
        ]
    lines += [
        "| law | path | condition | tracking max | tracking RMS | D max | D RMS | peak |τ| "
        "(max joint) | Σ RMS Δτ | sat. | compute [µs] | status |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        c = r["config"]
        m = r.get("metrics") or {}
        lines.append(
            f"| {r['law']} | {c['path']} | {r['condition']} | "
            f"{_mm(_metric(r, 'tracking_error_max_m'))} | {_mm(_metric(r, 'tracking_error_rms_m'))} | "
            f"{_mm(_metric(r, 'trocar_distance_max_m'))} | {_mm(_metric(r, 'trocar_distance_rms_m'))} | "
            f"{max(m['peak_torque']) if m else float('nan'):.4g} | "
            f"{np.sum(m['torque_increment_rms']) if m else float('nan'):.3g} | "
            f"{m.get('saturation_count', '—')} | "
            f"{m['compute_time_median_s'] * 1e6 if m else float('nan'):.0f} | {r['status']} |"
        )
    lines += [
        "",
        "## Worst over the three paths, per law (the accuracy targets)",
        "",
        "| law | condition | tracking max | D max | Σ RMS Δτ | Σ RMS Δτ/τ_max | RMS Δτ per joint "
        "| target (tracking, D) | met | runs |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for law, per in summary.items():
        for cond, v in per.items():
            if not isinstance(v, dict):
                continue
            tgt = TARGETS.get(cond)
            joints = v["torque_increment_rms_per_joint"]
            lines.append(
                f"| {law} | {cond} | {_mm(v['tracking_max_m'])} | {_mm(v['D_max_m'])} | "
                f"{v['torque_increment_rms_sum']:.3g} | {v['torque_increment_relative']:.3g} | "
                f"{'—' if joints is None else ', '.join(f'{x:.3g}' for x in joints)} | "
                f"{'—' if tgt is None else f'≤ {tgt[0] * 1e3:g} / ≤ {tgt[1] * 1e3:g}'} | "
                f"{'—' if tgt is None else ('yes' if v.get('target_met') else 'no')} | "
                f"{'all ok' if v['all_finished'] else '/'.join(v['statuses'])} |"
            )
    lines += ["", "## Verdict", ""]

    def word(flag: bool | None) -> str:
        return "?" if flag is None else ("not above" if flag else "ABOVE")

    for law, per in summary.items():
        lines.append(
            f"- **{law}**: {'all targets MET' if per['all_targets_met'] else 'not all targets met'}"
            f"; torque increment under noise+filter {word(per['increment_not_above_eq15'])} eq. "
            f"(15) compensated's (relative sum); joint by joint: "
            f"{_joint_word(per['increment_not_above_eq15_every_joint'])}."
        )
    lines.append("")
    return "\n".join(lines)


def _joint_word(flag: bool | None) -> str:
    if flag is None:
        return "?"
    return "not above on any joint" if flag else "above on at least one joint"


def write_figure(rows: Sequence[Row], path: str | Path) -> None:
    """Bar chart: worst D max and tracking max per law and condition (log scale)."""
    from matplotlib.figure import Figure

    laws = [law for law in DEFAULT_LAWS if any(r["law"] == law for r in rows)]
    laws += sorted({r["law"] for r in rows} - set(laws))
    conds = [c for c in [*CONDITIONS, *MOVING] if any(r["condition"] == c for r in rows)]
    fig = Figure(figsize=(13, 4.8), layout="constrained")
    axes = fig.subplots(1, 2)
    width = 0.8 / max(len(laws), 1)
    x = np.arange(len(conds))
    for ax, key, title in (
        (axes[0], "tracking_error_max_m", "worst tracking error max over the paths"),
        (axes[1], "trocar_distance_max_m", "worst trocar distance D max over the paths"),
    ):
        for i, law in enumerate(laws):
            vals = []
            for cond in conds:
                sel = [r for r in rows if r["law"] == law and r["condition"] == cond]
                v = [_metric(r, key) for r in sel if r.get("metrics")]
                vals.append(max(v) * 1e3 if v else np.nan)
            ax.bar(x + (i - (len(laws) - 1) / 2) * width, vals, width, label=law)
        ax.set_yscale("log")
        ax.set_xticks(x, conds, rotation=20)
        ax.set_ylabel("[mm] (log scale)")
        ax.set_title(title)
        ax.axhline(0.1, color="k", ls=":", lw=1, label="0.1 mm target")
        ax.axhline(1.0, color="k", ls="--", lw=1, label="1 mm target (mismatch)")
        ax.axhline(20.0, color="r", ls="-.", lw=1, label="paper, real robot: 20 mm")
        ax.grid(True, axis="y", which="both", alpha=0.3)
    axes[1].legend(fontsize="small")
    fig.savefig(path, dpi=120)
