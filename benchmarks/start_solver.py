"""The start-configuration solver: ``scipy.optimize.least_squares`` (the library's: ``"lm"`` for
nq = 5, ``"dogbox"`` for nq > 5, no bounds) against the hand-written Levenberg–Marquardt it replaced (FROZEN below, so
the yardstick does not move), and ``least_squares`` with the joint limits as bounds, in the same
run, through the same steps (``trocar.paths.start._solve``: the null-space pull for nq > 5, then
the same checks: residual, trocar depth, 2π shift, joint limits).

Random reachable targets: a configuration q* drawn uniformly in the inner 80 % of each joint's
range, the trocar at a random depth (25 % to 85 % of the instrument) on its instrument, the target
tip(q*); the guess is q* plus a Gaussian perturbation of ``spread`` × the joint's range (a warm
start at 2 %, a cold one at 10 %). Per solver: success rate (an answer that passes every check),
the median and worst residual max(|tip − target|, D) [m] measured independently of the solver,
the median and worst time per solve [ms]. "same root": both answers accepted and within 1e-9 of
each other; then the largest difference [rad or m]. Then the reachability check of the three
reference paths on D2M2 with each inner solver. Recorded in docs/results/start_solver.txt.

    .venv/bin/python benchmarks/start_solver.py [--targets 200] [--seed 0]
"""

from __future__ import annotations

import argparse
import copy
import math
import time
import tomllib
from functools import partial

import numpy as np

import trocar
from trocar.errors import UnreachablePathError
from trocar.instrument import trocar_distance
from trocar.paths import check_path_reachable, solve_start_configuration
from trocar.paths import reachability as reachability_module
from trocar.paths.start import (
    LSQ_TOL,
    _converge,
    _residual,
    _ResidualCache,
    _solve,
    _validate_solution,
)
from trocar.robot import load_robot, parse_robot_dict
from trocar.robot.description import resolve_robot_path
from trocar.scenario import reference_scenario


def frozen_lm(robot, tip_target, p_tr, q0, *, max_iter, tol=1e-12):
    """FROZEN: the hand-written Levenberg–Marquardt the library used before, unchanged: the
    minimum-norm damped step ``−Jᵀ(JJᵀ + λI)⁻¹ r``, stopped at |r| < ``tol`` [m]."""
    q = q0.copy()
    r, J, g = _residual(robot, q, tip_target, p_tr)
    cost = float(r @ r)
    lam = 1e-6
    it = 0
    while it < max_iter and math.sqrt(cost) >= tol:
        it += 1
        step = -J.T @ np.linalg.solve(J @ J.T + lam * np.eye(len(r)), r)
        r_new, J_new, g_new = _residual(robot, q + step, tip_target, p_tr)
        cost_new = float(r_new @ r_new)
        if np.isfinite(cost_new) and cost_new < cost:
            q, r, J, g, cost = q + step, r_new, J_new, g_new, cost_new
            lam = max(lam / 3.0, 1e-12)
        else:
            lam *= 8.0
            if lam > 1e6:
                break
    return q, math.sqrt(cost), it, g


def bounded_lsq(robot, tip_target, p_tr, q0, *, max_iter):
    """``least_squares`` with the joint limits as bounds (the guess moved strictly inside them
    first): ``"trf"`` for nq = 5 (``"lm"`` takes no bounds), ``"dogbox"`` for nq > 5."""
    from scipy.optimize import least_squares

    span = robot.q_max - robot.q_min
    x0 = np.clip(q0, robot.q_min + 1e-9 * span, robot.q_max - 1e-9 * span)
    cache = _ResidualCache(robot, tip_target, p_tr)
    sol = least_squares(
        cache.residual,
        x0,
        jac=cache.jacobian,
        bounds=(robot.q_min, robot.q_max),
        method="trf" if robot.nq <= 5 else "dogbox",
        x_scale=1.0,
        xtol=LSQ_TOL,
        ftol=LSQ_TOL,
        gtol=LSQ_TOL,
        max_nfev=max_iter,
    )
    r, _, g = cache(sol.x)
    return sol.x, float(math.sqrt(r @ r)), int(sol.nfev), g


SOLVERS = {
    "least_squares (library)": _converge,
    "hand-written LM (frozen)": partial(frozen_lm, tol=1e-12),
    "least_squares + bounds": bounded_lsq,
}


def start(robot, target, p_tr, q_guess, converge, tol=1e-12):
    """``solve_start_configuration``'s steps with ``converge`` as the inner solver."""
    q, res, it, g = _solve(
        robot,
        target,
        p_tr,
        q_guess,
        q_guess,
        tol=tol,
        max_iter=100,
        null_gain=0.5,
        null_iters=200,
        converge=converge,
    )
    return _validate_solution(robot, q, q_guess, res, it, g, tol, "benchmark")


def six_dof():
    """D2M2 on a carriage that slides along base −y: a redundant (nq = 6) robot."""
    data = tomllib.loads(resolve_robot_path("d2m2").read_text())
    slide = copy.deepcopy(data["joints"][0])
    slide.update(name="y", alpha="pi/2")
    data["joints"][0]["alpha"] = "-pi/2"
    data["joints"].insert(0, slide)
    data["robot"]["name"] = "d2m2-on-rail"
    return load_robot(parse_robot_dict(data, "benchmark: d2m2 on a rail"))


