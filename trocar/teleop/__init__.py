"""Teleoperation: a master streams the tip position over UDP, the robot follows it through the trocar.

``protocol`` (the wire: packets, authentication, replay window, freshness), ``session`` (the
robot's handshake and sessions), ``safety`` (scaling, clutch, smoother, workspace, watchdog),
``backend`` (what the loop drives), ``loop`` (``run_session``: the 1 kHz loop and its per-tick
steps in ``commands``, ``torque``, ``feedback``, ``recorder``), ``server`` (``serve``: the robot
side from a ``RunConfig``, ``robot_side``), ``rate`` (the rate keeper), ``faults`` (delay, loss,
duplication, reordering), ``master`` (a simulated master: ``sources``, ``sender``), ``hostile``
(hostile traffic for fuzzing). Wire format: docs/teleop_protocol.md.
"""
