"""Control-step benchmark: fast laws vs straightforward baselines, same run.

    .venv/bin/python benchmarks/bench_control.py [--json] [--closed-loop] [--sweep] [--calls N]

A thin script over ``trocar.bench`` (the same as ``trocar bench``); the frozen eq. (15)
baseline lives there (``StraightforwardDecoupling``) so that ``trocar bench`` can run it from an
installed package. See benchmarks/README.md for what is measured and how to read it.
"""

from __future__ import annotations

import sys

from trocar.cli import main

if __name__ == "__main__":
    sys.exit(main(["bench", *sys.argv[1:]]))
