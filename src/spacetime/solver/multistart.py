"""Multi-start with a resolution check: the default for articulated figures started from a guess.

The articulated examples have many local optima close together, and which one IPOPT lands on depends on
details that say nothing about the motion: the acrobot at 101 samples reaches 51.37, 58.07, 60.48,
63.95, 73.83, 96.15, 101.08 or 128.59 depending on the start, on the row or variable scaling and on
the barrier settings (docs/bases.md, "Multi-start"). So a given start is not allowed to decide the
local optimum alone:

1. candidates: the start asked for (the user's guess, else the default straight-line guess) and, when
   that is not the default guess, the default guess too; each is solved on one grid (one compiled solver,
   reused); on figures with contacts a third, structured start (``alternating_guess``);
2. resolution check (contact-free figures, see ``checks_resolution``): every candidate that solved is
   refined onto a finer grid and re-solved warm. A local optimum that exists only because the grid is
   coarse (one that the finer grid's solve leaves) is left this way; the acrobot's straight-line optimum
   at 101 samples, 63.95, becomes 52.97 at 201 and 51.37 back at 101, where the cart-pole's comes back
   unchanged (5 + 5 iterations). On the problem's own grid a candidate that converged within
   TRUSTED_MAX_ITER iterations of its start skips it (``trusted``: the cart-pole at 26 samples is then one
   solve on one grid, as a single solve);
3. a ladder of grids (``coarse_samples``): contact-free figures solve the candidates on about a quarter of
   the intervals, at least COARSE_MIN_SAMPLES samples (COARSE_FINE_MIN_SAMPLES from 201 samples on),
   applied again on that grid (401 -> 101 -> 26, 201 -> 101 -> 26, 101 -> 26, 51 -> 26), capped at
   COARSE_MAX_ITER iterations on the coarsest grid, and the check's finer grid is then the
   next grid of the ladder itself: the candidates' refined motions are ranked on it and the best is that
   grid's answer (the cart-pole at 101 samples: 37 iterations on 26, 6 on 101; no way back is needed,
   the finer grid being the one that is wanted). Each finer grid of the ladder is one warm solve from the
   one below. On the problem's own grid (no coarser grid, or the coarse grids did not solve: the acrobot
   from the line is infeasible on 26 to 71 samples) the check goes to 2n - 1 samples and back. With
   contacts, problems of at least twice ``contact_coarse_samples`` (41 for the Luxo jump) solve steps 1 and 2 there, then
   warm on their own grid from the best coarse optimum; from FINE_FROM_START_FACTOR times the coarse intervals
   on (``from_start``: 161 samples for the Luxo jump) the coarse grid only ranks the starts and the fine grid
   solves directly from the best-ranked start itself (the coarse optimum, warm, is the fallback), with
   ``fine_options``. A start that does not solve on the coarsest grid within its limit is solved
   on the next grid too (one perturbed acrobot start solved on 26 samples where the line did not, and its
   refinement stayed on 128.59: the line's run on 101 finds 51.37); when nothing carried over from a
   coarse grid, every start runs on the finer one, with the solver already built there. The problem's own
   grid, when its first use is such a direct attempt (it has no coarser grid, or nothing carried over), is
   built exactly as a single solve builds it (``_Grid``), so a direct attempt from the default guess ends
   where ``CompiledProblem(problem).solve()`` ends, and a strategy that makes one (keeping the best) never
   ends worse than that single solve;
4. when no start ended optimal, the statically balanced pose sequence ("static") is solved the same way;
   and when that fails too on a contact-free figure, the problem on 2n - 1 samples by this same strategy
   (which may hand it on once more, FINER_RESCUES), and this grid warm from its optimum ("finer, back"):
   from the line the acrobot was infeasible for every start on 21 to 71 samples, while 101 solves, and
   warm from there 51 does (33.74 in 34 iterations);
5. the best motion is returned: optimal first, then the lower cost (between failures: the smaller violation).

A refined grid (``Problem.refine``) has its base grid as its coarse grid (``coarse_problem``), which has its
own ladder: the shipped Luxo jump goes 41 -> 161 -> 607 samples.

The Motion's ``extra["strategy"]`` lists every solve (candidate, grid, status, cost, iterations, time).
"""

from __future__ import annotations

import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from ..motion import Motion
from ..problem import Problem
from .backends import SolverOptions
from .solve import stop_requested

