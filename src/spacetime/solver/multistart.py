"""Multi-start with a resolution check: the default strategy for articulated figures started from a guess.

Contract. ``Multistart().run(ctx)`` returns the best motion (``ranking.better``) of the solves below, each
recorded in ``ctx.log`` (strategy ``"multistart"``, the start as label), the one returned marked ``chosen``.
A direct attempt from the default guess on the problem's own grid is built exactly as a single solve builds
it (``_Grid``), so the strategy never ends worse than ``CompiledProblem(problem).solve()`` when it makes one.
Settings: ``settings.MultistartSettings`` (the reasons for its defaults: docs/decisions/010-solver-multistart-ladder.md).

1. Starts: the start asked for (the user's guess, else the straight line "linear"), the straight line when
   that was not the line, and on figures with timed contacts the alternating start (``alternating_guess``).
2. Resolution check (contact-free figures, ``checks_resolution``): a candidate that solved is refined onto a
   finer grid and re-solved warm (at most ``up_max_iter`` iterations); one whose refinement solves is solved
   again on its own grid from it ("refined, back"). A local optimum that exists only because the grid is
   coarse does not survive the round trip. A candidate optimal on the problem's own grid within
   ``trusted_max_iter`` iterations skips it (``trusted``).
3. Ladder of grids (``coarse_problem``): a problem of at least twice the intervals of its coarse grid solves
   the starts there first (recursively: each coarse grid has its own coarse grid). Contact-free, the
   coarsest grid caps its candidates at ``coarse_max_iter`` and its check's finer grid is the next grid of
   the ladder: the refined motions are ranked there and the best is that grid's answer; a start that did not
   solve on the coarse grid is solved on the finer grid too. With timed contacts the fine grid is solved warm
   from the best coarse optimum, or, from ``fine_from_start_factor`` times the coarse intervals on
   (``from_start``), directly from the start the coarse grid ranked best, with ``fine_options``. A refined
   grid (``Problem.refine``) has its base grid as coarse grid.
4. Fallbacks: when no start ended optimal, the statically balanced poses ("static") through the same grids;
   then, contact-free, the problem on 2n - 1 samples by this same strategy (``finer_rescues`` deep) and this
   grid warm from its optimum ("finer, back").
5. Limit continuation (``limit_continuation``; when nothing above ended optimal and the figure has torque
   bounds): the problem with its motors' ranges widened ``limit_scales[0]`` times, solved by steps 1 to 4,
   then tightened step by step to the problem's own ranges, each solve warm from the last optimum. A swing-up whose limit binds most of the time has no start near a feasible motion
   (the straight line needs many times the limit); with room to spare it solves, and each tightening
   moves the optimum a little. Only the solve at the problem's own ranges can be returned.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from ..motion import Motion
from ..problem import Problem
from .backends import SolverOptions
from .compiled import CompiledProblem
from .context import Request, SolveContext
from .ranking import best, better
from .settings import DEFAULT, MultistartSettings, StrategySettings

ALTERNATING = object()  # stands for alternating_guess on each grid
_DEFAULT = DEFAULT.multistart


def checks_resolution(problem: Problem) -> bool:
    """Whether the resolution check runs: contact-free figures only (on figures with timed contacts the
    refined solve from a coarse optimum rarely converges, so it would only cost a build and a solve)."""
    from ..terms.articulated import Contact

    return not any(isinstance(g, Contact) for g in problem.goals)


def _from_motion(init) -> bool:
    return isinstance(init, Motion) or (isinstance(init, (str, Path)) and init not in ("linear", "static"))


def applies(problem: Problem, init=None) -> bool:
    """Whether ``solve(..., multistart="auto")`` uses it: articulated figures (not the particle, whose scenes
    are convex or handled by continuation), positions and forces in the samples basis, started from a guess
    (not from a previous motion, which is already close)."""
    from ..character.particle import Particle

    if isinstance(problem.character, Particle):
        return False
    if not (problem.basis.is_samples and problem.force_basis.is_samples):
        return False
    return not _from_motion(init)


def alternating_guess(tr, settings: MultistartSettings = _DEFAULT) -> np.ndarray:
    """The straight-line guess plus one slow oscillation of alternating sign along the DOFs:
    q_j(t) += a L_j (-1)^j sin(m pi t / T), a = ``alt_amplitude``, m = ``alt_mode``, L_j DOF j's range along the
    line (1 when under 1e-3), on hinge and slide coordinates (quaternions keep the line). On a chain this
    folds successive joints in opposite directions (a crouch) in the first half and unfolds them after."""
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
    Q = Q + np.outer(np.sin(settings.alt_mode * np.pi * s), settings.alt_amplitude * L * sign)
    return tr.pack(Q, U)


def _is_default(init) -> bool:
    return init is None or (isinstance(init, str) and init == "linear")


def coarse_samples(problem: Problem, settings: MultistartSettings = _DEFAULT) -> int | None:
    """The grid the candidates are solved on first when the problem's own is fine (None: solve them here).

    Contact-free: (n - 1) // coarse_factor + 1 samples, at least coarse_min_samples, and at least
    coarse_fine_min_samples when the problem has twice as many intervals; applied again on that grid this
    makes a ladder (801 -> 201 -> 101 -> 26, 401 -> 101 -> 26, 101 -> 26, 51 -> 26). With contacts:
    ``contact_coarse_samples``. Either only when the problem has at least twice as many intervals."""
    n = problem.samples
    if checks_resolution(problem):
        s = settings
        lowest = s.coarse_fine_min_samples if n >= 2 * s.coarse_fine_min_samples - 1 else s.coarse_min_samples
        nc = max(lowest, (n - 1) // s.coarse_factor + 1)
    else:
        nc = contact_coarse_samples(problem, settings)
    return nc if n >= 2 * nc - 1 else None


def coarse_problem(problem: Problem, settings: MultistartSettings = _DEFAULT) -> Problem | None:
    """The problem on the grid the candidates are solved on first, or None (solve them on its own grid). A
    refined grid's is its base grid (the refinement dropped), else ``coarse_samples``."""
    if not problem.uniform:
        return problem.replaced(refine=())
    nc = coarse_samples(problem, settings)
    return None if nc is None else problem.with_samples(nc)


