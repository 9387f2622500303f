"""Iterate to Motion: turn a vector of unknowns of a transcription into a Motion with its report."""

from __future__ import annotations

import numpy as np

from ..hints import Hint, word
from ..motion import ARTICULATED_KEYS, REPORT_TOL, Motion, SolverInfo, Violation
from ..sections import Articulated
from ..transcription.nlp import Transcription
from .active import NEAR_LIMIT, active_set


def to_motion(tr: Transcription, nlp: dict, x: np.ndarray, g: np.ndarray, status: str, info: SolverInfo,
              bounds=None) -> Motion:
    """The Motion of unknowns ``x`` (with rows ``g = g(x)``) of ``tr``'s NLP under ``bounds`` (lbx, ubx, lbg,
    ubg; None: the NLP's own): trajectory, forces, body poses, objective by term, violations by (term,
    time); an articulated figure's section (``Model.motion_extra``'s table: ``Motion.articulated``, its other keys
    ``Motion.extra``); when not optimal, the terms near their limits (``Motion.active_bounds``); in a reduced
    basis the basis report (``Motion.basis``), with a hint when weak Newtonian rows leave the motion far from
    Newton pointwise; with a free final time the duration found (``Motion.free_duration``); with free
    contact times the switch times found (``Motion.switch_times``)."""
    Q, U = tr.values(x)
    forces = tr.forces_of(U)
    viols, max_v = violations(g, nlp, x, tr, bounds)
    costs = np.asarray(nlp["costs"](x)).ravel()
    poses = tr.model.body_poses(Q)
    extra: dict = dict(tr.model.motion_extra(Q, U, tr.times_of(x)))
    found = {k: extra.pop(k) for k in ARTICULATED_KEYS if k in extra}
    sections: dict = {"articulated": Articulated.of(found) if found else None, "hints": []}
    extra.update(tr.motion_extra(x))  # a transcription's own keys (a collocation's velocity states)
    if status != "optimal":
        sections["active_bounds"] = active_bounds(tr, nlp, x, g, bounds)
    if not (tr.basis_q.is_identity and tr.basis_u.is_identity):
        rep = tr.basis_report()
        if not (tr.basis_u.is_identity or tr.basis_u.is_derived):  # weak Newton: how far from pointwise the motion is
            r = float(np.max(np.abs(tr.pointwise_residual(x)), initial=0.0))
            rep["pointwise_newton_residual"] = r
            F = np.nanmax(np.abs(np.concatenate([f.ravel() for f in forces.values()])), initial=0.0)
            if r > 1e-3 * max(F, 1.0):
                h = Hint("weak_newton", {"basis": tr.basis_u.basis.type, "residual": r, "forces": float(F),
                                         "fully_actuated": tr.nu == tr.nq})
                sections["hints"] = [h]
                sections["hint"] = word(h)
        sections["basis"] = rep
    if tr.free_time:
        sections["free_duration"] = float(tr.duration_of(x))
    if tr.switching:
        sections["switch_times"] = switch_times(tr, x)
    return Motion(
        status=status,
        times=tr.times_of(x),
        dofs=list(tr.problem.character.dof_names),
        q=Q,
        forces=forces,
        bodies={b: {"position": p, "orientation": o} for b, (p, o) in poses.items()},
        objective=float(np.sum(costs)),
        objective_terms={nm: float(c) for nm, c in zip(nlp["cost_names"], costs)},
        max_violation=float(max_v),
        violations=viols[:200],
        solver=info,
        scene=_scene_found(tr, x),
        extra=extra,
        **sections,
    )


def _scene_found(tr: Transcription, x: np.ndarray) -> dict:
    """The problem's scene table; with free contact times every free end's guess is the time found (a
    re-solve of the motion's scene starts there; the viewer and the report draw the phases there)."""
    d = tr.problem.describe()
    if not tr.switching:
        return d
    found = {(sw.min, sw.max): float(t) for sw, t in zip(tr.grid.switches, tr.switches_of(x))}

    def end(e):
        if isinstance(e, dict) and (e.get("min"), e.get("max")) in found:
            return {"min": e["min"], "max": e["max"], "guess": found[(e["min"], e["max"])]}
        return [end(y) for y in e] if isinstance(e, list) else e

    for c in d.get("constraint", []):
        if "during" in c:
            c["during"] = end(c["during"])
    return d


def switch_times(tr: Transcription, x: np.ndarray) -> list[dict]:
    """The free switch times of ``x``: one table per switch, {time, min, max, contacts} (the contacts whose
    phases end or begin there), in time order."""
    from ..terms.timing import FreePhases

    out = []
    for sw, t in zip(tr.grid.switches, tr.switches_of(x)):
        names = [g.name for g in tr.problem.goals if isinstance(g.when, FreePhases)
                 and any(e.key == sw.key for e in g.when.switches)]
        out.append({"time": float(t), "min": sw.min, "max": sw.max, "contacts": names})
    return out


def active_bounds(tr: Transcription, nlp: dict, x: np.ndarray, g: np.ndarray, bounds=None) -> dict[str, dict[str, int]]:
    """Terms within 1% (``active.NEAR_LIMIT``) of a limit, and at how many of their times: when a solve fails
    these are the usual suspects (a thrust limit active everywhere, a joint at its stop)."""
    bounds = bounds or (tr.lbx, tr.ubx, nlp["lbg"], nlp["ubg"])
    return {t: {"active": len(set(a.active_times)), "of": len(a.times)}
            for t, a in active_set(tr, nlp, x, g, bounds, NEAR_LIMIT).items()}


def violations(g, nlp, x, tr: Transcription, bounds=None, tol: float = REPORT_TOL) -> tuple[list[Violation], float]:
    """The (term, time) pairs violated by more than ``tol``, worst first, and the largest violation
    (in the seed's units: scaled rows are divided back)."""
    lbx, ubx, lbg, ubg = bounds or (tr.lbx, tr.ubx, nlp["lbg"], nlp["ubg"])
    times = tr.times_of(x)
    stretch = times[-1] / tr.times[-1]  # instants move with a free duration
    row = np.maximum(np.maximum(lbg - g, g - ubg), 0.0) / tr.row_scale(x) if len(g) else np.zeros(0)
    xv = np.maximum(np.maximum(lbx - x, x - ubx), 0.0)
    worst_all = max(float(row.max(initial=0.0)), float(xv.max(initial=0.0)))
    worst: dict[tuple[str, float], float] = {}
    warp = (lambda t: float(np.interp(t, tr.times, times))) if tr.switching else (lambda t: float(t * stretch))
    for k in np.nonzero(row > tol)[0]:  # (free switch times move the samples: the grid's warp, linear between them)
        key = (str(nlp["g_term"][k]), round(warp(nlp["g_time"][k]), 9))
        worst[key] = max(worst.get(key, 0.0), float(row[k]))
    for k in np.nonzero(xv > tol)[0]:
        key = (str(tr.x_term[k]), round(float(times[tr.x_stage[k]]), 9))
        worst[key] = max(worst.get(key, 0.0), float(xv[k]))
    out = [Violation(t, tm, v) for (t, tm), v in worst.items()]
    out.sort(key=lambda v: -v.value)
    return out, worst_all
