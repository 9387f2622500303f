"""Error control for articulated figures: refine the time grid where MuJoCo cannot reproduce a step.

After a solve, every interval's local error is estimated independently of the transcription's rows: MuJoCo
integrates the interval from the motion's state with its actuation and contact forces
(``validation.intervals``), and the error is read in rad (translations in units of the figure's length L).
The motion meets a ``tolerance`` when those local errors add up to at most it over the whole motion; each
interval's share is ``tolerance * h_i / T``. Where an interval exceeds its share by a ratio r, the base-grid
interval it lies in is split k times finer, k = ceil(sqrt(r)) clipped to [2, ``max_split``] (the local error
of the central differences is O(h^3), its share O(h): the ratio falls as 1 / k^2), the grid's steps graded
so that neighbours differ by at most 2x (``Problem.times``), and the problem re-solved warm from the
previous motion (resampled onto the new grid, ``transcription.guess.from_motion``). Rounds repeat until the
motion meets the tolerance, or ``max_rounds`` rounds or ``max_samples`` samples are reached, or a re-solve
fails; ``motion.error_control`` records every round's error estimate, the final grid and the worst
interval, and says which of these ended it. As a strategy (``ErrorControl``, ``solve(..., tolerance=...)``)
the first solve is the rest of the strategy table's, each re-solve a single warm solve recorded in the solve
log (strategy ``"error_control"``; the one whose motion is returned marked ``chosen``).

It is the default wherever it applies (``budget``): every solve of an articulated figure's ``Problem`` on
the samples basis with a fixed duration runs it at ``DEFAULT_TOLERANCE``, the budget ``validate`` judges the
one-interval replays by, unless asked for another budget or for none (``tolerance=False``, a scene's
``[time] tolerance = false``: the problem solved as posed). The particle, reduced bases and free durations
are solved as posed.

The grid is written as ``Problem.refine`` stretches, one per run of base intervals with the same factor, so
a refined problem is an ordinary problem (its ``describe()`` is a valid scene ``[time]`` table). With free
contact times the refined problem's switch guesses are the times the last motion found
(``Problem.with_switch_guesses``), so its nominal grid is refined where that motion errs, and the re-solve
starts from those switch times.
"""

from __future__ import annotations

import time
from dataclasses import replace
from typing import Callable

import numpy as np

from ..motion import Motion, spacings
from ..problem import Problem, Refine
from ..sections import ErrorControlLog
from ..validation.intervals import DEFAULT_TOLERANCE, IntervalReport, interval_replays
from .context import Request, SolveContext
from .settings import DEFAULT, StrategySettings
from .single import Single

_DEFAULT = DEFAULT.error_control


def applies(problem: Problem) -> bool:
    """Whether error control can run on the problem: an MJCF figure on the samples basis, fixed duration."""
    return (hasattr(problem.character, "path") and hasattr(problem.character, "strip")
            and problem.basis.is_samples and problem.force_basis.is_samples and not problem.free_time)


def check_applies(problem: Problem, tolerance: float) -> None:
    """Raise SceneError (key ``time.tolerance``) unless error control can run on the problem."""
    from ..errors import SceneError

    if not applies(problem):
        raise SceneError("time.tolerance", "error control on an articulated (mjcf) figure, positions and forces "
                         "on the samples basis, with a fixed duration", tolerance)


def budget(problem, tolerance: float | bool | None = None, x0=None) -> float | None:
    """The local-error budget ``solve(..., tolerance=...)`` runs error control with, or None (solve as posed).

    None (the default) and True: ``DEFAULT_TOLERANCE`` where error control applies (a ``Problem`` of an
    articulated figure, ``applies``, not started from a raw vector ``x0``), else None (the particle, a
    reduced basis, a free duration: solved as posed); True raises SceneError where it cannot apply.
    False: None. A number: that budget (SceneError unless positive, and unless error control applies)."""
    if tolerance is False:
        return None
    if x0 is not None:
        return None
    if tolerance is None:
        return DEFAULT_TOLERANCE if isinstance(problem, Problem) and applies(problem) else None
    tol = DEFAULT_TOLERANCE if tolerance is True else check_tolerance(tolerance, "tolerance")
    if not isinstance(problem, Problem):
        from ..errors import SceneError

        raise SceneError("tolerance", "a Problem (error control re-poses it on finer grids), not a Transcription",
                         type(problem).__name__)
    check_applies(problem, tol)
    return tol