def contact_coarse_samples(problem: Problem, settings: MultistartSettings = _DEFAULT) -> int:
    """The coarse grid of a problem with timed contacts: coarse_samples_contact samples, or more, so that the
    shortest stretch between two contact switches keeps contact_intervals_per_phase intervals."""
    from ..terms.articulated import Contact
    from ..terms.timing import During, FreePhases, Phases, intervals_of

    T = problem.duration
    switches = {0.0, T}
    for t in problem.goals:
        if isinstance(t, Contact) and isinstance(t.when, (During, Phases)):  # (always in contact: no switch)
            for a, b in intervals_of(t.when):
                switches.update((float(a), float(b)))
        elif isinstance(t, Contact) and isinstance(t.when, FreePhases):  # a free switch: either end of its range
            switches.update(float(e) for e in t.when.fixed_ends)
            switches.update(x for sw in t.when.switches for x in (sw.min, sw.max))
    times = sorted(switches)
    gaps = [b - a for a, b in zip(times, times[1:]) if b - a > 1e-9 * max(T, 1.0)]
    if not gaps:
        return settings.coarse_samples_contact
    h = min(gaps) / settings.contact_intervals_per_phase
    return max(settings.coarse_samples_contact, int(np.ceil(T / h - 1e-9)) + 1)


def from_start(problem: Problem, nc: int, settings: MultistartSettings = _DEFAULT) -> bool:
    """Whether the fine grid of a problem with timed contacts, reached from a coarse grid of ``nc`` samples,
    is solved directly from the start the coarse grid ranked best rather than warm from the coarse optimum:
    when it has at least fine_from_start_factor times the coarse intervals. Not for a refined grid reached
    from its base grid (which resolves the rest of the motion as finely): warm from the base optimum."""
    if not problem.uniform:
        return False
    return not checks_resolution(problem) and problem.n - 1 >= settings.fine_from_start_factor * (nc - 1)


