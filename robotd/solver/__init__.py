"""The solver room: pure functions of (model, state, tracks, contacts) → θ̈ + diagnostics."""

from robotd.solver.integrate import integrate
from robotd.solver.kinematics import Kinematics
from robotd.solver.params import SolverParams
from robotd.solver.solve import Solution, State, solve
from robotd.solver.trajectory import Sample, Trajectory
from robotd.solver.workspace import Workspace

__all__ = ["Kinematics", "Sample", "Solution", "SolverParams", "State", "Trajectory",
           "Workspace", "integrate", "solve"]
