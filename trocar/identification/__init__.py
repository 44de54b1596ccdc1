"""Identification of a robot's dynamic model (``trocar identify``, docs/identification.md).

``excitation`` (Fourier trajectories optimised for the base parameters), ``collect`` (running one
on a plant robot: measured positions and commanded torques), ``estimate`` (Fourier-series
derivatives, weighted least squares, log-Cholesky consistent fit), ``robot_file`` (the identified
model as a robot file), ``identify`` (the pipeline and its report).
"""