def fine_options(problem: Problem, nc: int, options: SolverOptions,
                 settings: MultistartSettings = _DEFAULT) -> SolverOptions:
    """The options of a fine grid reached from a coarse grid of ``nc`` samples: fine_ipopt_options added (under
    the user's own) where ``from_start`` applies and IPOPT solves, else ``options`` unchanged."""
    if options.name != "ipopt" or not from_start(problem, nc, settings):
        return options
    return replace(options, options={**settings.fine_ipopt_options, **options.options})


def trusted(m: Motion, settings: MultistartSettings = _DEFAULT) -> bool:
    """Whether a candidate solved on the problem's own grid skips the resolution check: it converged within
    trusted_max_iter iterations of its start."""
    return m.ok and m.solver.iterations <= settings.trusted_max_iter


@dataclass(frozen=True)
class _Pass:
    """What one pass of the strategy over a ladder of grids holds fixed."""

    ctx: SolveContext
    options: SolverOptions
    keep_best: bool
    resolution_check: bool

    @property
    def settings(self) -> MultistartSettings:
        return self.ctx.settings.multistart

    def record(self, label: str, samples: int, m: Motion, cp) -> int:
        return self.ctx.record("multistart", label, samples, m, cp)


class _Grid:
    """One grid of the strategy and its CompiledProblem, built on first use. The problem's own grid (``own``),
    when first used for direct attempts from the starts, is built as a single solve builds it, with its own
    stage derivatives at its h: the same NLP bit for bit. Every other grid (a ladder's coarser grids, a grid
    reached warm, the check's finer grid) shares the stage derivatives of the solve's grids, h an input
    (``transcription.shared``, the store ``options.shared`` the strategy created; they round differently from
    a grid's own)."""

    def __init__(self, problem: Problem, options: SolverOptions, keep_best: bool, own: bool):
        self.problem, self.options, self.keep_best, self.own = problem, options, keep_best, own
        self.cp = None

    def get(self, direct: bool = False) -> CompiledProblem:
        if self.cp is None:
            options = self.options
            if options.shared is not None and direct and self.own:  # this grid's own stage derivatives
                options = replace(options, shared=options.shared.with_stages(False))
            self.cp = CompiledProblem(self.problem, options, keep_best=self.keep_best, lazy=True)
        return self.cp


def _multistart(ps: _Pass, problem: Problem, init, finer_rescue: int) -> tuple[str | None, Motion]:
    """Steps 1 to 4 (module docstring) on ``problem``: the kept (label, motion)."""
    starts = [("given" if not _is_default(init) else "linear", init)]
    if not _is_default(init):
        starts.append(("linear", None))
    if not checks_resolution(problem):  # figures with contacts: one more, structured, start
        starts.append(("alternating", ALTERNATING))
    # The grids' transcriptions build the figure's symbolic dynamics once, and those reached warm from a
    # coarser grid (the ladder's finer grids, the resolution check's) its stage derivatives too (_Grid).
    (label, m), _, _ = _solve_grid(ps, problem, starts)
    if not m.ok and not ps.ctx.stopped():
        (fb_label, fb), _, _ = _solve_grid(ps, problem, [("static", "static")])
        if better(fb, m):
            label, m = fb_label, fb
    if not m.ok and finer_rescue > 0 and not ps.ctx.stopped():
        up_label, up = _finer_rescue(ps, problem, init, finer_rescue)
        if up is not None and better(up, m):
            label, m = up_label, up
    return label, m


