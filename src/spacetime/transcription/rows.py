"""Constraint rows: the rows a term poses (with the term and time they report under), the Newtonian rows of
the dynamics, and weak rows for reduced bases.

Newtonian rows: the model's residual r(q_{i-1}, q_i, q_{i+1}, u_i) on every interior sample, mapped over the
horizon and posed multiplied by the base grid's h^2 (so they are O(1) in metres rather than O(1/h^2) in
newtons; a refined grid keeps the base h^2, so that its fine stretches' rows are not scaled down by their own
steps); reported violations are divided back. When the forces are in a reduced basis the rows cannot all
hold pointwise (more rows than force unknowns), so they are posed weakly: R W = 0 with W the
column-normalized force basis (quadrature-weighted on a refined grid), or for wavelet forces the B-splines
of its finest level (``Formulation.weak_newton_finest``: the same span, local functions). Derived forces
(``basis.forces = "derived"``) solve the rows: u = -J^-1 r(q, 0) with J = dr/du. Models with constrained
coordinates add their per-sample rows (unit quaternions).

Weak rows of a reduced position basis: a hard goal's per-sample equality rows R tested against the
finest-level B-splines active on each run of its samples (``basis.weak_test``), as many rows as the basis
has coefficients there.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Sequence

import casadi as ca
import numpy as np
import scipy.sparse as sp

from ..terms.base import Goal
from .basis import finest_centers, finest_space, to_dm, weak_test
from .models import Step

if TYPE_CHECKING:
    from .nlp import Transcription

DYNAMICS = "dynamics"
MANIFOLD = "unit quaternions"


@dataclass
class Rows:
    """Constraint rows lb <= expr <= ub, reported under ``term`` at ``times``, ordered by ``stages``."""

    expr: ca.MX
    lb: np.ndarray
    ub: np.ndarray
    term: str
    times: np.ndarray
    stages: np.ndarray
    scale: float = 1.0  # rows are posed as scale * residual
    scale_h2: bool = False  # the scale is h^2 with h free: rescale by (h / h_nominal)^2 when reporting


def rows_of(term: str, expr, lb, ub, times, stages) -> Rows:
    """Rows of ``expr`` (m rows) with scalar or per-row bounds; ``times`` and ``stages`` per column of the
    term's samples (each repeated for the m / len(times) rows of its column)."""
    m = expr.shape[0]
    times = np.asarray(times, float)
    rep = m // max(len(times), 1)
    return Rows(expr, np.broadcast_to(np.asarray(lb, float), (m,)).copy(),
                np.broadcast_to(np.asarray(ub, float), (m,)).copy(), term,
                np.repeat(times, rep), np.repeat(np.asarray(stages, int), rep))


def stage_residual(tr) -> ca.Function:
    """r(q_prev, q, q_next, u, h) of one sample (h an input whether or not the duration floats)."""
    m = tr.model
    qm, q, qp = (ca.SX.sym(s, tr.nq) for s in ("qm", "q", "qp"))
    u, h = ca.SX.sym("u", tr.nu), ca.SX.sym("h")
    if tr.free_time:
        r = m.stage_residual(Step.INPUT)(qm, q, qp, u, h)
    else:
        r = m.stage_residual(Step.FIXED, tr.h)(qm, q, qp, u)
    return ca.Function("r", [qm, q, qp, u, h], [r])

