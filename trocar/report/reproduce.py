"""``trocar reproduce``: the paper's experiments on the built-in D2M2, with figures and a report.

Runs (the reference scenario, docs/paper.md; Pinocchio plant with the published parameters and FV friction):

1. the grid: 3 paths × both readings of eq. (15) × {ideal, noisy, noisy+filter}, paper gains,
   friction NOT compensated (the paper's eq. (1) has none);
2. the exact-model check: 3 paths × both readings, ideal sensing, friction compensated;
3. the α sweep of §3.4 on the line: α from −500 to −20000, both readings, {ideal with friction
   compensation, noisy+filter}.

Writes into ``out``: ``logs/*.npz`` (every run), ``metrics.json`` (every row), the figures of the
paper (``fig07_line_tracking.png`` … ``fig12_helix_path.png``, ``fig_alpha_sweep.png``) and
``report.md``: our numbers beside the paper's, with what matches and what does not, stated from the
measured numbers.
"""

from __future__ import annotations

import json
import platform
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from trocar.control.opspace import DEFAULT_ALPHA, DEFAULT_KD, DEFAULT_KP
from trocar.experiment import NOISE_CONDITIONS, RunConfig
from trocar.report.batch import Row, run_batch
from trocar.report.compare import loop_words, relative_increment, robot_tau_max

PATHS = ("line", "circle", "helix")
READINGS = ("decoupling-literal", "decoupling-compensated")
ALPHAS = (-500.0, -1000.0, -2000.0, -4600.0, -10000.0, -20000.0)
PAPER = {
    "real_tracking_max_m": 0.02,
    "real_trocar_max_m": 0.02,
    "sim_tracking_max_m": 1e-3,
    "compute_time_s": 0.35e-3,
}


def plan(
    base: RunConfig | None = None, alphas: Sequence[float] = ALPHAS, quick: bool = False
) -> list[RunConfig]:
    """The list of runs (see the module docstring). ``quick``: shorter sweep for tests."""
    base = RunConfig() if base is None else base
    runs: list[RunConfig] = []
    for path in PATHS:
        for law in READINGS:
            for noise in NOISE_CONDITIONS:
                runs.append(replace(base, path=path, law=law, noise=noise))
    for path in PATHS:
        for law in READINGS:
            runs.append(
                replace(base, path=path, law=law, noise="ideal").with_options(
                    friction_compensation=True
                )
            )
    # the same, with the zero-order hold compensated (the law evaluated at mid-period)
    for path in PATHS:
        runs.append(
            replace(
                base, path=path, law="decoupling-compensated", noise="ideal", zoh_compensation=True
            ).with_options(friction_compensation=True)
        )
    # the zero-order-hold floor of the exact model: the same exact circle at 5 kHz control
    runs.append(
        replace(
            base, path="circle", law="decoupling-compensated", noise="ideal", control_dt=2e-4
        ).with_options(friction_compensation=True)
    )
    for alpha in alphas if not quick else alphas[::2]:
        for law in READINGS:
            runs.append(
                replace(base, path="line", law=law, noise="ideal").with_options(
                    alpha=alpha, friction_compensation=True
                )
            )
            runs.append(
                replace(base, path="line", law=law, noise="noisy+filter").with_options(alpha=alpha)
            )
    # unique labels for the log files
    return runs


def _label(config: RunConfig) -> str:
    extra = [] if config.control_dt == 1e-3 else [f"control{1 / config.control_dt:g}Hz"]
    if config.law_options.get("friction_compensation"):
        extra.append("fc")
    if "alpha" in config.law_options:
        extra.append(f"a{abs(config.law_options['alpha']):g}")
    return "_".join([config.label, *extra])


