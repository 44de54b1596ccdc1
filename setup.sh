#!/usr/bin/env bash
# Set up trocar from nothing (a virtual environment in .venv) and run the main job: the
# reproduction of the paper's experiments on the built-in D2M2 robot, written to ./reproduce.
#   ./setup.sh            set up, then run `trocar reproduce --out reproduce`
#   ./setup.sh --no-run   set up only (what CI does before the tests)
set -euo pipefail
cd "$(dirname "$0")"
PYTHON="${PYTHON:-python3}"
if [ ! -x .venv/bin/python ]; then
  "$PYTHON" -m venv .venv
fi
.venv/bin/python -m pip install --quiet --upgrade pip
.venv/bin/python -m pip install --quiet -e '.[test]'
if [ "${1:-}" != "--no-run" ]; then
  export MPLBACKEND=Agg
  .venv/bin/trocar reproduce --out reproduce
fi