class Multistart:
    """The strategy (``context.Strategy``): ``solve(..., multistart=True)``, or "auto" where ``applies``."""

    name = "multistart"

    def applies(self, problem, request: Request, settings: StrategySettings = DEFAULT) -> bool:
        if not isinstance(problem, Problem) or request.x0 is not None:
            return False
        if request.multistart not in (True, False, "auto"):
            raise ValueError(f"multistart must be True, False or 'auto', got {request.multistart!r}")
        return request.multistart is True or (request.multistart == "auto" and request.continuation is not True
                                              and applies(problem, request.init))

    def run(self, ctx: SolveContext, resolution_check: bool = True, finer_rescue: int | None = None) -> Motion:
        since = len(ctx.log)
        depth = ctx.settings.multistart.finer_rescues if finer_rescue is None else finer_rescue
        from ..transcription.shared import SharedDynamics

        options = ctx.options
        if options.shared is None:  # this solve's grids share one store (a nested solve: its caller's)
            options = replace(options, shared=SharedDynamics())
        ps = _Pass(ctx, options, ctx.request.keep_best, resolution_check)
        _, m = _multistart(ps, ctx.problem, ctx.request.init, depth)
        if not m.ok and not ctx.stopped():
            _, lc = limit_continuation(ps, ctx.problem, ctx.request.init)
            if lc is not None and better(lc, m):
                m = lc
        ctx.choose(m, "multistart", since)
        return m


def solve_multistart(problem: Problem, options: SolverOptions | None = None, *, init=None, on_iterate=None,
                     keep_best: bool = False, resolution_check: bool = True, finer_rescue: int | None = None,
                     settings: StrategySettings = DEFAULT) -> Motion:
    """The strategy on its own, outside ``solve()``; the motion carries its ``solve_log``."""
    ctx = SolveContext(problem, options or SolverOptions(), Request(init=init, keep_best=keep_best), on_iterate,
                       settings)
    m = Multistart().run(ctx, resolution_check, finer_rescue)
    m.solve_log = list(ctx.log)
    return m


def limit_bounds(tr, names: set[str], scale: float) -> tuple[np.ndarray, np.ndarray] | None:
    """(lbx, ubx) of ``tr`` with the bounds the torque-bound goals ``names`` put on unknowns widened ``scale``
    times about zero (about their middle for a range that does not contain zero); None when those goals
    bound no unknown (rows, or no actuator with a range)."""
    ix = np.array([k for k, t in enumerate(tr.x_term) if t in names], int)
    if ix.size == 0:
        return None
    lo, hi = tr.lbx[ix], tr.ubx[ix]
    mid = np.where((lo <= 0) & (hi >= 0), 0.0, 0.5 * (lo + hi))
    lbx, ubx = tr.lbx.copy(), tr.ubx.copy()
    lbx[ix] = np.where(np.isfinite(lo), mid + scale * (lo - mid), lo)
    ubx[ix] = np.where(np.isfinite(hi), mid + scale * (hi - mid), hi)
    return lbx, ubx


def widened(problem: Problem, scale: float) -> Problem:
    """``problem`` with every motor's torque bound widened to |tau| <= ``scale`` x the larger end of its range
    (a goal's ``max`` x ``scale``); muscles keep theirs. Contains the problem's own ranges for scale >= 1."""
    from dataclasses import replace as _replace

    from ..terms.articulated import TorqueBound

    c = problem.character
    motors = {a.name: a for a in getattr(c, "motors", [])}
    goals = []
    for g in problem.goals:
        if not isinstance(g, TorqueBound):
            goals.append(g)
            continue
        if g.max is not None:
            goals.append(_replace(g, max=g.max * scale))
            continue
        for n in (g.actuators or tuple(motors)):
            rng = motors[n].torque_range() if n in motors else None
            if rng is not None:
                goals.append(_replace(g, actuators=(n,), max=scale * max(abs(rng[0]), abs(rng[1]))))
        muscles = tuple(n for n in g.actuators if n not in motors) if g.actuators else tuple(
            a.name for a in getattr(c, "muscles", []) if a.ctrlrange is not None or a.forcerange is not None)
        if muscles:
            goals.append(_replace(g, actuators=muscles))
    return problem.replaced(goals=goals)


