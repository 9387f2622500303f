"""Why a solve failed, in the scene's words, and what to try next.

Reads the solver's return status and the least-violating iterate: which terms stay violated at which
times, whether IPOPT's restoration phase failed (it could not even find a point that violates the
constraints less), which bounds and inequality constraints are active (pressed against their limit),
and turns that into next steps a user can take: hints as data (``spacetime.hints.Hint``), worded by
``spacetime.hints`` (the report) and stored with their words for readers of motion.json.
"""

from __future__ import annotations

import numpy as np

from ..hints import Hint, paragraph
from ..motion import Motion
from ..transcription.nlp import Transcription
from .active import AT_LIMIT, active_set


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


def active_constraints(tr: Transcription, nlp: dict, bounds, x: np.ndarray, g: np.ndarray) -> dict[str, dict]:
    """Bounds and inequality rows pressed against their limit at ``x`` (``active.AT_LIMIT``; ``g = g(x)``):
    term -> {count, of, spans}."""
    return {t: {"count": a.active_rows, "of": a.rows, "spans": _spans(a.active_times)}
            for t, a in active_set(tr, nlp, x, g, bounds, AT_LIMIT).items()}


def diagnose(tr: Transcription, nlp: dict, bounds, x: np.ndarray, g: np.ndarray, motion: Motion,
             stats: dict) -> dict:
    """A plain-data diagnosis of a failed solve of ``tr``'s NLP under ``bounds`` (lbx, ubx, lbg, ubg) that
    ended at ``x`` (rows ``g = g(x)``) with the solver's ``stats``, with a one-paragraph ``hint``."""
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
    active = active_constraints(tr, nlp, bounds, x, g)
    problem = tr.problem
    kinds = {t.name: t.kind for t in problem.terms}
    kinds["dynamics"] = "dynamics"
    kinds["duration"] = "duration"

    hints: list[Hint] = []
    overdetermined = _too_few_degrees_of_freedom(tr, nlp, bounds)
    if overdetermined:
        hints.append(overdetermined)
    if motion.status == "iteration_limit":
        hints.append(Hint("iteration_limit", {"iterations": motion.solver.iterations}))
    if restoration_failed:
        hints.append(Hint("restoration_failed"))
    elif infeasible_detected:
        hints.append(Hint("infeasible_detected"))
    if violated:
        hints.append(Hint("still_violated", {"terms": [
            {"term": t, "kind": kinds.get(t, kinds.get(t.split(": ")[0], "?")), "spans": d["spans"],
             "worst": d["worst"]} for t, d in list(violated.items())[:3]]}))
    limits = [t for t, a in active.items() if kinds.get(t) in ("force_bound", "duration")]
    weak = _too_weak_to_stand(tr)
    for t in weak:
        hints.append(Hint("too_weak_to_stand", {"term": t}))
    for t in [t for t in limits if t not in weak]:
        a = active[t]
        if kinds[t] == "duration":
            hints.append(Hint("duration_at_bound"))
        else:
            hints.append(Hint("force_limit_active", {"term": t, "percent": 100 * a["count"] / max(a["of"], 1),
                                                     "spans": a["spans"]}))
    obstacles = [t for t in violated if kinds.get(t) == "keep_out"]
    if obstacles:
        hints.append(Hint("through_obstacle", {"terms": obstacles}))
    if "dynamics" in violated and not limits and not restoration_failed:
        hints.append(Hint("dynamics_violated"))
    if not hints:
        hints.append(Hint("solver_failed", {"return_status": rs}))
    elif overdetermined:  # the other hints describe a solve that could not have succeeded anyway
        hints = [overdetermined]
    return {
        "status": motion.status,
        "return_status": rs,
        "restoration_failed": bool(restoration_failed),
        "violated": violated,
        "active": active,
        "hints": [h.to_dict() for h in hints],
        "hint": paragraph(hints),  # (the hints in words, for readers of motion.json without spacetime.hints)
    }


def _too_few_degrees_of_freedom(tr: Transcription, nlp: dict, bounds) -> Hint | None:
    """More equality rows than free unknowns: no solver can meet them (IPOPT stops at once with
    Not_Enough_Degrees_Of_Freedom). Says which terms hold the rows and the position basis, if reduced."""
    lbx, ubx, lbg, ubg = bounds
    eq = np.asarray(lbg) == np.asarray(ubg)
    free = int(np.sum(np.asarray(lbx) < np.asarray(ubx)))
    if int(eq.sum()) <= free:
        return None
    terms, counts = np.unique(np.asarray(nlp["g_term"])[eq].astype(str), return_counts=True)
    top = [(t, c) for c, t in sorted(zip(counts.tolist(), terms.tolist()), reverse=True)[:3]]
    bq, bu = tr.basis_q, tr.basis_u
    return Hint("overdetermined", {"rows": int(eq.sum()), "free": free, "top": top,
                                   "basis": None if bq.is_identity else bq.basis.type, "size": int(bq.size),
                                   "forces_on_samples": bool(bu.is_identity)})


def _too_weak_to_stand(tr: Transcription) -> list[str]:
    """Force limits smaller than the static balancing force on the default poses (cannot even hover)."""
    from ..terms.library import ForceBound
    from ..transcription.guess import balancing_forces, root_targets

    bounds = [g for g in tr.problem.goals if isinstance(g, ForceBound) and g.max is not None and not g.is_soft]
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
