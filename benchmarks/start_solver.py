"""The start-configuration solver: the library's hand-written Levenberg–Marquardt
(``trocar.paths.start._lm``) against ``scipy.optimize.least_squares`` on the same residual and
analytic Jacobian (``"lm"`` for nq = 5 / ``"dogbox"`` for nq > 5; ``"trf"``; and bounded by the
joint limits), in the same run, through the same steps (``trocar.paths.start._solve``: the
null-space pull for nq > 5; then ``_validate_solution``: residual, trocar depth, 2π shift, joint
limits).

Random reachable targets: a configuration q* drawn uniformly in the inner 80 % of each joint's
range, the trocar at a random depth (25 % to 85 % of the instrument) on its instrument, the target
tip(q*); the guess is q* plus a Gaussian perturbation of ``spread`` × the joint's range (a warm
start at 2 %, a cold one at 10 %). Robots: D2M2 (nq = 5), D2M2 on a rail (nq = 6), the Panda
(nq = 7). Per solver: success (an answer that passes every check), the median and worst residual
max(|tip − target|, D) [m] measured independently of the solvers, the median and worst time per
solve [ms]; "same root": both answers accepted and within 1e-9 of each other, and the largest such
difference [rad or m]. Then the reference scenario's three starts on D2M2 (the reference runs start
there) and the reachability check of its paths with either inner solver. Recorded in
docs/results/start_solver.txt.

    .venv/bin/python benchmarks/start_solver.py [--targets 100] [--seed 0]
"""

from __future__ import annotations

import argparse
import copy
import math
import time
import tomllib
from functools import partial

import numpy as np
from scipy.optimize import least_squares  # imported before any timing (~0.5 s)

import trocar
from trocar.errors import UnreachablePathError
from trocar.instrument import trocar_distance
from trocar.paths import check_path_reachable, solve_start_configuration
from trocar.paths import reachability as reachability_module
from trocar.paths.start import _lm, _residual, _solve, _validate_solution
from trocar.robot import load_robot, parse_robot_dict
from trocar.robot.description import resolve_robot_path
from trocar.scenario import reference_scenario


class ResidualCache:
    """``_residual`` at the last q asked for, so that ``least_squares``'s separate calls for the
    residual and the Jacobian at the same q cost one evaluation."""

    def __init__(self, robot, tip_target, p_tr) -> None:
        self.robot, self.tip_target, self.p_tr = robot, tip_target, p_tr
        self._key = None
        self._value = None

    def __call__(self, q):
        key = q.tobytes()
        if key != self._key:
            self._value = _residual(self.robot, q, self.tip_target, self.p_tr)
            self._key = key
        return self._value

    def residual(self, q):
        return self(q)[0]

    def jacobian(self, q):
        return self(q)[1]


def lsq(robot, tip_target, p_tr, q0, *, tol, max_iter, method, bounded=False):
    """``scipy.optimize.least_squares`` on the library's residual and analytic Jacobian, unit
    variable scale, ``xtol = ftol = gtol = 1e-15`` (polished to round-off whatever ``tol``), at
    most ``max_iter`` residual evaluations; with ``bounded`` the joint limits are bounds (the
    guess moved strictly inside them first). Returns what ``_lm`` returns."""
    cache = ResidualCache(robot, tip_target, p_tr)
    options = {}
    if bounded:
        span = robot.q_max - robot.q_min
        q0 = np.clip(q0, robot.q_min + 1e-9 * span, robot.q_max - 1e-9 * span)
        options["bounds"] = (robot.q_min, robot.q_max)
    sol = least_squares(
        cache.residual,
        q0,
        jac=cache.jacobian,
        method=method,
        x_scale=1.0,
        xtol=1e-15,
        ftol=1e-15,
        gtol=1e-15,
        max_nfev=max_iter,
        **options,
    )
    r, _, g = cache(sol.x)
    return sol.x, float(math.sqrt(r @ r)), int(sol.nfev), g


def lsq_best(robot, tip_target, p_tr, q0, *, tol, max_iter):
    """``"lm"`` (MINPACK) for nq ≤ 5; ``"dogbox"`` for nq > 5, where ``"lm"`` refuses fewer
    residuals than unknowns and ``"trf"`` never takes the Gauss–Newton step."""
    method = "lm" if robot.nq <= 5 else "dogbox"
    return lsq(robot, tip_target, p_tr, q0, tol=tol, max_iter=max_iter, method=method)


def lsq_bounded(robot, tip_target, p_tr, q0, *, tol, max_iter):
    """Bounded by the joint limits: ``"trf"`` for nq ≤ 5 (``"lm"`` takes no bounds), ``"dogbox"``
    for nq > 5."""
    method = "trf" if robot.nq <= 5 else "dogbox"
    return lsq(robot, tip_target, p_tr, q0, tol=tol, max_iter=max_iter, method=method, bounded=True)


LIBRARY = "hand-written LM (library)"
SOLVERS = {
    LIBRARY: _lm,
    "least_squares lm/dogbox": lsq_best,
    "least_squares trf": partial(lsq, method="trf"),
    "least_squares + bounds": lsq_bounded,
}
"""The library's solver first: the others are compared with it."""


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
    """The reference paths' reachability check with either inner solver (``check_path_reachable``
    calls ``_solve``, given the other solver here for the time of the call)."""
    scenario = reference_scenario(robot)
    print("\nreachability of the reference paths on D2M2 (every 10 ms; max residual, time):")
    for label in (LIBRARY, "least_squares lm/dogbox"):
        converge = SOLVERS[label]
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
    """The reference scenario's three start configurations (where the reference runs start)."""
    scenario = reference_scenario(robot)
    print("\nreference starts on D2M2 from q_nom: |q_lsq − q_LM| [rad or m]; residual |r| [m]:")
    for name in ("line", "circle", "helix"):
        x = scenario.path(name).start
        q_lm = start(robot, x, scenario.p_tr, scenario.q_nom, _lm)
        q_lsq = start(robot, x, scenario.p_tr, scenario.q_nom, lsq_best)
        assert np.array_equal(
            q_lm, solve_start_configuration(robot, x, scenario.p_tr, scenario.q_nom)
        ), "the benchmark's steps are not the library's"
        r_lm = np.linalg.norm(_residual(robot, q_lm, x, scenario.p_tr)[0])
        r_lsq = np.linalg.norm(_residual(robot, q_lsq, x, scenario.p_tr)[0])
        print(
            f"  {name:6s} max diff {np.abs(q_lsq - q_lm).max():.1e}   hand-written LM |r| "
            f"{r_lm:.1e}   least_squares lm |r| {r_lsq:.1e}"
        )


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--targets", type=int, default=100, help="random targets per robot and spread")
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
            baseline = rows[LIBRARY]
            for label, r in rows.items():
                summary(label, r, None if r is baseline else baseline)
    d2m2 = robots[0]
    reference_starts(d2m2)
    reachability(d2m2)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