def check_tolerance(tolerance: float, key: str = "time.tolerance") -> float:
    """``tolerance`` as a float, or SceneError (named ``key``) unless it is a positive number."""
    from ..errors import SceneError

    if isinstance(tolerance, bool) or not isinstance(tolerance, (int, float)) or not tolerance > 0:
        raise SceneError(key, "a positive local-error budget in radians (translations in m / figure length), "
                         f"e.g. {DEFAULT_TOLERANCE:g} (the default), or false (the grid as posed)", tolerance)
    return float(tolerance)


#: MuJoCo's step in error control's replays (``validate`` replays at ``interval_replays``' 1e-4 s). The
#: replays converge as the step squared (the controls and contact forces held over each step); at 5e-4 s
#: their summed error is within 2e-4 of 1e-4 s's, relatively (cart-pole, acrobot, Kelly's biped, a coarse
#: Luxo jump; docs/performance.md, "Error control by default"), at a fifth of the steps.
ESTIMATE_TIMESTEP = 5e-4
#: Error control's budget is met when the estimate is below (1 - MARGIN) x the tolerance, so that
#: ``validate``'s finer replays of the same motion meet the tolerance too.
MARGIN = 0.01


def estimate(motion: Motion, problem: Problem) -> IntervalReport:
    """The per-interval error estimate of a motion of ``problem`` (``validation.intervals.interval_replays``
    on the figure's own compiled model, MuJoCo stepping ``ESTIMATE_TIMESTEP``)."""
    from ..character.multibody import compile_mjcf

    ch = problem.character
    return interval_replays(motion, compile_mjcf(ch.path, tuple(ch.strip)), timestep=ESTIMATE_TIMESTEP)


def base_factors(problem: Problem) -> np.ndarray:
    """[samples - 1] how many steps each base-grid interval has in ``problem.times`` (1: not refined)."""
    base = np.linspace(0.0, problem.duration, problem.samples)
    t = problem.times
    eps = 1e-9 * max(problem.duration, 1.0)
    return np.array([int(np.sum((t > a + eps) & (t <= b + eps))) for a, b in zip(base[:-1], base[1:])])


def refine_where(problem: Problem, report: IntervalReport, tolerance: float, max_split: int = _DEFAULT.max_split
                 ) -> Problem:
    """``problem`` on a finer grid where ``report``'s intervals exceed their share of ``tolerance`` (an interval
    split at most ``max_split`` times per round)."""
    base = np.linspace(0.0, problem.duration, problem.samples)
    f = base_factors(problem)
    t = np.asarray(report.times, float)
    ratio = report.ratio(tolerance)
    split = np.ones_like(f)
    for i in np.flatnonzero(ratio > 1.0):
        mid = 0.5 * (t[i] + t[i + 1])
        j = min(int(np.searchsorted(base, mid) - 1), len(f) - 1)
        k = int(min(max_split, max(2, np.ceil(np.sqrt(ratio[i])))))
        split[j] = max(split[j], k)
    f = f * split
    stretches: list[Refine] = []
    j = 0
    while j < len(f):
        k = j
        while k + 1 < len(f) and f[k + 1] == f[j]:
            k += 1
        if f[j] > 1:
            stretches.append(Refine(float(base[j]), float(base[k + 1]), int(f[j])))
        j = k + 1
    return problem.replaced(refine=tuple(stretches))


def _round_record(motion: Motion, report: IntervalReport, tolerance: float, seconds: float) -> dict:
    e = report.normalized
    k = report.worst
    h = spacings(report.times)
    return {"samples": len(motion.times), "status": motion.status, "objective": float(motion.objective),
            "error_sum": report.total, "exceeding": int(len(report.exceeding(tolerance))),
            "worst": {"t0": float(report.times[k]), "t1": float(report.times[k + 1]), "error": float(e[k]),
                      "dof": report.worst_dof(k), "step": float(h[k]), "contact": bool(report.contact[k])},
            "largest": float(e.max()) if len(e) else 0.0, "seconds": seconds}


