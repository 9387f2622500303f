"""Through a reduced basis: solve with the DOFs and forces in a coarse basis first, then in the problem's own
basis, warm from that motion; keep the better of that and the solve without the route.

A wavelet or B-spline basis has several times fewer unknowns, and its coarse functions move long stretches of
the motion at once. With the forces in the same basis its Newtonian rows hold only on average over each
function (weak rows, docs/bases.md), so its motion is a start, not a result: the second solve puts Newton's
laws back on every sample.

Contract: ``Through().run(ctx)`` (``solve(..., through="bspline")``, ``--through``, ``[solver] through``)
solves the route (records ``"route"`` and ``"answer"``, strategy ``"through"``), then the problem as the rest
of the strategy table would have without it, and returns the better motion (``ranking.better``; a tie keeps
the solve without the route). The route's answer is marked ``chosen`` only when it is kept. Asked for, not on
by default: which one wins depends on the scene (docs/decisions/013-solver-through.md).
"""

from __future__ import annotations

from dataclasses import replace

from ..basis import Basis
from ..motion import Motion
from ..problem import Problem
from ..solve_log import mark_chosen
from .backends import SolverOptions
from .compiled import CompiledProblem
from .context import Request, SolveContext
from .ranking import better
from .settings import DEFAULT, StrategySettings

THROUGH_TYPES = ("wavelet", "bspline")


def through_basis(through: Basis | str, problem: Problem) -> Basis:
    """The basis named by ``through``: a Basis as given, or a type name with phase knots (a triple knot at every
    lift-off and touch-down; none on a figure without contacts). Both names give the default wavelet basis's
    space: "wavelet" its hierarchy, "bspline" the B-splines of its finest level (as many control points as
    the wavelet has functions)."""
    if isinstance(through, Basis):
        if through.is_samples:
            raise ValueError("through: a reduced basis (wavelet or bspline), not the samples basis")
        return through
    if through not in THROUGH_TYPES:
        raise ValueError(f"through must be one of {', '.join(THROUGH_TYPES)} or a Basis, got {through!r}")
    if through == "bspline":
        return Basis("bspline", control_points=Basis("wavelet").size(problem.samples), phase_knots=True)
    return Basis(through, phase_knots=True)


def _route(ctx: SolveContext, through: Basis | str) -> tuple[Motion, int]:
    """The route's two single solves (the second from the first's motion, unless a stop was requested after
    the first): the last motion and its record."""
    problem = ctx.problem
    b = through_basis(through, problem)
    reduced = problem.with_basis(b, b)
    first = CompiledProblem(reduced, ctx.options, keep_best=True).solve(init=ctx.request.init,
                                                                       on_iterate=ctx.on_iterate)
    k = ctx.record("through", "route", reduced.n, first, basis=b.describe())
    m = first
    if not ctx.stopped():
        m = CompiledProblem(problem, ctx.options, keep_best=ctx.request.keep_best).solve(init=first,
                                                                                        on_iterate=ctx.on_iterate)
        k = ctx.record("through", "answer", problem.n, m, basis=problem.basis.describe())
    return m, k


def keep_better(route: Motion, plain: Motion) -> Motion:
    """The better of the route's motion and the plain solve's (``ranking.better``; a tie keeps the plain one)."""
    return route if better(route, plain) else plain


def check_no_switches(problem: Problem, key: str = "solver.through") -> None:
    """A route through a reduced basis does not apply to free contact times (they need the samples basis):
    a SceneError naming ``key``."""
    from ..errors import SceneError

    if problem.switches:
        raise SceneError(key, "no route through a reduced basis when contact times are free (the switch times "
                         "need positions and forces on the samples)", problem.switches[0].describe())


class Through:
    """The strategy (``context.Strategy``): applies when a reduced basis is asked for (``request.through``)."""

    name = "through"

    def applies(self, problem, request: Request, settings: StrategySettings = DEFAULT) -> bool:
        return isinstance(problem, Problem) and request.x0 is None and request.through is not None

    def run(self, ctx: SolveContext) -> Motion:
        check_no_switches(ctx.problem)
        route, k = _route(ctx, ctx.request.through)
        mark_chosen(ctx.log, k)
        if ctx.stopped():
            return route
        plain = ctx.derive(request=replace(ctx.request, through=None)).run()
        kept = keep_better(route, plain)
        if kept is not route:
            mark_chosen(ctx.log, k, False)
        return kept


def solve_through(problem: Problem, options: SolverOptions, through: Basis | str, *, init=None, on_iterate=None,
                  keep_best: bool = False, settings: StrategySettings = DEFAULT) -> Motion:
    """The route alone (both solves, no comparison with the plain solve); the motion carries its
    ``solve_log``."""
    ctx = SolveContext(problem, options, Request(init=init, keep_best=keep_best), on_iterate, settings)
    m, k = _route(ctx, through)
    mark_chosen(ctx.log, k)
    m.solve_log = list(ctx.log)
    return m
