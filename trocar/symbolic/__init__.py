"""Symbolic models of a robot from its robot file (what SYMORO gave the paper's authors).

``generate(robot, out_dir)`` writes the geometric, kinematic and dynamic models (customised
Newton–Euler), the base inertial parameters and the identification model (regressor) as NumPy,
numba and C code with operation counts, and a Markdown / LaTeX report; ``build(robot)`` gives the
same as Python objects. The command is ``trocar symbolic ROBOT --out DIR``; docs/symbolic.md.
"""

from trocar.symbolic.generate import SymbolicModel, build, generate

__all__ = ["SymbolicModel", "build", "generate"]
