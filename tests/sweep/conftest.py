"""Helpers for the sweep tests: sweep files written to tmp_path, short runs (0.05 s simulated)."""

from __future__ import annotations

import textwrap

import pytest

from trocar.sweep.results import NONDETERMINISTIC_COLUMNS

SHORT_S = 0.05
"""Simulated time of each test run [s]: 50 control ticks, enough for the metrics to move."""


@pytest.fixture
def write_spec(tmp_path):
    """``write_spec(text, name="s.toml")`` writes a sweep file and returns its path."""

    def write(text: str, name: str = "s.toml"):
        path = tmp_path / name
        path.write_text(textwrap.dedent(text))
        return path

    return write


def deterministic(table) -> list[dict]:
    """The rows of a results table without the columns that measure the machine."""
    keep = [n for n in table.column_names if n not in NONDETERMINISTIC_COLUMNS]
    return table.select(keep).to_pylist()


def same_rows(a: list[dict], b: list[dict]) -> bool:
    """Equal row by row, NaN equal to NaN (a failed run's metrics)."""
    if len(a) != len(b):
        return False
    for ra, rb in zip(a, b, strict=True):
        if ra.keys() != rb.keys():
            return False
        for k in ra:
            x, y = ra[k], rb[k]
            if isinstance(x, float) and isinstance(y, float) and x != x and y != y:
                continue
            if x != y:
                return False
    return True
