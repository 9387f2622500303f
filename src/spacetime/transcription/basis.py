"""Bases as sparse linear operators: coefficients -> values on the sample grid.

``operator(basis, s)`` evaluates every basis function of a ``spacetime.basis.Basis`` at the normalized
times ``s`` in [0, 1] (on a uniform grid sample i of n is at s = i / (n - 1); on a refined grid at
t_i / T) and returns the sparse matrix B with values = B @ coefficients, plus where each function lives in
time (its centre) and its level (wavelets). The basis functions live in time: their knots are uniform in
time (plus the phase knots), whatever the grid they are sampled on. The transcription multiplies by B once
per DOF group; nothing else in the NLP knows the basis.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from ..basis import Basis

DEGREE = 3


@dataclass
class Operator:
    """values = matrix @ coefficients. ``centers``: the time (normalized) each coefficient mostly moves;
    ``levels``: its wavelet level (0 for samples and bspline)."""

    basis: Basis
    matrix: sp.csr_matrix
    centers: np.ndarray
    levels: np.ndarray

    @property
    def size(self) -> int:
        return self.matrix.shape[1]

    @property
    def is_identity(self) -> bool:
        return self.basis.is_samples

    @property
    def is_derived(self) -> bool:
        return self.basis.is_derived

    def fit(self, values: np.ndarray, weights: np.ndarray | None = None) -> np.ndarray:
        """Least-squares coefficients of ``values`` (rows = evaluation times, any number of columns);
        ``weights`` (one per row, e.g. a refined grid's quadrature weights): the fit in time, not per sample
        (unweighted, a refined stretch's many samples would pull the fit their way)."""
        values = np.asarray(values, float)
        if self.is_identity:
            return values.copy()
        if self.is_derived:
            return np.zeros((0,) + values.shape[1:])
        B = self.matrix
        if weights is not None:
            r = np.sqrt(np.asarray(weights, float) / np.mean(weights))
            B, values = sp.diags(r) @ B, values * (r[:, None] if values.ndim > 1 else r)
        A = (B.T @ B).tocsc()
        # A tiny ridge keeps the normal equations solvable where a basis function barely touches a sample.
        A = A + sp.identity(A.shape[0], format="csc") * (1e-12 * max(A.diagonal().max(), 1.0))
        return np.asarray(sp.linalg.splu(A).solve(np.asarray(B.T @ values)))


def to_dm(mat: sp.spmatrix) -> "ca.DM":
    """A scipy sparse matrix as a CasADi sparse DM (structural zeros stay out of the pattern)."""
    import casadi as ca

    c = sp.csc_matrix(mat, dtype=float)
    c.eliminate_zeros()
    c.sort_indices()
    sparsity = ca.Sparsity(c.shape[0], c.shape[1], c.indptr.tolist(), c.indices.tolist())
    return ca.DM(sparsity, c.data.tolist())


def clamped_knots(intervals: int, extra=()) -> np.ndarray:
    """Knot vector of the clamped uniform cubic B-splines on [0, 1] with ``intervals`` pieces, plus each
    of ``extra`` (normalized times inside (0, 1)) as a knot of multiplicity 3 (C^0 there: phase knots)."""
    inner = np.linspace(0.0, 1.0, intervals + 1)
    if len(extra):
        extra = np.asarray(extra, float)
        # a uniform knot on a phase knot would make it 4-fold (a discontinuous basis): it is the phase knot
        inner = inner[np.all(np.abs(inner[:, None] - extra[None, :]) > 1e-12, axis=1)]
        inner = np.sort(np.concatenate([inner, np.repeat(extra, DEGREE)]))
    return np.concatenate([np.zeros(DEGREE), inner, np.ones(DEGREE)])


def _bsplines(s: np.ndarray, intervals: int, extra=()) -> sp.csr_matrix:
    t = clamped_knots(intervals, extra)
    from scipy.interpolate import BSpline  # here, not at import: scipy.interpolate costs ~0.4 s to import

    return BSpline.design_matrix(np.clip(s, 0.0, 1.0), t, DEGREE).tocsr()


def _bspline_centers(intervals: int, extra=()) -> np.ndarray:
    t = clamped_knots(intervals, extra)
    return np.array([t[i + 1 : i + DEGREE + 1].mean() for i in range(len(t) - DEGREE - 1)])  # Greville abscissae


def operator(basis: Basis, s: np.ndarray, knots=()) -> Operator:
    """The sparse operator of ``basis`` (resolved for a grid of ``len(s)`` points spanning [0, 1]);
    ``knots``: phase knots (normalized times) of a bspline basis with ``phase_knots``."""
    s = np.asarray(s, float)
    m = len(s)
    if basis.is_samples:
        return Operator(basis, sp.identity(m, format="csr"), s.copy(), np.zeros(m, int))
    if basis.is_derived:
        return Operator(basis, sp.csr_matrix((m, 0)), np.zeros(0), np.zeros(0, int))
    if basis.type == "bspline":
        cp = basis.control_points
        assert cp is not None, "resolve the basis first (Basis.resolved)"
        K = cp - DEGREE
        extra = knots if basis.phase_knots else ()
        c = _bspline_centers(K, extra)
        return Operator(basis, _bsplines(s, K, extra), c, np.zeros(len(c), int))
    # Hierarchical (lazy) cubic B-spline wavelets: all of level 0, then at each finer level the
    # B-splines centred on the knots that level adds, coarse levels first.
    assert basis.levels is not None, "resolve the basis first (Basis.resolved)"
    K0 = basis.coarse
    extra = np.asarray(knots if basis.phase_knots else (), float)
    cols = [_bsplines(s, K0, extra)]
    centers = [_bspline_centers(K0, extra)]
    levels = [np.zeros(cols[0].shape[1], int)]
    for j in range(1, basis.levels + 1):
        K = K0 * 2**j
        if len(extra):
            # with phase knots (every level has them, triple): the B-splines of this level's knot vector
            # whose middle knot is one this level adds (an odd uniform knot that is not a phase knot)
            t = clamped_knots(K, extra)
            odd = np.arange(1, K, 2) / K
            odd = odd[np.all(np.abs(odd[:, None] - extra[None, :]) > 1e-12, axis=1)]
            mid = t[2:len(t) - DEGREE - 1 + 2]  # middle knot of B-spline i: t[i + 2]
            new = np.flatnonzero(np.any(np.abs(mid[:, None] - odd[None, :]) < 1e-12, axis=1))
        else:
            new = np.arange(2, K + 1, 2)  # B-spline i is centred on knot (i - 1) / K: the odd knots are new
        cols.append(_bsplines(s, K, extra)[:, new])
        centers.append(_bspline_centers(K, extra)[new])
        levels.append(np.full(len(new), j))
    return Operator(basis, sp.hstack(cols, format="csr"), np.concatenate(centers), np.concatenate(levels))


def normalized_times(n: int, times=None) -> np.ndarray:
    """The samples' normalized times in [0, 1]: i / (n - 1) on a uniform grid (``times`` None), else
    (t_i - t_0) / (t_{n-1} - t_0) (a refined grid's own times)."""
    if times is None:
        return np.linspace(0.0, 1.0, n)
    t = np.asarray(times, float)
    s = (t - t[0]) / (t[-1] - t[0])
    s[-1] = 1.0
    return s


def group_operator(basis: Basis, n: int, interior: bool, knots=(), times=None, resolve: int | None = None
                   ) -> Operator:
    """The operator of a DOF group on a grid of ``n`` samples: all samples (positions) or the interior
    samples 1..n-2 (forces, which only the Newtonian constraint of an interior sample carries).
    ``times``: the samples' times on a non-uniform (refined) grid (the functions are evaluated there);
    ``resolve``: the sample count the basis' defaults are resolved for (``Basis.resolved``; default ``n``:
    a refined grid passes its base grid's samples, as its knots are uniform in time)."""
    s = normalized_times(n, times)
    if interior:
        s = s[1:-1]
    b = basis.resolved(n if resolve is None else resolve)
    return operator(b, s, knots)


def finest_space(op: Operator, n: int, interior: bool = False, knots=(), times=None) -> sp.csc_matrix | None:
    """The local functions that weak rows are tested against, on all ``n`` samples (n x p; ``interior``:
    on samples 1..n-2, as the forces), or None in the samples basis. The B-splines of the basis' finest
    level: a bspline basis is its own; the lazy wavelet hierarchy spans exactly the B-spline space of its
    finest level (coarse * 2**levels + 3 functions), whose functions are local, where the hierarchy's
    coarse ones span the whole motion (so rows tested against either hold in the same motions)."""
    b = op.basis
    if b.is_samples or b.is_derived:
        return None
    if b.type == "bspline":
        return sp.csc_matrix(op.matrix)
    fine = Basis("bspline", control_points=b.coarse * 2 ** b.levels + DEGREE, phase_knots=b.phase_knots)
    s = normalized_times(n, times)
    return sp.csc_matrix(operator(fine, s[1:-1] if interior else s, knots).matrix)


def finest_centers(op: Operator, knots=()) -> np.ndarray:
    """Where each function of ``finest_space`` lives (normalized time: Greville abscissae)."""
    b = op.basis
    if b.type == "wavelet":
        return _bspline_centers(b.coarse * 2 ** b.levels, knots if b.phase_knots else ())
    return op.centers


@dataclass
class WeakTest:
    """Weak rows of a block of per-sample rows R (d x m): R @ matrix (d x p). ``stages``: the sample each
    weak row is reported at (where its test function peaks); ``shared``: test functions of one run that
    are also active on another run of the same block (the basis cannot tell the runs apart there)."""

    matrix: sp.csr_matrix
    stages: np.ndarray
    shared: list


def _runs(samples: np.ndarray) -> list[np.ndarray]:
    cut = np.flatnonzero(np.diff(samples) != 1) + 1
    return np.split(samples, cut)


def weak_test(S: sp.csc_matrix, samples, differences: bool = False, tol: float = 1e-12,
              weights: np.ndarray | None = None) -> WeakTest:
    """Test functions for rows posed on ``samples`` (differences=False: one row set per sample, a function of
    that sample's q) or on the intervals [i - 1, i], i in ``samples`` (differences=True: a function of
    q_{i-1} and q_i that vanishes when they are equal, e.g. a contact point not sliding), in the space of
    ``S`` (``finest_space``: n x p B-splines, a partition of unity).

    Each run of consecutive samples is tested separately. Values: against the B-splines active on the
    run (nonzero on one of its samples), p_run of them: a residual that is a spline of the space vanishes
    on the run iff its p_run weighted means do (Schoenberg-Whitney: the restricted functions are
    independent when there is a sample in every knot span). Differences: the differences of a spline on a
    run span p_run - 1 dimensions (constants have none), tested against E_j = differences of
    sum_{i >= j} B_i over the run, j = 2..p_run: nonnegative local bumps (the discrete derivative of a
    B-spline partial sum, ~ a quadratic B-spline). Columns are normalized to sum 1 (weighted means, in the
    rows' own units), and a column that adds no rank (too few samples in a knot span) is left out.

    ``weights`` (a non-uniform grid; None on a uniform one, where the rows are what they always were): one
    per row, so that a test is a time integral rather than a mean over samples. Values: the samples'
    quadrature weights w_i; a test column is phi_i w_i / sum_k phi_k w_k (a weighted mean in time: a
    constant residual's row is that constant). Differences: h / step of each interval [i - 1, i] (h the
    base step). Their test E_j is itself a difference, E_j,i ~ step_i e_j(t_i), and the rows D_i ~ step_i v(t_i)
    are differences too, so E_j D carried step_i^2; with h / step_i a column is h e_j(t_i) / sum_k E_j,k and
    the row h (integral e_j v dt) / (integral e_j dt): h times a time mean of the rate v, in the rows' units
    of length as on a uniform grid (a constant rate v0 gives exactly h v0)."""
    samples = np.asarray(samples, int)
    m = len(samples)
    rows, cols, vals, stages, owner = [], [], [], [], []
    pos = 0
    active_by_run = []
    for run in _runs(samples) if m else []:
        pts = np.r_[run[0] - 1, run] if differences else run
        sub = S[pts, :].toarray()
        active = np.flatnonzero(np.abs(sub).max(axis=0) > tol)
        active_by_run.append(set(active.tolist()))
        A = sub[:, active]
        if differences:
            C = np.cumsum(A[:, ::-1], axis=1)[:, ::-1]  # C[:, j] = sum_{i >= j} B_i on the run
            T = C[1:, 1:] - C[:-1, 1:]
            Bspan = A[1:] - A[:-1]  # differences of every active function: the space the rows live in
        else:
            T, Bspan = A, A
        keep, rank = [], 0
        for j in range(T.shape[1]):  # greedy: a test column must add rank against the run's spline space
            s = T[:, j].sum()
            if not abs(s) > tol:
                continue
            trial = keep + [j]
            r = np.linalg.matrix_rank(T[:, trial].T @ Bspan, tol=1e-9 * max(1.0, np.abs(Bspan).max()))
            if r > rank:
                keep, rank = trial, r
        wr = None if weights is None else np.asarray(weights, float)[pos:pos + len(run)]
        for j in keep:
            if wr is None:
                t = T[:, j] / T[:, j].sum()
            elif differences:
                t = T[:, j] * wr / T[:, j].sum()
            else:
                t = T[:, j] * wr / (T[:, j] * wr).sum()
            nz = np.flatnonzero(np.abs(t) > tol)
            rows += (pos + nz).tolist()
            cols += [len(stages)] * len(nz)
            vals += t[nz].tolist()
            stages.append(int(run[np.argmax(T[:, j])]))  # its peak (the weights only scale it)
            owner.append(int(active[j]))
        pos += len(run)
    shared = []
    for a in range(len(active_by_run)):
        for b in range(a + 1, len(active_by_run)):
            both = active_by_run[a] & active_by_run[b]
            if both:
                shared.append((a, b, sorted(both)))
    M = sp.csr_matrix((vals, (rows, cols)), shape=(m, len(stages)))
    return WeakTest(M, np.asarray(stages, int), shared)
