"""``trocar sweep`` through ``trocar.cli.main``: dry run, a small run, a bad file."""

from __future__ import annotations

import re

from tests.sweep.conftest import SHORT_S
from trocar.cli import main

SMALL = f"""
[sweep]
laws = ["decoupling-compensated", "decoupling-literal"]
[fixed]
duration = {SHORT_S}
[axes.alpha]
values = [-1000.0, -8000.0]
[report]
x = "alpha"
y = "law"
"""


def test_dry_run_counts_and_estimates_without_running(write_spec, capsys):
    path = write_spec(SMALL)
    assert main(["sweep", str(path), "--dry-run", "--workers", "2"]) == 0
    out = capsys.readouterr().out
    assert "4 runs = 2 law(s) × 1 path(s) × 2 alpha" in out
    m = re.search(r"4 to run; estimated (\d+) s on 2 local worker", out)
    assert m is not None, out
    assert not (path.parent / "s-results" / "results.parquet").exists()


def test_run_writes_table_csv_figure_and_prints_best(write_spec, capsys, tmp_path):
    path = write_spec(SMALL)
    out_dir = tmp_path / "res"
    assert main(["sweep", str(path), "--workers", "1", "--no-progress", "--out", str(out_dir)]) == 0
    out = capsys.readouterr().out
    for name in ("results.parquet", "results.csv", "summary.png", "sweep.toml"):
        assert (out_dir / name).is_file(), name
    assert "best (least D max with tracking error max <= 1 mm)" in out
    assert "Pareto front" in out
    header = (out_dir / "results.csv").read_text().splitlines()[0].split(",")
    for col in ('"trocar_distance_max_m"', '"peak_torque_5"', '"law_alpha"', '"status"'):
        assert col in header
    # resuming a complete sweep runs nothing
    assert main(["sweep", str(path), "--workers", "1", "--no-progress", "--out", str(out_dir)]) == 0
    assert "0 run(s)" in capsys.readouterr().out


def test_bad_file_exits_1_with_the_key(write_spec, capsys):
    path = write_spec("[sweep]\nlaws = ['nope']\n", name="broken.toml")
    assert main(["sweep", str(path), "--dry-run"]) == 1
    err = capsys.readouterr().err
    assert "broken.toml: [sweep] laws: unknown law 'nope'" in err
