"""Bases as sparse linear operators: coefficients -> values on the sample grid.

``operator(basis, s)`` evaluates every basis function of a ``spacetime.basis.Basis`` at the normalized
times ``s`` in [0, 1] (sample i of n is at s = i / (n - 1)) and returns the sparse matrix B with
values = B @ coefficients, plus where each function lives in time (its centre) and its level (wavelets).
The transcription multiplies by B once per DOF group; nothing else in the NLP knows the basis.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.interpolate import BSpline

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

    def fit(self, values: np.ndarray) -> np.ndarray:
        """Least-squares coefficients of ``values`` (rows = evaluation times, any number of columns)."""
        values = np.asarray(values, float)
        if self.is_identity:
            return values.copy()
        if self.is_derived:
            return np.zeros((0,) + values.shape[1:])
        B = self.matrix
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


def clamped_knots(intervals: int) -> np.ndarray:
    """Knot vector of the clamped uniform cubic B-splines on [0, 1] with ``intervals`` pieces."""
    inner = np.linspace(0.0, 1.0, intervals + 1)
    return np.concatenate([np.zeros(DEGREE), inner, np.ones(DEGREE)])


def _bsplines(s: np.ndarray, intervals: int) -> sp.csr_matrix:
    t = clamped_knots(intervals)
    return BSpline.design_matrix(np.clip(s, 0.0, 1.0), t, DEGREE).tocsr()


def _bspline_centers(intervals: int) -> np.ndarray:
    t = clamped_knots(intervals)
    return np.array([t[i + 1 : i + DEGREE + 1].mean() for i in range(intervals + DEGREE)])  # Greville abscissae


def operator(basis: Basis, s: np.ndarray) -> Operator:
    """The sparse operator of ``basis`` (resolved for a grid of ``len(s)`` points spanning [0, 1])."""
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
        return Operator(basis, _bsplines(s, K), _bspline_centers(K), np.zeros(cp, int))
    # Hierarchical (lazy) cubic B-spline wavelets: all of level 0, then at each finer level the
    # B-splines centred on the knots that level adds, coarse levels first.
    assert basis.levels is not None, "resolve the basis first (Basis.resolved)"
    K0 = basis.coarse
    cols = [_bsplines(s, K0)]
    centers = [_bspline_centers(K0)]
    levels = [np.zeros(K0 + DEGREE, int)]
    for j in range(1, basis.levels + 1):
        K = K0 * 2**j
        new = np.arange(2, K + 1, 2)  # B-spline i is centred on knot (i - 1) / K: the odd knots are new
        cols.append(_bsplines(s, K)[:, new])
        centers.append(_bspline_centers(K)[new])
        levels.append(np.full(len(new), j))
    return Operator(basis, sp.hstack(cols, format="csr"), np.concatenate(centers), np.concatenate(levels))


def group_operator(basis: Basis, n: int, interior: bool) -> Operator:
    """The operator of a DOF group on a grid of ``n`` samples: all samples (positions) or the interior
    samples 1..n-2 (forces, which only the Newtonian constraint of an interior sample carries)."""
    s = np.linspace(0.0, 1.0, n)
    if interior:
        s = s[1:-1]
    b = basis.resolved(n)
    return operator(b, s)
