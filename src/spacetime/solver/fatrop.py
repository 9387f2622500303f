"""Fatrop (CasADi's structure-exploiting interior point, ``nlpsol(..., "fatrop", ...)``) on our transcription.

Fatrop wants an optimal-control problem: per stage k, states x_k and controls u_k, explicit dynamics
x_{k+1} = F_k(x_k, u_k) (gap-closing rows with identity on x_{k+1}), path rows g_k(x_k, u_k), and a
Lagrangian Hessian that is block diagonal by stage. Our NLP is on positions: the Newtonian row of sample i,
r(q_{i-1}, q_i, q_{i+1}, u_i) = 0, is implicit in q_{i+1}, and a few rows and cost terms couple
neighbouring samples (ghost rest rows, the trapezoid effort's extrapolated end forces, velocities).

The lifting (exact: the same NLP after a linear change of unknowns, so the same optimum):

- stage k's controls are the unknowns of sample k (q_k, then u_k);
- every row sits at the stage of the latest sample it touches, ``hi``; every unknown v of sample s that a
  row at a later stage needs is *carried*: copied into the states x_{s+1}, ..., x_{need(v)}. The dynamics
  are these copies, x_{k+1} = (carried part of x_k, carried part of u_k): linear, explicit, identity on
  x_{k+1}. The Newtonian row of sample i sits at stage i + 1 and reads q_{i-1}, q_i, u_i from x_{i+1}.
- the objective's Hessian couples some unknowns (the trapezoid effort: u_1 with u_2); each connected set
  of coupled unknowns is evaluated at the copies of the stage of its latest sample, so the lifted
  objective's Hessian is block diagonal too.

Bounds stay on the original unknowns (Fatrop makes them stage inequalities); copies are free. The
derivatives are CasADi's own, of the lifted NLP (its Fatrop interface takes no user Jacobian or Hessian):
the rest rows are expanded with the copies substituted. Fatrop's ``nlp_hess_l`` is the full symmetric
Hessian with the Lagrangian's gradient.

``lift(tr)`` returns the lifted NLP, or a reason why it does not apply: a free duration (the step is one
unknown shared by every stage), reduced bases (a coefficient moves many samples), derived forces, a stage
with more equality rows than it can carry. An expert's rows and costs (``tr.add_constraint``, ``add_cost``)
are placed like any other, by the samples they touch.

``SolverOptions(name="auto")`` runs IPOPT, never Fatrop: where Fatrop converges it reaches IPOPT's optimum,
but it was measured slower on every benchmark problem (docs/decisions/012-solver-fatrop-auto.md).
Fatrop's settings (``settings.FatropSettings``, ``SolverOptions.fatrop``): ``expand`` the lifted graph to SX,
and its options that differ from Fatrop's defaults: the LU of each stage's equality block keeps pivots down
to 1e-12 (our h^2-scaled Newtonian rows have force derivatives of h^2), and the barrier starts at 1e-2.
"""

from __future__ import annotations

import contextlib
import tempfile
import time
from dataclasses import dataclass

import casadi as ca
import numpy as np

PLUGIN = "fatrop"
#: Why ``name="auto"`` runs IPOPT (``choose``; ``Motion.formulation["solver_choice"]``).
AUTO_CHOICE = "ipopt: Fatrop was measured slower on every benchmark problem (docs/decisions/012-solver-fatrop-auto.md)"


def available() -> bool:
    try:
        return bool(ca.has_nlpsol(PLUGIN))
    except Exception:  # pragma: no cover - an old casadi
        return False


@dataclass
class Lifted:
    """The stage-ordered lifted NLP and how it maps to the transcription's."""

    z: ca.MX
    f: ca.MX
    g: ca.MX
    lbz: np.ndarray
    ubz: np.ndarray
    lbg: np.ndarray
    ubg: np.ndarray
    canon: np.ndarray  # w = z[canon]
    copies: np.ndarray  # z = w[copies] for a consistent lifted point (every copy equal to its original)
    row_of: np.ndarray  # row of the lifted g holding the original row r: g[r] = g_L[row_of[r]]
    N: int
    nx: list
    nu: list
    ng: list


