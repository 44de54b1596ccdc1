"""Compare two metric files of trocar runs number by number: what a refactor must not move.

    .venv/bin/python tools/compare_metrics.py OLD/metrics.json NEW/metrics.json      # reproduce
    .venv/bin/python tools/compare_metrics.py OLD/compare.json NEW/compare.json      # compare

Every numeric leaf of the two JSON trees is compared, except timings (compute times, real-time
factors, wall times) and file paths; prints the count, the worst relative difference and every
value that differs by more than ``--rtol`` (default 1e-12). Exit status 1 when any does.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Iterator
from typing import Any

TIMING_KEYS = ("compute", "real_time", "wall", "elapsed", "seconds", "log_path")
"""Leaves whose path contains one of these are not compared (they measure the machine)."""


def leaves(tree: Any, path: str = "") -> Iterator[tuple[str, Any]]:
    """(path, value) of every leaf of a JSON tree."""
    if isinstance(tree, dict):
        for key, value in tree.items():
            yield from leaves(value, f"{path}/{key}")
    elif isinstance(tree, list):
        for i, value in enumerate(tree):
            yield from leaves(value, f"{path}[{i}]")
    else:
        yield path, tree


def differences(old: Any, new: Any, rtol: float) -> tuple[int, float, list[str]]:
    """(numbers compared, worst relative difference, lines describing each difference)."""
    a, b = dict(leaves(old)), dict(leaves(new))
    compared, worst, lines = 0, 0.0, []
    for key in sorted(set(a) | set(b)):
        if any(t in key for t in TIMING_KEYS):
            continue
        va, vb = a.get(key), b.get(key)
        numeric = all(isinstance(v, int | float) and not isinstance(v, bool) for v in (va, vb))
        if numeric:
            compared += 1
            if va != vb:
                rel = abs(va - vb) / max(abs(va), abs(vb))  # type: ignore[arg-type]
                worst = max(worst, rel)
                if rel > rtol:
                    lines.append(f"{key}: {va!r} -> {vb!r} (relative {rel:.3g})")
        elif va != vb and not (isinstance(va, str) and "/" in va):
            lines.append(f"{key}: {va!r} -> {vb!r}")
    return compared, worst, lines


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("old")
    ap.add_argument("new")
    ap.add_argument("--rtol", type=float, default=1e-12)
    args = ap.parse_args(argv)
    with open(args.old) as f_old, open(args.new) as f_new:
        compared, worst, lines = differences(json.load(f_old), json.load(f_new), args.rtol)
    print(f"{compared} numbers compared; worst relative difference {worst:.3g}; "
          f"{len(lines)} beyond {args.rtol:g} or not numbers")  # fmt: skip
    for line in lines[:50]:
        print(line)
    return 1 if lines else 0


if __name__ == "__main__":
    sys.exit(main())
