"""The solver room: pure functions of (model, state, tracks, contacts) → θ̈ + diagnostics."""

from robotd.solver.integrate import integrate
from robotd.solver.kinematics import Kinematics
from robotd.solver.solve import Solution, SolverParams, State, Workspace, solve
from robotd.solver.trajectory import Sample, Trajectory

__all__ = ["Kinematics", "Sample", "Solution", "SolverParams", "State", "Trajectory",
           "Workspace", "integrate", "solve"]
