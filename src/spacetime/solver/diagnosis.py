"""Why a solve failed, in the scene's words, and what to try next.

Reads the solver's return status and the least-violating iterate: which terms stay violated at which
times, whether IPOPT's restoration phase failed (it could not even find a point that violates the
constraints less), which bounds and inequality constraints are active (pressed against their limit),
and turns that into a next step a user can take.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ..motion import Motion

if TYPE_CHECKING:
    from .solve import CompiledProblem

ACTIVE_TOL = 1e-6


def _spans(times: list[float]) -> list[list[float]]:
    """Sorted times grouped into contiguous runs [t_first, t_last]."""
    ts = sorted(set(times))
    if not ts:
        return []
    gaps = np.diff(ts)
    step = np.median(gaps) if len(gaps) else 0.0
    out = [[ts[0], ts[0]]]
    for a, b in zip(ts[:-1], ts[1:]):
        if b - a > 1.5 * step + 1e-12:
            out.append([b, b])
        else:
            out[-1][1] = b
    return out


def _fmt_spans(spans: list[list[float]]) -> str:
    parts = [f"t = {a:.3g} s" if abs(b - a) < 1e-12 else f"t = {a:.3g}..{b:.3g} s" for a, b in spans[:3]]
    return ", ".join(parts) + (" and more" if len(spans) > 3 else "")


def active_constraints(cp: "CompiledProblem", x: np.ndarray) -> dict[str, dict]:
    """Bounds and inequality rows at their limit at ``x``: term -> {count, of, spans}."""
    tr, nlp = cp.tr, cp._nlp
    lbx, ubx, lbg, ubg = cp.current_bounds()
    times = tr.times_of(x)
    found: dict[str, list[float]] = {}
    total: dict[str, int] = {}
    fixed = lbx == ubx  # fixed coefficients (adaptive refinement) are not limits anyone chose
    for k in np.nonzero((np.isfinite(lbx) | np.isfinite(ubx)) & ~fixed)[0]:
        term = str(tr.x_term[k])
        total[term] = total.get(term, 0) + 1
        tol = ACTIVE_TOL * (1 + max(abs(lbx[k]) if np.isfinite(lbx[k]) else 0, abs(ubx[k]) if np.isfinite(ubx[k]) else 0))
        if x[k] - lbx[k] <= tol or ubx[k] - x[k] <= tol:
            found.setdefault(term, []).append(float(times[tr.x_stage[k]]))
    g = np.asarray(cp._g(x)).ravel()
    ineq = lbg < ubg
    stretch = times[-1] / tr.times[-1]
    for k in np.nonzero(ineq)[0]:
        term = str(nlp["g_term"][k])
        total[term] = total.get(term, 0) + 1
        tol = ACTIVE_TOL * (1 + max(abs(lbg[k]) if np.isfinite(lbg[k]) else 0, abs(ubg[k]) if np.isfinite(ubg[k]) else 0))
        if g[k] - lbg[k] <= tol or ubg[k] - g[k] <= tol:
            found.setdefault(term, []).append(float(nlp["g_time"][k] * stretch))
    return {t: {"count": len(ts), "of": total[t], "spans": _spans(ts)} for t, ts in found.items()}


def diagnose(cp: "CompiledProblem", x: np.ndarray, motion: Motion, stats: dict) -> dict:
    """A plain-data diagnosis of a failed solve, with a one-paragraph ``hint``."""
    rs = str(stats.get("return_status", ""))
    restoration_failed = "Restoration_Failed" in rs or "restoration" in rs.lower()
    infeasible_detected = "Infeasible_Problem_Detected" in rs
    by_term: dict[str, dict] = {}
    for v in motion.violations:
        d = by_term.setdefault(v.term, {"worst": 0.0, "times": []})
        d["worst"] = max(d["worst"], v.value)
        d["times"].append(v.time)
    violated = {t: {"worst": d["worst"], "spans": _spans(d["times"]), "count": len(d["times"])}
                for t, d in sorted(by_term.items(), key=lambda kv: -kv[1]["worst"])}
    active = active_constraints(cp, x)
    problem = cp.problem
    kinds = {t.name: t.kind for t in problem.terms}
    kinds["dynamics"] = "dynamics"
    kinds["duration"] = "duration"

    hints: list[str] = []
    overdetermined = _too_few_degrees_of_freedom(cp)
    if overdetermined:
        hints.append(overdetermined)
    if motion.status == "iteration_limit":
        hints.append(f"the solver stopped after {motion.solver.iterations} iterations while still improving: "
                     "raise [solver] max_iter, or start closer to the answer (--continuation on, or "
                     "--init a previous motion.json)")
    if restoration_failed:
        hints.append("IPOPT's restoration phase failed: it could not find any nearby point that violates "
                     "the constraints less, which usually means the constraints contradict each other "
                     "near this start, or the start is far from every feasible motion")
    elif infeasible_detected:
        hints.append("IPOPT concluded the constraints are locally infeasible")
    if violated:
        parts = [f"{t!r} ({kinds.get(t, kinds.get(t.split(': ')[0], '?'))}) at {_fmt_spans(d['spans'])} by up to {d['worst']:.2g}"
                 for t, d in list(violated.items())[:3]]
        hints.append("still violated: " + "; ".join(parts))
    limits = [t for t, a in active.items() if kinds.get(t) in ("force_bound", "duration")]
    weak = _too_weak_to_stand(cp)
    for t in weak:
        hints.append(f"{t!r} is below the force that merely holds the character still against gravity along "
                     "the straight-line path: no duration can fix that; raise the limit")
    for t in [t for t in limits if t not in weak]:
        a = active[t]
        frac = a["count"] / max(a["of"], 1)
        if kinds[t] == "duration":
            hints.append(f"the duration is pressed against its bound: widen [time] duration {{min, max}}")
        else:
            hints.append(f"the limit {t!r} is active on {100 * frac:.0f}% of its samples "
                         f"({_fmt_spans(a['spans'])}): the motion needs more force than it allows; raise it, "
                         "lengthen the duration, or let the duration float ([time] duration = {min, max})")
    obstacles = [t for t in violated if kinds.get(t) == "keep_out"]
    if obstacles:
        hints.append(f"the path still passes through {', '.join(repr(o) for o in obstacles)}: start from a "
                     "guess that goes around it (--init a motion.json, or user-given arrays), or solve "
                     "coarse-to-fine (--continuation on)")
    if "dynamics" in violated and not limits and not restoration_failed:
        hints.append("the motion cannot obey Newton's laws as posed: check that the goals can be reached in "
                     "the given time, or try --continuation on / --init static")
    if not hints:
        hints.append(f"the solver returned {rs!r}; try --continuation on, another --init, or --solver sqp")
    elif overdetermined:  # the other hints describe a solve that could not have succeeded anyway
        hints = [overdetermined]
    return {
        "status": motion.status,
        "return_status": rs,
        "restoration_failed": bool(restoration_failed),
        "violated": violated,
        "active": active,
        "hint": ". ".join(h[0].upper() + h[1:] for h in hints) + ".",
    }


def _too_few_degrees_of_freedom(cp: "CompiledProblem") -> str | None:
    """More equality rows than free unknowns: no solver can meet them (IPOPT stops at once with
    Not_Enough_Degrees_Of_Freedom). Says which terms hold the rows and, in a reduced basis, what to change."""
    tr, nlp = cp.tr, cp._nlp
    lbx, ubx, lbg, ubg = cp.current_bounds()
    eq = np.asarray(lbg) == np.asarray(ubg)
    free = int(np.sum(np.asarray(lbx) < np.asarray(ubx)))
    if int(eq.sum()) <= free:
        return None
    terms, counts = np.unique(np.asarray(nlp["g_term"])[eq].astype(str), return_counts=True)
    top = ", ".join(f"'{t}' {c}" for c, t in sorted(zip(counts.tolist(), terms.tolist()), reverse=True)[:3])
    msg = (f"the NLP has {int(eq.sum())} equality rows for {free} free unknowns ({top} rows): it is "
           "over-determined before any solver runs")
    bq, bu = tr.basis_q, tr.basis_u
    if not bq.is_identity and bu.is_identity:
        msg += (f"; positions in the {bq.basis.type} basis ({bq.size} coefficients per DOF) with forces on the samples "
                "keep every sample's Newtonian rows of the DOFs no force drives: pose the forces in the same "
                f"basis ([basis] forces = \"{bq.basis.type}\", weak Newtonian rows), or use more "
                "coefficients, or the samples basis")
    elif not bq.is_identity:
        msg += f"; use more coefficients in the {bq.basis.type} basis, or the samples basis"
    return msg


def _too_weak_to_stand(cp: "CompiledProblem") -> list[str]:
    """Force limits smaller than the static balancing force on the default poses (cannot even hover)."""
    from ..terms.library import ForceBound
    from ..transcription.guess import balancing_forces, root_targets

    tr = cp.tr
    bounds = [g for g in cp.problem.goals if isinstance(g, ForceBound) and g.max is not None and not g.is_soft]
    if not bounds:
        return []
    try:
        Q, _ = tr.model.default_guess(tr.times, root_targets(tr))
        U = balancing_forces(tr, Q)
    except Exception:  # a model without a usable residual: no opinion
        return []
    out = []
    for g in bounds:
        cols = tr._channel_cols[g.force]
        if np.min(np.linalg.norm(U[:, cols], axis=1)) > g.max * (1 + 1e-9):
            out.append(g.name)
    return out
