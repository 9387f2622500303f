"""Adaptive refinement in the wavelet basis: start coarse, add detail coefficients only where needed.

As Liu, Gortler & Cohen (1994) did: solve with the coarse levels only, then ask every left-out detail
coefficient how much it would improve the solution, switch on those that matter, and re-solve warm
(the previous solution is exactly a point of the larger space: the new details start at zero).

The indicator of a left-out coefficient c_k (held at 0) is the decrease a Newton step on it alone would
bring to the Lagrangian, d_k = g_k^2 / (2 H_kk), with g = grad_x L and H = hess_x L at the solution,
L = f + lam_g . g. It is large where the objective wants more freedom and where a constraint (a
Newtonian residual, an obstacle) is pressing, which is exactly "where the residual or the objective
needs them". A coefficient is switched on when d_k exceeds ``rel_tol`` times the objective; refinement
goes one level deeper per round and stops when nothing is left to gain.

The NLP holds the levels in use and the next one; left-out coefficients are fixed (lbx = ubx = 0), which
IPOPT removes from its unknowns, so a round costs a solve, and a rebuild only when refinement reaches the
deepest level the NLP holds. Positions must be in the wavelet basis;
the forces in samples (strong Newton) or derived (inverse dynamics).
"""

from __future__ import annotations

from dataclasses import replace

import casadi as ca
import numpy as np

from ..errors import SceneError
from ..motion import Motion
from ..problem import Problem
from .backends import SolverOptions
from .compiled import CompiledProblem
from .context import Request, SolveContext
from .continuation import retry_other_mu
from .settings import DEFAULT, StrategySettings


def _sensitivity(cp: CompiledProblem) -> ca.Function:
    """(x, lam_g) -> (grad_x L, diag hess_x L) for the compiled NLP."""
    nlp = cp.nlp
    lam = ca.MX.sym("lam", nlp["g"].shape[0])
    L = nlp["f"] + ca.dot(lam, nlp["g"]) if nlp["g"].shape[0] else nlp["f"]
    H, grad = ca.hessian(L, nlp["x"])
    return ca.Function("sens", [nlp["x"], lam], [grad, ca.diag(H)])


def _transfer(x_old: np.ndarray, old, new) -> np.ndarray:
    """Unknowns of a shallower hierarchy in a deeper one: shared functions keep their coefficients
    (coarse levels first, so they are the leading ones), new details start at zero."""
    x = new.pack(*old.values(x_old), duration=old.duration_of(x_old) if old.free_time else None)
    m = old.q_idx.shape[0]
    x[new.q_idx[:m]] = x_old[old.q_idx]
    x[new.q_idx[m:]] = 0.0
    return x


class Adaptive:
    """The strategy (``context.Strategy``): ``solve(..., adaptive=True)``."""

    name = "adaptive"

    def applies(self, problem, request: Request, settings: StrategySettings = DEFAULT) -> bool:
        return isinstance(problem, Problem) and request.x0 is None and bool(request.adaptive)

    def run(self, ctx: SolveContext) -> Motion:
        s = ctx.settings.adaptive
        return _adaptive(ctx, s.start_level, s.rel_tol, s.max_rounds)


def solve_adaptive(problem: Problem, options: SolverOptions | None = None, *, init=None, on_iterate=None,
                   settings: StrategySettings = DEFAULT) -> Motion:
    """The strategy on its own, outside ``solve()``; the motion carries its ``solve_log``."""
    ctx = SolveContext(problem, options or SolverOptions(), Request(init=init, adaptive=True), on_iterate, settings)
    m = Adaptive().run(ctx)
    m.solve_log = list(ctx.log)
    return m