def limit_continuation(ps: _Pass, problem: Problem, init) -> tuple[str | None, Motion | None]:
    """Step 5 (module docstring): (label, motion) of the solve at the problem's own ranges, or (None, None)
    when the figure has no torque bound on its unknowns or the widened problem does not solve. The widened
    problem (``widened``) is solved by steps 1 to 4 (its grids, its starts and the static one; no finer
    rescue); each tightening is one warm solve on the problem's own grid with its bounds widened
    (``limit_bounds``). A tightening step that fails is retried halfway (geometrically) from the last
    optimum, at most ``limit_bisections`` times in all."""
    from ..terms.articulated import TorqueBound

    names = {g.name for g in problem.goals if isinstance(g, TorqueBound)}
    s = ps.settings
    if not names or not s.limit_scales:
        return None, None
    first = s.limit_scales[0]
    cp = CompiledProblem(problem, ps.options, keep_best=ps.keep_best)
    if limit_bounds(cp.tr, names, first) is None:
        return None, None
    on = ps.ctx.on_iterate
    loose = replace(ps, ctx=ps.ctx.derive(prefix=f"limits x{first:g}: "), keep_best=False)
    _, prev = _multistart(loose, widened(problem, first), init, 0)
    if not prev.ok or ps.ctx.stopped():
        return None, None
    done, todo, left = first, [x for x in s.limit_scales[1:] if x < first] + [1.0], s.limit_bisections
    while todo and not ps.ctx.stopped():
        scale = todo[0]
        lbx, ubx = (None, None) if scale == 1.0 else limit_bounds(cp.tr, names, scale)
        m = cp.solve(init=prev, lbx=lbx, ubx=ubx, on_iterate=on)
        ps.record(f"limits x{scale:.4g}", problem.n, m, cp)
        if m.ok:
            prev, done = m, scale
            todo.pop(0)
            if scale == 1.0:
                return "limits x1", m
        elif left > 0:
            left -= 1
            todo.insert(0, float(np.sqrt(done * scale)))
        else:
            return ("limits x1", m) if scale == 1.0 else (None, None)
    return None, None


def _finer_rescue(ps: _Pass, problem: Problem, init, depth: int) -> tuple[str | None, Motion | None]:
    """Step 4's last resort: the problem on 2n - 1 samples by this strategy (with ``depth - 1`` rescues of its
    own; its records labelled "finer: "), then this grid warm from its optimum. (None, None) when it does not
    apply (figures with contacts; beyond up_max_samples) or the finer grid fails too."""
    n_up = 2 * problem.samples - 1
    if not checks_resolution(problem) or n_up > ps.settings.up_max_samples:
        return None, None
    start = init if _is_default(init) or init == "static" else None  # a raw guess fits its own grid only
    inner = replace(ps, ctx=ps.ctx.derive(prefix="finer: "), keep_best=False)
    _, up = _multistart(inner, problem.with_samples(n_up), start, depth - 1)
    if not up.ok or ps.ctx.stopped():
        return None, None
    cp = CompiledProblem(problem, ps.options, keep_best=ps.keep_best)
    back = cp.solve(init=up, on_iterate=ps.ctx.on_iterate)
    ps.record("finer, back", problem.n, back, cp)
    return "finer, back", back


def _solve_grid(ps: _Pass, problem: Problem, starts: list, fine: _Grid | None = None):
    """Solve on this grid, through the coarser grids of its ladder. Returns the best (label, motion) here,
    the best (label, motion) reached on ``fine`` (the _Grid of the next finer grid, when this is a coarse
    stage whose candidates were checked there; else (None, None)), and the starts that did not solve here
    within the coarsest grid's cap (left to the finer grid)."""
    s = ps.settings
    raw = any(isinstance(st, np.ndarray) for _, st in starts)
    coarse = None if raw else coarse_problem(problem, s)  # a raw vector fits this grid only
    nc = None if coarse is None else coarse.n
    if nc is None:
        cap = s.coarse_max_iter if fine is not None and checks_resolution(problem) else None
        return _candidates(ps, problem, starts, [], None, fine, cap)
    grid = _Grid(problem, fine_options(problem, nc, ps.options, s), ps.keep_best, own=fine is None)
    (cl, cm), (fl, fm), pending = _solve_grid(replace(ps, keep_best=False), coarse, starts, fine=grid)
    if ps.ctx.stopped() and cm is not None:
        return (cl, cm), (None, None), []
    tried: list[tuple[str, Motion]] = []
    if fm is None and cm is not None and cm.ok and from_start(problem, nc, s):
        # Timed contacts: the coarse grid only ranks the starts; the fine grid solves from the best-ranked
        # start itself, directly (the single solve's NLP, with fine_options).
        picked = [(lb, st) for lb, st in starts if lb == cl]
        if picked:
            (bl, bm), _, _ = _candidates(ps, problem, picked, [], grid, fine, None)
            if bm is not None and (bm.ok or ps.ctx.stopped()):
                return (bl, bm), (None, None), []
            tried = [(bl, bm)] if bm is not None else []
            starts = [(lb, st) for lb, st in starts if lb != cl]
            pending = [(lb, st) for lb, st in pending if lb != cl]
    if fm is None and cm is not None and cm.ok:  # no check reached this grid: the coarse optimum warm-starts it
        cp = grid.get()
        fl, fm = cl + ", fine", cp.solve(init=cm, on_iterate=ps.ctx.on_iterate)
        ps.record(fl, problem.n, fm, cp)
    found = [(fl, fm)] if fm is not None and fm.ok else []
    # the starts that did not solve on the coarse grid (all of them when nothing carried over) run here, with
    # the solver already built
    return _candidates(ps, problem, pending if found else starts, found + tried, grid, fine, None)