def reproduce(
    out: str | Path,
    workers: int | None = None,
    progress: bool = True,
    quick: bool = False,
    duration: float | None = None,
    prefer_compiled: bool = True,
) -> dict[str, Any]:
    """Run the plan, write logs, figures, ``metrics.json`` and ``report.md`` into ``out``.
    ``duration`` caps each run's simulated time [s] (for smoke tests). ``prefer_compiled``: the
    compiled loop wherever a configuration has one (``run_batch``). Returns the summary."""
    out = Path(out)
    (out / "logs").mkdir(parents=True, exist_ok=True)
    base = RunConfig(duration=duration)
    configs = plan(base, quick=quick)
    rows = run_batch(
        configs,
        log_dir=None,
        workers=workers,
        progress=progress,
        log_paths=[str(out / "logs" / f"{_label(c)}.npz") for c in configs],
        prefer_compiled=prefer_compiled,
    )
    for row, c in zip(rows, configs, strict=True):
        row["label"] = _label(c)
        row["group"] = _group(c)
    summary = summarise(rows)
    (out / "metrics.json").write_text(
        json.dumps({"runs": rows, "summary": summary}, indent=1, default=float)
    )
    figures = write_figures(out, rows)
    (out / "report.md").write_text(render_report(rows, summary, figures))
    return {"out": str(out), "n_runs": len(rows), "summary": summary, "figures": figures}


def _group(c: RunConfig) -> str:
    if c.zoh_compensation:
        return "exact-zoh"
    if c.control_dt != 1e-3:
        return "zoh"
    if "alpha" in c.law_options:
        return "alpha-sweep"
    if c.law_options.get("friction_compensation"):
        return "exact"
    return "grid"


def _m(row: Row, key: str, scale: float = 1.0) -> float:
    m = row.get("metrics")
    if not m or m.get(key) is None:
        return float("nan")
    return float(m[key]) * scale


def _find(
    rows: Sequence[Row], group: str, path: str, law: str, noise: str, alpha: float | None = None
) -> Row | None:
    for r in rows:
        c = r["config"]
        if r["group"] != group or c["path"] != path or c["law"] != law or c["noise"] != noise:
            continue
        if alpha is not None and c["law_options"].get("alpha") != alpha:
            continue
        return r
    return None


def summarise(rows: Sequence[Row]) -> dict[str, Any]:
    """The numbers ``report.md`` is written from (all in SI units)."""
    s: dict[str, Any] = {"grid": {}, "exact": {}, "exact-zoh": {}, "zoh": {}, "alpha_sweep": {}}
    for r in rows:
        c = r["config"]
        key = f"{c['path']}/{c['law']}/{c['noise']}"
        entry: dict[str, Any] = {
            "status": r["status"],
            "tracking_max_m": _m(r, "tracking_error_max_m"),
            "tracking_rms_m": _m(r, "tracking_error_rms_m"),
            "D_max_m": _m(r, "trocar_distance_max_m"),
            "D_rms_m": _m(r, "trocar_distance_rms_m"),
            "torque_increment_rms": (r.get("metrics") or {}).get("torque_increment_rms"),
            "peak_torque": (r.get("metrics") or {}).get("peak_torque"),
            "saturations": (r.get("metrics") or {}).get("saturation_count"),
            "compute_median_s": _m(r, "compute_time_median_s"),
            "compute_p99_s": _m(r, "compute_time_p99_s"),
            "error": r.get("error"),
        }
        if r["group"] == "alpha-sweep":
            entry["alpha"] = c["law_options"]["alpha"]
            s["alpha_sweep"][f"{key}/{entry['alpha']:g}"] = entry
        else:
            s[r["group"]][key] = entry
    s["trends"] = alpha_trends(rows)
    s["machine"] = {"python": platform.python_version(), "processor": platform.processor()}
    return s


