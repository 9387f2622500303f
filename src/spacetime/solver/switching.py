"""Free contact times: also solve with the switches pinned at their guesses, then free from that motion, and keep
the better of that and the free solve the rest of the strategy table makes.

A problem with free switch times (``Problem.switches``) contains the fixed-timing problem with the switches at
their guesses on the same grid (``pinned``): its optimum is a feasible point of the free problem. The free NLP
is nonconvex in the switch times (the steps multiply the dynamics), so from the default guess it can land on a
local optimum worse than that point; started from the pinned optimum it cannot end above it. The strategy
(``FreeTiming``) therefore solves, by the rest of the strategy table: the pinned problem (records labelled
``pinned``), then the free problem warm from its motion (one solve, strategy ``"free_timing"``, label
``"from pinned"``), then the free problem as the table would have solved it alone, and returns the better of
the last two (``ranking.better``; a tie keeps the table's own). It applies to a problem with a switch whose
range is not a single time, started from a guess (not from a motion or a vector of unknowns).
"""

from __future__ import annotations

from dataclasses import replace

from ..motion import Motion
from ..problem import Problem
from ..terms.timing import FreePhases, Switch, nearest_sample
from .compiled import CompiledProblem
from .context import Request, SolveContext
from .multistart import _from_motion
from .ranking import better
from .settings import DEFAULT, StrategySettings


def pinned(problem: Problem) -> Problem:
    """``problem`` with every free switch time pinned at its guess's sample (a range of one time): the
    fixed-timing problem on the same grid."""
    times = problem.times

    def pin(e):
        if not isinstance(e, Switch):
            return e
        t = float(times[nearest_sample(e.nominal, times)])
        return Switch(t, t, t)

    goals = [replace(g, when=FreePhases(tuple(tuple(pin(e) for e in iv) for iv in g.when.intervals)))
             if isinstance(g.when, FreePhases) else g for g in problem.goals]
    return problem.replaced(goals=goals)


def free(problem: Problem) -> bool:
    """Whether the problem has a switch time that may move (a range wider than one time)."""
    return any(sw.min < sw.max for sw in problem.switches)


class FreeTiming:
    """The strategy (``context.Strategy``)."""

    name = "free_timing"

    def applies(self, problem, request: Request, settings: StrategySettings = DEFAULT) -> bool:
        return isinstance(problem, Problem) and request.x0 is None and not _from_motion(request.init) \
            and free(problem)

    def run(self, ctx: SolveContext) -> Motion:
        since = len(ctx.log)
        rest = tuple(s for s in ctx.table if s.name != self.name)
        fixed = ctx.derive(problem=pinned(ctx.problem), prefix="pinned ")
        fixed.table = rest
        first = fixed.run()
        if ctx.stopped():
            return first
        cp = CompiledProblem(ctx.problem, ctx.options, keep_best=ctx.request.keep_best)
        warm = cp.solve(init=first, on_iterate=ctx.on_iterate)
        ctx.record(self.name, "from pinned", cp.tr.n, warm, cp)
        if ctx.stopped():
            return warm
        alone = ctx.derive()
        alone.table = rest
        plain = alone.run()
        kept = warm if better(warm, plain) else plain
        if kept is warm:
            ctx.choose(warm, self.name, since)
        return kept
