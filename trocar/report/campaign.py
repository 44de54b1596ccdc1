"""Robustness campaign: the laws over seeds, plants, trocar placements, trocar motions and random
per-link model errors, summarised as distributions (``trocar compare --seeds N``).

Groups of runs (every run: the reference scenario's encoders with the velocity filter, friction
compensated in every law, each row re-runnable alone from its ``config``):

- ``noise``: seeds × plants (the Pinocchio twin with the published parameters, MuJoCo with the
  repaired ones) × trocar placements (``PLACEMENTS``) × trocar motions (fixed, breathing), the
  controller's model the robot file's;
- ``model-error``: per-link random model errors of the plant (``RunConfig.model_error_seed``:
  masses, first moments, inertias about the centre of mass ±20 %, friction ±50 %, one draw per
  seed), the controller on the nominal model; always the Pinocchio plant, the reference placement
  and a fixed trocar (the noise group is the baseline of those conditions);
- ``model-error+identified``: the same plants, the controller on the model identified from 10 s
  of noisy excitation of that plant (``trocar.identification``).

Per law and group: median, p95, p99 and worst of the tracking error max e, the trocar distance max
D and max(e, D) over the paths and conditions, with the runs that did not finish counted (a run
that diverged is worse than any number). Writes ``campaign.json`` (rows and summary),
``campaign.md``, ``campaign.csv`` (one line per run) and ``campaign.png`` (the distribution of
max(e, D), one curve per law and group).
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from trocar.experiment import RunConfig, law_variant
from trocar.report.batch import Row, run_batch

__all__ = ["CAMPAIGN_LAWS", "PLACEMENTS", "campaign", "plan_campaign", "summarise_campaign"]

PLACEMENTS: dict[str, tuple[float, float, float, float]] = {
    "reference": (0.0, 0.0, 0.0, 0.0),
    "x+5cm": (0.05, 0.0, 0.0, 0.0),
    "x-5cm": (-0.05, 0.0, 0.0, 0.0),
    "y+5cm": (0.0, 0.05, 0.0, 0.0),
    "y-5cm": (0.0, -0.05, 0.0, 0.0),
    "deeper 4cm": (0.0, 0.0, 0.0, 0.04),
    "shallower 4cm": (0.0, 0.0, 0.0, -0.04),
}
"""name → (dx, dy, dz, depth) [m]: the trocar (and the paths with it) moved by (dx, dy, dz) from
the reference scenario's, and raised by ``depth`` with the paths kept (a deeper insertion). On
D2M2 every path is reachable through every one of them with a breathing trocar (checked before
each run)."""

GROUPS = ("noise", "model-error", "model-error+identified")

CAMPAIGN_LAWS = ("hierarchical+observer", "hierarchical+dob", "decoupling-compensated")
"""The campaign's default laws: the two best beyond the paper and the paper's eq. (15)."""


def _placed(base: RunConfig, name: str, p_tr_ref: np.ndarray) -> RunConfig:
    dx, dy, dz, depth = PLACEMENTS[name]
    trocar = None if (dx, dy, dz) == (0.0, 0.0, 0.0) else tuple(np.add(p_tr_ref, (dx, dy, dz)))
    return replace(base, trocar=trocar, trocar_depth=depth)


CampaignRun = tuple[str, str, dict[str, Any], RunConfig]
"""(law spec, group, labels of the row, configuration) of one run of the campaign."""


def plan_campaign(
    laws: Iterable[str],
    paths: Sequence[str] = ("line", "circle", "helix"),
    seeds: int = 20,
    plants: Sequence[str] = ("pinocchio", "mujoco"),
    placements: Sequence[str] = tuple(PLACEMENTS),
    motions: Sequence[str] = ("fixed", "breathing"),
    mismatch_draws: int = 0,
    identified: dict[int, str] | None = None,
    robot: str = "d2m2",
    duration: float | None = None,
    first_seed: int = 0,
    settle_s: float = 0.0,
) -> list[CampaignRun]:
    """(law spec, group, labels, RunConfig) of every run. ``identified``: draw → identified
    robot file, for the ``model-error+identified`` group. Noise seeds and model-error draws are
    ``first_seed`` … ``first_seed + seeds − 1`` (and ``+ mismatch_draws − 1``): a campaign can be
    run on seeds a law was not tuned on. ``settle_s``: the settle phase of every run, unless the
    law spec brings its own (``recommended``)."""
    from trocar.robot import load_robot
    from trocar.scenario import reference_scenario

    p_tr_ref = reference_scenario(load_robot(robot)).p_tr
    base = RunConfig(robot=robot, noise="noisy+filter", duration=duration, settle_s=settle_s)
    runs: list[CampaignRun] = []
    for spec in laws:
        variant = law_variant(spec)
        law_base = replace(base, **variant).with_options(friction_compensation=True)
        for path in paths:
            for seed in range(first_seed, first_seed + seeds):
                for plant in plants:
                    for place in placements:
                        for motion in motions:
                            c = _placed(law_base, place, p_tr_ref)
                            c = replace(c, path=path, seed=seed, plant=plant, trocar_motion=motion)
                            labels = {"plant": plant, "placement": place, "motion": motion}
                            runs.append((spec, "noise", labels, c))
            for draw in range(first_seed, first_seed + mismatch_draws):
                c = replace(law_base, path=path, seed=draw, model_error_seed=draw)
                runs.append((spec, "model-error", {"draw": draw}, c))
                if identified and draw in identified:
                    ci = replace(c, controller_robot=identified[draw])
                    runs.append((spec, "model-error+identified", {"draw": draw}, ci))
    return runs


def _value(row: Row, key: str) -> float:
    m = row.get("metrics")
    return float("inf") if not m or row["status"] != "ok" else float(m[key])


def _stats(x: ArrayLike) -> dict[str, float]:
    x = np.asarray(x, dtype=float)
    # order statistics (no interpolation): a run that did not finish is +inf and stays one
    return {
        "median": float(np.percentile(x, 50, method="inverted_cdf")),
        "p95": float(np.percentile(x, 95, method="inverted_cdf")),
        "p99": float(np.percentile(x, 99, method="inverted_cdf")),
        "worst": float(np.max(x)),
    }


def summarise_campaign(rows: Iterable[Row]) -> dict[str, dict[str, dict[str, Any]]]:
    """law → group → {runs, not_finished, e / D / max(e, D): median, p95, p99, worst [m]}."""
    out: dict[str, dict[str, list[Row]]] = {}
    for row in rows:
        out.setdefault(row["law"], {}).setdefault(row["group"], []).append(row)
    summary: dict[str, dict[str, dict[str, Any]]] = {}
    for law, groups in out.items():
        summary[law] = {}
        for group, sel in groups.items():
            e = [_value(r, "tracking_error_max_m") for r in sel]
            d = [_value(r, "trocar_distance_max_m") for r in sel]
            summary[law][group] = {
                "runs": len(sel),
                "not_finished": sum(r["status"] != "ok" for r in sel),
                "e_max_m": _stats(e),
                "D_max_m": _stats(d),
                "max_e_D_m": _stats(np.maximum(e, d)),
            }
    return summary


def render_campaign(summary: dict, header: str = "") -> str:
    lines = [header, ""] if header else []
    lines += [
        "max(e, D) over every run of a group, [mm]; e: tracking error max, D: trocar distance max.",
        "",
        "| law | group | runs | not finished | median | p95 | p99 | worst | e p99 | D p99 |",
        "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for law, groups in summary.items():
        for group in GROUPS:
            s = groups.get(group)
            if not s:
                continue
            m = s["max_e_D_m"]
            lines.append(
                f"| {law} | {group} | {s['runs']} | {s['not_finished']} | "
                f"{1e3 * m['median']:.4f} | {1e3 * m['p95']:.4f} | {1e3 * m['p99']:.4f} | "
                f"{1e3 * m['worst']:.4f} | {1e3 * s['e_max_m']['p99']:.4f} | "
                f"{1e3 * s['D_max_m']['p99']:.4f} |"
            )
    return "\n".join(lines) + "\n"


CSV_COLUMNS = (
    "law", "group", "path", "seed", "plant", "placement", "motion", "draw", "status",
    "tracking_error_max_m", "trocar_distance_max_m",
)  # fmt: skip


def write_csv(rows: Iterable[Row], path: str | Path) -> None:
    """One line per run: what it was and its two numbers (the full rows are in the JSON)."""
    import csv

    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(CSV_COLUMNS)
        for r in rows:
            m = r.get("metrics") or {}
            cfg = r.get("config", {})
            w.writerow(
                [
                    r["law"], r["group"], cfg.get("path"), cfg.get("seed"), r.get("plant", cfg.get("plant")),
                    r.get("placement", ""), r.get("motion", cfg.get("trocar_motion")), r.get("draw", ""),
                    r["status"], m.get("tracking_error_max_m", ""), m.get("trocar_distance_max_m", ""),
                ]
            )  # fmt: skip


def write_cdf(rows: Sequence[Row], path: str | Path) -> None:
    """Empirical distribution of max(e, D) [mm] per law and group (log x axis)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(GROUPS), figsize=(15, 4.5), sharey=True)
    for ax, group in zip(axes, GROUPS, strict=True):
        for law in sorted({r["law"] for r in rows}):
            sel = [r for r in rows if r["law"] == law and r["group"] == group]
            if not sel:
                continue
            v = np.sort(
                [
                    1e3 * max(_value(r, "tracking_error_max_m"), _value(r, "trocar_distance_max_m"))
                    for r in sel
                ]
            )
            finite = np.isfinite(v)
            frac = np.arange(1, len(v) + 1) / len(v)
            ax.step(v[finite], frac[finite], where="post", label=f"{law} ({len(v)})")
        ax.axvline(0.1, color="k", lw=0.8, ls="--")
        ax.set_xscale("log")
        ax.set_title(group)
        ax.set_xlabel("max(e, D) [mm]")
        ax.grid(True, which="both", alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7)
    axes[0].set_ylabel("fraction of runs ≤")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _identify_draws(robot: str, draws: Iterable[int], out: Path, progress: bool) -> dict[int, str]:
    """Identify each drawn plant from one 10 s period of noisy excitation; draw → robot file."""
    import trocar
    from trocar.identification.excitation import optimise_excitation
    from trocar.identification.identify import identify
    from trocar.robot.robot import perturbed_description
    from trocar.symbolic.cache import compiled_model

    nominal = trocar.load_robot(robot)
    module, _ = compiled_model(nominal)
    excitation, _ = optimise_excitation(nominal, module, seed=0)
    files: dict[int, str] = {}
    (out / "identified").mkdir(parents=True, exist_ok=True)
    for draw in draws:
        plant = trocar.load_robot(perturbed_description(nominal, draw))
        result = identify(nominal, plant, noise=True, seed=draw, excitation=excitation)
        path = out / "identified" / f"{nominal.name}_draw{draw}.toml"
        path.write_text(result.robot_text)
        files[draw] = str(path.resolve())
        if progress:
            print(f"identified draw {draw}: {path}", flush=True)
    return files


