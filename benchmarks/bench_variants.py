"""Law variants in the compiled loop: per-step cost against eq. (15) and against the
straightforward loop, and what a robustness campaign costs, measured in one run.

Per variant (the best laws with their observer and disturbance compensation, and eq. (15)):

- compiled step: median of the in-loop kernel time (``log.compute_time_s``: the observer, the law
  and the compensation, read with ``clock_gettime`` inside the compiled loop) over a whole helix,
  the median of five such runs, taken round-robin over the variants (``--rounds``);
- straightforward step: the same median from ``trocar.sim.simulate`` (Python objects, Pinocchio);
- ratios: compiled / compiled eq. (15) (target ≤ 2; in each round, the variant's run over eq.
  (15)'s of the same round, then the median and the range over the rounds), straightforward /
  compiled (target ≥ 20);
- the same compiled step with the forward dynamics on the chain kernels instead of the robot's
  generated model (``TROCAR_GENERATED_DYNAMICS=0``, ``trocar.fast.generated``), in the same run.

Campaign: a sample of the best law's runs (seeds × paths × conditions, the Pinocchio plant at the
reference 0.1 ms RK4) timed on the compiled and on the straightforward loop, in this process;
prints runs per minute per core and the time of a 1000-run campaign on this machine's cores.

    .venv/bin/python benchmarks/bench_variants.py
    .venv/bin/python benchmarks/bench_variants.py --sample 4
    .venv/bin/python benchmarks/bench_variants.py --campaign 1000    # and run a whole campaign

``--campaign N`` also runs N campaign runs on every core (``run_batch``, the compiled loop) and
prints the wall time and runs per minute, measured, not extrapolated.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import sys
import time

import numpy as np

VARIANTS = (
    ("eq. (15) (decoupling-compensated)", dict(law="decoupling-compensated")),
    ("hierarchical", dict(law="hierarchical")),
    ("hierarchical+observer", dict(law="hierarchical", observer="auto")),
    ("hierarchical+dob", dict(law="hierarchical", observer="auto", observer_compensation=True)),
    ("decoupling-compensated+observer", dict(law="decoupling-compensated", observer="auto")),
    ("decoupling-compensated+zoh", dict(law="decoupling-compensated", zoh_compensation=True)),
    ("hierarchical+dob+zoh", dict(law="hierarchical", observer="auto", observer_compensation=True,
                                  zoh_compensation=True)),
    ("decoupling-compensated+guard", dict(law="decoupling-compensated", guard_d_limit=0.05)),
)  # fmt: skip


@contextlib.contextmanager
def generated_dynamics(on: bool):
    """The compiled loop's forward dynamics on the generated model (on) or on the chain kernels
    (off) inside the block (``trocar.fast.generated``'s switch)."""
    from trocar.fast.generated import ENVIRONMENT

    old = os.environ.get(ENVIRONMENT)
    os.environ[ENVIRONMENT] = "1" if on else "0"
    try:
        yield
    finally:
        if old is None:
            del os.environ[ENVIRONMENT]
        else:
            os.environ[ENVIRONMENT] = old


def step_times(configs, slow_duration: float, rounds: int = 5):
    """Per configuration: (compiled on the generated dynamics, compiled on the chain kernels,
    straightforward) median step [s], and the rounds' medians of the two compiled ones (lists,
    round by round). The compiled runs go round-robin over the configurations and the two
    dynamics, ``rounds`` times, so that a change in the machine's load spreads over all of them
    instead of falling on one row; each value is the median of the rounds' medians."""
    from dataclasses import replace

    from trocar.experiment import run_experiment

    fast = [{True: [], False: []} for _ in configs]
    for _ in range(rounds):
        for i, config in enumerate(configs):
            for on in (True, False):
                with generated_dynamics(on):
                    log = run_experiment(replace(config, fast=True)).log
                fast[i][on].append(float(np.median(log.compute_time_s)))
    out = []
    for i, config in enumerate(configs):
        slow = run_experiment(replace(config, duration=slow_duration))
        out.append(
            (
                float(np.median(fast[i][True])),
                float(np.median(fast[i][False])),
                float(np.median(slow.log.compute_time_s)),
                fast[i][True],
                fast[i][False],
            )
        )
    return out


def round_ratios(times: list[float], base: list[float]) -> np.ndarray:
    """Round by round, a configuration's compiled step over the baseline's in the same round:
    the two were measured seconds apart, so a slower or faster machine between rounds cancels."""
    return np.asarray(times) / np.asarray(base)


def campaign_sample(n: int):
    from trocar.experiment import RunConfig

    conditions = (
        dict(noise="noisy+filter"),
        dict(noise="noisy+filter", mass_scale=1.2, inertia_scale=1.2),
        dict(noise="noisy+filter", trocar_motion="breathing"),
    )
    out = []
    for i in range(n):
        cond = conditions[i % len(conditions)]
        path = ("line", "circle", "helix")[i % 3]
        out.append(
            RunConfig(path=path, law="hierarchical", observer="auto", seed=i, **cond).with_options(
                friction_compensation=True
            )
        )
    return out


def time_runs(configs, prefer_compiled: bool) -> float:
    from trocar.report.batch import run_batch

    t0 = time.perf_counter()
    rows = run_batch(configs, workers=1, progress=False, prefer_compiled=prefer_compiled)
    wall = time.perf_counter() - t0
    bad = [r for r in rows if r["status"] == "error"]
    if bad:
        raise SystemExit(f"a campaign run failed: {bad[0]['error']}")
    return wall


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--sample", type=int, default=6,
                    help="campaign runs timed per loop (the paths in turn)")  # fmt: skip
    ap.add_argument("--campaign", type=int, default=0, help="also run a campaign of N runs")
    ap.add_argument("--slow-duration", type=float, default=1.0,
                    help="simulated seconds of the straightforward step timing")  # fmt: skip
    ap.add_argument("--rounds", type=int, default=5,
                    help="round-robin rounds of the compiled step timings")  # fmt: skip
    args = ap.parse_args()
    from dataclasses import replace

    from trocar.experiment import RunConfig, run_experiment

    print(f"law variants, compiled vs straightforward; {os.cpu_count()} CPUs, load "
          f"{os.getloadavg()[0]:.2f}; {args.rounds} rounds")  # fmt: skip
    base = RunConfig(path="helix", noise="noisy+filter", seed=0)
    configs = [RunConfig(**{**base.as_dict(), **opts}) for _, opts in VARIANTS]
    for config in configs:  # load (or compile) every kernel before any timing
        run_experiment(replace(config, fast=True, duration=0.05))
    times = step_times(configs, args.slow_duration, rounds=args.rounds)
    rows = [(name, *t) for (name, _), t in zip(VARIANTS, times, strict=True)]
    eq15_rounds, eq15_chain_rounds = rows[0][4], rows[0][5]
    print("compiled: the observer's, zero-order hold's and plant's forward dynamics on the robot's "
          "generated model;\nchain kernels: the same loop with TROCAR_GENERATED_DYNAMICS=0 "
          "(interleaved runs). / eq.(15): the median over the rounds of the ratio in each round;\n"
          "range: its smallest and largest round")  # fmt: skip
    print(f"{'variant':<34}{'compiled µs':>12}{'/ eq.(15)':>10}{'range':>12}{'chain µs':>10}"
          f"{'/ eq.(15)':>10}{'python µs':>11}{'speed-up':>10}")  # fmt: skip
    for name, fast, chain, slow, fast_rounds, chain_rounds in rows:
        r = round_ratios(fast_rounds, eq15_rounds)
        rc = round_ratios(chain_rounds, eq15_chain_rounds)
        spread = f"{r.min():.2f}–{r.max():.2f}"
        print(f"{name:<34}{fast * 1e6:>12.2f}{np.median(r):>10.2f}{spread:>12}{chain * 1e6:>10.2f}"
              f"{np.median(rc):>10.2f}{slow * 1e6:>11.0f}{slow / fast:>10.0f}")  # fmt: skip
    sample = campaign_sample(args.sample)
    # outside the timing: the kernels, and the generated model of each robot description of the
    # sample (its ±20 % plant is a new one), which a new description costs once (then on disk)
    t0 = time.perf_counter()
    time_runs([replace(c, duration=0.05) for c in sample], True)
    warm = time.perf_counter() - t0
    fast_wall = time_runs(sample, True)
    with generated_dynamics(False):
        time_runs(sample[:1], True)
        chain_wall = time_runs(sample, True)
    slow_wall = time_runs(sample, False)
    cores = os.cpu_count() or 1
    per_run_fast, per_run_slow = fast_wall / args.sample, slow_wall / args.sample
    per_run_chain = chain_wall / args.sample
    print(
        f"\ncampaign sample (hierarchical+observer, noise + filter, ±20 % / breathing, 3 paths, "
        f"Pinocchio plant 0.1 ms RK4): {args.sample} runs\n"
        f"  (before the timing: kernels loaded and the sample's generated models made or loaded in "
        f"{warm:.1f} s)\n"
        f"  compiled loop: {per_run_fast:.2f} s per run, {60 / per_run_fast:.1f} runs/min per core\n"
        f"  compiled loop on the chain kernels: {per_run_chain:.2f} s per run "
        f"({per_run_chain / per_run_fast:.2f}x the generated dynamics')\n"
        f"  straightforward loop: {per_run_slow:.1f} s per run, "
        f"{60 / per_run_slow:.2f} runs/min per core\n"
        f"  ratio {per_run_slow / per_run_fast:.0f}x; 1000 runs on {cores} cores: "
        f"{1000 * per_run_fast / cores / 60:.1f} min compiled, "
        f"{1000 * per_run_slow / cores / 60:.0f} min straightforward (perfect scaling)"
    )
    if args.campaign:
        from trocar.report.batch import run_batch

        runs = campaign_sample(args.campaign)
        t0 = time.perf_counter()
        rows = run_batch(runs, workers=cores, progress=False)
        wall = time.perf_counter() - t0
        status = {s: sum(r["status"] == s for r in rows) for s in ("ok", "diverged", "error")}
        loops = {lp: sum(r.get("loop") == lp for r in rows) for lp in ("compiled", "python")}
        print(
            f"\ncampaign of {args.campaign} runs on {cores} cores: {wall / 60:.2f} min, "
            f"{args.campaign / wall * 60:.0f} runs/min; status {status}; loops {loops}; "
            f"the straightforward loop at its sampled rate would take "
            f"{args.campaign * per_run_slow / cores / 60:.0f} min ({wall and args.campaign * per_run_slow / cores / wall:.0f}x)"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
