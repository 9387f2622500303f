"""Solver backends (CasADi: IPOPT, SQP, Fatrop on a stage-ordered lifting), warm starts, and the
turning of numbers into a Motion."""

from .backends import SOLVERS, SolverOptions
from .solve import CompiledProblem, Iterate, solve

__all__ = ["SOLVERS", "CompiledProblem", "Iterate", "SolverOptions", "solve"]
