"""The numbered examples run headless (short durations) and print what they promise."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


@pytest.mark.parametrize(
    "script, args, expected",
    [
        ("01_robot_model.py", [], "INCONSISTENT"),
        ("02_paper_helix.py", ["0.05"], "tracking error max / RMS"),
        ("03_best_law.py", ["0.05"], "hierarchical+observer"),
    ],
)
def test_example_runs(script, args, expected, tmp_path):
    out = subprocess.run(
        [sys.executable, str(EXAMPLES / script), *args],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=300,
        env={**os.environ, "MPLBACKEND": "Agg"},
    )
    assert out.returncode == 0, out.stderr
    assert expected in out.stdout
