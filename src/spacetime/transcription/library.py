"""Compiling the library's terms (``spacetime.terms.library``: point goals, force bounds, effort, smoothness,
duration) into rows, bounds and costs; registered in ``transcription.compilers`` like every other term.

Point goals (position, velocity, keep-out) are posed on the world position p(q) of a body point: at an
instant, interpolated linearly between its two samples (``instant_weights``); over an interval, on every
sample of it. A velocity is the backward difference (p_i - p_{i-1}) / h_{i-1}. Effort is the quadrature of
|F|^2 over the interior samples (the model's ``effort_of``), smoothness sum_k |F_{k+1} - F_k|^2 / (t_{k+1} - t_k),
duration the duration T. Per-component force bounds of a hard goal are bounds on the force unknowns (rows
on the samples in a reduced force basis, where a coefficient bound is not a value bound).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Sequence

import casadi as ca
import numpy as np

from ..terms.library import Duration, Effort, ForceBound, KeepOut, Position, Smoothness, Velocity
from ..terms.timing import At, instant_weights, samples_in
from .compilers import register_cost_compiler, register_goal_compiler
from .rows import Rows, rows_of

if TYPE_CHECKING:
    from .nlp import Transcription


def points(tr: "Transcription", body, point, samples: Sequence[int]) -> ca.MX:
    """World positions (dim x len(samples)) of a body point on the given samples."""
    return tr.model.points(tr.Q[:, list(samples)], body, point)


def point_at(tr: "Transcription", body, point, t: float) -> ca.MX:
    """World position of a body point at time t (linear between its two samples)."""
    wts = instant_weights(t, tr.times)
    P = points(tr, body, point, [i for i, _ in wts])
    if len(wts) == 1 and wts[0][1] == 1.0:
        return P  # on a sample: nothing to interpolate (no MX product to build)
    return P @ ca.DM([wk for _, wk in wts])


def velocity_at(tr: "Transcription", body, point, t: float) -> tuple[ca.MX, int]:
    """The backward-difference velocity of a body point at time t, and the sample it is posed on."""
    i = tr.grid.velocity_sample(t)
    p = points(tr, body, point, [i - 1, i])
    return (p[:, 1] - p[:, 0]) / tr.step_of(i - 1), i


def _point_goal(tr: "Transcription", goal: Position | Velocity | KeepOut) -> list[Rows]:
    blocks: list[Rows] = []

    def block(expr, lb, ub, times, stages):
        blocks.append(rows_of(goal.name, expr, lb, ub, times, stages))

    target = ca.DM(goal.center if isinstance(goal, KeepOut) else goal.value) if not tr.parametric \
        else tr.parameter(goal.name, "center" if isinstance(goal, KeepOut) else "value",
                          goal.center if isinstance(goal, KeepOut) else goal.value)
    if isinstance(goal.when, At):
        t = goal.when.time(tr.problem.duration)
        if isinstance(goal, Velocity):
            v, st = velocity_at(tr, goal.body, goal.point, t)
            block(v - target, 0.0, 0.0, [t], [st])
            return blocks
        P = point_at(tr, goal.body, goal.point, t)
        times, stages = [t], [max(i for i, _ in instant_weights(t, tr.times))]
    else:
        idx = samples_in(goal.when, tr.times)
        if not idx:
            return blocks
        if isinstance(goal, Velocity) and tr.weak(goal):
            # reduced position basis: weak rows on the intervals [i - 1, i] the velocities are taken on
            ends = sorted({max(i, 1) for i in idx})
            V = tr.divided(points(tr, goal.body, goal.point, ends)
                           - points(tr, goal.body, goal.point, [e - 1 for e in ends]), [e - 1 for e in ends])
            blocks.append(tr.weak_block(goal, V - ca.repmat(target, 1, len(ends)), ends, True))
            return blocks
        if isinstance(goal, Velocity):
            a = np.array([0 if i == 0 else i - 1 for i in idx])
            b = np.array([1 if i == 0 else i for i in idx])
            cols = sorted(set(a) | set(b))
            P = points(tr, goal.body, goal.point, cols)
            pos = {c: j for j, c in enumerate(cols)}
            V = tr.divided(P[:, [pos[i] for i in b]] - P[:, [pos[i] for i in a]], a)
            block(ca.vec(V - ca.repmat(target, 1, len(idx))), 0.0, 0.0, tr.times[idx], np.maximum(idx, 1))
            return blocks
        P = points(tr, goal.body, goal.point, idx)
        times, stages = tr.times[idx], idx
    D = P - ca.repmat(target, 1, len(times))
    if isinstance(goal, KeepOut):
        block(ca.sum1(D * D).T, goal.radius**2, np.inf, times, stages)
    elif not isinstance(goal.when, At) and tr.weak(goal):
        blocks.append(tr.weak_block(goal, D, stages, False))
    else:
        block(D if D.shape[1] == 1 else ca.vec(D), 0.0, 0.0, times, stages)
    return blocks


def _box_of(goal: ForceBound, dim: int) -> tuple[np.ndarray, np.ndarray]:
    lo = np.full(dim, -np.inf) if goal.lower is None else np.asarray(goal.lower, float)
    hi = np.full(dim, np.inf) if goal.upper is None else np.asarray(goal.upper, float)
    if goal.form == "box" and goal.max is not None:
        lo, hi = np.maximum(lo, -goal.max), np.minimum(hi, goal.max)
    return lo, hi


def _bound_force(tr: "Transcription", goal: ForceBound) -> list[Rows]:
    """A hard force bound's per-component box: bounds on the force unknowns (rows on the samples in a
    reduced force basis: bounds on coefficients are not bounds on values in every basis)."""
    idx = samples_in(goal.when, tr.times, 1, tr.n - 2)
    if not idx:
        return []
    lo, hi = _box_of(goal, len(tr.layout.channel_cols[goal.force]))
    if not tr.basis_u.is_identity:
        Fm = tr.channel(goal.force, idx)
        return [rows_of(goal.name, Fm[j, :].T, lo[j], hi[j], tr.times[idx], idx)
                for j in range(Fm.shape[0]) if np.isfinite(lo[j]) or np.isfinite(hi[j])]
    ix = tr.force_unknowns(goal.force, idx)
    tr.lbx[ix] = np.maximum(tr.lbx[ix], lo)
    tr.ubx[ix] = np.minimum(tr.ubx[ix], hi)
    tr.x_term[ix] = goal.name
    return []


def _force_bound(tr: "Transcription", goal: ForceBound) -> list[Rows]:
    blocks = [] if goal.is_soft else _bound_force(tr, goal)
    idx = samples_in(goal.when, tr.times, 1, tr.n - 2)
    if idx and goal.form == "squared" and goal.max is not None:
        Fm = tr.channel(goal.force, idx)
        blocks.append(rows_of(goal.name, ca.sum1(Fm * Fm).T, -np.inf, goal.max**2, tr.times[idx], idx))
    return blocks


def _soft_box_penalty(tr: "Transcription", goal: ForceBound):
    """A soft force bound's per-component box: the squared violations (None when it has no box)."""
    if not (goal.lower is not None or goal.upper is not None or goal.form == "box"):
        return None
    idx = samples_in(goal.when, tr.times, 1, tr.n - 2)
    if not idx:
        return 0
    Fm = tr.channel(goal.force, idx)
    lo, hi = _box_of(goal, Fm.shape[0])
    if not tr.uniform:  # each sample weighs its step (the caller's dt is 1 on a refined grid)
        wr = ca.sqrt(tr.grid.weight_row(idx)) if tr.grid.H is not None else ca.DM(np.sqrt(tr.weights(idx))).T
        Fm = Fm * ca.repmat(wr, Fm.shape[0], 1)
        lo_row = [lo[j] * wr for j in range(Fm.shape[0])]
        hi_row = [hi[j] * wr for j in range(Fm.shape[0])]
    else:
        lo_row, hi_row = list(lo), list(hi)
    pen = 0
    for j in range(Fm.shape[0]):
        if np.isfinite(lo[j]):
            pen += ca.sumsqr(ca.fmax(lo_row[j] - Fm[j, :], 0))
        if np.isfinite(hi[j]):
            pen += ca.sumsqr(ca.fmax(Fm[j, :] - hi_row[j], 0))
    return pen


