"""A longer fuzz campaign of the robot side, in-process (the test suite runs 10⁵ datagrams once).

For each seed: ``trocar.teleop.hostile.fuzz_serve`` with every hostile kind (a buggy master and
an attacker), then with the attacker's kinds only. Prints, per run, datagrams, exceptions
(must be 0), non-finite or out-of-limit torques (0), the largest torque step over the slew limit
(≤ 1), how far the tip left the workspace, and for the attacker runs whether the live master kept
the robot from its first engagement to the end.

    .venv/bin/python benchmarks/teleop_fuzz.py                       # 5 seeds × 10⁶ datagrams
    .venv/bin/python benchmarks/teleop_fuzz.py --seeds 2 --datagrams 200000
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

KEY = b"fuzz-benchmark-key-0123456789abcdef"


def main() -> int:
    from trocar.robot import load_robot
    from trocar.sim.log import load_log
    from trocar.teleop.hostile import ATTACKER_KINDS, HOSTILE_KINDS, fuzz_serve

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--datagrams", type=int, default=1_000_000)
    args = ap.parse_args()
    tau_max = np.asarray(load_robot("d2m2").tau_max)
    failed = 0
    print(
        f"{'run':<16}{'datagrams':>11}{'s':>7}{'exc':>5}{'bad tau':>8}{'step/limit':>11}"
        f"{'outside mm':>11}{'internal':>9}{'kept':>6}"
    )
    for seed in range(args.seeds):
        for label, kinds in (("all", HOSTILE_KINDS), ("attacker", ATTACKER_KINDS)):
            with tempfile.TemporaryDirectory() as tmp:
                log_path = Path(tmp) / "f.npz"
                t0 = time.perf_counter()
                exc = 0
                try:
                    stats, master, sock = fuzz_serve(
                        KEY, args.datagrams, log_path, kinds=kinds, seed=seed
                    )
                except Exception as e:  # noqa: BLE001 — counted: must not happen
                    print(f"seed {seed} {label}: {type(e).__name__}: {e}")
                    exc, failed = 1, failed + 1
                    continue
                wall = time.perf_counter() - t0
                log = load_log(log_path)
                state = np.load(Path(tmp) / "f.teleop.npz")["state"]
            tau = log.tau
            bad = int(np.sum(~np.isfinite(tau)) + np.sum(np.abs(tau) > tau_max * (1 + 1e-12)))
            step = float(np.max(np.abs(np.diff(tau, axis=0)) / (0.05 * tau_max)))
            running = state == 1
            kept = bool(running.any() and running[int(np.argmax(running)) :].all())
            ok = (
                bad == 0
                and step <= 1 + 1e-9
                and stats.dropped["internal"] == 0
                and stats.workspace_excursion_max_m < 2e-3
                and (label == "all" or kept)
            )
            failed += not ok
            # a buggy master's absurd in-session commands hold the robot by design: "-"
            kept_text = "-" if label == "all" else ("yes" if kept else "no")
            print(
                f"{f'seed {seed} {label}':<16}{sock.count:>11}{wall:>7.1f}{exc:>5}{bad:>8}"
                f"{step:>11.3f}{1e3 * stats.workspace_excursion_max_m:>11.3f}"
                f"{stats.dropped['internal']:>9}{kept_text:>6}"
            )
    print("verdict:", "all checks hold" if not failed else f"{failed} run(s) FAILED")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