SAME_COST = 1e-8         # relative: costs closer than this are the same optimum
UP_MAX_SAMPLES = 1001    # the resolution check refines to 2n - 1 samples only up to this size
COARSE_FACTOR = 4        # contact-free: a coarse grid has about a quarter of the intervals ...
COARSE_MIN_SAMPLES = 26  # ... and at least this many samples (the cart-pole: 37 iterations from the line at 26,
                         # 208 at 51, 138 at 101)
COARSE_FINE_MIN_SAMPLES = 101  # ... and at least this many when the problem has twice as many intervals: the
                               # coarsest grid the acrobot solves on from the line (infeasible on 26 to 71), so
                               # that a figure that gives up on 26 is not solved on its own fine grid directly
                               # (the acrobot at 201 samples through 51: 1.28 s, through 101: 0.6 s)
COARSE_MAX_ITER = 60     # the coarsest grid of a ladder gives up after this many iterations (the cart-pole: 37)
TRUSTED_MAX_ITER = COARSE_MAX_ITER  # a candidate optimal within this many iterations on the problem's own grid is not
                                    # checked on 2n - 1 samples (``trusted``): the budget a coarse grid's solve has
COARSE_SAMPLES_CONTACT = 41  # with contacts: the Luxo jump's own grid (at 101 samples the direct solves from the
                             # line and the alternating start both stop at 1000 iterations; warm from 41: optimal)
CONTACT_INTERVALS_PER_PHASE = 12  # the Luxo jump on 41 samples: 14, 12 and 14 intervals in its three phases
FINE_FROM_START_FACTOR = 4  # with contacts, a problem of at least this many times the coarse grid's intervals is solved
                            # from the start the coarse grid ranked best, not warm from its optimum (``_solve_grid``)
# ... with MUMPS's relative pivot threshold lowered from IPOPT's 1e-6: the KKT matrices of these NLPs are rank-deficient
# (the dependent contact rows), and at 161 to 301 Luxo samples an iteration costs 2-2.6x less (the Luxo jump at 200
# samples from the alternating start: the same 425 iterations and optimum, 6.9 s against 25 s; docs/journal/benchmarks-2026.md)
FINE_IPOPT_OPTIONS = {"ipopt.mumps_pivtol": 1e-8}
FINER_RESCUES = 2        # step 4: how many times a failing grid may hand the problem to one twice as fine (the
                         # acrobot from the line: 31 -> 61 -> 121 samples, and back)
UP_MAX_ITER = 60         # the refined solve starts from a solution: it lands near it quickly (the acrobot: 37
                         # iterations, the cart-pole: 5) or is dropped


def checks_resolution(problem: Problem) -> bool:
    """Whether the resolution check runs: contact-free figures only. Measured (docs/bases.md): it takes the
    acrobot at 101 samples from 63.95 to 51.37 and leaves the cart-pole unchanged (5 + 5 iterations); on the
    Luxo jump (timed contact phases) the refined solve from the 41-sample optimum does not converge in 200
    iterations, so there it would only cost a build and a solve of the finer grid."""
    from ..terms.articulated import Contact

    return not any(isinstance(g, Contact) for g in problem.goals)


def applies(problem: Problem, init=None) -> bool:
    """Whether ``solve(..., multistart="auto")`` uses it: articulated figures (not the particle, whose scenes
    are convex or handled by continuation), positions and forces in the samples basis, started from a guess
    (not from a previous motion, which is already close)."""
    from ..character.particle import Particle

    if isinstance(problem.character, Particle):
        return False
    if not (problem.basis.is_samples and problem.force_basis.is_samples):
        return False
    if isinstance(init, Motion) or (isinstance(init, (str, Path)) and init not in ("linear", "static")):
        return False
    return True


ALT_AMPLITUDE = 0.5   # of each DOF's range along the straight line
ALT_MODE = 2          # one full sine period over the horizon


def alternating_guess(tr) -> np.ndarray:
    """The straight-line guess plus one slow oscillation, of alternating sign along the DOFs:
    q_j(t) += 0.5 L_j (-1)^j sin(2 pi t / T), L_j DOF j's range along the line (1 when under 1e-3), on the
    hinge and slide coordinates (ball and free joints' quaternions keep the line). On a
    chain this folds successive joints in opposite directions (a crouch) in the first half of the motion and
    unfolds them in the second. Measured on the Luxo jump at 41 samples: it reaches 2.1912 where the straight
    line reaches 2.3763 and 10 perturbed starts 2.2494 at best (docs/bases.md)."""
    Q, U = tr.values(tr.initial_guess())
    s = tr.times / tr.times[-1]
    L = np.ptp(Q, axis=0)
    L = np.where(L < 1e-3, 1.0, L)
    sign = np.array([(-1.0) ** j for j in range(Q.shape[1])])
    joints = getattr(tr.problem.character, "joints", None)
    if joints is not None:  # only scalar coordinates (hinge, slide): a quaternion is not moved off its sphere
        scalar = np.zeros(Q.shape[1], bool)
        for jt in joints:
            if jt.type in ("hinge", "slide"):
                scalar[jt.qadr] = True
        sign = np.where(scalar, sign, 0.0)
    Q = Q + np.outer(np.sin(ALT_MODE * np.pi * s), ALT_AMPLITUDE * L * sign)
    return tr.pack(Q, U)


