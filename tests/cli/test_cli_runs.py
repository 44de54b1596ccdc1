"""Smoke runs of the experiment commands on short paths, and their bad-input paths."""

from __future__ import annotations

import json

import numpy as np
import pytest

from trocar.cli import main
from trocar.sim.log import load_log


def test_run_prints_metrics_and_writes_log(tmp_path, capsys):
    log = tmp_path / "run.npz"
    rc = main(
        ["run", "line", "--duration", "0.05", "--log", str(log), "--csv", str(tmp_path / "r.csv")]
    )
    out = capsys.readouterr().out
    assert rc == 0
    assert "tracking error max / RMS" in out and "trocar distance D max / RMS" in out
    lg = load_log(log)
    assert lg.n == 51  # 0 … 0.05 s at 1 kHz
    assert lg.metadata["config"]["law"] == "decoupling-compensated"
    assert (tmp_path / "r.csv").exists()


def test_run_json_and_law_options(capsys):
    rc = main(
        [
            "run",
            "circle",
            "--duration",
            "0.03",
            "--law",
            "hierarchical",
            "--noise",
            "--json",
            "--observer",
        ]
    )
    assert rc == 0
    doc = json.loads(capsys.readouterr().out.strip().splitlines()[0])
    assert doc["config"]["law"] == "hierarchical"
    assert doc["config"]["noise"] == "noisy"
    assert doc["config"]["observer"] == "auto"
    assert doc["metrics"]["n_samples"] == 31


def test_literal_reading_divergence_is_reported_and_logged(tmp_path, capsys):
    log = tmp_path / "lit.npz"
    rc = main(["run", "line", "--law", "decoupling-literal", "--log", str(log)])
    err = capsys.readouterr().err
    assert rc == 1
    assert "diverged" in err and str(log) in err
    lg = load_log(log)
    assert lg.metadata["divergence"]["kind"] in ("limit", "runaway")
    assert np.all(np.isfinite(lg.q))


@pytest.mark.parametrize(
    "argv, message",
    [
        (["run", "line", "--law", "no-such-law", "--duration", "0.01"], "unknown control law"),
        (["run", "line", "--plant-dt", "3e-4", "--duration", "0.01"], "divide"),
        (["run", "line", "--trocar", "0.6", "-0.03", "nan", "--duration", "0.01"], "trocar"),
        (["run", "line", "--trocar", "1.5", "1.5", "0.5", "--duration", "0.01"], "workspace"),
        (["run", "nofile.csv", "--duration", "0.01"], "nofile.csv"),
        (["run", "line", "--duration", "nan"], "duration"),
        (["run", "line", "--duration", "-1"], "duration"),
        (["run", "line", "--law", "damped-posture", "--alpha", "5", "--duration", "0.01"], "alpha"),
        (["run", "line", "--plant-dt", "3e-4", "--duration", "0.01"], "0.00025"),
    ],
)
def test_bad_inputs_are_clear_errors(argv, message, capsys):
    rc = main(argv)
    err = capsys.readouterr().err
    assert rc == 1, err
    assert message in err.lower() or message in err


def test_trocar_beyond_the_tip_is_refused(tmp_path, capsys):
    """Waypoints above the trocar: the instrument would have to reach beyond its tip."""
    csv = tmp_path / "above.csv"
    csv.write_text("t,x,y,z\n0,0.60175,-0.03606,-0.25\n1,0.61,-0.03606,-0.25\n")
    rc = main(["run", str(csv), "--duration", "0.01"])
    err = capsys.readouterr().err
    assert rc == 1
    assert "beyond the tip" in err or "behind" in err