def inverse_dynamics(tr) -> ca.MX:
    """Forces (nu x n-2) that make every sample's Newtonian residual vanish: u = -J^-1 r(q, 0), with
    J = dr/du; exact for residuals linear in u (every character we know), fully actuated only."""
    from ..errors import SceneError

    if tr.nu != tr.nq:
        raise SceneError("basis.forces", "'derived' only for fully actuated characters (as many force "
                         f"components as DOFs); {tr.problem.character.name!r} has {tr.nq} DOFs and "
                         f"{tr.nu} force components", "derived")
    qm, q, qp = (ca.SX.sym(s, tr.nq) for s in ("qm", "q", "qp"))
    u, h = ca.SX.sym("u", tr.nu), ca.SX.sym("h")
    hp = ca.SX.sym("hp")  # a refined grid: h is the step before the sample, hp the one after
    r = stage_residual(tr)(qm, q, qp, u, h) if tr.uniform else tr.model.stage_residual(Step.STEPS)(qm, q, qp, u, h, hp)
    J = ca.substitute(ca.jacobian(r, u), u, ca.DM.zeros(tr.nu))
    r0 = ca.substitute(r, u, ca.DM.zeros(tr.nu))
    if not ca.depends_on(J, ca.vertcat(qm, q, qp, h, hp)):
        Jn = np.asarray(ca.evalf(J))
        if np.linalg.matrix_rank(Jn) < tr.nu:
            raise SceneError("basis.forces", "'derived' only when the forces move every DOF", "derived")
        ustar = -ca.mtimes(ca.DM(np.linalg.inv(Jn)), r0)
    else:
        ustar = -ca.solve(J, r0)
    n = tr.n
    g = ca.Function("inverse_dynamics", [qm, q, qp, h, hp], [ustar])  # (hp unused on a uniform grid)
    return g.map(n - 2)(tr.Q[:, : n - 2], tr.Q[:, 1 : n - 1], tr.Q[:, 2:n], *tr.step_rows(range(1, n - 1)))

def residuals(tr) -> ca.MX:
    """The Newtonian residuals of all interior samples (nr x n-2)."""
    n = tr.n
    Qm, Q, Qp = tr.Q[:, : n - 2], tr.Q[:, 1 : n - 1], tr.Q[:, 2:n]
    if tr.uniform:
        return tr.model.residual_horizon(tr.hs, Qm, Q, Qp, tr.U)
    if tr.grid.H is not None:  # free switch times: symbolic steps
        return tr.model.stage_residual(Step.STEPS).map(n - 2)(Qm, Q, Qp, tr.U, *tr.step_rows(range(1, n - 1)))
    hm, hp = tr.interior_steps()
    return tr.model.stage_residual(Step.STEPS).map(n - 2)(Qm, Q, Qp, tr.U, ca.DM(hm).T, ca.DM(hp).T)

def add_dynamics(tr) -> None:
    """The Newtonian rows (pointwise, or weak in a reduced force basis) and the manifold rows of every sample."""
    n = tr.n
    if not tr.basis_u.is_derived:  # derived forces satisfy every Newtonian row by construction
        R = residuals(tr)
        # The base grid's h^2 on a refined grid too (samples basis, fixed duration): times each sample's
        # own h- h+, the rows of a 10x refined stretch would be 100x smaller than the others
        # (docs/articulated.md, "Refined grids").
        s = tr.h**2
        S = tr.hs**2  # symbolic when the duration is free: the rows stay polynomial in h
        nr = tr.model.nr
        if tr.basis_u.is_identity:
            stages = np.repeat(np.arange(1, n - 1), nr)
            if not tr.free_time and n > 2:
                tr._stage_block = len(tr._blocks)  # rows s * r(z_i): see stagewise_derivatives()
            tr._push(S * ca.vec(R), 0.0, 0.0, DYNAMICS, tr.times[stages], stages, scale=s,
                       scale_h2=tr.free_time)
        else:
            # Weak (Galerkin) rows: each is a weighted mean of the residual over one force basis function
            # (wavelets: over one B-spline of the finest level, which span the same functions: the same
            # rows up to an invertible combination, but local, where coarse functions span the motion).
            fine = tr.weak_newton_finest and tr.basis_u.basis.type == "wavelet"
            W = (finest_space(tr.basis_u, n, interior=True, knots=tr._knots,
                              times=None if tr.uniform else tr.times)
                 if fine else tr.basis_u.matrix).tocsc().astype(float)
            if not tr.uniform:  # a time integral: each sample weighs its quadrature weight (h- + h+) / 2
                W = (sp.diags(tr.weights(np.arange(1, n - 1))) @ W).tocsc()
            W = W @ sp.diags(1.0 / np.maximum(np.asarray(W.sum(axis=0)).ravel(), 1e-300))
            tr._W = W
            Rw = ca.mtimes(S * R, to_dm(W))  # nr x (test functions)
            st = tr.grid.stage_at(finest_centers(tr.basis_u, tr._knots)) if fine else tr.x_stage[tr.u_idx[:, 0]]
            stages = np.repeat(st, nr)
            if not tr.free_time and n > 2:
                tr._stage_block = len(tr._blocks)  # rows (W^T x I) s r(z_i): see stagewise_derivatives()
            tr._push(ca.vec(Rw), 0.0, 0.0, DYNAMICS, tr.times[stages], stages, scale=s,
                       scale_h2=tr.free_time)
    qs = ca.SX.sym("q", tr.nq)
    c = tr.model.sample_constraints(qs)
    if c is not None:  # e.g. unit quaternions, on every sample whatever the force basis
        C = ca.Function("manifold", [qs], [c]).map(n)(tr.Q)
        st = np.repeat(np.arange(n), c.shape[0])
        tr._push(ca.vec(C), 0.0, 0.0, MANIFOLD, tr.times[st], st)

