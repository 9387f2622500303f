"""Exact first and second derivatives of the NLP assembled stage by stage.

CasADi derives the Jacobian and the Lagrangian Hessian of a whole NLP by colouring: one sweep of the
whole graph per colour, a few dozen colours for the banded structure of a multibody transcription. On the
expanded SX graph that is slow to *build* (luxo-jump, 100 samples: 2 s of ``nlpsol``, 4.5 s at 200) and
the result is large (1.4 M instructions for 8 k Hessian nonzeros); on the MX graph it is slow to
*evaluate* (every colour re-evaluates every stage).

The Newtonian rows are one small function r(q_{i-1}, q_i, q_{i+1}, u_i) per interior sample. Here its
Jacobian and the Hessian of l^T r with respect to its 3 nq + nu inputs are derived once, symbolically, on
that small function, mapped over the samples, and their nonzeros scattered (summed where neighbouring
stages overlap) into the global sparsity. Every other row and the objective (boundary poses, contacts,
costs: few and cheap) keep CasADi's derivatives. The result is handed to ``nlpsol`` as its ``jac_g`` and
``hess_lag`` functions: the same NLP, exact derivatives, built in milliseconds.

Used for the samples bases with a fixed duration (``Transcription.stagewise``); anything else (reduced
bases, a free duration, derived forces) keeps CasADi's own derivatives.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np
import scipy.sparse as sp


@dataclass
class StageRows:
    """Where the mapped stage residual sits in the NLP: rows ``scale * r(z_i)`` at ``rows[i]`` of g, with
    z_i = w[inputs[i]] (q_{i-1}, q_i, q_{i+1}, u_i)."""

    residual: ca.Function  # r(qm, q, qp, u) of one stage
    inputs: np.ndarray  # [N, nz] indices into w
    rows: np.ndarray  # [N, nr] indices into g
    scale: float


def _stage_function(r: ca.Function) -> tuple[ca.Function, ca.Function]:
    """Jacobian dr/dz and upper triangle of the Hessian of l^T r(z), z the stacked stage inputs."""
    zs = [ca.SX.sym(f"z{k}", r.size1_in(k)) for k in range(r.n_in())]
    z = ca.vertcat(*zs)
    lam = ca.SX.sym("l", r.size1_out(0))
    # Common subexpressions merged before and after differentiating: the derivatives of the Lagrangian
    # dynamics repeat much of their work (luxo: Hessian 15,290 -> 8,729 instructions, 3x faster mapped).
    R = ca.cse(r(*zs))
    J = ca.cse(ca.jacobian(R, z))
    H = ca.cse(ca.triu(ca.jacobian(ca.gradient(ca.dot(lam, R), z), z)))
    return ca.Function("stage_jac", [z], [J]), ca.Function("stage_hess", [z, lam], [H])


def _nz(M: ca.MX) -> ca.MX:
    return ca.vec(M.nz[:]) if M.nnz() else ca.MX(0, 1)  # (the nonzeros of a row vector come as a row)


def _sparsity_triplets(S: ca.Sparsity) -> tuple[np.ndarray, np.ndarray]:
    r, c = S.get_triplet()
    return np.asarray(r, int), np.asarray(c, int)


def derivative_functions(x: ca.MX, f: ca.MX, g: ca.MX, g_rest: ca.MX, rest_rows: np.ndarray, ng: int,
                         stages: StageRows, expand: bool, compile_fn=None) -> dict[str, ca.Function]:
    """``jac_g`` and ``hess_lag`` Functions for ``nlpsol`` (CasADi's signatures), from the stage rows and
    the remaining rows ``g_rest`` (at ``rest_rows`` of g) and the objective ``f``, all of ``x``.
    ``compile_fn`` (Function -> Function), if given, replaces the two stage functions (compiled C)."""
    nx = x.shape[0]
    N, nz = stages.inputs.shape
    nr = stages.rows.shape[1]
    Jst, Hst = _stage_function(stages.residual)
    s = float(stages.scale)
    Jst_eval, Hst_eval = (compile_fn(Jst), compile_fn(Hst)) if compile_fn is not None else (Jst, Hst)

    # The remaining rows and the objective: CasADi's derivatives (expanded to SX where the model asks).
    xs = ca.SX.sym("x", nx) if expand else ca.MX.sym("x", nx)
    lam_f = type(xs).sym("lam_f")
    lam_r = type(xs).sym("lam_r", g_rest.shape[0])
    rest = ca.Function("rest", [x], [f, g_rest])
    if expand:
        rest = rest.expand()
    fr, gr = rest(xs)
    Jr = ca.jacobian(gr, xs)
    Hr = ca.triu(ca.hessian(lam_f * fr + ca.dot(lam_r, gr), xs)[0])
    rest_jac = ca.Function("rest_jac", [xs], [Jr])
    rest_hess = ca.Function("rest_hess", [xs, lam_f, lam_r], [Hr])

    # Global triplets: stage nonzeros first (stage by stage), then the rest's.
    jr, jc = _sparsity_triplets(Jst.sparsity_out(0))
    J_rows = [stages.rows[:, jr].ravel(), np.asarray(rest_rows, int)[_sparsity_triplets(Jr.sparsity())[0]]]
    J_cols = [stages.inputs[:, jc].ravel(), _sparsity_triplets(Jr.sparsity())[1]]
    hr, hc = _sparsity_triplets(Hst.sparsity_out(0))
    a, b = stages.inputs[:, hr].ravel(), stages.inputs[:, hc].ravel()
    H_rows = [np.minimum(a, b), *[_sparsity_triplets(Hr.sparsity())[0]]]
    H_cols = [np.maximum(a, b), _sparsity_triplets(Hr.sparsity())[1]]

    X, P = ca.MX.sym("x", nx), ca.MX.sym("p", 0)
    LF, LG = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", ng)
    Z = ca.reshape(X[stages.inputs.ravel().tolist()], nz, N)
    Lst = s * ca.reshape(LG[stages.rows.ravel().tolist()], nr, N)

    # Jacobian: no duplicates, a permutation of the nonzeros into compressed columns.
    rows, cols = np.concatenate(J_rows), np.concatenate(J_cols)
    Jsp, order = _assemble(rows, cols, ng, nx, sum_duplicates=False)
    vals = ca.vertcat(s * _nz(Jst_eval.map(N)(Z)), _nz(rest_jac(X)))
    Jg = ca.MX(Jsp, vals[order.tolist()])
    # Hessian: overlapping stages sum into the same entries.
    rows, cols = np.concatenate(H_rows), np.concatenate(H_cols)
    Hsp, A = _assemble(rows, cols, nx, nx, sum_duplicates=True)
    vals = ca.vertcat(_nz(Hst_eval.map(N)(Z, Lst)), _nz(rest_hess(X, LF, LG[np.asarray(rest_rows, int).tolist()])))
    Hl = ca.MX(Hsp, ca.mtimes(A, vals))
    g_all = ca.Function("g", [x], [g])(X)
    return {
        "jac_g": ca.Function("nlp_jac_g", [X, P], [g_all, Jg], ["x", "p"], ["g", "jac_g_x"]),
        "hess_lag": ca.Function("nlp_hess_l", [X, P, LF, LG], [Hl], ["x", "p", "lam_f", "lam_g"],
                                ["triu_hess_gamma_x_x"]),
    }


def _assemble(rows: np.ndarray, cols: np.ndarray, nrow: int, ncol: int, sum_duplicates: bool):
    """The compressed-column sparsity of the triplets, and how to get its nonzeros from the triplet values:
    an index permutation (no duplicates) or a constant 0/1 summation matrix (duplicates summed)."""
    K = len(rows)
    M = sp.csc_matrix((np.arange(1, K + 1, dtype=float), (rows, cols)), shape=(nrow, ncol)) if not sum_duplicates \
        else None
    if not sum_duplicates:
        M.sort_indices()
        if M.nnz != K:
            raise ValueError("duplicate Jacobian entries")
        S = ca.Sparsity(nrow, ncol, M.indptr.tolist(), M.indices.tolist())
        return S, (M.data.astype(int) - 1)
    # unique entries in column-major order
    key = cols.astype(np.int64) * nrow + rows
    uniq, inv = np.unique(key, return_inverse=True)
    ur, uc = uniq % nrow, uniq // nrow
    C = sp.csc_matrix((np.ones(len(uniq)), (ur, uc)), shape=(nrow, ncol))
    C.sort_indices()
    S = ca.Sparsity(nrow, ncol, C.indptr.tolist(), C.indices.tolist())
    A = sp.csc_matrix((np.ones(K), (inv, np.arange(K))), shape=(len(uniq), K))
    return S, ca.DM(ca.Sparsity(A.shape[0], A.shape[1], A.indptr.tolist(), A.indices.tolist()), A.data.tolist())
