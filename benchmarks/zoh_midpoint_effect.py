"""What taking the observer's midpoint acceleration where the zero-order-hold law ran changes.

Around a ``ZohCompensated`` law, ``ObservedLaw`` takes its midpoint acceleration at the state the
law ran at (``ZohCompensated.last_mid_state``) instead of at its own prediction's midpoint, so that
the compiled loop solves with the law's factor of A (``docs/laws.md``). This runs
``hierarchical+dob+zoh`` (friction compensated) under the reference encoder noise on the
straightforward loop both ways —
the other way by hiding the law's state from the observer — and prints, per path and seed, the max
tracking error and max D of each and their relative change, and the mean change over the runs.

    .venv/bin/python benchmarks/zoh_midpoint_effect.py                 # seeds 0-4, 3 paths
    .venv/bin/python benchmarks/zoh_midpoint_effect.py --seeds 10
"""

from __future__ import annotations

import argparse
import os
import sys
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from trocar.control.observer import ObservedLaw
from trocar.control.zoh import ZohCompensated

_COMPUTE = ObservedLaw.compute


def _hidden(self, q, qd, ref):  # type: ignore[no-untyped-def]
    if isinstance(self.law, ZohCompensated):
        self.law.last_mid_state = None  # the observer then takes its own midpoint
    return _COMPUTE(self, q, qd, ref)


def _run(args: tuple[str, int, bool]) -> tuple[float, float]:
    from trocar.experiment import RunConfig, run_experiment

    path, seed, own_midpoint = args
    # a worker runs both kinds of job: set the method every time
    ObservedLaw.compute = _hidden if own_midpoint else _COMPUTE  # type: ignore[method-assign]
    config = RunConfig(
        path=path, law="hierarchical", observer="auto", observer_compensation=True,
        zoh_compensation=True, noise="noisy+filter", seed=seed,
    ).with_options(friction_compensation=True)  # fmt: skip
    m = run_experiment(config).metrics
    assert m is not None
    return m.tracking_error_max_m, m.trocar_distance_max_m


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", type=int, default=5)
    p.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    a = p.parse_args(argv)
    cases = [(path, s) for path in ("line", "circle", "helix") for s in range(a.seeds)]
    jobs = [(path, s, own) for path, s in cases for own in (False, True)]
    with ProcessPoolExecutor(a.workers) as ex:
        results = list(ex.map(_run, jobs))
    print(
        "path    seed  e max [mm] (law's state / own midpoint)   D max [mm]          rel. change e, D"
    )
    changes = []
    for i, (path, s) in enumerate(cases):
        (e1, d1), (e0, d0) = results[2 * i], results[2 * i + 1]
        ce, cd = e1 / e0 - 1.0, d1 / d0 - 1.0
        changes.append((ce, cd))
        print(f"{path:7s} {s:4d}  {1e3 * e1:.4f} / {1e3 * e0:.4f}"
              f"                  {1e3 * d1:.4f} / {1e3 * d0:.4f}   {ce:+.2e}, {cd:+.2e}")  # fmt: skip
    c = np.array(changes)
    se = c.std(axis=0, ddof=1) / np.sqrt(len(c))
    print(
        f"mean relative change over {len(c)} runs: e {c[:, 0].mean():+.2e} (s.e. {se[0]:.1e}), "
        f"D {c[:, 1].mean():+.2e} (s.e. {se[1]:.1e}); largest |change| "
        f"{np.abs(c).max():.2e}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
