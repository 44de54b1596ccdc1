"""Identification over random plants: D2M2 and the Panda, each drawn with per-link model errors
(masses, first moments, inertias ±20 %, friction ±50 %), identified from one 10 s period of
excitation with the reference encoders (noise and quantization).

One excitation per robot is optimised first (the regressor does not depend on the parameters,
so it serves every draw); then per draw: recording, estimation, consistent fit, validation on a
second excitation. Prints, over the draws, median / p95 / worst of: the worst validation torque
RMS error over the joints (% of that joint's RMS torque), the overall one, the worst relative
error of the well-identified base parameters (relative standard deviation < 1 %), their count.

    .venv/bin/python benchmarks/bench_identification.py [--draws 10] [--robot d2m2 --robot panda]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import trocar
from trocar.identification.excitation import optimise_excitation
from trocar.identification.identify import identify, perturbed_description
from trocar.symbolic.cache import compiled_model


def _stats(x) -> str:
    x = np.asarray(x, dtype=float)
    return f"median {np.median(x):.3g}, p95 {np.percentile(x, 95):.3g}, worst {x.max():.3g}"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--draws", type=int, default=10)
    ap.add_argument("--robot", action="append")
    args = ap.parse_args()
    for name in args.robot or ["d2m2", "panda"]:
        nominal = trocar.load_robot(name)
        module, _ = compiled_model(nominal)
        t = time.perf_counter()
        exc, cond = optimise_excitation(nominal, module, seed=0)
        print(
            f"{name}: excitation optimised in {time.perf_counter() - t:.1f} s, condition {cond:.1f}"
        )
        rows = []
        for draw in range(args.draws):
            plant = trocar.load_robot(perturbed_description(nominal, 100 + draw))
            t = time.perf_counter()
            s = identify(nominal, plant, noise=True, seed=draw, excitation=exc).summary()
            rows.append(
                (
                    100 * s["validation"]["consistent"]["worst_joint"],
                    100 * s["validation"]["consistent"]["total"],
                    100 * s["worst_relative_error_well_identified"],
                    s["well_identified"],
                    100 * s["validation"]["nominal"]["worst_joint"],
                    time.perf_counter() - t,
                )
            )
        cols = np.array(rows)
        nb = len(s["base_parameters"])
        print(f"  {args.draws} draws, {nb} base parameters")
        print(f"  validation error, worst joint [%]:         {_stats(cols[:, 0])}")
        print(f"  validation error, all joints [%]:          {_stats(cols[:, 1])}")
        print(f"  well-identified parameters' worst error [%]: {_stats(cols[:, 2])}")
        print(f"  well-identified count:                     min {cols[:, 3].min():.0f}, "
              f"median {np.median(cols[:, 3]):.0f}")  # fmt: skip
        print(f"  nominal model's validation error, worst joint [%]: {_stats(cols[:, 4])}")
        print(f"  time per identification [s]:               {_stats(cols[:, 5])}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
