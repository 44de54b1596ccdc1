"""01 — Load the built-in D2M2, look at its kinematics, dynamics and inertial consistency.

.venv/bin/python examples/01_robot_model.py
"""

import numpy as np

import trocar

robot = trocar.load_robot("d2m2")
q_nom = np.array([0.0, np.pi / 4, -np.pi / 2, 0.0, 0.0])  # q1 [m], q2..q5 [rad]

line = robot.instrument_line(q_nom)
print(f"tip at q_nom: {robot.tip_position(q_nom).round(5)} m")
print(f"instrument direction: {line.direction_in_base.round(3)} (length {line.length:.3f} m)")
print(f"A(q_nom) diagonal: {np.diag(robot.mass_matrix(q_nom)).round(4)} [kg, kg·m²]")
print(f"g(q_nom): {robot.gravity(q_nom).round(3)} [N, N·m]")
for link in robot.consistency():
    print(" ", link.describe())