def _adaptive(ctx: SolveContext, start_level: int, rel_tol: float, max_rounds: int) -> Motion:
    """Solve in the wavelet basis with as few detail coefficients as the motion needs (module docstring); every
    round is one record in ``ctx.log`` (strategy ``"adaptive"``), and ``motion.basis["coefficients_used"]``
    says how many coefficients (per DOF group) the final motion uses."""
    from ..transcription.guess import make_guess

    problem, options, init, on_iterate = ctx.problem, ctx.options, ctx.request.init, ctx.on_iterate
    if problem.basis.type != "wavelet":
        raise SceneError("basis.type", "'wavelet' for adaptive refinement", problem.basis.type)
    if not (problem.force_basis.is_samples or problem.force_basis.is_derived):
        raise SceneError("basis.forces", "'samples' or 'derived' with adaptive refinement", problem.force_basis.type)
    full = problem.basis.resolved(problem.samples)
    L_full = full.levels

    def build(level: int):
        cp = CompiledProblem(problem.with_basis(replace(full, levels=level)), options)
        return cp, _sensitivity(cp)

    # Start no coarser than the equality goals allow (fewer coefficients than goals is infeasible);
    # counting them needs only a transcription, not a compiled solver.
    from ..transcription import transcribe

    probe = transcribe(problem.with_basis(replace(full, levels=0))).nlp()
    n_eq = int(np.sum((probe["lbg"] == probe["ubg"]) & (probe["g_term"] != "dynamics")))
    nq = problem.character.nq
    while start_level < L_full and (full.coarse * 2**start_level + 3) * nq < n_eq + nq:
        start_level += 1  # level <= l holds coarse * 2**l + 3 functions
    cp, sens = build(min(start_level + 1, L_full))
    levels_of = lambda c: c.tr.basis_q.levels  # noqa: E731
    tr = cp.tr
    active = levels_of(cp) <= start_level
    x = make_guess(tr, init)
    rounds = []
    motion = None
    for r in range(max_rounds):
        tr, nlp = cp.tr, cp.nlp
        idx, levels = tr.q_idx, levels_of(cp)
        lbx, ubx = tr.lbx.copy(), tr.ubx.copy()
        off = idx[~active].ravel()
        lbx[off] = ubx[off] = 0.0
        x = np.asarray(x, float).copy()
        x[off] = 0.0
        first = cp.solve(x0=x, lbx=lbx, ubx=ubx, on_iterate=on_iterate)
        x_r = x  # (bound by value for the retry)
        # as in continuation: a round that fails is retried once with the other barrier update
        motion, alt, _, _ = retry_other_mu(cp, first, lambda c: c.solve(x0=x_r, lbx=lbx, ubx=ubx, on_iterate=on_iterate),
                                           default_mu="monotone")
        last = alt.last if motion is not first else cp.last
        x = last["x"]
        lam_g = last["lam_g"] if last["lam_g"] is not None else np.zeros(len(nlp["lbg"]))
        g, hd = (np.asarray(a).ravel() for a in sens(x, lam_g))
        gain = np.sum(g[idx] ** 2 / (2 * np.maximum(np.abs(hd[idx]), 1e-12)), axis=1)  # per coefficient
        deepest = int(levels[active].max())
        candidates = ~active & (levels <= deepest + 1)
        threshold = rel_tol * max(abs(motion.objective), 1.0)
        switch = candidates & (gain > threshold)
        rounds.append(ctx.record("adaptive", f"round {r}", problem.n, motion, cp, details={
            "coefficients": int(active.sum()), "levels_in_nlp": int(levels.max()),
            "max_gain_left": float(gain[~active].max(initial=0.0)), "added": int(switch.sum())}))
        if not switch.any():
            break
        active = active | switch
        deepest = int(levels[active].max())
        if deepest + 1 > levels.max() and levels.max() < L_full:  # the next level is not in the NLP yet
            old = cp.tr
            cp, sens = build(deepest + 1)
            x = _transfer(x, old, cp.tr)
            grown = np.zeros(cp.tr.q_idx.shape[0], bool)
            grown[: len(active)] = active
            active = grown
    assert motion is not None
    tr = cp.tr
    full_size = full.size(problem.samples) * tr.nq
    used_q = int(active.sum()) * tr.nq
    used = used_q + int(tr.u_idx.size) + (1 if tr.free_time else 0)
    if motion.basis is None:
        motion.basis = tr.basis_report()
    rep = motion.basis
    rep["q"] = full.describe()
    rep["coefficients"]["q"] = full_size
    rep["unknowns"] = full_size + int(tr.u_idx.size) + (1 if tr.free_time else 0)
    rep["coefficients_used"] = {"q": used_q, "forces": int(tr.u_idx.size)}
    rep["unknowns_used"] = used
    rep["levels_used"] = sorted({int(v) for v in levels_of(cp)[active]})
    ctx.choose(motion, "adaptive", rounds[0])
    return motion
