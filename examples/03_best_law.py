"""03 — The best law of `trocar compare` (trocar as a second-priority task, run on a model-based
observer) beside the paper's, on the same path and noise: tracking error and trocar distance D.

    .venv/bin/python examples/03_best_law.py [seconds]
"""

import sys

from trocar.experiment import RunConfig, law_variant, run_experiment

duration = float(sys.argv[1]) if len(sys.argv) > 1 else None
for spec in ("decoupling-compensated", "hierarchical+observer"):
    config = RunConfig(path="circle", noise="noisy+filter", duration=duration, **law_variant(spec))
    m = run_experiment(config.with_options(friction_compensation=True)).metrics
    print(
        f"{spec:26s} tracking max {m.tracking_error_max_m * 1e3:7.4f} mm   "
        f"D max {m.trocar_distance_max_m * 1e3:7.4f} mm"
    )