def weak_test_of(tr, goal: Goal, samples: Sequence[int], differences: bool = False):
    """``basis.weak_test`` on this grid's finest-level B-splines; a SceneError when two runs of ``samples``
    share one (the basis cannot hold the term on both and release it in between)."""
    from ..errors import SceneError

    if not hasattr(tr, "_test_space"):
        tr._test_space = finest_space(tr.basis_q, tr.n, knots=tr._knots,
                                        times=None if tr.uniform else tr.times)
    wts = None
    if not tr.uniform:  # tests are time integrals (``weak_test``): quadrature weights, h / step for differences
        i = np.asarray(samples, int)
        wts = tr.h / tr.steps[i - 1] if differences else tr.weights(i)
    wt = weak_test(tr._test_space, samples, differences, weights=wts)
    if wt.shared:
        samples = np.asarray(samples, int)
        runs = np.split(samples, np.flatnonzero(np.diff(samples) != 1) + 1)
        a, b, _ = wt.shared[0]
        t_end, t_start = tr.times[runs[a][-1]], tr.times[runs[b][0] - (1 if differences else 0)]
        gap = max(t_start - t_end, tr.h if tr.uniform else float(tr.steps.min()))
        K = int(np.ceil(4 * tr.problem.duration / gap))
        b0 = tr.basis_q.basis
        need = (f"at least {K + 3} control points" if b0.type == "bspline" else
                f"levels >= {int(np.ceil(np.log2(max(K / b0.coarse, 1))))} (coarse = {b0.coarse})")
        raise SceneError(f"goal {goal.name!r}", f"a position basis fine enough to let the term go between "
                         f"its phases (it holds on t <= {t_end:g} s and t >= {t_start:g} s: a B-spline of the "
                         f"finest level spans both, so the basis cannot release it in the {gap:g} s between; "
                         f"{need})", b0.describe())
    return wt

def weak_rows(tr, goal: Goal, R: ca.MX, samples: Sequence[int], differences: bool = False
              ) -> tuple[ca.MX, np.ndarray, np.ndarray]:
    """Rows R (d x m, column k on sample ``samples[k]``; with ``differences`` on the interval
    [samples[k] - 1, samples[k]]) as weak rows vec(R T) for a reduced position basis: weighted means of
    the residual against the local B-splines of the basis' finest level active on each run of samples
    (``basis.weak_test``), as many as the basis has coefficients there (one fewer for differences). A
    motion of the basis cannot satisfy more independent rows than that: posed on every sample, the
    contact, pose and rest rows alone outnumbered the coefficients (IPOPT: "too few degrees of
    freedom"). Returns (rows, times, stages) for ``_block`` (d rows per test function)."""
    wt = weak_test_of(tr, goal, samples, differences)
    d = R.shape[0]
    expr = ca.vec(ca.mtimes(R, to_dm(wt.matrix))) if wt.matrix.shape[1] else ca.MX(0, 1)
    st = wt.stages
    return expr, np.repeat(tr.times[st], d), np.repeat(st, d)


def weak_block(tr: "Transcription", goal: Goal, R: ca.MX, samples: Sequence[int], differences: bool = False) -> Rows:
    """Equality rows R = 0 (d x len(samples)) posed weakly for a reduced position basis (``weak_rows``)."""
    expr, times, stages = weak_rows(tr, goal, R, samples, differences)
    m = expr.shape[0]
    return Rows(expr, np.zeros(m), np.zeros(m), goal.name, times, stages)
