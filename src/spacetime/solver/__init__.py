"""Solver backends (CasADi: IPOPT, SQP, Fatrop on a stage-ordered lifting), the strategies that run them,
and the turning of numbers into a Motion."""

from .backends import SOLVERS, SolverOptions
from .compiled import CompiledProblem
from .context import Iterate
from .settings import (AdaptiveSettings, ContinuationSettings, ErrorControlSettings, FatropSettings,
                       MultistartSettings, StrategySettings)
from .solve import STRATEGIES, solve

__all__ = ["SOLVERS", "STRATEGIES", "AdaptiveSettings", "CompiledProblem", "ContinuationSettings",
           "ErrorControlSettings", "FatropSettings", "Iterate", "MultistartSettings", "SolverOptions",
           "StrategySettings", "solve"]
