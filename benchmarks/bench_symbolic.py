"""Symbolic models: generation time, operation counts, and the generated numba model against the
fast kernels, measured in one run, for D2M2 and the Panda.

- generation: wall time of ``trocar symbolic ROBOT --out DIR --check 0`` in a fresh process
  (interpreter start, sympy import, every model, every file; target ≤ 30 s for D2M2), then the same
  with ``--compile --check 100`` (C compiled with -Wall -Wextra -Werror, numpy and C checked
  against Pinocchio at 100 states: the worst error is printed);
- speed: ``trocar.bench.symbolic`` (compiled loops; ratio of the generated inverse dynamics to the
  fast ``chain_dynamics``, target ≤ 2).

    .venv/bin/python benchmarks/bench_symbolic.py
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from trocar.bench.symbolic import bench_symbolic, format_symbolic

TROCAR = [sys.executable, "-m", "trocar"]


def _timed(args: list[str]) -> tuple[float, str]:
    t = time.perf_counter()
    done = subprocess.run(TROCAR + args, capture_output=True, text=True, check=True)
    return time.perf_counter() - t, done.stdout


def main() -> int:
    for robot in ("d2m2", "panda"):
        with tempfile.TemporaryDirectory() as folder:
            seconds, _ = _timed(["symbolic", robot, "--out", folder, "--check", "0"])
            print(
                f"{robot}: trocar symbolic (every model and file, fresh process): {seconds:.1f} s"
            )
            seconds, out = _timed(
                ["symbolic", robot, "--out", folder, "--check", "100", "--compile", "--json"]
            )
            summary = json.loads(out)
            base = summary["base_parameters"]
            print(
                f"  base parameters {base['count']} of {base['standard']}, numerical rank "
                f"{base['numerical_rank']}; with C compile and checks: {seconds:.1f} s"
            )
            for kind, errors in summary["checks"].items():
                worst = max(errors, key=errors.get)
                print(f"  {kind} vs Pinocchio, 100 states: worst {errors[worst]:.1e} ({worst})")
            print(f"  operation counts: {json.dumps(summary['operations'])}")
            print(f"  files: {', '.join(Path(p).name for p in summary['files'].values())}")
        print(format_symbolic(bench_symbolic(robot)))
        print()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
