"""02 — The paper's controller (eq. 15, null-space compensation) on the reference helix, with the
reference encoder noise and a filtered velocity; metrics, and the log for `trocar plot/replay`.

    .venv/bin/python examples/02_paper_helix.py [seconds]
"""

import sys

from trocar.experiment import RunConfig, run_experiment
from trocar.sim.metrics import format_metrics

duration = float(sys.argv[1]) if len(sys.argv) > 1 else None  # None: the whole 8.5 s helix
config = RunConfig(
    path="helix", law="decoupling-compensated", noise="noisy+filter", duration=duration
)
result = run_experiment(config, log_path="helix_eq15.npz")
result.raise_if_diverged()
print(format_metrics(result.metrics, title="helix, eq. (15) compensated, noisy + filter"))
print(
    f"log: {result.log_path}  (try: trocar plot {result.log_path}; trocar replay {result.log_path} --html h.html)"
)
