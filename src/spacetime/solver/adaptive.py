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

The NLP is built once with every coefficient; left-out ones are fixed (lbx = ubx = 0), which IPOPT
removes from its unknowns, so each round costs only a solve. Positions must be in the wavelet basis;
the forces in samples (strong Newton) or derived (inverse dynamics).
"""

from __future__ import annotations

import time

import casadi as ca
import numpy as np

from ..errors import SceneError
from ..motion import Motion
from ..problem import Problem
from .backends import SolverOptions

START_LEVEL = 1   # levels 0..START_LEVEL are on from the start
REL_TOL = 1e-5    # switch a detail on when it promises more than this fraction of the objective
MAX_ROUNDS = 12


def solve_adaptive(problem: Problem, options: SolverOptions | None = None, *, init=None, on_iterate=None,
                   start_level: int = START_LEVEL, rel_tol: float = REL_TOL, max_rounds: int = MAX_ROUNDS) -> Motion:
    """Solve in the wavelet basis with as few detail coefficients as the motion needs.

    The Motion's extra["adaptive"] lists the rounds and extra["basis"]["coefficients_used"] how many
    coefficients (per DOF group) the final motion uses.
    """
    from ..transcription.guess import make_guess
    from .solve import CompiledProblem

    if problem.basis.type != "wavelet":
        raise SceneError("basis.type", "'wavelet' for adaptive refinement", problem.basis.type)
    if not (problem.force_basis.is_samples or problem.force_basis.is_derived):
        raise SceneError("basis.forces", "'samples' or 'derived' with adaptive refinement", problem.force_basis.type)
    t_all = time.perf_counter()
    cp = CompiledProblem(problem, options or SolverOptions())
    tr, nlp = cp.tr, cp._nlp
    levels = tr.basis_q.levels
    idx = tr.q_idx  # [mq, nq]
    # Start no coarser than the equality goals allow (fewer coefficients than goals is infeasible).
    n_eq = int(np.sum(nlp["lbg"] == nlp["ubg"]) - np.sum((nlp["g_term"] == "dynamics") & (nlp["lbg"] == nlp["ubg"])))
    while start_level < levels.max() and (levels <= start_level).sum() * tr.nq < n_eq + tr.nq:
        start_level += 1
    active = levels <= start_level
    lam = ca.MX.sym("lam", nlp["g"].shape[0])
    L = nlp["f"] + ca.dot(lam, nlp["g"]) if nlp["g"].shape[0] else nlp["f"]
    H, grad = ca.hessian(L, nlp["x"])
    sens = ca.Function("sens", [nlp["x"], lam], [grad, ca.diag(H)])

    x = make_guess(tr, init)
    rounds = []
    motion = None
    for r in range(max_rounds):
        lbx, ubx = tr.lbx.copy(), tr.ubx.copy()
        off = idx[~active].ravel()
        lbx[off] = ubx[off] = 0.0
        x = np.where(np.isin(np.arange(tr.nw), off), 0.0, x)
        motion = cp.solve(x0=x, lbx=lbx, ubx=ubx, on_iterate=on_iterate)
        x = cp.last["x"]
        lam_g = cp.last["lam_g"] if cp.last["lam_g"] is not None else np.zeros(len(nlp["lbg"]))
        g, hd = (np.asarray(a).ravel() for a in sens(x, lam_g))
        gain = np.sum(g[idx] ** 2 / (2 * np.maximum(np.abs(hd[idx]), 1e-12)), axis=1)  # per coefficient
        deepest = int(levels[active].max())
        candidates = ~active & (levels <= deepest + 1)
        threshold = rel_tol * max(abs(motion.objective), 1.0)
        switch = candidates & (gain > threshold)
        rounds.append({"round": r, "coefficients": int(active.sum()), "status": motion.status,
                       "objective": motion.objective, "iterations": motion.solver.iterations,
                       "max_gain_left": float(gain[~active].max(initial=0.0)), "added": int(switch.sum())})
        if not switch.any():
            # Nothing at the next level pays: look one level deeper only if something there is large.
            deeper = ~active & (gain > threshold)
            if not deeper.any():
                break
            switch = deeper & (levels <= int(levels[deeper].min()))
            rounds[-1]["added"] = int(switch.sum())
        active = active | switch
    assert motion is not None
    used_q = int(active.sum()) * tr.nq
    used = used_q + int(tr.u_idx.size) + (1 if tr.free_time else 0)
    rep = motion.extra.setdefault("basis", tr.basis_report())
    rep["coefficients_used"] = {"q": used_q, "forces": int(tr.u_idx.size)}
    rep["unknowns_used"] = used
    rep["levels_used"] = sorted({int(v) for v in levels[active]})
    motion.extra["adaptive"] = {"rounds": rounds, "total_s": time.perf_counter() - t_all,
                                "iterations": sum(r["iterations"] for r in rounds),
                                "coefficients_used": used_q, "of": int(idx.size)}
    return motion