def test_reproduce_quick_writes_report_and_figures(tmp_path, capsys):
    out = tmp_path / "rep"
    rc = main(
        [
            "reproduce",
            "--out",
            str(out),
            "--quick",
            "--duration",
            "0.02",
            "--workers",
            "1",
            "--no-progress",
        ]
    )
    assert rc == 0
    report = (out / "report.md").read_text()
    assert "Our numbers beside the paper's" in report and "α sweep" in report
    metrics = json.loads((out / "metrics.json").read_text())
    assert len(metrics["runs"]) == 18 + 6 + 3 + 1 + 12
    assert (out / "fig07_line_tracking_and_distance.png").exists()
    assert (out / "fig_alpha_sweep.png").exists()
    assert len(list((out / "logs").glob("*.npz"))) == len(metrics["runs"])


def test_compare_smoke(tmp_path, capsys):
    out = tmp_path / "cmp"
    rc = main(
        [
            "compare",
            "--out",
            str(out),
            "--duration",
            "0.02",
            "--laws",
            "hierarchical",
            "decoupling-compensated+observer",
            "--paths",
            "line",
            "--workers",
            "1",
            "--no-progress",
        ]
    )
    assert rc == 0
    doc = json.loads((out / "compare.json").read_text())
    assert {r["law"] for r in doc["rows"]} == {"hierarchical", "decoupling-compensated+observer"}
    assert {r["condition"] for r in doc["rows"]} >= {
        "ideal",
        "noisy+filter",
        "mass+20%",
        "breathing",
    }
    assert (out / "compare.png").exists() and (out / "compare.md").exists()


def test_compare_settle_is_applied_and_said(tmp_path, capsys):
    out = tmp_path / "cmp"
    rc = main(
        ["compare", "--out", str(out), "--duration", "0.02", "--settle", "0.05", "--laws",
         "hierarchical", "--paths", "line", "--workers", "1", "--no-progress"]
    )  # fmt: skip
    assert rc == 0
    doc = json.loads((out / "compare.json").read_text())
    assert {r["config"]["settle_s"] for r in doc["rows"]} == {0.05}
    # 0.05 s of settle + 0.02 s of path: the metrics count the path's ticks only
    assert {r["metrics"]["n_samples"] for r in doc["rows"] if r["metrics"]} == {21}
    assert "Settle phase: every controller engaged 0.05 s" in (out / "compare.md").read_text()


def test_unreachable_path_is_refused_before_simulating(tmp_path, capsys):
    """The end of this path is 0.5 m below the trocar: the check before the run says when and
    which joint, and nothing is simulated (no log written)."""
    csv = tmp_path / "far.csv"
    csv.write_text("t,x,y,z\n0,0.54175,-0.03606,-0.405\n2,0.60175,-0.03606,-0.80\n")
    log = tmp_path / "far.npz"
    rc = main(["run", str(csv), "--log", str(log)])
    err = capsys.readouterr().err
    assert rc == 1
    assert "at t = " in err and "beyond its lower limit" in err
    assert not log.exists()


def test_guard_trip_is_printed(capsys):
    rc = main(["run", "line", "--law", "decoupling-literal", "--guard", "5", "--duration", "0.3"])
    out = capsys.readouterr().out
    assert rc == 0
    assert "GUARD TRIPPED" in out and "exceeded the guard limit 5.000 mm" in out


def test_repaired_mujoco_plant_is_announced(capsys):
    rc = main(["run", "line", "--plant", "mujoco", "--duration", "0.01"])
    out = capsys.readouterr().out
    assert rc == 0
    assert "REPAIRED inertial parameters" in out


def test_run_accepts_the_law_variants_of_compare(capsys):
    rc = main(["run", "line", "--law", "hierarchical+dob", "--duration", "0.02", "--json"])
    assert rc == 0
    doc = json.loads(capsys.readouterr().out.strip().splitlines()[0])
    assert doc["config"]["law"] == "hierarchical"
    assert doc["config"]["observer"] == "auto" and doc["config"]["observer_compensation"] is True
    assert main(["run", "line", "--law", "hierarchical+foo", "--duration", "0.02"]) == 1
    assert "unknown law variant" in capsys.readouterr().err