def alpha_trends(rows: Sequence[Row]) -> dict[str, dict[str, dict[str, Any]]]:
    """For each reading: does D decrease with |α|, is tracking independent of α, does the torque
    oscillation grow with |α| (Spearman-like monotonicity over the sweep, from the numbers)."""
    out: dict[str, dict[str, dict[str, Any]]] = {}
    for law in READINGS:
        per: dict[str, dict[str, Any]] = {}
        for noise in ("ideal", "noisy+filter"):
            pts = sorted(
                (
                    (abs(r["config"]["law_options"]["alpha"]), r)
                    for r in rows
                    if r["group"] == "alpha-sweep"
                    and r["config"]["law"] == law
                    and r["config"]["noise"] == noise
                    and r["status"] == "ok"
                ),
                key=lambda p: p[0],
            )
            if len(pts) < 2:
                stopped = [
                    r
                    for r in rows
                    if r["group"] == "alpha-sweep"
                    and r["config"]["law"] == law
                    and r["config"]["noise"] == noise
                    and r["status"] != "ok"
                ]
                per[noise] = {
                    "n": len(pts),
                    "stopped": len(stopped),
                    "D_max_before_stop_m": [_m(r, "trocar_distance_max_m") for r in stopped],
                }
                continue
            a = np.array([p[0] for p in pts])
            dmax = np.array([_m(p[1], "trocar_distance_max_m") for p in pts])
            track = np.array([_m(p[1], "tracking_error_max_m") for p in pts])
            inc = np.array(
                [relative_increment(p[1], robot_tau_max(p[1]["config"]["robot"])) for p in pts]
            )
            per[noise] = {
                "abs_alpha": a.tolist(),
                "D_max_m": dmax.tolist(),
                "tracking_max_m": track.tolist(),
                "torque_increment_relative": inc.tolist(),
                "D_decreases": bool(np.all(np.diff(dmax) < 0)),
                "D_ratio_first_last": float(dmax[0] / dmax[-1]) if dmax[-1] > 0 else float("inf"),
                "tracking_spread_m": float(track.max() - track.min()),
                "tracking_relative_spread": float((track.max() - track.min()) / track.max()),
                "oscillation_grows": bool(np.all(np.diff(inc) > 0)),
                "oscillation_ratio_last_first": float(inc[-1] / inc[0])
                if inc[0] > 0
                else float("inf"),
            }
        out[law] = per
    return out


def write_figures(out: Path, rows: Sequence[Row]) -> list[str]:
    """The paper's figures from the logs of the grid runs; returns the file names written."""
    from trocar.report import figures
    from trocar.sim.log import load_log

    written: list[str] = []

    def logs_for(path: str, law: str) -> tuple[list[Any], list[str]]:
        logs: list[Any] = []
        labels: list[str] = []
        for noise in NOISE_CONDITIONS:
            r = _find(rows, "grid", path, law, noise)
            if r and r.get("log") and Path(r["log"]).exists() and r.get("metrics"):
                logs.append(load_log(r["log"]))
                labels.append(f"{law.replace('decoupling-', '')}, {noise}")
        return logs, labels

    numbers = {"line": ("07", "08"), "circle": ("09", "10"), "helix": ("11", None)}
    for path, (fig_err, fig_tau) in numbers.items():
        logs: list[Any] = []
        labels: list[str] = []
        for law in READINGS:
            lg, lb = logs_for(path, law)
            logs += lg
            labels += lb
        if not logs:
            continue
        name = f"fig{fig_err}_{path}_tracking_and_distance.png"
        figures.plot_tracking_and_distance(logs, out / name, labels=labels)
        written.append(name)
        if fig_tau:
            r = _find(rows, "grid", path, "decoupling-compensated", "noisy")
            if r and r.get("metrics"):
                name = f"fig{fig_tau}_{path}_torques.png"
                figures.plot_torques(load_log(r["log"]), out / name)
                written.append(name)
    r = _find(rows, "grid", "helix", "decoupling-compensated", "ideal")
    if r and r.get("metrics"):
        name = "fig12_helix_path.png"
        figures.plot_path_3d(load_log(r["log"]), out / name)
        written.append(name)
    sweep = [
        {
            "alpha": x["config"]["law_options"]["alpha"],
            "reading": f"{x['config']['law'].replace('decoupling-', '')}, {x['config']['noise']}",
            **x["metrics"],
        }
        for x in rows
        if x["group"] == "alpha-sweep" and x.get("metrics")
    ]
    if sweep:
        name = "fig_alpha_sweep.png"
        figures.plot_alpha_sweep(sweep, out / name)
        written.append(name)
    return written


def _mm(v: float | None) -> str:
    return "—" if v is None or not np.isfinite(v) else f"{v * 1e3:.4g}"


