"""What the solves of one ``solve()`` call share: the request, the iteration stream with its stop request,
the solve log, and the interface every strategy has."""

from __future__ import annotations

import weakref
from dataclasses import dataclass, replace
from typing import Any, Callable, Protocol

from ..motion import Motion
from ..problem import Problem
from ..solve_log import Stage, mark_chosen
from .backends import SolverOptions
from .settings import DEFAULT, StrategySettings


@dataclass
class Iterate:
    """What a solver iteration looks like from outside; streamed to ``on_iterate``."""

    iteration: int
    objective: float
    violation: float


class StopRequest:
    """A user's ``on_iterate`` for strategies that run several solves (multistart, continuation, adaptive):
    once it has returned ``False``, every later solve stops at its first iteration and ``requested`` tells
    the strategy to start no more solves, so "stop" stops the whole strategy, not one of its solves."""

    def __init__(self, on_iterate: Callable[[Iterate], object]):
        self.on_iterate = on_iterate
        self.requested = False
        self.on_solve = getattr(on_iterate, "on_solve", None)  # the stage hook, see CompiledProblem.solve

    def __call__(self, it: Iterate) -> object:
        if self.requested:
            return False
        if self.on_iterate(it) is False:
            self.requested = True
            return False
        return None

    @staticmethod
    def wrap(on_iterate: Callable[[Iterate], object] | None) -> "StopRequest | None":
        return None if on_iterate is None else StopRequest(on_iterate)


def stop_requested(on_iterate) -> bool:
    """Whether ``on_iterate`` is a StopRequest whose user asked to stop."""
    return isinstance(on_iterate, StopRequest) and on_iterate.requested


@dataclass(frozen=True)
class Request:
    """What ``solve()`` was asked for beyond the problem and the solver options (see ``solve.solve``)."""

    init: Any = None
    x0: Any = None
    continuation: bool | str = "auto"
    adaptive: bool = False
    multistart: bool | str = "auto"
    through: Any = None
    tolerance: float | None = None
    keep_best: bool = False


class Strategy(Protocol):
    """A way of solving a problem, one row of ``solve.STRATEGIES``."""

    name: str

    def applies(self, problem: Problem, request: Request, settings: StrategySettings = DEFAULT) -> bool:
        """Whether this strategy takes the problem (the table's first that does, runs)."""

    def run(self, ctx: "SolveContext") -> Motion:
        """Solve ``ctx.problem`` and return the motion kept, its solves recorded in ``ctx.log``."""


class SolveContext:
    """What the strategies of one ``solve()`` share: the solver options, the request, the strategy settings,
    the stop request (``on_iterate``, to hand to every solve), the solve log and the strategy table (for a
    strategy that runs the rest of the table on a variant of the problem, ``derive(...).run()``)."""

    def __init__(self, problem, options: SolverOptions, request: Request | None = None, on_iterate=None,
                 settings: StrategySettings = DEFAULT, table: tuple = (), log: list[Stage] | None = None):
        self.problem, self.options = problem, options
        self.request = request or Request()
        self.on_iterate = on_iterate if isinstance(on_iterate, StopRequest) or on_iterate is None \
            else StopRequest(on_iterate)
        self.settings, self.table = settings, table
        self.log: list[Stage] = [] if log is None else log
        self.prefix = ""
        self._made: list[tuple[Motion, int]] = []  # (motion, its record), for ``choose``
        self._built: weakref.WeakSet = weakref.WeakSet()  # compiled problems whose build time is logged

    def stopped(self) -> bool:
        """Whether the user's ``on_iterate`` asked to stop: start no more solves."""
        return stop_requested(self.on_iterate)

    def derive(self, problem=None, request: Request | None = None, options: SolverOptions | None = None,
               prefix: str = "") -> "SolveContext":
        """A context for a sub-solve: the same stop request, settings, table and log (records labelled with
        ``prefix``), another problem, request or options."""
        child = SolveContext(self.problem if problem is None else problem, options or self.options,
                             request or self.request, self.on_iterate, self.settings, self.table, self.log)
        child.prefix = self.prefix + prefix
        child._made, child._built = self._made, self._built
        return child

    def run(self) -> Motion:
        """Solve with the first strategy of the table that applies."""
        for s in self.table:
            if s.applies(self.problem, self.request, self.settings):
                return s.run(self)
        raise ValueError("no strategy applies")  # (the table ends with the single solve, which always does)

    def record(self, strategy: str, label: str, samples: int, m: Motion, cp=None, **fields) -> int:
        """Append the record of a solve that produced ``m`` (with compiled problem ``cp``, whose build time is
        counted on its first record only) and return its index; ``fields`` override what ``m`` says."""
        build_s = m.solver.build_s
        if cp is not None:
            if cp in self._built:
                build_s -= cp.build_s
            self._built.add(cp)
        rec = dict(strategy=strategy, label=self.prefix + label, samples=samples, status=m.status, cost=m.objective,
                   iterations=m.solver.iterations, seconds=m.solver.wall_s, build_s=build_s,
                   violation=m.max_violation)
        rec.update(fields)
        self.log.append(Stage(**rec))
        self._made.append((m, len(self.log) - 1))
        return len(self.log) - 1

    def annotate(self, index: int, note: str) -> None:
        """Set the ``note`` of record ``index``."""
        self.log[index] = replace(self.log[index], note=note)

    def choose(self, m: Motion, strategy: str, since: int = 0) -> None:
        """Mark the record of ``m`` as the one ``strategy`` returned, and no other of its records from
        index ``since`` on."""
        for k in range(since, len(self.log)):
            if self.log[k].strategy == strategy and self.log[k].chosen:
                mark_chosen(self.log, k, False)
        for made, k in reversed(self._made):
            if made is m and k >= since and self.log[k].strategy == strategy:
                mark_chosen(self.log, k)
                return