def targets(robot, n, spread, rng):
    """``n`` (target [m], trocar [m], guess [m, rad]) reachable by construction."""
    span = robot.q_max - robot.q_min
    out = []
    for _ in range(n):
        q_star = robot.q_min + span * rng.uniform(0.1, 0.9, robot.nq)
        line = robot.instrument_line(q_star)
        depth = rng.uniform(0.25, 0.85) * line.length
        p_tr = line.origin_in_base + depth * line.direction_in_base
        guess = q_star + spread * span * rng.standard_normal(robot.nq)
        out.append((robot.tip_position(q_star), p_tr, guess))
    return out


def measure(robot, cases, converge):
    """Per case: (q or None, residual [m] or nan, seconds)."""
    rows = []
    for target, p_tr, guess in cases:
        t0 = time.perf_counter()
        try:
            q = start(robot, target, p_tr, guess, converge)
        except UnreachablePathError:
            q = None
        dt = time.perf_counter() - t0
        res = float("nan")
        if q is not None:
            tip_err = float(np.linalg.norm(robot.tip_position(q) - target))
            res = max(tip_err, trocar_distance(robot, q, p_tr))
        rows.append((q, res, dt))
    return rows


def summary(label, rows, reference=None):
    ok = [r for r in rows if r[0] is not None]
    res = np.array([r[1] for r in ok]) if ok else np.array([np.nan])
    ms = 1e3 * np.array([r[2] for r in rows])
    same = ""
    if reference is not None:
        pairs = [(a[0], b[0]) for a, b in zip(rows, reference, strict=True) if a[0] is not None]
        pairs = [(a, b) for a, b in pairs if b is not None]
        close = [float(np.abs(a - b).max()) for a, b in pairs if np.abs(a - b).max() < 1e-9]
        worst = f"{max(close):.1e}" if close else "-"
        same = f"  same root {len(close)}/{len(pairs)} (max diff {worst})"
    print(
        f"  {label:26s} success {len(ok):4d}/{len(rows)}  residual median {np.median(res):.1e} "
        f"worst {np.max(res):.1e} m  time median {np.median(ms):6.2f} worst {np.max(ms):7.2f} ms"
        + same
    )


def reachability(robot):
    """The reference paths' reachability check, each inner solver (as ``check_path_reachable``
    calls ``_solve``)."""
    scenario = reference_scenario(robot)
    print("\nreachability of the reference paths on D2M2 (every 10 ms; max residual, time):")
    for label, converge in SOLVERS.items():
        if label.endswith("bounds"):
            continue
        original = reachability_module._solve
        reachability_module._solve = partial(_solve, converge=converge)
        try:
            cells = []
            for name in ("line", "circle", "helix"):
                path = scenario.path(name)
                q0 = solve_start_configuration(robot, path.start, scenario.p_tr, scenario.q_nom)
                t0 = time.perf_counter()
                rep = check_path_reachable(robot, path, scenario.p_tr, q0)
                dt = time.perf_counter() - t0
                cells.append(
                    f"{name} {rep.max_residual:.1e} m {dt:.2f} s ({len(rep.times)} samples)"
                )
        finally:
            reachability_module._solve = original
        print(f"  {label:26s} " + "; ".join(cells))


def reference_starts(robot):
    """The reference scenario's three start configurations with both solvers."""
    scenario = reference_scenario(robot)
    print("\nreference starts on D2M2 (from q_nom): |q_lsq − q_LM| [rad or m], residual |r| [m]:")
    for name in ("line", "circle", "helix"):
        x = scenario.path(name).start
        q_lsq = start(robot, x, scenario.p_tr, scenario.q_nom, _converge)
        q_lm = start(robot, x, scenario.p_tr, scenario.q_nom, SOLVERS["hand-written LM (frozen)"])
        r_lsq = np.linalg.norm(_residual(robot, q_lsq, x, scenario.p_tr)[0])
        r_lm = np.linalg.norm(_residual(robot, q_lm, x, scenario.p_tr)[0])
        assert np.array_equal(
            q_lsq, solve_start_configuration(robot, x, scenario.p_tr, scenario.q_nom)
        ), "the benchmark's steps are not the library's"
        print(
            f"  {name:6s} max diff {np.abs(q_lsq - q_lm).max():.1e}   least_squares |r| "
            f"{r_lsq:.1e}   hand-written LM |r| {r_lm:.1e}"
        )


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--targets", type=int, default=200, help="random targets per robot and spread")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    robots = [trocar.load_robot("d2m2"), six_dof(), trocar.load_robot("panda")]
    print(f"start solver: {args.targets} random reachable targets per robot and spread, seed "
          f"{args.seed}")  # fmt: skip
    for robot in robots:
        for spread in (0.02, 0.10):
            rng = np.random.default_rng(args.seed)
            cases = targets(robot, args.targets, spread, rng)
            print(f"\n{robot.name} (nq = {robot.nq}), guess spread {spread:.0%} of each range:")
            rows = {label: measure(robot, cases, c) for label, c in SOLVERS.items()}
            baseline = rows["hand-written LM (frozen)"]
            for label, r in rows.items():
                summary(label, r, None if r is baseline else baseline)
    d2m2 = robots[0]
    reference_starts(d2m2)
    reachability(d2m2)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