def campaign(
    out: str | Path,
    laws: Iterable[str],
    paths: Sequence[str] = ("line", "circle", "helix"),
    seeds: int = 20,
    plants: Sequence[str] = ("pinocchio", "mujoco"),
    placements: Sequence[str] = tuple(PLACEMENTS),
    motions: Sequence[str] = ("fixed", "breathing"),
    mismatch_draws: int = 0,
    identify_draws: bool = True,
    robot: str = "d2m2",
    duration: float | None = None,
    workers: int | None = None,
    progress: bool = True,
    prefer_compiled: bool = True,
    first_seed: int = 0,
    settle_s: float = 0.0,
) -> dict[str, Any]:
    """Run the campaign; write ``campaign.json``, ``campaign.md``, ``campaign.png``."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    identified = (
        _identify_draws(robot, range(first_seed, first_seed + mismatch_draws), out, progress)
        if mismatch_draws and identify_draws
        else None
    )
    runs = plan_campaign(
        laws, paths, seeds, plants, placements, motions, mismatch_draws, identified, robot,
        duration, first_seed, settle_s,
    )  # fmt: skip
    rows = run_batch(
        [c for *_, c in runs], workers=workers, progress=progress, prefer_compiled=prefer_compiled
    )
    for (spec, group, labels, _), row in zip(runs, rows, strict=True):
        row.update(law=spec, group=group, **labels)
        row.pop("log", None)
    summary = summarise_campaign(rows)
    header = (
        f"# Robustness campaign on {robot}: {len(rows)} runs ({seeds} seeds from {first_seed} × plants "
        f"{', '.join(plants)} × {len(placements)} trocar placements × motions "
        f"{', '.join(motions)} × paths {', '.join(paths)}; {mismatch_draws} model-error draws)"
    )
    from trocar.validate import json_safe

    # strict JSON: a run that did not finish (+inf) is written as null
    (out / "campaign.json").write_text(
        json.dumps(json_safe({"rows": rows, "summary": summary}), indent=1, allow_nan=False)
    )
    (out / "campaign.md").write_text(render_campaign(summary, header))
    write_cdf(rows, out / "campaign.png")
    write_csv(rows, out / "campaign.csv")
    return {"out": str(out), "rows": rows, "summary": summary}