def why_not(tr) -> str | None:
    """Why the lifting does not apply to this transcription (None: it does)."""
    if tr.free_time:
        return "free duration (the step is an unknown shared by every stage)"
    if tr.switching:
        return "free contact times (a switch time is an unknown shared by the stages of its segments)"
    if not (tr.basis_q.is_identity and tr.basis_u.is_identity):
        return "reduced basis (a coefficient moves many samples)"
    if tr.basis_u.is_derived:
        return "derived forces"
    if tr._stage_block is None:
        return "no Newtonian stage rows"
    if not tr.uniform:
        return "refined grid (the lifting's stage rows take one step h)"
    return None


def lift(tr) -> Lifted | str:
    """The Fatrop-structured NLP of ``tr`` (see the module docstring), or a reason why not."""
    reason = why_not(tr)
    if reason:
        return reason
    nlp = tr.nlp()
    w, f = tr.w, nlp["f"]
    nw, n, nq, nu_ = tr.nw, tr.n, tr.nq, tr.nu
    samp = np.asarray(tr.x_stage, int)  # sample of every unknown
    blocks = tr._blocks
    sb = tr._stage_block
    others = [b for k, b in enumerate(blocks) if k != sb]
    g_rest = ca.vertcat(*[b.expr for b in others]) if others else ca.MX(0, 1)
    lb_rest = np.concatenate([b.lb for b in others]) if others else np.zeros(0)
    ub_rest = np.concatenate([b.ub for b in others]) if others else np.zeros(0)
    # where each block's rows are in the original g (sorted by stage, nlp["perm"])
    perm = nlp["perm"]
    where = np.empty(len(perm), int)
    where[perm] = np.arange(len(perm))
    sizes = [len(b.lb) for b in blocks]
    starts = np.r_[0, np.cumsum(sizes)]
    stage_rows_orig = where[starts[sb] + np.arange(sizes[sb])]
    rest_rows_orig = np.concatenate([where[starts[k] + np.arange(sizes[k])] for k in range(len(blocks)) if k != sb]) \
        if others else np.zeros(0, int)

    # Which samples every rest row touches.
    Jr = ca.jacobian_sparsity(g_rest, w) if g_rest.shape[0] else ca.Sparsity(0, nw)
    rr, rc = (np.asarray(v, int) for v in Jr.get_triplet())
    m_rest = g_rest.shape[0]
    hi = np.zeros(m_rest, int)
    lo = np.full(m_rest, n)
    if len(rr):
        np.maximum.at(hi, rr, samp[rc])
        np.minimum.at(lo, rr, samp[rc])
    lo = np.minimum(lo, hi)

    # The objective's Hessian: connected sets of coupled unknowns, each evaluated at its latest sample.
    Hf = ca.jacobian_sparsity(ca.gradient(f, w), w)
    hr, hc = (np.asarray(v, int) for v in Hf.get_triplet())
    parent = np.arange(nw)

    def find(a):
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        return a

    for a, b in zip(hr, hc):
        if a != b:
            ra, rb = find(a), find(b)
            if ra != rb:
                parent[ra] = rb
    roots = np.array([find(v) for v in range(nw)])
    comp_hi = np.zeros(nw, int)
    np.maximum.at(comp_hi, roots, samp)
    c_f = comp_hi[roots]  # stage at which each unknown enters the objective

    # How long every unknown must be carried.
    need = np.maximum(samp, c_f)
    N_st = n - 2
    inputs = np.hstack([tr.q_idx[:-2], tr.q_idx[1:-1], tr.q_idx[2:], tr.u_idx])  # [N_st, 3nq+nu], stage i+1
    st_stage = np.arange(2, n)  # the Newtonian rows of sample i (row index i-1) sit at stage i+1
    np.maximum.at(need, inputs.ravel(), np.repeat(st_stage, inputs.shape[1]))
    # Fatrop needs at most nx_k + nu_k equalities per stage (the bounds that fix an unknown count too): rows
    # that do not fit are moved on to the next stage, their unknowns carried one stage longer.
    K = n
    hi0 = hi.copy()
    row_stage = hi.copy()
    eq_rest = lb_rest == ub_rest
    cols_of = [[] for _ in range(m_rest)]
    for a, b in zip(rr, rc):
        cols_of[a].append(int(b))
    if len(rr):
        np.maximum.at(need, rc, row_stage[rr])
    diff = np.zeros(K + 2, int)
    np.add.at(diff, samp + 1, 1)
    np.add.at(diff, need + 1, -1)
    nr = tr.model.nr
    fixed = np.zeros(K, int)
    np.add.at(fixed, samp[tr.lbx == tr.ubx], 1)
    eq_count = fixed.copy()
    np.add.at(eq_count, st_stage, nr)
    np.add.at(eq_count, row_stage[eq_rest], 1)
    by_stage = [[] for _ in range(K)]
    for j in np.nonzero(eq_rest)[0]:
        by_stage[row_stage[j]].append(int(j))
    own_n = np.bincount(samp, minlength=K)
    carried = 0
    for k in range(K):
        carried += diff[k]
        while eq_count[k] > carried + own_n[k]:
            if k == K - 1 or not by_stage[k]:
                return f"more equality rows than unknowns at stage {k} (Fatrop needs them stage by stage)"
            j = by_stage[k].pop()
            row_stage[j] = k + 1
            by_stage[k + 1].append(j)
            eq_count[k] -= 1
            eq_count[k + 1] += 1
            for v in cols_of[j]:
                if need[v] < k + 1:
                    diff[need[v] + 1] += 1
                    diff[k + 2] -= 1
                    need[v] = k + 1
    hi = row_stage

    # Layout of z: stage k = [x_k (carried unknowns of earlier samples, by sample then index), u_k (sample k's)].
    idx: dict[tuple[int, int], int] = {}
    nx, nuk = [], []
    copies = []
    lbz, ubz = [], []
    own = [np.nonzero(samp == k)[0] for k in range(K)]
    carried_by = [[] for _ in range(K)]
    for v in np.argsort(samp * (nw + 1) + np.arange(nw), kind="stable"):
        for k in range(samp[v] + 1, need[v] + 1):
            carried_by[k].append(int(v))
    pos = 0
    for k in range(K):
        xs = carried_by[k]
        for v in xs:
            idx[(v, k)] = pos
            pos += 1
        for v in own[k]:
            idx[(int(v), k)] = pos
            pos += 1
        nx.append(len(xs))
        nuk.append(len(own[k]))
        copies.extend(xs)
        copies.extend(own[k].tolist())
        lbz.append(np.full(len(xs), -np.inf))
        lbz.append(tr.lbx[own[k]])
        ubz.append(np.full(len(xs), np.inf))
        ubz.append(tr.ubx[own[k]])
    nz = pos
    copies = np.asarray(copies, int)
    canon = np.array([idx[(v, samp[v])] for v in range(nw)], int)
    z = ca.MX.sym("z", nz)
    zs = ca.SX.sym("z", nz)

    def at(vs, k):
        return [idx[(int(v), int(k))] for v in vs]

    # Rows, each tagged with its stage and a kind (0: gap, 1: path) for the ordering.
    exprs, stage_of, kind, lbg, ubg, orig = [], [], [], [], [], []
    # gap rows: x_{k+1} - copy = 0
    gi = []
    gs = []
    gstage = []
    for k in range(K - 1):
        for v in carried_by[k + 1]:
            gi.append(idx[(v, k + 1)])
            gs.append(idx[(v, k)])
            gstage.append(k)
    gi, gs, gstage = np.asarray(gi, int), np.asarray(gs, int), np.asarray(gstage, int)
    # rest rows, their unknowns read at the copies of their stage (expanded, substituted)
    ws = ca.SX.sym("w", nw)
    gr = ca.Function("rest", [w], [g_rest]).expand()(ws) if m_rest else ca.SX(0, 1)
    pieces = []
    single = np.nonzero((lo == hi0) & (hi == hi0))[0]  # rows of one sample, at its stage: no copies to read
    multi = np.setdiff1d(np.arange(m_rest), single)
    if len(single):
        pieces.append(ca.substitute(gr[single.tolist()], ws, zs[canon.tolist()]))
    if len(multi):
        for k in np.unique(hi[multi]):
            rows_k = multi[hi[multi] == k]
            sel = np.isin(rr, rows_k)
            vs = np.unique(rc[sel])
            pieces.append(ca.substitute(gr[rows_k.tolist()], ws[vs.tolist()], zs[at(vs, k)]))
    # the rows in the order of ``pieces``: one-sample rows, then the others stage by stage
    rest_expr_rows = np.r_[single, *[multi[hi[multi] == k] for k in np.unique(hi[multi])]].astype(int)
    rest_L_sx = ca.vertcat(*pieces) if pieces else ca.SX(0, 1)
    rest_L = ca.Function("rest_L", [zs], [rest_L_sx])(z) if m_rest else ca.MX(0, 1)

    # Assemble: gap rows, stage rows, rest rows (in rest_expr_rows order), then sort by (stage, kind).
    st_rows_stage = np.repeat(st_stage, nr)
    n_gap, n_st, n_re = len(gi), N_st * nr, len(rest_expr_rows)
    key_stage = np.r_[gstage, st_rows_stage, hi[rest_expr_rows]]
    key_kind = np.r_[np.zeros(n_gap, int), np.ones(n_st + n_re, int)]
    order = np.lexsort((np.arange(len(key_stage)), key_kind, key_stage))
    pos_of = np.empty(len(order), int)
    pos_of[order] = np.arange(len(order))
    lb_all = np.r_[np.zeros(n_gap), np.zeros(n_st), lb_rest[rest_expr_rows]]
    ub_all = np.r_[np.zeros(n_gap), np.zeros(n_st), ub_rest[rest_expr_rows]]

    # Newtonian rows on the lifted inputs.
    inputs_L = np.array([at(inputs[i], i + 2) for i in range(N_st)], int)
    scale = float(blocks[sb].scale)
    r = tr.model.residual(tr.h)
    Z = ca.reshape(z[inputs_L.ravel().tolist()], inputs_L.shape[1], N_st)
    zsplit = ca.vertsplit(Z, np.cumsum([0, nq, nq, nq, nu_]).tolist())
    R = r.map(N_st)(*zsplit)
    gap = z[gi.tolist()] - z[gs.tolist()] if n_gap else ca.MX(0, 1)
    g_all = ca.vertcat(gap, scale * ca.vec(R), rest_L)
    g_L = g_all[order.tolist()]
    # The objective at its stage copies.
    f_L = ca.Function("f", [w], [f])(z[[idx[(v, int(c_f[v]))] for v in range(nw)]])

    # Original rows -> lifted rows.
    row_of = np.empty(len(perm), int)
    row_of[stage_rows_orig] = pos_of[n_gap + np.arange(n_st)]
    if m_rest:
        row_of[rest_rows_orig[rest_expr_rows]] = pos_of[n_gap + n_st + np.arange(n_re)]
    ng = np.zeros(K, int)
    np.add.at(ng, key_stage[key_kind == 1], 1)
    return Lifted(z, f_L, g_L, np.concatenate(lbz), np.concatenate(ubz), lb_all[order], ub_all[order], canon,
                  copies, row_of, K - 1, nx, nuk, ng.tolist())


