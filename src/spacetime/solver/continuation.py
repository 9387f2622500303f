"""Coarse-to-fine continuation: solve a coarse version of the problem, then refine and re-solve from it.

The coarse problems are the same scene with fewer unknowns: fewer samples (samples basis), fewer control
points (bspline), or fewer wavelet levels on the same samples (wavelet; the coarse solution is then exactly
a point of the fine space, details zero). Each solution, resampled onto the next grid
(``transcription.guess.from_motion``), warm-starts the next solve. Coarse functions move long stretches of
the motion at once, which lets a poor start find the constraint surface.

Contract: ``Continuation().run(ctx)`` solves the ladder ``ladder(problem)`` from coarsest to the problem
itself and returns the last stage's motion; every stage is one record in ``ctx.log`` (strategy
``"continuation"``). Coarse stages stop at ``coarse_max_iter`` iterations and a tolerance of at most
``coarse_tol``; with IPOPT every stage uses ``stage_ipopt_options`` (the adaptive barrier update, under the
user's options) and a stage that fails is retried once from the same start with the other barrier update,
the better result (``ranking.better``) kept. Settings: ``settings.ContinuationSettings``; the reasons for
the defaults and for "auto": docs/decisions/011-solver-continuation.md.
"""

from __future__ import annotations

from dataclasses import replace

from ..problem import Problem
from ..motion import Motion
from .backends import SolverOptions
from .compiled import CompiledProblem
from .context import Request, SolveContext
from .ranking import better
from .settings import DEFAULT, ContinuationSettings, StrategySettings

OTHER_MU = {"adaptive": "monotone", "monotone": "adaptive"}
_DEFAULT = DEFAULT.continuation


def coarser(problem: Problem, settings: ContinuationSettings = _DEFAULT) -> Problem | None:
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
    n = (problem.samples - 1) // settings.factor + 1
    if n < settings.min_samples:
        return None
    return problem.with_samples(n)


def ladder(problem: Problem, stages: int | None = None, settings: ContinuationSettings = _DEFAULT) -> list[Problem]:
    """Problems from coarsest to ``problem`` itself, at most ``stages`` (default ``max_stages``) of them."""
    stages = settings.max_stages if stages is None else stages
    out = [problem]
    while len(out) < stages:
        c = coarser(out[0], settings)
        if c is None:
            break
        out.insert(0, c)
    return out


def use_continuation(problem: Problem, continuation: bool | str, init=None,
                     settings: ContinuationSettings = _DEFAULT) -> bool:
    """Whether ``solve(..., continuation=...)`` goes coarse-to-fine: True/"on" whenever the ladder has more
    than one stage, False/"off" never; "auto" for particle scenes with a keep-out obstacle on at least
    ``auto_min_factor * min_samples`` samples started from a guess (not from a previous motion, which is
    already close), where the ladder has more than one stage."""
    if continuation is True or continuation == "on":
        return len(ladder(problem, settings=settings)) > 1
    if continuation is False or continuation == "off":
        return False
    if continuation != "auto":
        raise ValueError(f"continuation must be True, False or 'auto', got {continuation!r}")
    from pathlib import Path

    if isinstance(init, Motion) or (isinstance(init, (str, Path)) and init not in ("linear", "static")):
        return False
    return _auto(problem, settings) and len(ladder(problem, settings=settings)) > 1


def _auto(problem: Problem, settings: ContinuationSettings) -> bool:
    from ..character.particle import Particle
    from ..terms.library import KeepOut

    nonconvex = any(isinstance(g, KeepOut) for g in problem.goals) and isinstance(problem.character, Particle)
    return nonconvex and problem.samples >= settings.auto_min_factor * settings.min_samples


def retry_other_mu(cp: CompiledProblem, motion: Motion, solve, default_mu: str | None = None
                   ) -> tuple[Motion, CompiledProblem | None, int, float]:
    """When ``motion`` (a solve of ``cp``) failed under IPOPT with a barrier update named in its options (else
    ``default_mu``), solve once more with the other one (``solve(other_cp)``) and keep the better
    (``ranking.better``): (motion kept, the retry's compiled problem or None, its iterations, its seconds)."""
    mu = cp.options.options.get("ipopt.mu_strategy", default_mu)
    if motion.ok or cp.options.name != "ipopt" or mu not in OTHER_MU:
        return motion, None, 0, 0.0
    other = CompiledProblem(cp.tr, replace(cp.options, options={**cp.options.options,
                                                                "ipopt.mu_strategy": OTHER_MU[mu]}))
    second = solve(other)
    return (second if better(second, motion) else motion), other, second.solver.iterations, second.solver.wall_s


class Continuation:
    """The strategy (``context.Strategy``): ``solve(..., continuation=True)``, or "auto" where measured to help."""

    name = "continuation"

    def applies(self, problem, request: Request, settings: StrategySettings = DEFAULT) -> bool:
        return isinstance(problem, Problem) and request.x0 is None and \
            use_continuation(problem, request.continuation, request.init, settings.continuation)

    def run(self, ctx: SolveContext, stages: int | None = None) -> Motion:
        s = ctx.settings.continuation
        options = ctx.options
        if options.name == "ipopt":
            options = replace(options, options={**s.stage_ipopt_options, **options.options})
        # Coarse stages need not be solved tightly: they only have to land near the fine optimum.
        coarse_opts = replace(options, tol=max(options.tol, s.coarse_tol), constr_tol=max(options.constr_tol, s.coarse_tol),
                              max_iter=min(options.max_iter, s.coarse_max_iter))
        steps = ladder(ctx.problem, stages, s)
        guess, motion, last_record = ctx.request.init, None, None
        for k, p in enumerate(steps):
            if ctx.stopped() and motion is not None:
                break
            o = options if k == len(steps) - 1 else coarse_opts
            cp = CompiledProblem(p, o)
            first = cp.solve(init=guess, on_iterate=ctx.on_iterate)
            start = guess
            motion, retry, its, wall = retry_other_mu(cp, first, lambda c: c.solve(init=start, on_iterate=ctx.on_iterate))
            last_record = ctx.record("continuation", f"stage {k}", p.n, motion, cp,
                                     iterations=first.solver.iterations + its, seconds=first.solver.wall_s + wall,
                                     build_s=cp.build_s, unknowns=cp.tr.nw,
                                     basis=p.basis.resolved(p.samples).describe(),
                                     note="retried with the other barrier update" if retry is not None else "")
            guess = motion
        assert motion is not None
        ctx.choose(motion, "continuation", last_record)
        return motion


def solve_continuation(problem: Problem, options: SolverOptions | None = None, *, init=None, on_iterate=None,
                       stages: int | None = None, settings: StrategySettings = DEFAULT) -> Motion:
    """The strategy on its own, outside ``solve()``; the motion carries its ``solve_log``."""
    ctx = SolveContext(problem, options or SolverOptions(), Request(init=init), on_iterate, settings)
    m = Continuation().run(ctx, stages)
    m.solve_log = list(ctx.log)
    return m
