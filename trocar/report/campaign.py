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
  of noisy excitation of that plant (``trocar.identification``);
- ``noise+identified`` (``identify_plants``): the noise group with the controller on the model
  identified from 10 s of noisy excitation of its plant — the Pinocchio twin or MuJoCo, one
  identification per plant and seed (``IDENTIFICATION_SEED_OFFSET``): what a user does with a
  real robot whose model is not known. MuJoCo simulates a physically consistent robot, which the
  identification can find; the twin simulates the published parameters, which no consistent
  model matches, so its identified model keeps an error that its own (nominal) model has not.

Per law and group: median, p95, p99 and worst of the tracking error max e, the trocar distance max
D and max(e, D) over the paths and conditions, with the runs that did not finish counted (a run
that diverged is worse than any number); the same per plant for the groups that run both.
Writes ``campaign.json`` (rows and summary), ``campaign.md``, ``campaign.csv`` (one line per run)
and ``campaign.png`` (the distribution of max(e, D): one panel per group, one curve per law, and
per plant in a group that ran both).
"""

from __future__ import annotations

import functools
import json
from collections.abc import Iterable, Sequence
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from trocar.experiment import RunConfig, law_variant
from trocar.report.batch import Row, run_batch

if TYPE_CHECKING:
    from trocar.identification.excitation import FourierExcitation

__all__ = [
    "CAMPAIGN_LAWS",
    "GROUPS",
    "IDENTIFICATION_SEED_OFFSET",
    "PLACEMENTS",
    "campaign",
    "plan_campaign",
    "read_csv",
    "render_campaign",
    "summarise_campaign",
]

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

GROUPS = ("noise", "noise+identified", "model-error", "model-error+identified")
IDENTIFICATION_SEED_OFFSET = 10_000
"""The ``noise+identified`` group identifies plant P for seed s with the noise seed
``IDENTIFICATION_SEED_OFFSET + s``: not the run's own noise stream."""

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
    identified_plants: dict[tuple[str, int], str] | None = None,
) -> list[CampaignRun]:
    """(law spec, group, labels, RunConfig) of every run. ``identified``: draw → identified
    robot file, for the ``model-error+identified`` group; ``identified_plants``: (plant, seed) →
    identified robot file, for the ``noise+identified`` group. Noise seeds and model-error draws are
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
                            if identified_plants and (plant, seed) in identified_plants:
                                ci = replace(c, controller_robot=identified_plants[(plant, seed)])
                                runs.append((spec, "noise+identified", dict(labels), ci))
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
            summary[law][group] = _group_summary(sel)
            plants = sorted({r["plant"] for r in sel if r.get("plant")})
            if len(plants) > 1:
                summary[law][group]["by_plant"] = {
                    p: _group_summary([r for r in sel if r.get("plant") == p]) for p in plants
                }
    return summary


def _group_summary(sel: Sequence[Row]) -> dict[str, Any]:
    e = [_value(r, "tracking_error_max_m") for r in sel]
    d = [_value(r, "trocar_distance_max_m") for r in sel]
    return {
        "runs": len(sel),
        "not_finished": sum(r["status"] != "ok" for r in sel),
        "e_max_m": _stats(e),
        "D_max_m": _stats(d),
        "max_e_D_m": _stats(np.maximum(e, d)),
    }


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
            lines.append(_row(law, group, s))
            for plant, sp_ in s.get("by_plant", {}).items():
                lines.append(_row(law, f"{group}, {plant} plant", sp_))
    return "\n".join(lines) + "\n"


def _row(law: str, group: str, s: dict[str, Any]) -> str:
    m = s["max_e_D_m"]
    return (
        f"| {law} | {group} | {s['runs']} | {s['not_finished']} | "
        f"{1e3 * m['median']:.4f} | {1e3 * m['p95']:.4f} | {1e3 * m['p99']:.4f} | "
        f"{1e3 * m['worst']:.4f} | {1e3 * s['e_max_m']['p99']:.4f} | "
        f"{1e3 * s['D_max_m']['p99']:.4f} |"
    )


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


def read_csv(path: str | Path) -> list[Row]:
    """The rows of a ``campaign.csv`` (``write_csv``) in the form ``summarise_campaign`` reads:
    law, group, plant, status and the two numbers (None for a run that did not finish)."""
    import csv

    rows: list[Row] = []
    with open(path, newline="") as fh:
        for r in csv.DictReader(fh):
            metrics = None
            if r["status"] == "ok":
                metrics = {
                    "tracking_error_max_m": float(r["tracking_error_max_m"]),
                    "trocar_distance_max_m": float(r["trocar_distance_max_m"]),
                }
            rows.append(
                {"law": r["law"], "group": r["group"], "plant": r["plant"], "status": r["status"],
                 "metrics": metrics}
            )  # fmt: skip
    return rows


def write_cdf(rows: Sequence[Row], path: str | Path) -> None:
    """Empirical distribution of max(e, D) [mm] per law and group (log x axis), one panel per
    group the rows hold; in a group that ran both plants, each plant's too (thin lines)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    groups = [g for g in GROUPS if any(r["group"] == g for r in rows)] or list(GROUPS[:1])
    fig, axes = plt.subplots(1, len(groups), figsize=(5 * len(groups), 4.5), sharey=True,
                             squeeze=False)  # fmt: skip
    styles = ("--", ":", "-.", (0, (5, 1, 1, 1, 1, 1)))
    for ax, group in zip(axes[0], groups, strict=True):
        for i, law in enumerate(sorted({r["law"] for r in rows})):
            sel = [r for r in rows if r["law"] == law and r["group"] == group]
            if not sel:
                continue
            color = f"C{i}"
            _cdf(ax, sel, f"{law} ({len(sel)})", color, "-", 1.5)
            plants = sorted({r["plant"] for r in sel if r.get("plant")})
            if len(plants) > 1:
                for k, plant in enumerate(plants):
                    ls = styles[k % len(styles)]
                    part = [r for r in sel if r.get("plant") == plant]
                    _cdf(ax, part, f"{law}, {plant} ({len(part)})", color, ls, 0.8)
        ax.axvline(0.1, color="k", lw=0.8, ls="--")
        ax.set_xscale("log")
        ax.set_title(group)
        ax.set_xlabel("max(e, D) [mm]")
        ax.grid(True, which="both", alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7)
    axes = axes[0]
    axes[0].set_ylabel("fraction of runs ≤")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