def _is_default(init) -> bool:
    return init is None or (isinstance(init, str) and init == "linear")


def _better(a: Motion, b: Motion | None) -> bool:
    """Optimal beats not; between optima the lower cost wins; between failures the smaller violation."""
    if b is None or a.ok != b.ok:
        return b is None or a.ok
    if a.ok:  # a later solve must be really lower: the same optimum found again keeps the first one's name
        return a.objective < b.objective - SAME_COST * max(1.0, abs(b.objective))
    return (a.max_violation, a.objective) < (b.max_violation, b.objective)


def coarse_samples(problem: Problem) -> int | None:
    """The grid the candidates are solved on first when the problem's own is fine (None: solve them here).

    Contact-free figures: about a quarter of the intervals, (n - 1) // COARSE_FACTOR + 1 samples, but at
    least COARSE_MIN_SAMPLES, and at least COARSE_FINE_MIN_SAMPLES when the problem has twice as many
    intervals; applied again on that grid, this makes a ladder (801 -> 201 -> 101 -> 26, 401 -> 101 -> 26,
    201 -> 101 -> 26, 101 -> 26, 51 -> 26) whose coarsest grid holds the candidates and the resolution
    check and whose finer grids are warm refinements. With contacts: ``contact_coarse_samples``. Either only when the problem
    has at least twice as many intervals."""
    n = problem.samples
    if checks_resolution(problem):
        lowest = COARSE_FINE_MIN_SAMPLES if n >= 2 * COARSE_FINE_MIN_SAMPLES - 1 else COARSE_MIN_SAMPLES
        nc = max(lowest, (n - 1) // COARSE_FACTOR + 1)
    else:
        nc = contact_coarse_samples(problem)
    return nc if n >= 2 * nc - 1 else None


def coarse_problem(problem: Problem) -> Problem | None:
    """The problem on the grid the candidates are solved on first, or None (solve them on its own grid). A
    refined grid's is its base grid (the refinement dropped), else ``coarse_samples``."""
    if not problem.uniform:
        return problem.replaced(refine=())
    nc = coarse_samples(problem)
    return None if nc is None else problem.with_samples(nc)


def contact_coarse_samples(problem: Problem) -> int:
    """The coarse grid of a problem with timed contacts: COARSE_SAMPLES_CONTACT, or more when the contact
    phases need them, so that the shortest stretch between two contact switches keeps as many intervals as
    the Luxo jump's shortest (its 0.3-s flight: 12 of its 40). A fixed 41 samples over 16 hops (641 samples)
    left 652 equality rows for 597 unknowns: both coarse candidates ended infeasible."""
    from ..terms.articulated import Contact
    from ..terms.timing import During, Phases, intervals_of

    T = problem.duration
    switches = {0.0, T}
    for t in problem.goals:
        if isinstance(t, Contact) and isinstance(t.when, (During, Phases)):  # (always in contact: no switch)
            for a, b in intervals_of(t.when):
                switches.update((float(a), float(b)))
    times = sorted(switches)
    gaps = [b - a for a, b in zip(times, times[1:]) if b - a > 1e-9 * max(T, 1.0)]
    if not gaps:
        return COARSE_SAMPLES_CONTACT
    h = min(gaps) / CONTACT_INTERVALS_PER_PHASE
    return max(COARSE_SAMPLES_CONTACT, int(np.ceil(T / h - 1e-9)) + 1)


def solve_multistart(problem: Problem, options: SolverOptions | None = None, *, init=None, on_iterate=None,
                     keep_best: bool = False, resolution_check: bool = True, finer_rescue: int = FINER_RESCUES) -> Motion:
    from ..transcription.shared import SharedDynamics

    t_all = time.perf_counter()
    options = options or SolverOptions()
    if options.shared is None:  # this solve's grids share one store (a nested solve, the finer rescue, its caller's)
        options = replace(options, shared=SharedDynamics())
    log: list[dict] = []
    starts = [("given" if not _is_default(init) else "linear", init)]
    if not _is_default(init):
        starts.append(("linear", None))
    if not checks_resolution(problem):  # figures with contacts: one more, structured, start
        starts.append(("alternating", ALTERNATING))
    # The grids' transcriptions build the figure's symbolic dynamics once, and those reached warm from a
    # coarser grid (the ladder's finer grids, the resolution check's) its stage derivatives too (_Grid).
    (label, m), _, _ = _solve_grid(problem, options, starts, on_iterate, keep_best,
                                   resolution_check, log)
    if not m.ok and not stop_requested(on_iterate):
        # Every start failed: one more, the statically balanced pose sequence, through the same grids. The
        # acrobot over 64 durations in 3.5..4.5 s failed from the line on 5; from here all 5 solve.
        (fb_label, fb), _, _ = _solve_grid(problem, options, [("static", "static")],
                                           on_iterate, keep_best, resolution_check, log)
        if _better(fb, m):
            label, m = fb_label, fb
    if not m.ok and finer_rescue > 0 and not stop_requested(on_iterate):
        (up_label, up) = _finer_rescue(problem, options, init, on_iterate, keep_best,
                                       resolution_check, log, finer_rescue)
        if up is not None and _better(up, m):
            label, m = up_label, up
    m.extra["strategy"] = {"name": "multistart", "chosen": label, "solves": log,
                           "grids": sorted({x["samples"] for x in log}),
                           "iterations": sum(x["iterations"] for x in log), "total_s": time.perf_counter() - t_all}
    return m


ALTERNATING = object()  # stands for alternating_guess on each grid


def _finer_rescue(problem, options, init, on_iterate, keep_best, resolution_check, log, depth: int):
    """Step 4's last resort (module docstring): the problem on 2n - 1 samples by this strategy (with
    ``depth - 1`` rescues of its own), then this grid warm from its optimum. (None, None) when it does not
    apply (figures with contacts, whose fine grids are the hard ones; beyond UP_MAX_SAMPLES) or the finer
    grid fails too."""
    from .solve import CompiledProblem

    n_up = 2 * problem.samples - 1
    if not checks_resolution(problem) or n_up > UP_MAX_SAMPLES:
        return None, None
    start = init if _is_default(init) or init == "static" else None  # a raw guess fits its own grid only
    up = solve_multistart(problem.with_samples(n_up), options, init=start, on_iterate=on_iterate, keep_best=False,
                          resolution_check=resolution_check, finer_rescue=depth - 1)
    for line in up.extra["strategy"]["solves"]:
        log.append(dict(line, candidate="finer: " + line["candidate"]))
    if not up.ok or stop_requested(on_iterate):
        return None, None
    cp = CompiledProblem(problem, options, keep_best=keep_best)
    back = cp.solve(init=up, on_iterate=on_iterate)
    _record(log, "finer, back", problem.n, back, cp)
    return "finer, back", back


class _Grid:
    """One grid of the strategy and its CompiledProblem, built on first use. The problem's own grid (``own``),
    when first used for direct attempts from the starts (it has no coarser grid, or nothing carried over
    from them), is built as a single solve builds it, with its own stage derivatives at its h: the same NLP
    bit for bit, so such an attempt ends where ``CompiledProblem(problem).solve()`` ends (the shared
    derivatives, with h an input, round differently: the acrobot at 26 samples ended infeasible with them,
    optimal at 80.41 with its own). Every other grid (a ladder's coarser grids, a grid reached warm, the
    check's finer grid) shares the stage derivatives of the solve's grids (``transcription.shared``, the
    store ``options.shared`` this solve created)."""

    def __init__(self, problem: Problem, options: SolverOptions, keep_best: bool, own: bool):
        self.problem, self.options, self.keep_best, self.own = problem, options, keep_best, own
        self.cp = None

    def get(self, direct: bool = False):
        if self.cp is None:
            from .solve import CompiledProblem

            options = self.options
            if options.shared is not None and direct and self.own:  # this grid's own stage derivatives
                options = replace(options, shared=options.shared.with_stages(False))
            self.cp = CompiledProblem(self.problem, options, keep_best=self.keep_best, lazy=True)
        return self.cp


def _solve_grid(problem, options, starts, on_iterate, keep_best, resolution_check, log, fine=None):
    """Solve on this grid, through the coarser grids of its ladder. Returns the best (label, motion) here,
    the best (label, motion) reached on ``fine`` (the _Grid of the next finer grid, when this is a coarse
    stage whose candidates were checked there; else (None, None)), and the starts that did not solve
    here within the coarsest grid's cap (left to the finer grid). Every solve is appended to ``log``."""
    raw = any(isinstance(st, np.ndarray) for _, st in starts)
    coarse = None if raw else coarse_problem(problem)  # a raw vector fits this grid only
    nc = None if coarse is None else coarse.n
    if nc is None:
        cap = COARSE_MAX_ITER if fine is not None and checks_resolution(problem) else None
        return _candidates(problem, options, starts, [], on_iterate, keep_best, resolution_check, log, None, fine,
                           cap)
    grid = _Grid(problem, fine_options(problem, nc, options), keep_best, own=fine is None)
    (cl, cm), (fl, fm), pending = _solve_grid(coarse, options, starts, on_iterate, False,
                                              resolution_check, log, fine=grid)
    if stop_requested(on_iterate) and cm is not None:
        return (cl, cm), (None, None), []
    tried: list[tuple[str, Motion]] = []
    if fm is None and cm is not None and cm.ok and from_start(problem, nc):
        # Timed contacts: the coarse optimum is a poor start on a fine grid (it rides impulses the fine grid
        # resolves; docs/journal/benchmarks-2026.md, "The Luxo jump on fine grids"), so the coarse grid only ranks the starts
        # and the fine grid solves from the best-ranked start itself, directly (the single solve's NLP, with
        # fine_options).
        picked = [(lb, st) for lb, st in starts if lb == cl]
        if picked:
            (bl, bm), _, _ = _candidates(problem, options, picked, [], on_iterate, keep_best, resolution_check,
                                         log, grid, fine, None)
            if bm is not None and (bm.ok or stop_requested(on_iterate)):
                return (bl, bm), (None, None), []
            tried = [(bl, bm)] if bm is not None else []
            starts = [(lb, st) for lb, st in starts if lb != cl]
            pending = [(lb, st) for lb, st in pending if lb != cl]
    if fm is None and cm is not None and cm.ok:  # no check reached this grid: the coarse optimum warm-starts it
        cp = grid.get()
        fl, fm = cl + ", fine", cp.solve(init=cm, on_iterate=on_iterate)
        _record(log, fl, problem.n, fm, cp)
    found = [(fl, fm)] if fm is not None and fm.ok else []
    # the starts that did not solve on the coarse grid (all of them when nothing carried over) run here, with
    # the solver already built (recorded after the coarse solves)
    return _candidates(problem, options, pending if found else starts, found + tried, on_iterate, keep_best,
                       resolution_check, log, grid, fine, None)


def from_start(problem: Problem, nc: int) -> bool:
    """Whether the fine grid of a problem with timed contacts, reached from a coarse grid of ``nc`` samples, is
    solved from the start the coarse grid ranked best (directly: the single solve's NLP from that start)
    rather than warm from the coarse optimum: when it has at least FINE_FROM_START_FACTOR times the coarse
    intervals. Measured on the Luxo jump (docs/journal/benchmarks-2026.md, "The Luxo jump on fine grids"): warm from the
    41-sample optimum, 81 and 100 samples are optimal in 200 and 149 iterations, but 200 samples ends
    infeasible after 650 (so does every warm chain tried: 100 -> 200, 81 -> 161); from the alternating
    start itself, 200 samples is optimal in 425. That grid's solves use ``fine_options``. Not for a refined
    grid reached from its base grid, which resolves the rest of the motion as finely: warm from the base
    grid's optimum (luxo-heavy-base with its take-off and landing refined 20x, 741 samples from its 161: from
    the start the iteration limit, 1000 iterations in 72 s, then warm 554)."""
    if not problem.uniform:
        return False
    return not checks_resolution(problem) and problem.n - 1 >= FINE_FROM_START_FACTOR * (nc - 1)


def fine_options(problem: Problem, nc: int, options: SolverOptions) -> SolverOptions:
    """The options of a fine grid reached from a coarse grid of ``nc`` samples: FINE_IPOPT_OPTIONS added (under
    the user's own) where ``from_start`` applies and IPOPT solves, else ``options`` unchanged."""
    if options.name != "ipopt" or not from_start(problem, nc):
        return options
    return replace(options, options={**FINE_IPOPT_OPTIONS, **options.options})


def _record(log: list, label: str, grid: int, m: Motion, cp) -> dict:
    """One line of ``extra["strategy"]["solves"]``; a solver's build time is counted on its first line (and
    the set-up of a solver with another iteration limit on the line that needed it)."""
    build_s = m.solver.build_s - (cp.build_s if getattr(cp, "_logged", False) else 0.0)
    cp._logged = True
    log.append({"candidate": label, "samples": grid, "status": m.status, "objective": m.objective,
                "iterations": m.solver.iterations, "wall_s": m.solver.wall_s, "build_s": build_s})
    return log[-1]


def _best(found: list[tuple[str, Motion]]) -> tuple[str | None, Motion | None]:
    best_label, best = None, None
    for label, m in found:
        if _better(m, best):
            best_label, best = label, m
    return best_label, best


def trusted(m: Motion) -> bool:
    """Whether a candidate solved on the problem's own grid skips the resolution check (2n - 1 and back): it
    converged within TRUSTED_MAX_ITER iterations of its start. Measured (docs/bases.md, "Multi-start"): the
    check changed the optimum only after long direct solves (the cart-pole at 21 samples: 206 iterations,
    88.43 -> 78.91; the acrobot at 26: 281, 80.41 -> 76.13; at 101: 200, 63.95 -> 51.37), and returned it
    unchanged after the quick ones (the cart-pole at 26: 37 iterations; at 31 to 46: 106 to 145), where it
    cost a second grid's build and two solves for nothing."""
    return m.ok and m.solver.iterations <= TRUSTED_MAX_ITER


def _candidates(problem, options, starts, checked, on_iterate, keep_best, resolution_check, log, grid, fine, cap):
    """Steps 1, 2 and 4 on this grid (see the module's docstring) for ``starts``, ranked with ``checked``
    (motions on this grid that already came through a coarser grid's check). ``grid``: this grid's _Grid
    (None: a new one). ``fine``: the next finer grid of a ladder, which is then the resolution check's finer
    grid: every motion here is refined onto it and ranked there, the best refined motion is returned with
    the best one here, and no way back is needed. ``cap``: the candidates' iteration limit (COARSE_MAX_ITER
    on the coarsest grid of a ladder, which only has to be cheap: a start that does not solve there is
    returned as pending, for the finer grid; the acrobot from the line is infeasible on 26 samples, after
    285 iterations)."""
    from .solve import CompiledProblem

    grid = grid or _Grid(problem, options, keep_best, own=fine is None)
    cp = grid.get(direct=bool(starts))
    found, pending, lines = list(checked), [], {}
    for label, start in starts:
        if stop_requested(on_iterate) and found:
            break
        if start is ALTERNATING:
            m = cp.solve(x0=alternating_guess(cp.tr), on_iterate=on_iterate, max_iter=cap)
        elif isinstance(start, np.ndarray):
            m = cp.solve(x0=start, on_iterate=on_iterate, max_iter=cap)
        else:
            m = cp.solve(init=start, on_iterate=on_iterate, max_iter=cap)
        lines[id(m)] = _record(log, label, problem.n, m, cp)
        found.append((label, m))
        if not m.ok and cap is not None:
            pending.append((label, start))

    up_iter = min(options.max_iter, UP_MAX_ITER)
    check = resolution_check and checks_resolution(problem)
    if check and fine is not None:
        refined = []
        for label, m in found:
            if m.ok:
                fcp = fine.get()
                mu = fcp.solve(init=m, max_iter=up_iter, on_iterate=on_iterate)
                _record(log, label + " refined", fine.problem.n, mu, fcp)
                if mu.ok:
                    refined.append((label + " refined", mu))
        return _best(found), _best(refined), pending
    n_up = 2 * problem.samples - 1
    if check and n_up <= UP_MAX_SAMPLES:
        up = None
        for label, m in found[len(checked):]:
            if not m.ok:
                continue
            if trusted(m):
                lines[id(m)]["check"] = f"resolution check skipped: optimal within {TRUSTED_MAX_ITER} iterations"
                continue
            if stop_requested(on_iterate):
                break
            if up is None:  # built with the limit: one solver set-up, not two
                up = CompiledProblem(problem.with_samples(n_up), replace(options, max_iter=up_iter))
            mu = up.solve(init=m)
            _record(log, label + " refined", n_up, mu, up)
            if not mu.ok:
                continue
            md = cp.solve(init=mu, on_iterate=on_iterate)
            _record(log, label + " refined, back", problem.n, md, cp)
            found.append((label + " refined, back", md))
    return _best(found), (None, None), pending
