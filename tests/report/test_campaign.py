"""The robustness campaign: its plan, its statistics, and rows that re-run alone."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from trocar.errors import ConfigurationError
from trocar.experiment import RunConfig, law_variant, run_experiment
from trocar.report.campaign import (
    PLACEMENTS,
    campaign,
    plan_campaign,
    read_csv,
    render_campaign,
    summarise_campaign,
)


def test_plan_covers_every_combination_once():
    runs = plan_campaign(
        ["hierarchical+observer", "decoupling-compensated"], paths=("line", "circle"), seeds=3,
        plants=("pinocchio", "mujoco"), placements=("reference", "x+5cm"),
        motions=("fixed", "breathing"), mismatch_draws=2, identified={0: "a.toml", 1: "b.toml"},
        first_seed=10,
    )  # fmt: skip
    noise = [r for r in runs if r[1] == "noise"]
    assert len(noise) == 2 * 2 * 3 * 2 * 2 * 2
    assert len({(r[0], repr(r[3])) for r in noise}) == len(noise)  # no duplicate configuration
    assert {r[3].seed for r in noise} == {10, 11, 12}
    mm = [r for r in runs if r[1] == "model-error"]
    assert {r[3].model_error_seed for r in mm} == {10, 11} and len(mm) == 2 * 2 * 2
    ident = [r for r in runs if r[1] == "model-error+identified"]
    assert ident == []  # the identified files are for draws 0 and 1, not 10 and 11
    runs = plan_campaign(
        ["hierarchical+observer"], paths=("line",), seeds=1, plants=("pinocchio",),
        placements=("reference",), motions=("fixed",), mismatch_draws=2,
        identified={10: "a.toml", 11: "b.toml"}, first_seed=10,
    )  # fmt: skip
    ident = [r for r in runs if r[1] == "model-error+identified"]
    assert sorted((r[3].model_error_seed, r[3].controller_robot) for r in ident) == [
        (10, "a.toml"), (11, "b.toml"),
    ]  # fmt: skip
    assert all(r[3].robot == "d2m2" for r in ident)
    placed = next(r[3] for r in noise if r[2]["placement"] == "x+5cm")
    ref = next(r[3] for r in noise if r[2]["placement"] == "reference")
    assert ref.trocar is None and placed.trocar is not None
    assert all(r[3].law_options.get("friction_compensation") for r in runs)


def test_identified_plants_give_the_noise_runs_again_on_their_own_plants_model():
    files = {("pinocchio", 10): "p10.toml", ("mujoco", 10): "m10.toml", ("mujoco", 11): "m11.toml"}
    runs = plan_campaign(
        ["recommended-identified"], paths=("line",), seeds=2, plants=("pinocchio", "mujoco"),
        placements=("reference", "x+5cm"), motions=("fixed",), first_seed=10,
        identified_plants=files,
    )  # fmt: skip
    noise = {(r[2]["plant"], r[2]["placement"], r[3].seed): r[3] for r in runs if r[1] == "noise"}
    ident = [r for r in runs if r[1] == "noise+identified"]
    # every noise run whose (plant, seed) was identified, once, on that file: nothing else differs
    assert len(ident) == 2 * 3
    for _, _, labels, c in ident:
        key = (labels["plant"], labels["placement"], c.seed)
        assert c.controller_robot == files[(labels["plant"], c.seed)]
        assert c == dataclasses.replace(noise[key], controller_robot=c.controller_robot)
    assert ("pinocchio", 11) not in {(r[2]["plant"], r[3].seed) for r in ident}


def test_summary_splits_the_groups_that_run_both_plants():
    def row(plant: str, e: float) -> dict:
        return {"law": "a", "group": "noise", "status": "ok", "plant": plant,
                "metrics": {"tracking_error_max_m": e, "trocar_distance_max_m": 0.0}}  # fmt: skip

    rows = [row("pinocchio", 1e-4 * (i + 1)) for i in range(10)]
    rows += [row("mujoco", 1e-3 * (i + 1)) for i in range(10)]
    s = summarise_campaign(rows)["a"]["noise"]
    assert s["max_e_D_m"]["worst"] == pytest.approx(1e-2)
    assert s["by_plant"]["pinocchio"]["max_e_D_m"]["worst"] == pytest.approx(1e-3)
    assert s["by_plant"]["mujoco"]["runs"] == 10
    assert s["by_plant"]["mujoco"]["max_e_D_m"]["median"] == pytest.approx(5e-3)
    one = summarise_campaign([row("pinocchio", 1e-4)])["a"]["noise"]
    assert "by_plant" not in one
    md = render_campaign(summarise_campaign(rows))
    assert "| a | noise, mujoco plant | 10 |" in md


def test_statistics_count_a_run_that_did_not_finish_as_worse_than_any():
    rows = [
        {"law": "a", "group": "noise", "status": "ok",
         "metrics": {"tracking_error_max_m": 1e-4 * (i + 1), "trocar_distance_max_m": 5e-5}}
        for i in range(99)
    ] + [{"law": "a", "group": "noise", "status": "diverged", "metrics": None}]  # fmt: skip
    s = summarise_campaign(rows)["a"]["noise"]
    assert s["runs"] == 100 and s["not_finished"] == 1
    assert math.isinf(s["max_e_D_m"]["worst"])
    assert s["max_e_D_m"]["p99"] == pytest.approx(99e-4)  # order statistic, not interpolated
    assert s["max_e_D_m"]["median"] == pytest.approx(50e-4)


def test_campaign_row_reruns_alone_with_the_same_numbers(tmp_path):
    result = campaign(
        tmp_path, laws=["hierarchical+observer"], paths=("line",), seeds=1,
        plants=("pinocchio",), placements=("reference", "deeper 4cm"), motions=("breathing",),
        mismatch_draws=1, identify_draws=False, duration=0.3, progress=False, workers=1,
    )  # fmt: skip
    assert (tmp_path / "campaign.md").is_file() and (tmp_path / "campaign.png").is_file()
    rows = result["rows"]
    assert {r["group"] for r in rows} == {"noise", "model-error"}
    # the kept one-line-per-run file gives the table back (read_csv, tools/campaign_table.py)
    table = render_campaign(summarise_campaign(read_csv(tmp_path / "campaign.csv")))
    assert table.splitlines()[-3:] == (tmp_path / "campaign.md").read_text().splitlines()[-3:]
    for row in rows:
        config = RunConfig(**{**row["config"], "fast": False})
        again = run_experiment(config, prefer_compiled=True).metrics
        assert again.tracking_error_max_m == pytest.approx(
            row["metrics"]["tracking_error_max_m"], rel=1e-9
        )
        assert again.trocar_distance_max_m == pytest.approx(
            row["metrics"]["trocar_distance_max_m"], rel=1e-9
        )


def test_identified_plant_rows_rerun_alone_on_their_written_model(tmp_path):
    result = campaign(
        tmp_path, laws=["recommended-identified"], paths=("line",), seeds=1, first_seed=3,
        plants=("mujoco",), placements=("reference",), motions=("fixed",), identify_plants=True,
        duration=0.3, progress=False, workers=1,
    )  # fmt: skip
    rows = result["rows"]
    ident = [r for r in rows if r["group"] == "noise+identified"]
    assert len(ident) == 1 and len(rows) == 2
    written = tmp_path / "identified" / "d2m2_mujoco_seed3.toml"
    assert ident[0]["config"]["controller_robot"] == str(written.resolve())
    for row in rows:
        again = run_experiment(RunConfig(**{**row["config"], "fast": False}), prefer_compiled=True)
        assert again.metrics.tracking_error_max_m == pytest.approx(
            row["metrics"]["tracking_error_max_m"], rel=1e-9
        )
    # the identified model is not the nominal one: the two rows differ
    noise = next(r for r in rows if r["group"] == "noise")
    assert noise["metrics"]["tracking_error_max_m"] != ident[0]["metrics"]["tracking_error_max_m"]


def test_model_error_seed_changes_the_plant_only_and_reproducibly():
    base = RunConfig(path="line", law="hierarchical", duration=0.3).with_options(
        friction_compensation=True
    )
    from dataclasses import replace

    nominal = run_experiment(base).metrics
    a = run_experiment(replace(base, model_error_seed=3)).metrics
    b = run_experiment(replace(base, model_error_seed=3)).metrics
    assert a.tracking_error_max_m == b.tracking_error_max_m
    assert a.tracking_error_max_m > 10 * nominal.tracking_error_max_m  # the model is wrong now
    with pytest.raises(ConfigurationError, match="model_error_seed"):
        RunConfig(model_error_seed=-1)


def test_recommended_resolves_to_one_place_in_the_code():
    from trocar.experiment import RECOMMENDED

    v = law_variant("recommended")
    assert v["law"] == RECOMMENDED["law"]
    assert v["law_options"] == RECOMMENDED["options"]
    config = RunConfig(**v)
    assert config.observer_compensation and config.settle_s == RECOMMENDED["config"]["settle_s"]
    with pytest.raises(ConfigurationError, match="recommended"):
        law_variant("hierarchical+nope")


def test_recommended_identified_is_the_same_law_with_a_softer_loop():
    from trocar.experiment import RECOMMENDED, RECOMMENDED_IDENTIFIED

    v = law_variant("recommended-identified")
    r = law_variant("recommended")
    assert v["law"] == r["law"] and v["law_options"] == RECOMMENDED_IDENTIFIED["options"]
    assert {k: v[k] for k in RECOMMENDED_IDENTIFIED["config"]} == RECOMMENDED_IDENTIFIED["config"]
    assert v["observer_compensation"] and r["observer_compensation"]
    law = RunConfig(**v).law_options
    for gain in ("kp", "kd", "kp_trocar", "kd_trocar"):
        assert max(law[gain]) < max(RECOMMENDED["options"][gain])


def test_placements_are_reachable_on_d2m2():
    """Every placement, every path, with a breathing trocar: the start solver and the
    reachability check accept them (what the campaign runs)."""
    from dataclasses import replace

    import trocar
    from trocar.experiment import build_trocar_motion, check_reachable
    from trocar.scenario import reference_scenario

    robot = trocar.load_robot("d2m2")
    sc = reference_scenario(robot)
    for name, (dx, dy, dz, depth) in PLACEMENTS.items():
        up = np.array([0.0, 0.0, depth])
        s2 = replace(
            sc,
            p_tr=sc.p_tr + np.array([dx, dy, dz]) + up,
            line_start_from_trocar=sc.line_start_from_trocar - up,
            circle_center_from_trocar=sc.circle_center_from_trocar - up,
            helix_center_from_trocar=sc.helix_center_from_trocar - up,
        )
        for path in ("line", "circle", "helix"):
            check_reachable(
                robot, s2.path(path), build_trocar_motion("breathing", s2.p_tr), s2.q_nom
            )
        assert name


def test_campaign_flags_without_seeds_are_refused(capsys):
    from trocar.cli import main

    assert main(["compare", "--mismatch-draws", "3", "--out", "x"]) == 1
    assert "--mismatch-draws" in capsys.readouterr().err
    assert main(["compare", "--seeds", "1", "--plants", "bullet", "--out", "x"]) == 1
    assert "--plants" in capsys.readouterr().err
