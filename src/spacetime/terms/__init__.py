"""Terms: what a motion must do (goals) and how (costs), placed in time. No solver imports."""

from .base import Cost, Goal, Term
from .library import Duration, Effort, ForceBound, KeepOut, Position, Smoothness, Velocity
from .timing import ALWAYS, Always, At, During, Timing

__all__ = [
    "ALWAYS", "Always", "At", "Cost", "Duration", "During", "Effort", "ForceBound", "Goal", "KeepOut",
    "Position", "Smoothness", "Term", "Timing", "Velocity",
]
