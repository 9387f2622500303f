"""Multi-start with a resolution check: the default for articulated figures started from a guess.

The articulated examples have many local optima close together, and which one IPOPT lands on depends on
details that say nothing about the motion: the acrobot at 101 samples reaches 51.37, 58.07, 60.48,
63.95, 73.83, 96.15, 101.08 or 128.59 depending on the start, on the row or variable scaling and on
the barrier settings (docs/bases.md, "Multi-start"). So a given start is not allowed to decide the
local optimum alone:

1. candidates: the start asked for (the user's guess, else the default straight-line guess) and, when
   that is not the default guess, the default guess too; each is solved on the problem as posed (one
   compiled solver, reused); on figures with contacts a third, structured start (``alternating_guess``);
2. resolution check ("up and down", contact-free figures, see ``checks_resolution``): every candidate that solved is refined onto a twice finer grid
   (2n - 1 samples), re-solved warm, and brought back onto the problem's own grid, warm. A local
   optimum that exists only because the grid is coarse (one that the finer grid's solve leaves) is
   left this way; the problem's own optimum comes back unchanged in a few iterations (the cart-pole:
   5 + 5 iterations, same cost);
3. on a fine grid (contact-free figures: at least 201 samples; with contacts: at least 81) steps 1 and 2 run
   on COARSE_SAMPLES (COARSE_SAMPLES_CONTACT) samples
   and their best motion warm-starts one solve on the problem's grid (the acrobot at 401 samples: 14
   iterations there, same optimum as the direct solve; the cart-pole at 401: 6 instead of 360); if that
   solve fails, steps 1 and 2 run on the problem's grid;
4. the best motion is returned: optimal first, then the lower cost (between failures: the smaller violation).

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

SAME_COST = 1e-8         # relative: costs closer than this are the same optimum
UP_MAX_SAMPLES = 1001    # the resolution check refines to 2n - 1 samples only up to this size
COARSE_SAMPLES = 101     # coarsest grid the contact-free examples solve on from the straight line (the acrobot
                         # is infeasible at 51, 61 and 71 samples)
COARSE_SAMPLES_CONTACT = 41  # with contacts: the Luxo jump's own grid (at 101 samples the direct solves from the
                             # line and the alternating start both stop at 1000 iterations; warm from 41: optimal)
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
    """The grid the candidates are solved on first when the problem's own is fine: COARSE_SAMPLES for
    contact-free figures, COARSE_SAMPLES_CONTACT with contacts, when the problem has at least twice as many
    intervals (None otherwise)."""
    nc = COARSE_SAMPLES if checks_resolution(problem) else COARSE_SAMPLES_CONTACT
    return nc if problem.samples >= 2 * nc - 1 else None


def solve_multistart(problem: Problem, options: SolverOptions | None = None, *, init=None, on_iterate=None,
                     keep_best: bool = False, resolution_check: bool = True) -> Motion:
    from .solve import CompiledProblem

    t_all = time.perf_counter()
    options = options or SolverOptions()
    nc = None if isinstance(init, np.ndarray) else coarse_samples(problem)  # a raw vector fits this grid only
    if nc is not None:
        # Coarse to fine: the candidates and the resolution check on the coarse grid, then one warm solve here.
        coarse = solve_multistart(problem.with_samples(nc), options, init=init, on_iterate=on_iterate,
                                  resolution_check=resolution_check)
        cp = CompiledProblem(problem, options, keep_best=keep_best)
        m = cp.solve(init=coarse, on_iterate=on_iterate)
        cs = coarse.extra.pop("strategy")
        fine = {"candidate": cs["chosen"] + ", fine", "samples": problem.samples, "status": m.status,
                "objective": m.objective, "iterations": m.solver.iterations, "wall_s": m.solver.wall_s,
                "build_s": cp.build_s}
        if m.ok:
            solves = cs["solves"] + [fine]
            m.extra["strategy"] = {"name": "multistart", "chosen": fine["candidate"], "coarse_samples": nc,
                                   "solves": solves, "iterations": sum(x["iterations"] for x in solves),
                                   "total_s": time.perf_counter() - t_all}
            return m
        # the coarse optimum did not carry over: the candidates on this grid (recorded after the coarse solves)
        m = _solve_here(problem, options, init, on_iterate, keep_best, resolution_check, t_all,
                        cs["solves"] + [fine])
        return m
    return _solve_here(problem, options, init, on_iterate, keep_best, resolution_check, t_all, [])


def _solve_here(problem, options, init, on_iterate, keep_best, resolution_check, t_all, log) -> Motion:
    from .solve import CompiledProblem

    cp = CompiledProblem(problem, options, keep_best=keep_best)
    first = len(log)

    def record(label: str, grid: int, m: Motion, build_s: float = 0.0) -> None:
        log.append({"candidate": label, "samples": grid, "status": m.status, "objective": m.objective,
                    "iterations": m.solver.iterations, "wall_s": m.solver.wall_s, "build_s": build_s})

    starts = [("given" if not _is_default(init) else "linear", init)]
    if not _is_default(init):
        starts.append(("linear", None))
    if not checks_resolution(problem):  # figures with contacts: one more, structured, start
        starts.append(("alternating", alternating_guess(cp.tr)))
    found = []
    for label, start in starts:
        if isinstance(start, np.ndarray):
            m = cp.solve(x0=start, on_iterate=on_iterate)
        else:
            m = cp.solve(init=start, on_iterate=on_iterate)
        record(label, problem.samples, m, cp.build_s if len(log) == first else 0.0)
        found.append((label, m))

    up = None
    n_up = 2 * problem.samples - 1
    if resolution_check and n_up <= UP_MAX_SAMPLES and checks_resolution(problem):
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
