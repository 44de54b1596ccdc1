"""Whether a whole path can be followed with the instrument through the (possibly moving)
trocar within the joint limits: the start solver applied along the path, warm-started."""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from trocar.errors import ConfigurationError, UnreachablePathError
from trocar.paths.base import Path, _fmt
from trocar.paths.start import _joint_names, _solve, _unit_of, _unreachable, _validate_solution
from trocar.robot.protocol import Robot
from trocar.trocar_motion import TrocarMotion, as_trocar_motion
from trocar.validate import vector


class ReachabilityReport(NamedTuple):
    """What ``check_path_reachable`` measured along a path (all at the sampled times)."""

    path: str
    """Path name."""
    times: np.ndarray
    """(n,) sampled times [s] (motion and hold)."""
    q: np.ndarray
    """(n, nq) configurations [m, rad]: tip on the path, instrument through the trocar."""
    q_min_used: np.ndarray
    """(nq,) smallest value of each joint along the path [m, rad]."""
    q_max_used: np.ndarray
    """(nq,) largest value of each joint along the path [m, rad]."""
    max_excursion: np.ndarray
    """(nq,) max |q(t) − q_start| per joint [m, rad]."""
    min_margin: np.ndarray
    """(nq,) smallest distance to either joint limit per joint [m, rad]."""
    max_residual: float
    """Largest solver residual (tip error and trocar distance) [m]."""
    depth_range: tuple[float, float]
    """Smallest and largest trocar depth along the instrument from the frame-5 origin [m]."""
    max_joint_speed: np.ndarray
    """(nq,) max |Δq/Δt| between samples [m/s, rad/s] (an estimate of the needed joint speed)."""

    @property
    def worst_margin(self) -> tuple[int, float]:
        """(joint index, margin) of the joint that comes closest to a limit."""
        k = int(np.argmin(self.min_margin))
        return k, float(self.min_margin[k])

    def describe(self) -> dict:
        """JSON-able summary (no per-sample arrays)."""
        return {
            "path": self.path,
            "n_samples": len(self.times),
            "q_min_used": self.q_min_used.tolist(),
            "q_max_used": self.q_max_used.tolist(),
            "max_excursion": self.max_excursion.tolist(),
            "min_margin": self.min_margin.tolist(),
            "max_residual_m": self.max_residual,
            "depth_range_m": list(self.depth_range),
            "max_joint_speed": self.max_joint_speed.tolist(),
        }


def check_path_reachable(
    robot: Robot,
    path: Path,
    trocar: TrocarMotion | ArrayLike,
    q_start: ArrayLike,
    n_samples: int | None = None,
    *,
    max_jump: float = 0.5,
    tol: float = 1e-10,
    null_gain: float = 0.2,
) -> ReachabilityReport:
    """Follow ``path`` (motion and hold) with the instrument through ``trocar`` (a
    ``TrocarMotion`` or a fixed point [m]) by solving at ``n_samples`` evenly spaced times
    (default: one every 10 ms, at least 50), each warm-started from the previous solution, from
    ``q_start`` [m, rad] (typically ``solve_start_configuration``'s answer).

    Raises ``UnreachablePathError`` that says at which time, for which tip position and why: a
    joint out of its limits (and by how much), the solver failed (residual), the trocar beyond the
    tip, or a jump of the solution larger than ``max_jump`` [rad or m] between two samples (a
    branch change or a singularity). The error carries ``time``, ``tip_target``, ``reason``.
    With nq > 5 each step also pulls toward ``q_start`` in the null space (gain ``null_gain``).
    """
    if not isinstance(path, Path):
        raise ConfigurationError(f"path must be a trocar.paths.Path, got {path!r}")
    motion: TrocarMotion = as_trocar_motion(trocar)
    q_home = _checked_q_start(robot, q_start)
    times = _sample_times(path.total_duration, n_samples)
    targets = path.sample_many(times).position
    qs = np.empty((len(times), robot.nq))
    residuals = np.empty(len(times))
    depths = np.empty(len(times))
    q_prev = q_home.copy()  # nq > 5: the null-space motion pulls back toward q_start (q_home)
    for i, (t, x) in enumerate(zip(times, targets, strict=True)):
        p_tr = motion.position(t)
        where = (
            f"path {path.name!r} at t = {t:.3f} s (tip target {_fmt(x)} m, trocar {_fmt(p_tr)} m)"
        )
        info = dict(time=float(t), tip_target=x.copy())
        try:
            q_i, res, it, g = _solve(
                robot,
                x,
                p_tr,
                q_prev,
                q_home,
                tol=tol,
                max_iter=60,
                null_gain=null_gain,
                null_iters=1,
            )
            q_i = _validate_solution(robot, q_i, q_prev, res, it, g, tol, where)
        except UnreachablePathError as exc:
            for key, value in info.items():
                setattr(exc, key, value)
            raise
        if i > 0:
            _check_jump(robot, q_i, q_prev, max_jump, where, times[i - 1], res, info)
        qs[i], residuals[i], depths[i] = q_i, res, g.depth
        q_prev = q_i
    return _report(robot, path.name, times, qs, residuals, depths)


def _checked_q_start(robot: Robot, q_start: ArrayLike) -> np.ndarray:
    return vector(q_start, "q_start", size=robot.nq)


def _sample_times(total_duration: float, n_samples: int | None) -> np.ndarray:
    """``n_samples`` evenly spaced times over [0, total_duration] [s] (default: every 10 ms, at
    least 50)."""
    if n_samples is None:
        n_samples = max(50, int(math.ceil(total_duration / 0.01)) + 1)
    if int(n_samples) != n_samples or n_samples < 2:
        raise ConfigurationError(f"n_samples must be an integer >= 2, got {n_samples!r}")
    return np.linspace(0.0, total_duration, int(n_samples))


def _check_jump(
    robot: Robot,
    q: np.ndarray,
    q_prev: np.ndarray,
    max_jump: float,
    where: str,
    t_prev: float,
    res: float,
    info: dict[str, object],
) -> None:
    """Refuse a jump of a joint larger than ``max_jump`` [rad or m] since the previous sample at
    ``t_prev`` [s]: a branch change or a singularity."""
    jump = np.abs(q - q_prev)
    if jump.max() > max_jump:
        k = int(np.argmax(jump))
        raise _unreachable(
            f"{where}: joint {_joint_names(robot)[k]} jumps by {jump[k]:.3f} "
            f"{_unit_of(robot, k)} since t = {t_prev:.3f} s (branch change or "
            "singularity); sample the path more finely or change the start configuration",
            reason="jump",
            residual=res,
            q=q,
            **info,
        )


def _report(
    robot: Robot,
    name: str,
    times: np.ndarray,
    qs: np.ndarray,
    residuals: np.ndarray,
    depths: np.ndarray,
) -> ReachabilityReport:
    """The per-joint summary of the configurations ``qs`` (n, nq) solved at ``times`` (n,) [s]."""
    margin = np.minimum(qs - robot.q_min, robot.q_max - qs).min(axis=0)
    dt = np.diff(times)
    speed = (np.abs(np.diff(qs, axis=0)) / dt[:, None]).max(axis=0)
    return ReachabilityReport(
        path=name,
        times=times,
        q=qs,
        q_min_used=qs.min(axis=0),
        q_max_used=qs.max(axis=0),
        max_excursion=np.abs(qs - qs[0]).max(axis=0),
        min_margin=margin,
        max_residual=float(residuals.max()),
        depth_range=(float(depths.min()), float(depths.max())),
        max_joint_speed=speed,
    )
