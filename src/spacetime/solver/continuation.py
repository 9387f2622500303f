"""Coarse-to-fine continuation: solve a coarse version of the problem, then refine and re-solve from it.

The coarse problems are the same scene with fewer unknowns: fewer samples (samples basis), fewer
control points (bspline), or fewer wavelet levels on the same samples (wavelet; the coarse solution is
then exactly a point of the fine space, details zero). Each solution, resampled onto the next grid
(``transcription.guess.from_motion``), warm-starts the next solve. Coarse problems have few unknowns
and coarse functions move long stretches of the motion at once, which is what lets a poor start find
the constraint surface (the seed: "coefficients affect larger time intervals, which leads to faster
convergence").
"""

from __future__ import annotations

import time
from pathlib import Path
from dataclasses import replace
from typing import Callable

from ..motion import Motion
from ..problem import Problem
from .backends import SolverOptions
from .solve import stop_requested

MIN_SAMPLES = 21   # coarsest grid of the samples basis
FACTOR = 4         # each coarser stage has about a quarter of the unknowns
MAX_STAGES = 3     # including the problem itself
COARSE_MAX_ITER = 300  # a coarse stage only has to land near the answer; its best iterate is used anyway
# IPOPT's adaptive barrier update (Nocedal, Waechter & Waltz 2009) measured better along the ladder:
# the particle-waypoints scene at 201/1001/4001 samples took 1031/94/1057 iterations with the default
# monotone update (coarse stages stalling at the iteration limit) and 38/103/78 with the adaptive one.
# From randomly perturbed starts the picture is mixed (benchmarks/robustness.py): a stage that fails with
# one barrier update is retried once, from the same start, with the other, and the better result kept.
STAGE_IPOPT_OPTIONS = {"ipopt.mu_strategy": "adaptive"}
OTHER_MU = {"adaptive": "monotone", "monotone": "adaptive"}


def coarser(problem: Problem) -> Problem | None:
    """The next coarser problem, or None when it would be too coarse. A refined grid's is its base grid (the
    refinement dropped), as in the default strategy."""
    if not problem.uniform:
        return problem.replaced(refine=())
    if not problem.basis.is_samples:
        bq = problem.basis.coarser(problem.samples)
        if bq is None:
            return None
        bu = problem.force_basis.coarser(problem.samples) if not problem.force_basis.is_samples else None
        return problem.with_basis(bq, bu)
    n = (problem.samples - 1) // FACTOR + 1
    if n < MIN_SAMPLES:
        return None
    return problem.with_samples(n)


def ladder(problem: Problem, stages: int = MAX_STAGES) -> list[Problem]:
    """Problems from coarsest to ``problem`` itself."""
    out = [problem]
    while len(out) < stages:
        c = coarser(out[0])
        if c is None:
            break
        out.insert(0, c)
    return out


def use_continuation(problem: Problem, continuation: bool | str, init=None) -> bool:
    """Whether ``solve(..., continuation=...)`` goes coarse-to-fine.

    "auto" turns it on only where it was measured to help (benchmarks/robustness.py, docs/bases.md):
    particle scenes with obstacles on fine grids, started from a default guess (not articulated figures:
    measured to reach worse local optima there, see ``_auto_rule``).
    On the particle's convex scenes IPOPT needs one or two iterations and continuation only adds builds.
    """
    if continuation is True or continuation == "on":
        return len(ladder(problem)) > 1
    if continuation is False or continuation == "off":
        return False
    if continuation != "auto":
        raise ValueError(f"continuation must be True, False or 'auto', got {continuation!r}")
    from ..motion import Motion

    if isinstance(init, Motion) or (isinstance(init, (str, Path)) and init not in ("linear", "static")):
        return False  # a warm start from a previous motion is already close: no coarse solve needed
    return AUTO_RULE(problem) and len(ladder(problem)) > 1


def _auto_rule(problem: Problem) -> bool:
    from ..terms.library import KeepOut

    # Measured only where it pays: obstacle scenes of the particle. On articulated figures it is not on by
    # default: the acrobot at 101 samples lands in a worse local optimum through the coarse stage (cost
    # 128.59 with it, 63.95 without), the cart-pole gains nothing (82.2218 both ways).
    nonconvex = any(isinstance(g, KeepOut) for g in problem.goals) and _is_particle(problem)
    return nonconvex and problem.samples >= 4 * MIN_SAMPLES


def _is_particle(problem: Problem) -> bool:
    from ..character.particle import Particle

    return isinstance(problem.character, Particle)


AUTO_RULE: Callable[[Problem], bool] = _auto_rule


def _better(a: Motion, b: Motion) -> bool:
    """Optimal beats not; then the smaller violation; then the lower cost."""
    return (not a.ok, round(a.max_violation, 12), a.objective) < (not b.ok, round(b.max_violation, 12), b.objective)


def solve_continuation(problem: Problem, options: SolverOptions | None = None, *, init=None,
                       on_iterate=None, stages: int = MAX_STAGES) -> Motion:
    """Solve ``problem`` coarse-to-fine. The Motion's extra["continuation"] lists each stage."""
    from .solve import CompiledProblem

    options = options or SolverOptions()
    if options.name == "ipopt":
        options = replace(options, options={**STAGE_IPOPT_OPTIONS, **options.options})
    # Coarse stages need not be solved tightly: they only have to land near the fine optimum.
    coarse_opts = replace(options, tol=max(options.tol, 1e-6), constr_tol=max(options.constr_tol, 1e-6),
                          max_iter=min(options.max_iter, COARSE_MAX_ITER))
    steps = ladder(problem, stages)
    log = []
    guess = init
    motion = None
    t_all = time.perf_counter()
    for k, p in enumerate(steps):
        if stop_requested(on_iterate) and motion is not None:
            break
        last = k == len(steps) - 1
        o = options if last else coarse_opts
        cp = CompiledProblem(p, o)
        motion = cp.solve(init=guess, on_iterate=on_iterate)
        its, wall, retried = motion.solver.iterations, motion.solver.wall_s, False
        mu = o.options.get("ipopt.mu_strategy")
        if not motion.ok and o.name == "ipopt" and mu in OTHER_MU:
            other = CompiledProblem(cp.tr, replace(o, options={**o.options, "ipopt.mu_strategy": OTHER_MU[mu]}))
            second = other.solve(init=guess, on_iterate=on_iterate)
            its, wall, retried = its + second.solver.iterations, wall + second.solver.wall_s, True
            if _better(second, motion):
                motion = second
        log.append({"samples": p.n, "unknowns": cp.tr.nw, "basis": p.basis.resolved(p.samples).describe(),
                    "status": motion.status, "iterations": its, "retried": retried,
                    "objective": motion.objective, "wall_s": wall, "build_s": cp.build_s})
        guess = motion
    assert motion is not None
    motion.extra["continuation"] = {"stages": log, "total_s": time.perf_counter() - t_all,
                                    "iterations": sum(s["iterations"] for s in log)}
    return motion