def _candidates(ps: _Pass, problem: Problem, starts: list, checked: list, grid: _Grid | None,
                fine: _Grid | None, cap: int | None):
    """Steps 1, 2 and 4 on this grid for ``starts``, ranked with ``checked`` (motions on this grid that
    already came through a coarser grid's check). ``grid``: this grid's _Grid (None: a new one). ``fine``:
    the next finer grid of a ladder, which is then the resolution check's finer grid: every motion here is
    refined onto it and ranked there, the best refined motion is returned with the best one here, and no
    way back is needed. ``cap``: the candidates' iteration limit (coarse_max_iter on the coarsest grid of a
    ladder: a start that does not solve there is returned as pending, for the finer grid)."""
    s, ctx = ps.settings, ps.ctx
    grid = grid or _Grid(problem, ps.options, ps.keep_best, own=fine is None)
    cp = grid.get(direct=bool(starts))
    found, pending, lines = list(checked), [], {}
    for label, start in starts:
        if ctx.stopped() and found:
            break
        if start is ALTERNATING:
            m = cp.solve(x0=alternating_guess(cp.tr, s), on_iterate=ctx.on_iterate, max_iter=cap)
        elif isinstance(start, np.ndarray):
            m = cp.solve(x0=start, on_iterate=ctx.on_iterate, max_iter=cap)
        else:
            m = cp.solve(init=start, on_iterate=ctx.on_iterate, max_iter=cap)
        lines[id(m)] = ps.record(label, problem.n, m, cp)
        found.append((label, m))
        if not m.ok and cap is not None:
            pending.append((label, start))

    up_iter = min(ps.options.max_iter, s.up_max_iter)
    check = ps.resolution_check and checks_resolution(problem)
    if check and fine is not None:
        refined = []
        for label, m in found:
            if m.ok:
                fcp = fine.get()
                mu = fcp.solve(init=m, max_iter=up_iter, on_iterate=ctx.on_iterate)
                ps.record(label + " refined", fine.problem.n, mu, fcp)
                if mu.ok:
                    refined.append((label + " refined", mu))
        return best(found), best(refined), pending
    n_up = 2 * problem.samples - 1
    if check and n_up <= s.up_max_samples:
        up = None
        for label, m in found[len(checked):]:
            if not m.ok:
                continue
            if trusted(m, s):
                ctx.annotate(lines[id(m)], f"resolution check skipped: optimal within {s.trusted_max_iter} iterations")
                continue
            if ctx.stopped():
                break
            if up is None:  # built with the limit: one solver set-up, not two
                up = CompiledProblem(problem.with_samples(n_up), replace(ps.options, max_iter=up_iter))
            mu = up.solve(init=m)
            ps.record(label + " refined", n_up, mu, up)
            if not mu.ok:
                continue
            md = cp.solve(init=mu, on_iterate=ctx.on_iterate)
            ps.record(label + " refined, back", problem.n, md, cp)
            found.append((label + " refined, back", md))
    return best(found), (None, None), pending
