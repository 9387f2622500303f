"""Through a reduced basis: solve with the DOFs and forces in a coarse basis first, then in the problem's own
basis, warm from that motion.

The coarse basis is the route and the problem's own basis the answer. A wavelet or B-spline basis has
several times fewer unknowns, and its coarse functions move long stretches of the motion at once (the
seed's "coefficients affect larger time intervals"). With the forces in the same basis its Newtonian rows
hold only on average over each function (weak rows, docs/bases.md), so its motion is a start, not a result:
the second solve puts Newton's laws back on every sample.

It is one more candidate, not a replacement: ``solve(..., through="bspline")`` (``--through``,
``[solver] through``) solves the route and the problem as it would have without it (the default strategy, or
what was asked for), and keeps the better motion (optimal first, then the lower cost). Measured on four Luxo
hops on their refined grid (2425 samples, docs/journal/benchmarks-2026.md "On the grid where the jump is physical"): the
route through the phase-knot bspline 31.641938 in 241 s CPU, through the wavelet the same in about 1000 s
with max_iter 3000 (with the default 1000 the wavelet stops short, and the route ends on the default's
optimum), where the default strategy lands on 41.924687 in 701 s. On one hop of the same scene the route ends at
10.985617 against the default's 8.174785, so it is asked for, not on by default (docs/bases.md, "Solving
through a reduced basis").
"""

from __future__ import annotations

import time
from typing import Callable

from ..basis import Basis
from ..motion import Motion
from ..problem import Problem
from .backends import SolverOptions
from .multistart import _better
from .solve import stop_requested

THROUGH_TYPES = ("wavelet", "bspline")


def through_basis(through: Basis | str, problem: Problem) -> Basis:
    """The basis named by ``through``: a Basis as given, or a type name with phase knots (a triple knot at every
    lift-off and touch-down; none on a figure without contacts), the reduced bases that solve a jump. Both
    names give the default wavelet basis's space: "wavelet" its hierarchy, "bspline" the B-splines of its
    finest level (as many control points as the wavelet has functions: on four refined Luxo hops 259,
    where the bspline's own default, one per 4 samples, 161, leads the samples solve to 41.924687 instead of
    31.641938)."""
    if isinstance(through, Basis):
        if through.is_samples:
            raise ValueError("through: a reduced basis (wavelet or bspline), not the samples basis")
        return through
    if through not in THROUGH_TYPES:
        raise ValueError(f"through must be one of {', '.join(THROUGH_TYPES)} or a Basis, got {through!r}")
    if through == "bspline":
        return Basis("bspline", control_points=Basis("wavelet").size(problem.samples), phase_knots=True)
    return Basis(through, phase_knots=True)


def solve_through(problem: Problem, options: SolverOptions, through: Basis | str, *, init=None,
                  on_iterate: Callable | None = None, keep_best: bool = False) -> Motion:
    """Solve ``problem`` in ``through_basis(through, problem)`` (positions and forces), then in its own basis from that
    motion. Both are single solves. The returned Motion's ``extra["through"]`` lists the two stages; when the
    first stops on request, its motion is returned."""
    from .solve import CompiledProblem

    b = through_basis(through, problem)
    reduced = problem.with_basis(b, b)
    t_all = time.perf_counter()
    first = CompiledProblem(reduced, options, keep_best=True).solve(init=init, on_iterate=on_iterate)
    stages = [_stage(b.describe(), reduced, first)]
    m = first
    if not stop_requested(on_iterate):
        m = CompiledProblem(problem, options, keep_best=keep_best).solve(init=first, on_iterate=on_iterate)
        stages.append(_stage(problem.basis.describe(), problem, m))
    m.extra["through"] = {"basis": b.describe(), "stages": stages, "total_s": time.perf_counter() - t_all,
                          "iterations": sum(s["iterations"] for s in stages)}
    return m


def keep_better(route: Motion, plain: Motion) -> Motion:
    """The better of the route's motion and the plain solve's (a tie keeps the plain one), with
    ``extra["through"]`` saying which was chosen and what the other reached."""
    info = dict(route.extra["through"])
    chosen = route if _better(route, plain) else plain
    info["chosen"] = "through" if chosen is route else "default"
    info["default"] = {"status": plain.status, "objective": plain.objective}
    chosen.extra["through"] = info
    return chosen


def _stage(basis: dict, problem: Problem, m: Motion) -> dict:
    return {"basis": basis, "samples": problem.n, "status": m.status, "objective": m.objective,
            "iterations": m.solver.iterations, "wall_s": m.solver.wall_s, "build_s": m.solver.build_s,
            "max_violation": m.max_violation}
