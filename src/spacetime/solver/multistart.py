"""Multi-start with a resolution check: the default for articulated figures started from a guess.

The articulated examples have many local optima close together, and which one IPOPT lands on depends on
details that say nothing about the motion: the acrobot at 101 samples reaches 51.37, 58.07, 60.48,
63.95, 73.83, 96.15, 101.08 or 128.59 depending on the start, on the row or variable scaling and on
the barrier settings (docs/bases.md, "Multi-start"). So a given start is not allowed to decide the
local optimum alone:

1. candidates: the start asked for (the user's guess, else the default straight-line guess) and, when
   that is not the default guess, the default guess too; each is solved on the problem as posed (one
   compiled solver, reused);
2. resolution check ("up and down"): every candidate that solved is refined onto a twice finer grid
   (2n - 1 samples), re-solved warm, and brought back onto the problem's own grid, warm. A local
   optimum that exists only because the grid is coarse (one that the finer grid's solve leaves) is
   left this way; the problem's own optimum comes back unchanged in a few iterations (the cart-pole:
   5 + 5 iterations, same cost);
3. the best motion is returned: optimal first, then the lower cost (between failures: the smaller violation).

The Motion's ``extra["strategy"]`` lists every solve (candidate, grid, status, cost, iterations, time).
"""

from __future__ import annotations

import time
from dataclasses import replace
from pathlib import Path

from ..motion import Motion
from ..problem import Problem
from .backends import SolverOptions

UP_MAX_SAMPLES = 1001    # the resolution check refines to 2n - 1 samples only up to this size
UP_MAX_ITER = 200        # the refined solve starts from a solution: it either lands near it quickly or is dropped


def applies(problem: Problem, init=None) -> bool:
    """Whether ``solve(..., multistart="auto")`` uses it: articulated figures (not the particle, whose scenes
    are convex or handled by continuation), positions and forces in the samples basis, started from a guess
    (not from a previous motion, which is already close)."""
    from ..character.particle import Particle
    from ..motion import Motion as _M

    if isinstance(problem.character, Particle):
        return False
    if not (problem.basis.is_samples and problem.force_basis.is_samples):
        return False
    if isinstance(init, _M) or (isinstance(init, (str, Path)) and init not in ("linear", "static")):
        return False
    return True


def _is_default(init) -> bool:
    return init is None or (isinstance(init, str) and init == "linear")


def _better(a: Motion, b: Motion | None) -> bool:
    """Optimal beats not; between optima the lower cost wins; between failures the smaller violation."""
    if b is None or a.ok != b.ok:
        return b is None or a.ok
    if a.ok:
        return a.objective < b.objective
    return (a.max_violation, a.objective) < (b.max_violation, b.objective)


def solve_multistart(problem: Problem, options: SolverOptions | None = None, *, init=None, on_iterate=None,
                     keep_best: bool = False, resolution_check: bool = True) -> Motion:
    from .solve import CompiledProblem

    t_all = time.perf_counter()
    options = options or SolverOptions()
    cp = CompiledProblem(problem, options, keep_best=keep_best)
    log: list[dict] = []

    def record(label: str, grid: int, m: Motion, build_s: float = 0.0) -> None:
        log.append({"candidate": label, "samples": grid, "status": m.status, "objective": m.objective,
                    "iterations": m.solver.iterations, "wall_s": m.solver.wall_s, "build_s": build_s})

    starts = [("given" if not _is_default(init) else "linear", init)]
    if not _is_default(init):
        starts.append(("linear", None))
    found = []
    for label, start in starts:
        m = cp.solve(init=start, on_iterate=on_iterate)
        record(label, problem.samples, m, cp.build_s if not log else 0.0)
        found.append((label, m))

    up = None
    n_up = 2 * problem.samples - 1
    if resolution_check and n_up <= UP_MAX_SAMPLES:
        for label, m in list(found):
            if not m.ok:
                continue
            if up is None:
                up = CompiledProblem(problem.with_samples(n_up), replace(options, max_iter=min(options.max_iter,
                                                                                           UP_MAX_ITER)))
                up_build = up.build_s
            else:
                up_build = 0.0
            mu = up.solve(init=m)
            record(label + " refined", n_up, mu, up_build)
            if not mu.ok:
                continue
            md = cp.solve(init=mu, on_iterate=on_iterate)
            record(label + " refined, back", problem.samples, md)
            found.append((label + " refined, back", md))

    best_label, best = None, None
    for label, m in found:
        if _better(m, best):
            best_label, best = label, m
    assert best is not None
    best.extra["strategy"] = {"name": "multistart", "chosen": best_label, "solves": log,
                              "iterations": sum(s["iterations"] for s in log),
                              "total_s": time.perf_counter() - t_all}
    return best
