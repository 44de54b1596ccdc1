"""`trocar bench`: smoke runs through cli.main (structure and agreement, never timings)."""

from __future__ import annotations

import json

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
