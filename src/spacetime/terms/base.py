"""Named, timed, weighted terms: what a motion must do (goals) and how (costs).

A term is plain data. Where and when it applies is its ``when``; a goal is a hard constraint unless it
was made soft with ``.soft(weight)``, in which case its squared residual is added to the objective.
The transcription layer compiles each term type into CasADi expressions.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Self

from .timing import ALWAYS, At, During, Phases, Timing


@dataclass(frozen=True)
class Term:
    name: str | None = field(default=None, kw_only=True)
    when: Timing = field(default=ALWAYS, kw_only=True)

    kind: str = field(default="term", init=False, repr=False)

    def at(self, t: float) -> Self:
        return replace(self, when=At(t))

    def at_start(self) -> Self:
        return replace(self, when=At("start"))

    def at_end(self) -> Self:
        return replace(self, when=At("end"))

    def during(self, t0: float, t1: float) -> Self:
        return replace(self, when=During(float(t0), float(t1)))

    def during_phases(self, *intervals: tuple[float, float]) -> Self:
        """Applies on every sample of any of the intervals (t0, t1), ... (disjoint, in order)."""
        return replace(self, when=Phases(tuple(intervals)))

    def always(self) -> Self:
        return replace(self, when=ALWAYS)

    def named(self, name: str) -> Self:
        return replace(self, name=name)

    def params(self) -> dict:
        """The term's own parameters as plain data (for reports and saved scenes)."""
        skip = {"name", "when", "kind", "weight"}
        return {k: v for k, v in self.__dict__.items() if k not in skip}


@dataclass(frozen=True)
class Goal(Term):
    """Something the motion must satisfy. Hard by default; ``.soft(w)`` makes it a weighted cost."""

    weight: float | None = field(default=None, kw_only=True)

    @property
    def is_soft(self) -> bool:
        return self.weight is not None

    def soft(self, weight: float) -> Self:
        return replace(self, weight=float(weight))

    def hard(self) -> Self:
        return replace(self, weight=None)


@dataclass(frozen=True)
class Cost(Term):
    """A quantity to minimize, integrated over ``when`` (all of the horizon by default)."""

    weight: float = field(default=1.0, kw_only=True)

    def weighted(self, weight: float) -> Self:
        return replace(self, weight=float(weight))