def solve_error_controlled(problem: Problem, first: Callable[[Problem], Motion],
                           again: Callable[[Problem, Motion], Motion], tolerance: float = DEFAULT_TOLERANCE, *,
                           max_rounds: int = _DEFAULT.max_rounds, max_samples: int = _DEFAULT.max_samples,
                           max_split: int = _DEFAULT.max_split, stop: Callable[[], bool] = lambda: False) -> Motion:
    """Solve ``problem`` with ``first(problem)``, then refine and re-solve with ``again(refined, previous)``
    until the motion's one-interval errors sum to at most ``tolerance`` (module docstring). Returns the last
    motion that solved (its ``error_control``, a ``sections.ErrorControlLog``, says how it ended)."""
    tolerance = check_tolerance(tolerance, "tolerance")
    t0 = time.perf_counter()
    motion = first(problem)
    kept = motion
    rounds = []
    p = problem
    ended = None
    while True:
        rep = estimate(motion, p)
        rounds.append(_round_record(motion, rep, tolerance, time.perf_counter() - t0))
        if not motion.ok:
            ended = f"the solve on {len(motion.times)} samples did not converge ({motion.status})"
            break
        if rep.total <= (1.0 - MARGIN) * tolerance:
            ended = "met"
            break
        if len(rounds) > max_rounds:
            ended = f"round limit: {max_rounds} refinements"
            break
        if stop():
            ended = "stopped on request"
            break
        q = refine_where(p.with_switch_guesses(motion.switch_times), rep, tolerance, max_split)
        if q.n > max_samples:
            ended = f"sample limit: the next grid would have {q.n} samples (max {max_samples})"
            break
        nxt = again(q, motion)
        if not nxt.ok:
            rounds.append({"samples": q.n, "status": nxt.status, "objective": float(nxt.objective),
                           "seconds": time.perf_counter() - t0})
            ended = f"the re-solve on {q.n} samples did not converge ({nxt.status}); kept {len(motion.times)}"
            break
        p, motion = q, nxt
    if motion is not kept:  # what the first solve did (its strategy), on the final motion too
        motion.solve_log = list(kept.solve_log) + list(motion.solve_log)
    motion.error_control = ErrorControlLog(
        tolerance=tolerance, met=ended == "met", ended=ended, rounds=rounds,
        grid={"samples": p.samples, "refine": [r.describe() for r in p.refine], "n": p.n},
        seconds=time.perf_counter() - t0,
    )
    return motion


class ErrorControl:
    """The strategy (``context.Strategy``): applies when a ``tolerance`` is asked for (``request.tolerance``)."""

    name = "error_control"

    def applies(self, problem, request: Request, settings: StrategySettings = DEFAULT) -> bool:
        return request.tolerance is not None and isinstance(problem, Problem) and request.x0 is None

    def run(self, ctx: SolveContext, first: Callable[[Problem], Motion] | None = None) -> Motion:
        """Error control on ``ctx``'s problem; its first solve is the rest of the strategy table's, or
        ``first(problem)`` when given (a sweep's solve on a shared build), recording into ``ctx``'s log."""
        tolerance = check_tolerance(ctx.request.tolerance)
        check_applies(ctx.problem, tolerance)
        rest = replace(ctx.request, tolerance=None)
        warm = Request(continuation=False, multistart=False, keep_best=ctx.request.keep_best)

        def again(p: Problem, prev: Motion) -> Motion:
            return Single("error_control").run(ctx.derive(problem=p, request=replace(warm, init=prev)))

        since = len(ctx.log)
        s = ctx.settings.error_control
        m = solve_error_controlled(ctx.problem, first or (lambda p: ctx.derive(problem=p, request=rest).run()), again,
                                   tolerance, max_rounds=s.max_rounds, max_samples=s.max_samples,
                                   max_split=s.max_split, stop=ctx.stopped)
        ctx.choose(m, "error_control", since)
        return m