class FatropPath:
    """Solve a transcription with Fatrop on its lifted NLP; ``FatropPath.build(tr, options)`` is the reason
    (a string) when the lifting does not apply."""

    def __init__(self, tr, lifted: Lifted, options):
        self.tr, self.L = tr, lifted
        fs = options.fatrop
        opts = {
            "structure_detection": "manual", "N": lifted.N, "nx": lifted.nx, "nu": lifted.nu, "ng": lifted.ng,
            "expand": fs.expand, "print_time": False,
            "fatrop": dict(fs.options, print_level=10 if options.verbose else 0, tol=options.tol,
                           constr_viol_tol=options.constr_tol, max_iter=options.max_iter),
        }
        extra = {k[len("fatrop."):]: v for k, v in options.options.items() if k.startswith("fatrop.")}
        opts["fatrop"].update(extra)
        nlp = {"x": lifted.z, "f": lifted.f, "g": lifted.g}
        with tempfile.TemporaryDirectory() as tmp, contextlib.chdir(tmp):  # the interface saves
            self.solver = ca.nlpsol("spacetime_fatrop", PLUGIN, nlp, opts)     # nlp_hess_l.casadi in the cwd

    @classmethod
    def build(cls, tr, options) -> "FatropPath | str":
        if not available():
            return "this casadi has no fatrop plugin"
        L = lift(tr)
        if isinstance(L, str):
            return L
        return cls(tr, L, options)

    def solve(self, x0, lbx, ubx, lbg, ubg) -> dict:
        L = self.L
        z0 = np.asarray(x0, float)[L.copies]
        lbz, ubz = L.lbz.copy(), L.ubz.copy()
        lbz[L.canon], ubz[L.canon] = lbx, ubx
        lbgL, ubgL = L.lbg.copy(), L.ubg.copy()
        lbgL[L.row_of], ubgL[L.row_of] = lbg, ubg
        t0 = time.perf_counter()
        sol = self.solver(x0=z0, lbx=lbz, ubx=ubz, lbg=lbgL, ubg=ubgL)
        wall = time.perf_counter() - t0
        zs = np.asarray(sol["x"]).ravel()
        gL = np.asarray(sol["g"]).ravel()
        lam = np.asarray(sol["lam_g"]).ravel()
        lamx = np.asarray(sol["lam_x"]).ravel()
        return {"x": zs[L.canon], "g": gL[L.row_of], "lam_g": lam[L.row_of], "lam_x": lamx[L.canon],
                "stats": self.solver.stats(), "wall": wall}