def _channels(tr: "Transcription", cost) -> list[str]:
    force = getattr(cost, "force", None)
    return [force] if force is not None else [c.name for c in tr.model.effort_channels]


def _effort(tr: "Transcription", cost: Effort):
    idx = samples_in(cost.when, tr.times, 1, tr.n - 2)
    if not idx:
        return 0
    return sum(tr.model.effort_of(tr.grid, nm, tr.channel(nm, idx), idx, tr.Q, tr.U) for nm in _channels(tr, cost))


def _smoothness(tr: "Transcription", cost: Smoothness):
    idx = samples_in(cost.when, tr.times, 1, tr.n - 2)
    val = 0
    for nm in _channels(tr, cost):
        if len(idx) > 1:
            Fm = tr.channel(nm, idx)
            if tr.uniform:
                val += tr.hs * ca.sumsqr((Fm[:, 1:] - Fm[:, :-1]) / tr.hs)
            elif tr.grid.H is not None:  # free switch times: the steps are symbolic
                dtab = tr.grid.time_row(idx[1:]) - tr.grid.time_row(idx[:-1])
                D = Fm[:, 1:] - Fm[:, :-1]
                val += ca.sum2(ca.sum1(D * D) / dtab)
            else:  # sum over consecutive samples of |dF|^2 / (t_b - t_a)
                dtab = tr.times[np.asarray(idx[1:])] - tr.times[np.asarray(idx[:-1])]
                D = Fm[:, 1:] - Fm[:, :-1]
                val += ca.mtimes(ca.sum1(D * D), ca.DM(1.0 / dtab))
    return val


def _duration(tr: "Transcription", cost: Duration):
    return tr.T  # time-optimal; with Effort, effort-plus-time (a constant when T is fixed)


for _cls in (Position, Velocity, KeepOut):
    register_goal_compiler(_cls, _point_goal)
register_goal_compiler(ForceBound, _force_bound, soft_penalty=_soft_box_penalty)
register_cost_compiler(Effort, _effort)
register_cost_compiler(Smoothness, _smoothness)
register_cost_compiler(Duration, _duration)
