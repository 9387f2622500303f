"""Solve a problem: run the first strategy of an ordered table that applies, and return its Motion."""

from __future__ import annotations

from typing import Callable

import numpy as np

from ..basis import Basis
from ..motion import Motion
from ..problem import Problem
from ..solve_log import summary
from ..transcription.nlp import Transcription
from .adaptive import Adaptive
from .backends import SolverOptions
from .compiled import CompiledProblem, Iterate
from .context import Request, SolveContext, StopRequest, stop_requested
from .continuation import Continuation
from .error_control import ErrorControl, budget
from .multistart import Multistart
from .settings import DEFAULT, StrategySettings
from .single import Single
from .switching import FreeTiming
from .through import Through

__all__ = ["STRATEGIES", "CompiledProblem", "Iterate", "StopRequest", "solve", "stop_requested", "strategy_of"]

#: The strategies in the order they are asked (``applies``); the first that applies runs. Error control and
#: the route through a reduced basis run the rest of the table for their first solve; free contact times run it
#: twice (with the switches pinned, then free), ``solver.switching``.
STRATEGIES = (ErrorControl(), FreeTiming(), Through(), Adaptive(), Continuation(), Multistart(), Single())


def solve(problem: Problem | Transcription, solver: str | SolverOptions = "ipopt", *,
          x0: np.ndarray | None = None, init=None, continuation: bool | str = "auto",
          adaptive: bool = False, multistart: bool | str = "auto", through: Basis | str | None = None,
          on_iterate: Callable[[Iterate], object] | None = None,
          keep_best: bool = False, tolerance: float | bool | None = None,
          settings: StrategySettings = DEFAULT, **solver_options) -> Motion:
    """Find the motion. ``solver`` is ``"ipopt"`` (default), ``"sqp"``, ``"fatrop"``, ``"auto"`` (IPOPT; see
    ``SolverOptions``) or a ``SolverOptions``; extra keyword arguments (``max_iter``, ``tol``, ``verbose``,
    ``options``) go to ``SolverOptions``.

    ``init`` is where to start (``transcription.guess.make_guess``: "linear" (default), "static", a Motion, a
    motion.json path, {"q", "forces", "times"} arrays); ``x0`` a raw vector of unknowns (then the problem is
    solved as posed, by one solve). The strategy is the first of ``STRATEGIES`` that applies:

    - error control (articulated figures on the samples basis with a fixed duration, by default; the scene's
      ``[time] tolerance``): solve, then refine the time grid where MuJoCo's one-interval replays err and
      re-solve warm until the local errors sum to at most ``tolerance`` (rad, translations in m / figure
      length; default ``validation.intervals.DEFAULT_TOLERANCE``, the budget ``validate`` judges by;
      ``tolerance=False`` solves the problem as posed; ``solver.error_control.budget``,
      ``motion.error_control``);
    - free contact times (a contact's ``during`` end as a range, started from a guess): solve with the
      switches pinned at their guesses, then free from that motion, and keep the better of that and the free
      solve by the rest of the table (``solver.switching``);
    - ``through`` ("wavelet", "bspline" or a Basis): also solve in that reduced basis first, then in the
      problem's own from its motion, and keep the better of that and the solve without it
      (``solver.through``);
    - ``adaptive``: wavelet basis only, start coarse and add detail coefficients where needed
      (``solver.adaptive``);
    - ``continuation``: True solves coarse-to-fine (``solver.continuation``), False never, "auto" (default)
      where ``continuation.use_continuation`` says it helps;
    - ``multistart``: True also solves from the default guess and checks every optimum on a finer grid
      (``solver.multistart``); "auto" (default) does so for articulated figures started from a guess, when
      continuation is not asked for;
    - else one solve.

    ``settings`` holds the strategies' tunables (``settings.StrategySettings``). ``on_iterate`` receives an
    ``Iterate`` per solver iteration; returning ``False`` stops the solve (with a strategy of several solves,
    all of it: the best motion so far is returned). ``keep_best`` returns the least-violating iterate of a
    failed solve (see ``CompiledProblem``). ``motion.solve_log`` records every solve the strategy ran
    (``spacetime.solve_log``), ``motion.provenance`` the versions and thread settings, and
    ``motion.formulation`` every choice made on the way, the strategy with its steps included
    (``formulation["strategy"]``, docs/motion-format.md).
    """
    opts = solver if isinstance(solver, SolverOptions) else SolverOptions(name=solver, **solver_options)
    request = Request(init=init, x0=x0, continuation=continuation, adaptive=adaptive, multistart=multistart,
                      through=through, tolerance=budget(problem, tolerance, x0), keep_best=keep_best)
    ctx = SolveContext(problem, opts, request, on_iterate, settings, STRATEGIES)
    m = ctx.run()
    m.solve_log = list(ctx.log)
    m.formulation["strategy"] = strategy_of(m)
    return m


def strategy_of(m: Motion) -> dict:
    """The strategy that produced ``m`` and its steps (``solve_log.summary`` of ``m.solve_log``), with error
    control's tolerance, grids and outcome (``m.error_control``) when it ran."""
    out = summary(m.solve_log)
    ec = m.error_control
    if ec is not None:
        out["error_control"] = {"tolerance": ec.tolerance, "samples": [r["samples"] for r in ec.rounds],
                                "met": ec.met}
    return out
