"""Tool-tip paths (line, circle, helix, CSV waypoints), their timing laws, the start-configuration
solver and the reachability check.

Every path gives the desired tip position [m], velocity [m/s] and acceleration [m/s²] in the base
frame as a function of time [s]; see ``docs/paths.md``. One concept per module:

- ``base``: the ``Path`` interface and ``PathSample``;
- ``timing``: the scalar timing laws (trapezoidal, minimum jerk);
- ``curves``: line, circle, helix, ``DelayedPath``;
- ``waypoints``: the CSV waypoint format and ``WaypointPath``;
- ``start``: ``solve_start_configuration`` (tip on a target, instrument through the trocar);
- ``reachability``: ``check_path_reachable`` (the start solver followed along a whole path).
"""

from trocar.paths.base import DEFAULT_HOLD_S, Path, PathSample
from trocar.paths.curves import (
    CirclePath,
    DelayedPath,
    HelixPath,
    LinePath,
    circle_path,
    helix_path,
    line_path,
)
from trocar.paths.reachability import ReachabilityReport, check_path_reachable
from trocar.paths.start import StartConfiguration, solve_start_configuration
from trocar.paths.start import _perp_basis as _perp_basis  # the solver's internals, for the tests
from trocar.paths.start import _residual as _residual
from trocar.paths.timing import MinimumJerkTiming, TimingLaw, TimingSample, TrapezoidalTiming
from trocar.paths.waypoints import WaypointPath, Waypoints, load_waypoints, waypoint_path

__all__ = [
    "DEFAULT_HOLD_S",
    "CirclePath",
    "DelayedPath",
    "HelixPath",
    "LinePath",
    "MinimumJerkTiming",
    "Path",
    "PathSample",
    "ReachabilityReport",
    "StartConfiguration",
    "TimingLaw",
    "TimingSample",
    "TrapezoidalTiming",
    "WaypointPath",
    "Waypoints",
    "check_path_reachable",
    "circle_path",
    "helix_path",
    "line_path",
    "load_waypoints",
    "solve_start_configuration",
    "waypoint_path",
]
