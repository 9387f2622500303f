"""Exact first and second derivatives of the NLP assembled stage by stage.

CasADi derives the Jacobian and the Lagrangian Hessian of a whole NLP by colouring: one sweep of the
whole graph per colour, a few dozen colours for the banded structure of a multibody transcription. On the
expanded SX graph that is slow to *build* and the result is large (about two hundred instructions per
Hessian nonzero on an articulated figure); on the MX graph it is slow to *evaluate* (every colour
re-evaluates every stage). Measurements: docs/decisions/027-transcription-cheaper-derivative-form.md.

The Newtonian rows are one small function r(q_{i-1}, q_i, q_{i+1}, u_i) per interior sample. Here its
Jacobian and the Hessian of l^T r with respect to its 3 nq + nu inputs are derived once, symbolically, on
that small function, mapped over the samples, and their nonzeros scattered (summed where neighbouring
stages overlap) into the global sparsity. Every other row and the objective (boundary poses, contacts,
costs: few and cheap) keep CasADi's derivatives. The result is handed to ``nlpsol`` as its ``jac_g`` and
``hess_lag`` functions: the same NLP, exact derivatives, built in milliseconds.

Used with a fixed duration (``Transcription.stagewise_derivatives``), in the samples basis and in reduced
bases (bspline, wavelet), on uniform and refined grids (a refined grid's steps h-, h+ are per-stage
parameters of the stage functions, ``StageRows.params``, in every basis), and on a parametric NLP (goal
targets and weights as the NLP's ``p``, ``Transcription(parametric=True)``) in the samples basis: the
Newtonian rows hold no parameter, the other rows' and the objective's derivatives take ``p`` as an input.
In a reduced basis the unknowns w are coefficients and the sample values are y = B w with a constant sparse
B (``StageRows.operator``): the stage derivatives are scattered into the Jacobian J_y and the full
symmetric Hessian H_y in y, the other rows and the objective are differentiated in y too (where they are
local in time; ``StageRows.rest_in_y``), and the chain rule gives the exact J = J_y B and H = triu(B^T H_y
B), two sparse products whose cost is nnz(H_y) times the basis functions per sample, rather than CasADi
colouring a graph whose every row touches every coefficient of its samples (weak Newtonian rows of a
reduced force basis too). With free switch times the steps are affine in the switch unknowns: they join
each stage's inputs (``switch_stages``). Anything else (a free duration, derived forces) keeps CasADi's own
derivatives.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np
import scipy.sparse as sp

from .models import Step
from .shared import SharedDynamics, shared_or_built


@dataclass
class StageRows:
    """Where the mapped stage residual sits in the NLP: rows ``scale * r(z_i)`` at ``rows[i]`` of g, with
    z_i = w[inputs[i]] (q_{i-1}, q_i, q_{i+1}, u_i)."""

    residual: ca.Function  # r(qm, q, qp, u) of one stage
    inputs: np.ndarray  # [N, nz] indices into w
    rows: np.ndarray  # [N, nr] indices into g
    scale: float
    operator: sp.spmatrix | None = None  # y = operator @ w: then ``inputs`` index the sample values y
    rest_in_y: tuple | None = None  # (y, f(y), g_rest(y)): the other rows and the objective in y, if they can be
    weights: sp.spmatrix | None = None  # weak rows: g[rows.ravel()] = weights @ (scale * r(z_i), stage by stage)
    step: float | None = None  # given: ``residual`` takes the step h as a fifth input, and this is its value
    params: np.ndarray | None = None  # [N, k] given: ``residual``'s last k inputs, constants per stage (a refined
                                      # grid's steps h-, h+), not differentiated
    shared: SharedDynamics | None = None  # with ``step``: where the h-free stage derivatives are kept


CSE_MIN_WORK = 8000  # stages x residual instructions from which the stage functions are put through cse


def _stage_function(r: ca.Function, cse: bool = True, params: int = 0) -> tuple[ca.Function, ca.Function]:
    """Jacobian dr/dz and upper triangle of the Hessian of l^T r(z), z the stacked stage inputs; the last
    ``params`` inputs of r are not differentiated, they become the last inputs of both functions."""
    n_z = r.n_in() - params
    zs = [ca.SX.sym(f"z{k}", r.size1_in(k)) for k in range(n_z)]
    ps = [ca.SX.sym(f"p{k}", r.size1_in(n_z + k)) for k in range(params)]
    z = ca.vertcat(*zs)
    lam = ca.SX.sym("l", r.size1_out(0))
    # Common subexpressions merged before and after differentiating: the derivatives of the Lagrangian
    # dynamics repeat much of their work. Small NLPs skip it (``CSE_MIN_WORK``): there it costs more build
    # than it saves in the solve (docs/decisions/027-transcription-cheaper-derivative-form.md).
    c = ca.cse if cse else (lambda e: e)
    R = c(r(*zs, *ps))
    J = c(ca.jacobian(R, z))
    H = c(ca.triu(ca.jacobian(ca.gradient(ca.dot(lam, R), z), z)))
    return ca.Function("stage_jac", [z, *ps], [J]), ca.Function("stage_hess", [z, lam, *ps], [H])


def _stage_functions(stages: "StageRows", cse: bool) -> tuple[ca.Function, ca.Function]:
    """``_stage_function`` of the stage residual. With ``stages.step``, the residual's fifth input is the
    step: the derivatives are taken with h symbolic, once per residual in ``stages.shared`` (every grid of
    a solve), and this grid's h is bound in by one SX call (constants fold: the instructions are
    those of a derivation at this h)."""
    r = stages.residual
    if stages.params is not None:
        return _stage_function(r, cse, params=stages.params.shape[1])
    if stages.step is None:
        return _stage_function(r, cse)
    _, Jh, Hh = shared_or_built(stages.shared, ("stage", id(r), cse), lambda: (r, *_stage_function(r, cse, params=1)))
    z = ca.SX.sym("z", Jh.size1_in(0))
    lam = ca.SX.sym("l", Hh.size1_in(1))
    h = ca.DM(float(stages.step))
    return ca.Function("stage_jac", [z], [Jh(z, h)]), ca.Function("stage_hess", [z, lam], [Hh(z, lam, h)])


def _nz(M: ca.MX) -> ca.MX:
    return ca.vec(M.nz[:]) if M.nnz() else ca.MX(0, 1)  # (the nonzeros of a row vector come as a row)


def _sparsity_triplets(S: ca.Sparsity) -> tuple[np.ndarray, np.ndarray]:
    r, c = S.get_triplet()
    return np.asarray(r, int), np.asarray(c, int)


def derivative_functions(x: ca.MX, f: ca.MX, g: ca.MX, g_rest: ca.MX, rest_rows: np.ndarray, ng: int,
                         stages: StageRows, expand: bool, compile_fn=None, p: ca.MX | None = None
                         ) -> dict[str, ca.Function]:
    """``jac_g`` and ``hess_lag`` Functions for ``nlpsol`` (CasADi's signatures), from the stage rows and
    the remaining rows ``g_rest`` (at ``rest_rows`` of g) and the objective ``f``, all of ``x`` (and of the
    parameters ``p``, when given: a parametric NLP's goal targets and weights, which only the remaining
    rows and the objective may hold; the samples basis only).
    ``compile_fn`` (Function -> Function), if given, replaces the two stage functions (compiled C)."""
    nx = x.shape[0]
    npar = 0 if p is None else p.shape[0]
    N, nz = stages.inputs.shape
    nr = stages.rows.shape[1]
    Jst, Hst = _stage_functions(stages, cse=N * stages.residual.n_instructions() >= CSE_MIN_WORK)
    s = float(stages.scale)
    Jst_eval, Hst_eval = (compile_fn(Jst), compile_fn(Hst)) if compile_fn is not None else (Jst, Hst)
    Pst = [] if stages.params is None else [ca.DM(c).T for c in np.asarray(stages.params, float).T]  # per stage
    if stages.operator is not None and stages.rest_in_y is not None:
        X, P = ca.MX.sym("x", nx), ca.MX.sym("p", 0)
        LF, LG = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", ng)
        return _all_through_operator(X, P, LF, LG, ca.Function("g", [x], [g])(X), stages, Jst, Hst, Jst_eval,
                                     Hst_eval, np.asarray(rest_rows, int), ng, expand, Pst)

    # The remaining rows and the objective: CasADi's derivatives (expanded to SX where the model asks).
    rest_jac, rest_hess, Jr, Hr = _rest_derivatives(x, f, g_rest, expand, "", upper=True, p=p)

    # Global triplets: stage nonzeros first (stage by stage), then the rest's.
    jr, jc = _sparsity_triplets(Jst.sparsity_out(0))
    rjr, rjc = _sparsity_triplets(Jr.sparsity())
    J_rows = np.r_[stages.rows[:, jr].ravel(), np.asarray(rest_rows, int)[rjr]]
    J_cols = np.r_[stages.inputs[:, jc].ravel(), rjc]
    hr, hc = _sparsity_triplets(Hst.sparsity_out(0))
    a, b = stages.inputs[:, hr].ravel(), stages.inputs[:, hc].ravel()  # upper in z, not always in x
    rhr, rhc = _sparsity_triplets(Hr.sparsity())
    H_rows, H_cols = np.r_[np.minimum(a, b), rhr], np.r_[np.maximum(a, b), rhc]

    X, P = ca.MX.sym("x", nx), ca.MX.sym("p", npar)
    LF, LG = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", ng)
    XP = [X] if p is None else [X, P]
    if stages.operator is not None:
        return _through_operator(X, P, LF, LG, ca.Function("g", [x], [g])(X), stages, Jst, Hst, Jst_eval, Hst_eval,
                                 rest_jac, rest_hess, np.asarray(rest_rows, int), ng, Pst)
    Z = ca.reshape(X[stages.inputs.ravel().tolist()], nz, N)
    Lst = s * ca.reshape(LG[stages.rows.ravel().tolist()], nr, N)

    # Jacobian: no duplicates, a permutation of the nonzeros into compressed columns.
    Jsp, order = _permutation(J_rows, J_cols, ng, nx)
    vals = ca.vertcat(s * _nz(Jst_eval.map(N)(Z, *Pst)), _nz(rest_jac(*XP)))
    Jg = ca.MX(Jsp, vals[order.tolist()])
    # Hessian: overlapping stages (and the rest) sum into the same entries.
    Hsp, A = _summation(H_rows, H_cols, nx, nx)
    vals = ca.vertcat(_nz(Hst_eval.map(N)(Z, Lst, *Pst)), _nz(rest_hess(*XP, LF, LG[np.asarray(rest_rows, int).tolist()])))
    Hl = ca.MX(Hsp, ca.mtimes(A, vals))
    g_all = ca.Function("g", [x] if p is None else [x, p], [g])(*XP)
    return _nlp_functions(X, P, LF, LG, g_all, Jg, Hl)


def _rest_derivatives(x, f, g, expand: bool, suffix: str, upper: bool, p=None):
    """CasADi's own derivatives of the rows that are not stage rows, and of the objective, in the input x
    (functions of x, or of x and the parameters ``p`` when given): the Jacobian of g and the Hessian of
    lam_f f + lam_r^T g (its upper triangle when ``upper``), as Functions, and their expressions (for the
    sparsity)."""
    n = x.shape[0]
    xs = ca.SX.sym("x", n) if expand else ca.MX.sym("x", n)
    ps = [] if p is None else [type(xs).sym("p", p.shape[0])]
    lam_f = type(xs).sym("lam_f")
    lam_r = type(xs).sym("lam_r", g.shape[0])
    rest = ca.Function("rest" + suffix, [x] if p is None else [x, p], [f, g])
    if expand:
        rest = rest.expand()
    fr, gr = rest(xs, *ps)
    Jr = ca.jacobian(gr, xs)
    Hr = ca.hessian(lam_f * fr + ca.dot(lam_r, gr), xs)[0]
    if upper:
        Hr = ca.triu(Hr)
    return (ca.Function("rest_jac" + suffix, [xs, *ps], [Jr]),
            ca.Function("rest_hess" + suffix, [xs, *ps, lam_f, lam_r], [Hr]), Jr, Hr)


def _operator_inputs(X, stages: StageRows):
    """The constant basis operator B (as DM, and its transpose), the number of sample values ny, the stage
    count N and width nz, the row scale, and the stage inputs Z (nz x N) read off the sample values B X."""
    from .basis import to_dm

    Bs = sp.csc_matrix(stages.operator, dtype=float)
    N, nz = stages.inputs.shape
    B, Bt = to_dm(Bs), to_dm(Bs.T)
    Y = ca.mtimes(B, X)
    Z = ca.reshape(Y[stages.inputs.ravel().tolist()], nz, N)
    return B, Bt, Bs.shape[0], N, nz, float(stages.scale), Y, Z


def _through_operator(X, P, LF, LG, g_all, stages: StageRows, Jst, Hst, Jst_eval, Hst_eval, rest_jac, rest_hess,
                      rest_rows: np.ndarray, ng: int, Pst=()) -> dict[str, ca.Function]:
    """A linear basis: the stage inputs are sample values y = B w (B = ``stages.operator``, sparse). The
    stage derivatives are scattered into the sample-value Jacobian J_y (ng x ny) and the full symmetric
    Hessian H_y (ny x ny) as above, then mapped exactly by the chain rule: J = J_y B, H = triu(B^T H_y B),
    two sparse products with constant B (cost ~ nnz(H_y) x the functions per sample, not per stage entry
    squared). ``Pst``: the stages' parameters (a refined grid's steps), one row per parameter."""
    B, Bt, ny, N, _, s, _, Z = _operator_inputs(X, stages)
    Lst = s * ca.reshape(LG[stages.rows.ravel().tolist()], stages.rows.shape[1], N)

    jr, jc = _sparsity_triplets(Jst.sparsity_out(0))
    Jsp, order = _permutation(stages.rows[:, jr].ravel(), stages.inputs[:, jc].ravel(), ng, ny)
    Jy = ca.MX(Jsp, (s * _nz(Jst_eval.map(N)(Z, *Pst)))[order.tolist()])
    Jg = ca.mtimes(Jy, B) + ca.mtimes(_selector(rest_rows, ng), rest_jac(X))
    Hy = _stage_hessian_y(Hst, Hst_eval, stages, Z, Lst, ny, N, Pst)
    Hl = ca.triu(ca.mtimes(Bt, ca.mtimes(Hy, B))) + rest_hess(X, LF, LG[rest_rows.tolist()])
    return _nlp_functions(X, P, LF, LG, g_all, Jg, Hl)


def _all_through_operator(X, P, LF, LG, g_all, stages: StageRows, Jst, Hst, Jst_eval, Hst_eval,
                          rest_rows: np.ndarray, ng: int, expand: bool, Pst=()) -> dict[str, ca.Function]:
    """As ``_through_operator``, with the other rows and the objective differentiated in the sample values
    y as well (``stages.rest_in_y``): J = (J_y + J_rest,y) B, H = triu(B^T (H_y + H_rest,y) B)."""
    B, Bt, ny, N, _, s, Yv, Z = _operator_inputs(X, stages)
    from .basis import to_dm

    # Stage rows v = s r(z_i) (stage by stage) land in g through the constant map M: g = M v (+ the rest).
    nr = Jst.size1_out(0)
    nv = N * nr
    Wt = sp.identity(nv, format="csr") if stages.weights is None else sp.csr_matrix(stages.weights)
    Eb = sp.csr_matrix((np.ones(stages.rows.size), (stages.rows.ravel(), np.arange(stages.rows.size))),
                       shape=(ng, stages.rows.size))
    Ms = (Eb @ Wt).tocsc()
    M = to_dm(Ms)
    Lst = s * ca.reshape(ca.mtimes(to_dm(Ms.T), LG), nr, N)

    Ysym, fy, gy = stages.rest_in_y
    rest_jac, rest_hess, _, _ = _rest_derivatives(Ysym, fy, gy, expand, "_y", upper=False)

    jr, jc = _sparsity_triplets(Jst.sparsity_out(0))
    vrows = np.arange(nv).reshape(N, nr)
    Jsp, order = _permutation(vrows[:, jr].ravel(), stages.inputs[:, jc].ravel(), nv, ny)
    Jv = ca.MX(Jsp, (s * _nz(Jst_eval.map(N)(Z, *Pst)))[order.tolist()])
    Jg = ca.mtimes(ca.mtimes(M, Jv) + ca.mtimes(_selector(rest_rows, ng), rest_jac(Yv)), B)
    Hy = _stage_hessian_y(Hst, Hst_eval, stages, Z, Lst, ny, N, Pst) + rest_hess(Yv, LF, LG[rest_rows.tolist()])
    Hl = ca.triu(ca.mtimes(Bt, ca.mtimes(Hy, B)))
    return _nlp_functions(X, P, LF, LG, g_all, Jg, Hl)


def _selector(rows: np.ndarray, ng: int) -> ca.DM:
    """The constant ng x K matrix that puts K rows computed apart (the non-stage rows) at their places in g."""
    from .basis import to_dm

    K = len(rows)
    return to_dm(sp.csc_matrix((np.ones(K), (rows, np.arange(K))), shape=(ng, K)))


def _stage_hessian_y(Hst, Hst_eval, stages: StageRows, Z, Lst, ny: int, N: int, Pst=()) -> ca.MX:
    """The stage Hessians (weighted by their multipliers ``Lst``) summed into the full symmetric Hessian in
    the sample values y (ny x ny)."""
    hr, hc = _sparsity_triplets(Hst.sparsity_out(0))
    a, b = stages.inputs[:, hr].ravel(), stages.inputs[:, hc].ravel()
    src = np.arange(len(a))
    off = a != b  # an off-diagonal stage entry stands for both (a, b) and (b, a)
    Hsp, A = _summation(np.r_[a, b[off]], np.r_[b, a[off]], ny, ny, np.r_[src, src[off]], len(a))
    return ca.MX(Hsp, ca.mtimes(A, _nz(Hst_eval.map(N)(Z, Lst, *Pst))))


def _nlp_functions(X, P, LF, LG, g_all, Jg, Hl) -> dict[str, ca.Function]:
    """IPOPT's two derivative callbacks, named as CasADi's nlpsol expects them."""
    return {
        "jac_g": ca.Function("nlp_jac_g", [X, P], [g_all, Jg], ["x", "p"], ["g", "jac_g_x"]),
        "hess_lag": ca.Function("nlp_hess_l", [X, P, LF, LG], [Hl], ["x", "p", "lam_f", "lam_g"],
                                ["triu_hess_gamma_x_x"]),
    }


def _permutation(rows: np.ndarray, cols: np.ndarray, nrow: int, ncol: int) -> tuple[ca.Sparsity, np.ndarray]:
    """The compressed-column sparsity of distinct triplets, and which triplet each of its nonzeros is."""
    K = len(rows)
    M = sp.csc_matrix((np.arange(1, K + 1, dtype=float), (rows, cols)), shape=(nrow, ncol))
    M.sort_indices()
    if M.nnz != K:  # scipy summed duplicates
        raise ValueError("duplicate Jacobian entries")
    return ca.Sparsity(nrow, ncol, M.indptr.tolist(), M.indices.tolist()), M.data.astype(int) - 1


def _summation(rows: np.ndarray, cols: np.ndarray, nrow: int, ncol: int, source: np.ndarray | None = None,
               nvalues: int | None = None) -> tuple[ca.Sparsity, ca.DM]:
    """The compressed-column sparsity of triplets with repeats, and the constant 0/1 matrix A that sums the
    triplet values into its nonzeros (nonzeros = A @ values); triplet t has value ``values[source[t]]``
    (default: values[t]) of ``nvalues`` values."""
    K = len(rows)
    source = np.arange(K) if source is None else np.asarray(source, int)
    nvalues = K if nvalues is None else nvalues
    uniq, inv = np.unique(cols.astype(np.int64) * nrow + rows, return_inverse=True)  # column-major order
    C = sp.csc_matrix((np.ones(len(uniq)), (uniq % nrow, uniq // nrow)), shape=(nrow, ncol))
    C.sort_indices()
    A = sp.csc_matrix((np.ones(K), (inv.ravel(), source)), shape=(len(uniq), nvalues))
    A.sum_duplicates()
    A.sort_indices()
    return (ca.Sparsity(nrow, ncol, C.indptr.tolist(), C.indices.tolist()),
            ca.DM(ca.Sparsity(A.shape[0], A.shape[1], A.indptr.tolist(), A.indices.tolist()), A.data.tolist()))


def switch_stages(tr, r: ca.Function, inputs: np.ndarray) -> tuple[ca.Function, np.ndarray, np.ndarray]:
    """Free switch times: stage i's steps h-, h+ are affine in the switch unknowns S (``TimeGrid.step_affine``),
    h = c0 + c . S[js] over m = min(3, switches) distinct switches js of the stage (padded with other switches
    at coefficient 0). The stage residual r(z, h-, h+) becomes r(z, S[js], c-, c+): S[js] join the stage's
    differentiated inputs (their columns of ``inputs``), the 2 (m + 1) coefficients are its parameters."""
    aff = tr.grid.step_affine()
    ns = len(tr.grid.switches)
    m = min(3, ns)
    n = tr.n
    js = np.zeros((n - 2, m), int)
    coef = np.zeros((n - 2, 2 * (m + 1)))
    for row, i in enumerate(range(1, n - 1)):
        need = sorted(set(aff[i - 1][1]) | set(aff[i][1]))
        if len(need) > m:
            raise ValueError("a stage's steps depend on more than three switch times")
        pick = need + [j for j in range(ns) if j not in need][: m - len(need)]
        js[row] = pick
        for side, k in ((0, i - 1), (1, i)):
            c0, cs = aff[k]
            coef[row, side * (m + 1)] = c0
            coef[row, side * (m + 1) + 1: (side + 1) * (m + 1)] = [cs.get(j, 0.0) for j in pick]
    z = [ca.SX.sym(nm, r.size1_in(k)) for k, nm in enumerate(("qm", "q", "qp", "u"))]
    S = ca.SX.sym("s", m)
    c = [ca.SX.sym(f"c{k}") for k in range(2 * (m + 1))]
    hm = c[0] + sum(c[1 + k] * S[k] for k in range(m))
    hp = c[m + 1] + sum(c[m + 2 + k] * S[k] for k in range(m))
    fn = ca.Function("r_switch", [*z, S, *c], [r(*z, hm, hp)])
    return fn, np.hstack([inputs, tr.S_idx[js]]), coef


def transcription_derivatives(tr, nlp: dict, expand: bool, compile_fn=None) -> dict[str, ca.Function] | None:
    """``jac_g`` and ``hess_lag`` of a transcription's NLP (``Transcription.stagewise_derivatives``): its
    Newtonian block as ``StageRows`` (through the sample values y = P w in a reduced basis; weighted by the
    weak test functions W for reduced forces), every other row and the objective by CasADi. None where the
    weighted rows have no sample-value path (an expert's term on w)."""

    blocks = tr._blocks
    p = nlp.get("p")
    if p is not None and (not (tr.basis_q.is_identity and tr.basis_u.is_identity)
                          or ca.depends_on(blocks[tr._stage_block].expr, p)):
        return None  # (parameters: the samples basis, and stage rows free of them, only)
    sizes = [len(b.lb) for b in blocks]
    start = int(np.sum(sizes[: tr._stage_block]))
    perm = nlp["perm"]
    where = np.empty(len(perm), int)
    where[perm] = np.arange(len(perm))  # concatenated row -> row of g
    n, nq, nr = tr.n, tr.nq, tr.model.nr
    weak = not tr.basis_u.is_identity  # rows vec(s R W): weights (W^T x I) on the stage rows s r(z_i)
    nblock = len(blocks[tr._stage_block].lb)
    rows = where[start + np.arange(nblock)].reshape(-1, nr)
    weights = sp.kron(sp.csr_matrix(tr._W).T, sp.identity(nr), format="csr") if weak else None
    i = np.arange(1, n - 1)
    if tr.basis_q.is_identity and not weak:
        P, q_of, u_of = None, tr.q_idx, tr.u_idx
    else:
        # Sample values y = P w: y = [vec(Q), vec(U)], sample by sample.
        nu, nw = tr.nu, tr.nw

        def group(op, idx, dim, offset):
            # (coo_matrix(csr_array) scrambles the entries with this scipy: through csr_matrix)
            B = sp.csr_matrix(op.matrix).tocoo()  # samples x coefficients: V[d, i] = sum_j B[i, j] w[idx[j, d]]
            d = np.arange(dim)
            return ((offset + B.row[:, None] * dim + d).ravel(), idx[B.col].ravel(), np.repeat(B.data, dim))

        qr, qc, qv = group(tr.basis_q, tr.q_idx, nq, 0)
        ur, uc, uv = group(tr.basis_u, tr.u_idx, nu, n * nq)
        P = sp.csr_matrix((np.r_[qv, uv], (np.r_[qr, ur], np.r_[qc, uc])), shape=(n * nq + (n - 2) * nu, nw))
        q_of = np.arange(n * nq).reshape(n, nq)
        u_of = n * nq + np.arange((n - 2) * nu).reshape(n - 2, nu)
    inputs = np.hstack([q_of[i - 1], q_of[i], q_of[i + 1], u_of[i - 1]])
    # The other rows, in their order in g, built without the Newtonian block.
    others = [b for k, b in enumerate(blocks) if k != tr._stage_block]
    cat = np.r_[np.arange(start), np.arange(start + nblock, len(perm))]  # their concatenated rows
    order = np.argsort(where[cat], kind="stable")
    rest_rows = where[cat][order]
    g = nlp["g"]
    g_rest = ca.vertcat(*[b.expr for b in others])[order.tolist()] if len(cat) else ca.MX(0, 1)
    model = tr.model
    # With shared stage derivatives (the grids of one solve): the residual with the step as an input,
    # whose stage derivatives are derived once for every grid; else this grid's own.
    r_h = model.stage_residual(Step.INPUT, derivatives=True) if Step.INPUT in model.steps else None
    r = r_h if r_h is not None else model.stage_residual(Step.FIXED, tr.h, derivatives=True)
    params = None
    if not tr.uniform:  # a refined grid: r(z, h-, h+), the steps per stage
        r = model.stage_residual(Step.STEPS, derivatives=True)
        r_h, params = None, np.column_stack(tr.interior_steps())
    if tr.grid.H is not None:  # free switch times: the steps are affine in switch unknowns, stage inputs too
        r, inputs, params = switch_stages(tr, r, inputs)
    rest_y = None
    if P is not None:
        # The other rows and the objective as functions of the sample values too (where they are local:
        # their derivatives in the coefficients would couple every coefficient a sample touches).
        Y = ca.MX.sym("y", P.shape[0])
        Qy = ca.reshape(Y[: n * nq], nq, n)
        Uy = ca.reshape(Y[n * nq :], tr.nu, n - 2)
        fy, gy = ca.graph_substitute([nlp["f"], g_rest], [tr.Q, tr.U], [Qy, Uy])
        if not ca.depends_on(ca.vertcat(fy, gy), tr.w):  # else (an expert's term on w) CasADi's on w
            rest_y = (Y, fy, gy)
    if weak and rest_y is None:
        return None  # (the weighted rows are assembled on the sample-value path only)
    stages = StageRows(r, inputs, rows, float(blocks[tr._stage_block].scale), P, rest_y, weights,
                       step=tr.h if r_h is not None else None, params=params, shared=tr.shared)
    return derivative_functions(tr.w, nlp["f"], g, g_rest, rest_rows, len(perm), stages, expand, compile_fn, p=p)