@functools.lru_cache(maxsize=4)
def _excitation(robot: str) -> FourierExcitation:
    """The optimised excitation of ``robot`` (one serves every plant of the same geometry: the
    regressor does not depend on the parameters)."""
    import trocar
    from trocar.identification.excitation import optimise_excitation
    from trocar.symbolic.cache import compiled_model

    nominal = trocar.load_robot(robot)
    module, _ = compiled_model(nominal)
    excitation, _ = optimise_excitation(nominal, module, seed=0)
    return excitation


def _cdf(ax: Any, sel: Sequence[Row], label: str, color: str, ls: Any, lw: float) -> None:
    v = np.sort(
        [
            1e3 * max(_value(r, "tracking_error_max_m"), _value(r, "trocar_distance_max_m"))
            for r in sel
        ]
    )
    finite = np.isfinite(v)
    frac = np.arange(1, len(v) + 1) / len(v)
    ax.step(v[finite], frac[finite], where="post", label=label, color=color, ls=ls, lw=lw)


def _identify_draws(robot: str, draws: Iterable[int], out: Path, progress: bool) -> dict[int, str]:
    """Identify each drawn plant from one 10 s period of noisy excitation; draw → robot file."""
    import trocar
    from trocar.identification.identify import identify
    from trocar.robot.robot import perturbed_description

    nominal = trocar.load_robot(robot)
    excitation = _excitation(robot)
    files: dict[int, str] = {}
    for draw in draws:
        plant = trocar.load_robot(perturbed_description(nominal, draw))
        result = identify(nominal, plant, noise=True, seed=draw, excitation=excitation)
        files[draw] = _keep_identified(
            out, f"{nominal.name}_draw{draw}", result.robot_text, f"draw {draw}", progress
        )
    return files


def _keep_identified(out: Path, stem: str, robot_text: str, what: str, progress: bool) -> str:
    """Write an identified model to ``OUT/identified/STEM.toml``; its absolute path."""
    path = out / "identified" / f"{stem}.toml"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(robot_text)
    if progress:
        print(f"identified {what}: {path}", flush=True)
    return str(path.resolve())


def _identify_plants(
    robot: str, plants: Iterable[str], seeds: Iterable[int], out: Path, progress: bool
) -> dict[tuple[str, int], str]:
    """Identify each plant (the simulator of the robot file: the Pinocchio twin, MuJoCo) once per
    seed from one 10 s period of noisy excitation; (plant, seed) → robot file."""
    import trocar
    from trocar.identification.identify import identify

    nominal = trocar.load_robot(robot)
    excitation = _excitation(robot)
    files: dict[tuple[str, int], str] = {}
    for plant in plants:
        for seed in seeds:
            result = identify(
                nominal, nominal, plant=plant, noise=True,
                seed=IDENTIFICATION_SEED_OFFSET + seed, excitation=excitation,
            )  # fmt: skip
            files[(plant, seed)] = _keep_identified(
                out, f"{nominal.name}_{plant}_seed{seed}", result.robot_text,
                f"the {plant} plant for seed {seed}", progress,
            )  # fmt: skip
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
    identify_plants: bool = False,
) -> dict[str, Any]:
    """Run the campaign; write ``campaign.json``, ``campaign.md``, ``campaign.png``.
    ``identify_plants``: add the ``noise+identified`` group."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    identified = (
        _identify_draws(robot, range(first_seed, first_seed + mismatch_draws), out, progress)
        if mismatch_draws and identify_draws
        else None
    )
    identified_plants = (
        _identify_plants(robot, plants, range(first_seed, first_seed + seeds), out, progress)
        if identify_plants
        else None
    )
    runs = plan_campaign(
        laws, paths, seeds, plants, placements, motions, mismatch_draws, identified, robot,
        duration, first_seed, settle_s, identified_plants,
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
        f"{', '.join(motions)} × paths {', '.join(paths)}; {mismatch_draws} model-error draws"
        + ("; the noise runs again on each plant's identified model" if identify_plants else "")
        + ")"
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
