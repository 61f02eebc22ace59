"""Generic multi-phase direct-collocation transcription of optimal control problems.

Knows no robot: phases carry implicit DAE dynamics as casadi Functions (paper eqs. (6)-(13)).
"""

from biped_opt.ocp.collocation import DirectCollocation, Graph, Scheme
from biped_opt.ocp.problem import (
    BoundaryConstraint,
    Continuity,
    CycleConstraint,
    FreeDuration,
    Impact,
    Parameter,
    PathConstraint,
    PathNodes,
    Periodicity,
    Phase,
    Problem,
    Transition,
)
from biped_opt.ocp.solution import (
    PhaseTrajectory,
    Sample,
    Solution,
    Status,
    TimeOutOfRangeError,
    Timings,
)
from biped_opt.ocp.solver import (
    Hessian,
    SolverOptions,
    clear_solver_cache,
    guess_from_solution,
    solve,
    solver_setup,
)
from biped_opt.ocp.stall import StallRule
from biped_opt.ocp.transcription import NLP, Block, ConstraintBlock, VariableBlock, transcribe

__all__ = [
    "NLP",
    "Block",
    "BoundaryConstraint",
    "ConstraintBlock",
    "Continuity",
    "CycleConstraint",
    "DirectCollocation",
    "FreeDuration",
    "Graph",
    "Hessian",
    "Impact",
    "Parameter",
    "PathConstraint",
    "PathNodes",
    "Periodicity",
    "Phase",
    "PhaseTrajectory",
    "Problem",
    "Sample",
    "Scheme",
    "Solution",
    "SolverOptions",
    "StallRule",
    "Status",
    "TimeOutOfRangeError",
    "Timings",
    "Transition",
    "VariableBlock",
    "clear_solver_cache",
    "guess_from_solution",
    "solve",
    "solver_setup",
    "transcribe",
]