def render_report(
    rows: Sequence[Row], summary: dict[str, Any], figures_written: Sequence[str]
) -> str:
    """``report.md``: our numbers beside the paper's, and what matches and what does not."""
    lines = [
        "# trocar reproduce — Michelin, Poignet, Dombre (IROS 2004) on the built-in D2M2",
        "",
        "Reference scenario (docs/paper.md): Pinocchio plant with the published parameters and FV "
        "friction, integrated by RK4 at 0.1 ms; controller at 1 kHz with zero-order hold; paper "
        f"gains K_p = {DEFAULT_KP:g}, K_d = {DEFAULT_KD:g}, α = −{-DEFAULT_ALPHA:g} unless stated. "
        "*literal*: eq. (15) as printed "
        "(Γ_null = α∇φ); *compensated*: Γ_null = α∇φ + b + g. Noise (reference scenario): 16-bit "
        "encoders + σ = 1e-4 rad (1e-5 m), velocity by finite difference; *+filter*: 2nd-order "
        "Butterworth low-pass on the velocity. Friction is not compensated in the grid (eq. 1 "
        "has none); it is in the *exact-model* rows.",
    ]
    lines += ["", "## The grid (all lengths in mm)", ""]
    lines += _grid_table(rows)
    lines += ["", "## Exact model, friction compensated (ideal sensing)", ""]
    lines += _exact_table(rows)
    lines += ["", "## Our numbers beside the paper's", ""]
    lines += _comparison(rows, summary)
    lines += ["", "## The α sweep (§3.4), line path", ""]
    lines += _sweep_table(rows)
    lines += ["", "### What the sweep says, reading by reading", ""]
    lines += _trend_text(summary["trends"])
    if figures_written:
        lines += ["", "## Figures", ""]
        lines += [f"- ![{f}]({f})" for f in figures_written]
    failed = [r for r in rows if r["status"] != "ok"]
    if failed:
        lines += ["", "## Runs that did not finish", ""]
        lines += [f"- `{r['label']}`: {r['status']}: {r.get('error')}" for r in failed]
    lines += [
        "",
        "Every number above comes from `metrics.json` in this folder, and every run's log is in "
        "`logs/` (format: docs/log_format.md). Regenerate with `trocar reproduce --out DIR`.",
        "",
    ]
    return "\n".join(lines)


