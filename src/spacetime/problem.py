"""A problem: a character, a horizon, goals and costs. Plain data, no solver imports; re-solvable."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Iterable

import numpy as np

from .character.base import Character
from .errors import SceneError
from .terms.base import Cost, Goal, Term
from .terms.library import Effort, ForceBound, KeepOut, Position, Smoothness, Velocity


@dataclass
class Problem:
    """Find the motion of ``character`` over ``duration`` seconds, on ``samples`` equally spaced samples,
    that satisfies every hard goal and minimizes the weighted sum of costs and soft goals."""

    character: Character
    duration: float
    samples: int = 101
    goals: list[Goal] = field(default_factory=list)
    costs: list[Cost] = field(default_factory=list)

    def __post_init__(self) -> None:
        if not (float(self.duration) > 0):
            raise SceneError("time.duration", "a positive duration in seconds", self.duration)
        self.duration = float(self.duration)
        if not isinstance(self.samples, (int, np.integer)) or isinstance(self.samples, bool) or self.samples < 3:
            raise SceneError("time.samples", "a whole number of samples, at least 3", self.samples)
        self.samples = int(self.samples)

    # -- building -------------------------------------------------------------------------------
    def add(self, *goals: Goal, key: str | None = None) -> "Problem":
        """Require goals (hard constraints unless made soft). Returns the problem, for chaining."""
        for g in goals:
            if not isinstance(g, Goal):
                raise TypeError(f"add() takes goals (Position, Velocity, ...); use minimize() for {g!r}")
            g = self._named(g)
            validate_term(self.character, self.duration, g, key or f"goal {g.name!r}")
            self.goals.append(g)
        return self

    def minimize(self, cost: Cost, weight: float | None = None, key: str | None = None) -> "Problem":
        """Add a cost to the objective, optionally with a weight."""
        if not isinstance(cost, Cost):
            raise TypeError(f"minimize() takes a cost (Effort, Smoothness, ...), got {cost!r}")
        if weight is not None:
            cost = cost.weighted(weight)
        cost = self._named(cost)
        validate_term(self.character, self.duration, cost, key or f"objective {cost.name!r}")
        self.costs.append(cost)
        return self

    def _named(self, term: Term) -> Term:
        taken = {t.name for t in self.terms}
        if term.name is not None:
            if term.name in taken:
                raise SceneError(f"term {term.name!r}", "a name no other term of the problem has", term.name)
            return term
        name, k = term.kind, 2
        while name in taken:
            name, k = f"{term.kind}_{k}", k + 1
        return term.named(name)

    # -- reading --------------------------------------------------------------------------------
    @property
    def terms(self) -> list[Term]:
        return [*self.goals, *self.costs]

    @property
    def h(self) -> float:
        return self.duration / (self.samples - 1)

    @property
    def times(self) -> np.ndarray:
        return np.linspace(0.0, self.duration, self.samples)

    def with_samples(self, samples: int) -> "Problem":
        """The same problem on another grid (for convergence studies and coarse-to-fine solves)."""
        return Problem(self.character, self.duration, samples, list(self.goals), list(self.costs))

    def describe(self) -> dict:
        return {
            "character": self.character.describe(),
            "time": {"duration": self.duration, "samples": self.samples},
            "constraint": [_describe_term(g) for g in self.goals],
            "objective": [_describe_term(c) for c in self.costs],
        }


def _describe_term(t: Term) -> dict:
    d: dict = {"type": t.kind, "name": t.name}
    w = t.when.describe()
    if isinstance(w, list):
        d["during"] = w
    elif w != "always":
        d["at"] = w
    for k, v in t.params().items():
        if v is not None:
            d[k] = list(v) if isinstance(v, tuple) else v
    if getattr(t, "weight", None) is not None:
        d["weight"] = t.weight
    return d


def validate_term(character: Character, duration: float, term: Term, key: str) -> None:
    """Check a term against its character and horizon; raise SceneError naming ``key`` otherwise."""
    term.when.check(duration, f"{key}.{'during' if hasattr(term.when, 't0') else 'at'}")
    wd = character.world_dim
    if isinstance(term, (Position, Velocity)):
        if len(term.value) != wd:
            raise SceneError(f"{key}.value", f"{wd} numbers (a point in the character's {wd}D world)",
                             list(term.value))
        _check_body(character, term.body, f"{key}.body")
    if isinstance(term, KeepOut):
        if len(term.center) != wd:
            raise SceneError(f"{key}.center", f"{wd} numbers", list(term.center))
        if not term.radius > 0:
            raise SceneError(f"{key}.radius", "a positive radius", term.radius)
        _check_body(character, term.body, f"{key}.body")
    if isinstance(term, (ForceBound, Effort, Smoothness)) and term.force is not None:
        names = [c.name for c in character.force_channels]
        if term.force not in names:
            raise SceneError(f"{key}.force", f"one of the character's forces: {', '.join(names)}", term.force)
    if isinstance(term, ForceBound):
        dim = character.force_channel(term.force).dim
        if term.form not in ("squared", "box"):
            raise SceneError(f"{key}.form", "'squared' or 'box'", term.form)
        if term.max is None and term.lower is None and term.upper is None:
            raise SceneError(f"{key}", "one of 'max', 'lower', 'upper'", None)
        if term.max is not None and not term.max > 0:
            raise SceneError(f"{key}.max", "a positive force magnitude", term.max)
        for side in ("lower", "upper"):
            v = getattr(term, side)
            if v is not None and len(v) != dim:
                raise SceneError(f"{key}.{side}", f"{dim} numbers (one per component of {term.force!r})", list(v))
    if isinstance(term, Goal) and term.weight is not None and not term.weight > 0:
        raise SceneError(f"{key}.weight", "a positive weight (a soft goal)", term.weight)
    if isinstance(term, Cost) and not term.weight >= 0:
        raise SceneError(f"{key}.weight", "a non-negative weight", term.weight)


def _check_body(character: Character, body: str | None, key: str) -> None:
    if body is not None and body not in character.body_names:
        raise SceneError(key, f"one of the character's bodies: {', '.join(character.body_names)}", body)


def all_goals_of(problem: Problem, kind: type) -> Iterable[Goal]:
    return (g for g in problem.goals if isinstance(g, kind))