def choose(tr, options):
    """(FatropPath or None, why): what ``CompiledProblem`` runs for ``options.name`` "fatrop" or "auto" ("auto"
    is IPOPT: ``AUTO_CHOICE``). Fatrop has no iteration callback: with ``keep_best`` a failed Fatrop solve
    returns its last iterate, and ``on_iterate`` hears of the end only."""
    if options.name == "auto":
        return None, AUTO_CHOICE
    if options.compile is True:
        return None, "ipopt: compile=True compiles IPOPT's derivative functions"
    path = FatropPath.build(tr, options)
    if isinstance(path, str):
        return None, f"ipopt: Fatrop does not apply ({path})"
    return path, "fatrop: stage-ordered lifting (spacetime.solver.fatrop)"


def solve_motion(cp, path: "FatropPath", x0, bounds):
    """Solve with Fatrop and turn the result into ``cp``'s Motion (as ``CompiledProblem.solve`` does)."""
    from ..motion import SolverInfo
    from .backends import status_of

    lbx, ubx, lbg, ubg = bounds
    try:
        r = path.solve(x0, lbx, ubx, lbg, ubg)
    except RuntimeError as exc:  # Fatrop asserts on structure it cannot handle at run time
        return None, f"error: {exc}".splitlines()[0]
    x, g, stats = r["x"], r["g"], dict(r["stats"])
    if stats.get("success"):
        stats["return_status"] = "Solve_Succeeded"
    else:  # Fatrop's return flag is 1 for every failure: say which one we can tell
        limit = int(stats.get("iter_count", 0)) >= cp.options.max_iter
        stats["return_status"] = "Maximum_Iterations_Exceeded" if limit else \
            f"fatrop failed (return flag {stats.get('return_status')}, {stats.get('unified_return_status', '')})"
    status = status_of(stats, cp.violation(x, g), cp.options.constr_tol)
    info = SolverInfo("fatrop", int(stats.get("iter_count", 0)), r["wall"], cp.build_s,
                      str(stats.get("return_status", "")))
    return cp.finish(x, g, status, stats, r["lam_g"], r["lam_x"], info), None