def _grid_table(rows: Sequence[Row]) -> list[str]:
    """The grid: path × reading × sensing, every metric in mm."""
    lines = [
        "| path | reading | sensing | tracking max | tracking RMS | D max | D RMS | Σ RMS Δτ | "
        "saturations | status |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        if r["group"] != "grid":
            continue
        c = r["config"]
        m = r.get("metrics") or {}
        inc = m.get("torque_increment_rms")
        lines.append(
            f"| {c['path']} | {c['law'].replace('decoupling-', '')} | {c['noise']} | "
            f"{_mm(_m(r, 'tracking_error_max_m'))} | {_mm(_m(r, 'tracking_error_rms_m'))} | "
            f"{_mm(_m(r, 'trocar_distance_max_m'))} | {_mm(_m(r, 'trocar_distance_rms_m'))} | "
            f"{'—' if inc is None else f'{sum(inc):.3g}'} | {m.get('saturation_count', '—')} | "
            f"{r['status']}{': ' + r['error'] if r.get('error') else ''} |"
        )
    return lines


def _exact_table(rows: Sequence[Row]) -> list[str]:
    """The exact-model runs (with and without the zero-order-hold compensation), and what the
    5 kHz run says about the remaining error."""
    lines = [
        "| path | reading | zero-order hold | tracking max [mm] | D max [mm] | status |",
        "|---|---|---|---|---|---|",
    ]
    for r in rows:
        if r["group"] not in ("exact", "exact-zoh"):
            continue
        c = r["config"]
        lines.append(
            f"| {c['path']} | {c['law'].replace('decoupling-', '')} | "
            f"{'compensated (+zoh)' if r['group'] == 'exact-zoh' else 'as is'} | "
            f"{_mm(_m(r, 'tracking_error_max_m'))} | {_mm(_m(r, 'trocar_distance_max_m'))} | "
            f"{r['status']} |"
        )
    zoh = [r for r in rows if r["group"] == "zoh"]
    exact_circle = _find(rows, "exact", "circle", "decoupling-compensated", "ideal")
    if zoh and exact_circle:
        lines += [
            "",
            "With an exact model the decoupling is exact at every instant (`J q̈ + J̇ q̇ = Ẍ*`, "
            "tested to 1e-9), so what remains is the zero-order hold: the torque is computed at "
            "the start of each 1 ms period and the state moves during it. The same exact circle "
            f"controlled at 5 kHz: tracking max {_mm(_m(zoh[0], 'tracking_error_max_m'))} mm, "
            f"against {_mm(_m(exact_circle, 'tracking_error_max_m'))} mm at 1 kHz — the error is "
            "first order in the control period, not a modelling error. Evaluating the law at "
            "the middle of the period it acts over (`trocar.control.zoh`, `+zoh` rows above) "
            "cancels that first-order term at 1 kHz.",
        ]
    return lines


def _comparison(rows: Sequence[Row], summary: dict[str, Any]) -> list[str]:
    def select(group: str, law: str, noise: str) -> list[Row]:
        return [
            r
            for r in rows
            if r["group"] == group and r["config"]["law"] == law and r["config"]["noise"] == noise
        ]

    def worst(group: str, law: str, noise: str, key: str) -> float:
        vals = [_m(r, key) for r in select(group, law, noise)]
        vals = [v for v in vals if np.isfinite(v)]
        return max(vals) if vals else float("nan")

    def caveat(group: str, law: str, noise: str) -> str:
        bad = sorted({r["status"] for r in select(group, law, noise) if r["status"] != "ok"})
        return f" (runs {'/'.join(bad)}: numbers up to the stop)" if bad else ""

    def verdict(ok: bool, group: str, law: str, noise: str, yes: str, no: str) -> str:
        if caveat(group, law, noise):
            return f"{no}{caveat(group, law, noise)}"
        return yes if ok else no

    ct = [_m(r, "compute_time_median_s") for r in rows if r.get("metrics")]
    ct99 = [_m(r, "compute_time_p99_s") for r in rows if r.get("metrics")]
    out = [
        "| claim | paper | ours (worst over the 3 paths) | verdict |",
        "|---|---|---|---|",
    ]
    for law in READINGS:
        short = law.replace("decoupling-", "")
        t_ideal = worst("grid", law, "ideal", "tracking_error_max_m")
        t_exact = worst("exact", law, "ideal", "tracking_error_max_m")
        out.append(
            f"| simulation tracking < 1 mm ({short}, friction not compensated) | < 1 mm | "
            f"{_mm(t_ideal)} mm | "
            f"{verdict(t_ideal < 1e-3, 'grid', law, 'ideal', 'matches', 'does NOT match')} |"
        )
        out.append(
            f"| tracking, exact model + friction compensation ({short}) | (exact: 0) | "
            f"{_mm(t_exact)} mm | "
            f"{verdict(t_exact < 1e-5, 'exact', law, 'ideal', '< 0.01 mm', '≥ 0.01 mm')} |"
        )
        if law == "decoupling-compensated":
            t_zoh = worst("exact-zoh", law, "ideal", "tracking_error_max_m")
            out.append(
                f"| the same with the zero-order hold compensated ({short}+zoh) | (exact: 0) | "
                f"{_mm(t_zoh)} mm | "
                f"{verdict(t_zoh < 1e-5, 'exact-zoh', law, 'ideal', '< 0.01 mm', '≥ 0.01 mm')} |"
            )
        for noise in ("ideal", "noisy", "noisy+filter"):
            d = worst("grid", law, noise, "trocar_distance_max_m")
            t = worst("grid", law, noise, "tracking_error_max_m")
            out.append(
                f"| tracking and D < 2 cm (real robot) vs ours {short}, {noise} | < 20 mm / < 20 mm | "
                f"{_mm(t)} / {_mm(d)} mm | "
                + verdict(
                    t < 0.02 and d < 0.02,
                    "grid",
                    law,
                    noise,
                    "within the paper's bounds",
                    "OUTSIDE the paper's bounds",
                )
                + " |"
            )
    if ct:
        out.append(
            f"| control computation per step | < 0.35 ms (Pentium III 500 MHz) | median "
            f"{np.median(ct) * 1e6:.0f} µs, p99 {np.max(ct99) * 1e6:.0f} µs ({loop_words(rows)}, "
            f"on this shared machine; both paths side by side: `trocar bench`) | "
            f"{'matches' if np.median(ct) < 0.35e-3 else 'slower'} (median) |"
        )
    return out


def _sweep_table(rows: Sequence[Row]) -> list[str]:
    out = [
        "| reading | sensing | α | tracking max [mm] | D max [mm] | Σ RMS Δτ | status |",
        "|---|---|---|---|---|---|---|",
    ]
    sweep = [r for r in rows if r["group"] == "alpha-sweep"]
    sweep.sort(
        key=lambda r: (
            r["config"]["law"],
            r["config"]["noise"],
            -r["config"]["law_options"]["alpha"],
        )
    )
    for r in sweep:
        c = r["config"]
        m = r.get("metrics") or {}
        inc = m.get("torque_increment_rms")
        lines_inc = "—" if inc is None else f"{sum(inc):.3g}"
        out.append(
            f"| {c['law'].replace('decoupling-', '')} | {c['noise']}"
            f"{' (+fc)' if c['law_options'].get('friction_compensation') else ''} | "
            f"{c['law_options']['alpha']:g} | {_mm(_m(r, 'tracking_error_max_m'))} | "
            f"{_mm(_m(r, 'trocar_distance_max_m'))} | {lines_inc} | {r['status']} |"
        )
    return out


def _alpha_dependence(t: dict[str, Any]) -> str:
    """Independent of α when the spread is below 1 µm (the ZOH floor of an exact run) or below
    5 % of the largest value."""
    if t["tracking_spread_m"] < 1e-6:
        return "independent of α (spread < 1 µm)"
    if t["tracking_relative_spread"] < 0.05:
        return "independent of α (spread < 5 %)"
    return "depends on α"


def _trend_text(trends: dict[str, dict[str, dict[str, Any]]]) -> list[str]:
    out: list[str] = []
    for law, per in trends.items():
        short = law.replace("decoupling-", "")
        for noise, t in per.items():
            if "D_decreases" not in t:
                if t.get("stopped"):
                    d = [v for v in t["D_max_before_stop_m"] if np.isfinite(v)]
                    out.append(
                        f"- **{short}, {noise}**: {t['stopped']} of the sweep's "
                        f"{t['stopped'] + t['n']} runs diverged (the uncompensated null space "
                        "drifts off the trocar until a joint "
                        f"leaves its range; D reached {min(d) * 1e3:.3g}–{max(d) * 1e3:.3g} mm "
                        "before the stop), so no trend can be stated: the literal reading does "
                        "not reproduce §3.4."
                    )
                else:
                    out.append(f"- {short}, {noise}: not enough finished runs to judge.")
                continue
            out.append(
                f"- **{short}, {noise}**: D max "
                f"{'decreases monotonically' if t['D_decreases'] else 'does NOT decrease monotonically'}"
                f" as |α| grows ({t['D_max_m'][0] * 1e3:.3g} → {t['D_max_m'][-1] * 1e3:.3g} mm, "
                f"×{t['D_ratio_first_last']:.3g}); tracking max spans "
                f"{t['tracking_spread_m'] * 1e3:.3g} mm over the sweep "
                f"({t['tracking_relative_spread']:.1%} of its largest value: "
                f"{_alpha_dependence(t)}); "
                f"the torque oscillation (Σ_j RMS Δτ_j / τ_max,j) "
                f"{'grows' if t['oscillation_grows'] else 'does NOT grow monotonically'} with |α| "
                f"(×{t['oscillation_ratio_last_first']:.3g} from |α| = {t['abs_alpha'][0]:g} to "
                f"{t['abs_alpha'][-1]:g})."
            )
    return out
