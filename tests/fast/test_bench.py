"""`trocar bench`: smoke runs through cli.main (structure and agreement, never timings)."""

from __future__ import annotations

import json

import pytest

from trocar.cli import main


def test_bench_json(capsys):
    rc = main(["bench", "--law", "decoupling-literal", "--law", "hierarchical", "--calls", "100",
               "--baseline-calls", "100", "--json"])  # fmt: skip
    assert rc == 0
    report = json.loads(capsys.readouterr().out)["control_step"]
    assert report["robot"] == "d2m2"
    assert [r["law"] for r in report["laws"]] == ["decoupling-literal", "hierarchical"]
    for r in report["laws"]:
        assert len(r["rows"]) == 4
        assert all(row["median_us"] > 0 and row["p99_us"] >= row["median_us"] for row in r["rows"])
        assert r["max_rel_torque_diff_vs_baseline"] < 1e-9
        assert r["max_rel_torque_diff_vs_library"] < 1e-9
    assert "frozen" in report["laws"][0]["rows"][3]["implementation"]


def test_bench_table_and_bad_option(capsys):
    assert main(["bench", "--law", "augmented", "--calls", "100", "--baseline-calls", "100"]) == 0
    out = capsys.readouterr().out
    assert "augmented" in out and "baseline / fast step()" in out
    assert main(["bench", "--calls", "10"]) == 1
    assert "--calls" in capsys.readouterr().err
    assert main(["bench", "--law", "nope", "--calls", "100", "--baseline-calls", "100"]) == 1


def test_bench_closed_loop_and_sweep_json(capsys):
    """Structure and consistency of the closed-loop and sweep reports (never timings)."""
    from trocar import bench

    cases = (("mujoco", "rk4", 1e-3), ("mujoco", "euler", 1e-3), ("fast-chain", "rk4", 1e-3))
    report = bench.bench_closed_loop(duration=0.05, repeats=1, baseline_duration=0.02,
                                     cases=cases)  # fmt: skip
    assert [(r["plant"], r["integrator"], r["plant_dt_s"]) for r in report["rows"]] == list(cases)
    for r in report["rows"]:
        assert r["simulated_s"] == pytest.approx(0.051)
        assert r["real_time_factor"] > 0 and r["real_time_factor_cpu"] > 0
        diffs = r["rel_metric_diff_vs_fine_step"]
        assert r["max_rel_metric_diff_vs_fine_step"] == max(diffs.values())
        assert r["within_tolerance"] == (max(diffs.values()) <= bench.TOLERANCE)
        assert not r["diverged"]
    # RK4 at 1 ms agrees with 0.1 ms far inside 1 %: it must be a chosen step
    assert report["chosen"]["mujoco"]["integrator"] == "rk4"
    assert report["chosen"]["fast-chain"] == {"integrator": "rk4", "plant_dt_s": 1e-3}
    assert len(report["baselines"]) == 6
    text = bench.format_closed_loop(report)
    assert "<- chosen" in text and "trocar.sim.simulate" in text
    json.dumps(report)

    sweep = bench.bench_sweep(runs=1, workers=2, baseline_runs=1, duration=0.02)
    assert [r["processes"] for r in sweep["rows"]] == [1, 2, 1]
    assert [r["runs"] for r in sweep["rows"]] == [1, 2, 1]
    assert all(r["runs_per_minute"] > 0 for r in sweep["rows"])
    assert "runs/min" in bench.format_sweep(sweep)


def test_bench_cli_rejects_bad_sweep_options(capsys):
    assert main(["bench", "--calls", "100", "--baseline-calls", "100", "--sweep-runs", "0",
                 "--law", "decoupling-literal"]) == 1  # fmt: skip
    assert "--sweep-runs" in capsys.readouterr().err
