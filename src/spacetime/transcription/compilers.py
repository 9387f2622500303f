"""The registry of term compilers: how each kind of goal and cost becomes rows, bounds and objective terms.

Every term type, the library's (``transcription.library``) and the articulated ones
(``transcription.articulated``, ``transcription.contact``, ``transcription.collisions``), registers here the
same way, and the transcription looks its compiler up by the term's type (its class, then its bases):

- a goal compiler ``fn(tr, goal) -> list[Rows]`` returns the goal's rows (``transcription.rows``); a hard
  goal may also tighten bounds on the unknowns (``tr.lbx``, ``tr.ubx``, ``tr.x_term``) and return fewer or no
  rows. The transcription poses the rows as constraints, or, for a soft goal, as a weighted penalty on
  their violation; ``soft_penalty(tr, goal) -> MX | None`` adds what a soft goal penalizes beyond its rows.
- a cost compiler ``fn(tr, cost) -> MX`` returns the cost's value; the transcription multiplies it by the
  cost's weight.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable


@dataclass(frozen=True)
class GoalCompiler:
    rows: Callable[[Any, Any], list]
    soft_penalty: Callable[[Any, Any], Any] | None = None


_GOALS: dict[type, GoalCompiler] = {}
_COSTS: dict[type, Callable[[Any, Any], Any]] = {}


def register_goal_compiler(cls: type, fn: Callable, soft_penalty: Callable | None = None) -> None:
    """Teach the transcription goals of type ``cls``: ``fn(tr, goal) -> list[Rows]``."""
    _GOALS[cls] = GoalCompiler(fn, soft_penalty)


def register_cost_compiler(cls: type, fn: Callable) -> None:
    """Teach the transcription costs of type ``cls``: ``fn(tr, cost) -> MX`` (before its weight)."""
    _COSTS[cls] = fn


def _lookup(table: dict, term, what: str):
    for t in type(term).__mro__:
        if t in table:
            return table[t]
    raise TypeError(f"the transcription does not know {what} of kind {term.kind!r}")


def goal_compiler(goal) -> GoalCompiler:
    """The compiler registered for ``goal``'s type (TypeError when there is none)."""
    return _lookup(_GOALS, goal, "goals")


def cost_compiler(cost) -> Callable:
    """The compiler registered for ``cost``'s type (TypeError when there is none)."""
    return _lookup(_COSTS, cost, "costs")
