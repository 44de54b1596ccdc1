"""``trocar symbolic``: files written, summary printed, checks run, bad input refused in one line."""

from __future__ import annotations

import json

import numpy as np

from trocar.cli import main


def test_symbolic_writes_every_file_and_checks(tmp_path, capsys):
    out = tmp_path / "d2m2"
    assert main(["symbolic", "d2m2", "--out", str(out), "--check", "5"]) == 0
    text = capsys.readouterr().out
    for suffix in (".py", "_numba.py", ".h", ".c", ".md", ".tex", ".json"):
        assert (out / f"d2m2_model{suffix}").is_file(), suffix
    assert "base parameters: 32 of 65 standard (numerical rank of the regressor: 32)" in text
    assert "inverse_dynamics" in text and "check against Pinocchio (numpy, 5 states)" in text
    summary = json.loads((out / "d2m2_model.json").read_text())
    assert summary["base_parameters"]["count"] == summary["base_parameters"]["numerical_rank"]
    report = (out / "d2m2_model.md").read_text()
    assert "| `ZZR2` |" in report and "Operation counts" in report


def test_symbolic_json_summary(tmp_path, capsys):
    assert main(["symbolic", "d2m2", "--out", str(tmp_path), "--check", "2", "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert max(summary["checks"]["numpy"].values()) < 1e-10
    assert summary["operations"]["inverse_dynamics"]["multiplications"] > 0


def test_symbolic_bad_input_is_one_line(tmp_path, capsys):
    assert main(["symbolic", "no_such_robot", "--out", str(tmp_path)]) == 1
    err = capsys.readouterr().err
    assert "no_such_robot" in err and len(err.strip().splitlines()) == 1
    assert main(["symbolic", "d2m2", "--out", str(tmp_path), "--check", "-1"]) == 1
    assert "--check" in capsys.readouterr().err


def test_bench_symbolic_times_generated_and_fast_kernels_in_one_run():
    from trocar.bench.symbolic import bench_symbolic, format_symbolic

    report = bench_symbolic("d2m2", calls=2000, repeats=1)
    assert set(report["per_call_ns"]) == set(report["ratio_to_fast_chain_dynamics"])
    assert all(np.isfinite(ns) and ns > 0 for ns in report["per_call_ns"].values())
    assert report["operations"]["inverse_dynamics"]["multiplications"] == 130  # D2M2's count
    assert "generated inverse_dynamics" in format_symbolic(report)


def test_symbolic_check_fails_loudly_above_tolerance(tmp_path, capsys, monkeypatch):
    import trocar.symbolic.check as check

    monkeypatch.setattr(check, "compare_with_pinocchio", lambda *a, **k: {"gravity": 1e-3})
    assert main(["symbolic", "d2m2", "--out", str(tmp_path), "--check", "2"]) == 1
    assert "differs from Pinocchio" in capsys.readouterr().err
