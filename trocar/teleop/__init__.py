"""Teleoperation: a master streams the tip position over UDP, the robot follows it through the trocar.

``protocol`` (packets, authentication, validation), ``rate`` (the 1 kHz rate keeper), ``faults``
(delay, loss, duplication, reordering), ``safety`` (scaling, clutch, smoother, workspace, watchdog),
``master`` (a simulated master), ``server`` (the robot side). Wire format: docs/teleop_protocol.md.
"""
