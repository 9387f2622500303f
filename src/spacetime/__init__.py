"""Spacetime: physically based motion by spacetime constraints optimization.

    import spacetime as st
    jet = st.Particle(mass=1.0, dim=2, gravity=(0, -9.81))
    problem = st.Problem(jet, duration=1.0, samples=101)
    problem.add(st.Position((0, 0)).at_start(), st.Position((1, 0)).at_end(),
                st.Velocity((0, 0)).at_start(), st.Velocity((0, 0)).at_end())
    problem.minimize(st.Effort("jet"))
    motion = st.solve(problem)
"""

from .basis import Basis
from .character import Character, ForceChannel, Particle
from .errors import SceneError, SpacetimeError
from .motion import Motion, Violation
from .problem import Problem
from .solver import CompiledProblem, Iterate, SolverOptions, solve
from .terms import Duration, Effort, ForceBound, KeepOut, Position, Smoothness, Velocity
from .terms.timing import At, During

__version__ = "0.1.0"

__all__ = [
    "At", "Basis", "Character", "CompiledProblem", "Duration", "During", "Effort", "ForceBound", "ForceChannel", "Iterate",
    "KeepOut", "Motion", "Particle", "Position", "Problem", "SceneError", "Smoothness", "SolverOptions",
    "SpacetimeError", "Velocity", "Violation", "solve",
]
