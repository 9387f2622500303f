"""The direct path: NLPs that are equality-constrained convex QPs are solved by one sparse KKT factorization.

When every constraint row is an equality, no unknown is bounded, every row is linear in the unknowns and
the objective is quadratic (checked symbolically: ``casadi.is_linear`` / ``casadi.is_quadratic``), the
optimum and its multipliers solve one linear system,

    [ H  J^T ] [ x   ]   [ -c         ]        g(x) = J x + g0,  f(x) = 1/2 x^T H x + c^T x + f0,
    [ J   0  ] [ lam ] = [ lbg - g0   ]        lam: CasADi's sign, grad f + J^T lam = 0.

The jet particle of the seed (fuel objective, Newtonian rows, rest and position goals) is such a problem;
IPOPT solves it in one iteration too, but pays its set-up (nlpsol) and its interior-point machinery.

J and H are read off the NLP's own functions, exactly in the sense of linear algebra: the Jacobian
pattern of g (and of grad f) is coloured (columns that share no row get one colour), and g and grad f
are evaluated on one seed per colour (``_affine``). The KKT matrix is reordered by reverse Cuthill-McKee
(bandwidth 4 on the particle) and factored by LAPACK's banded LU (``gbtrf``, partial pivoting), or by
SuperLU when the bandwidth is large.

It stays a real solver: the answer is accepted only if the KKT residual, measured with the NLP's own
g and gradient of f (and the extracted J, exact for an affine g), is within the solver's tolerances
(``constr_tol`` on the rows as posed, ``tol`` relative on stationarity), and only when the objective's
Hessian is certainly positive semidefinite (symmetric and diagonally dominant with a nonnegative
diagonal: then the KKT point is the global minimum). Anything else -- a bound, an inequality, a nonlinear
row, a singular or inconsistent system, a Hessian we cannot certify -- goes to IPOPT as before.

Unknowns fixed by their bounds (lbx = ubx, finite; an editor's window holds the motion outside it so) are
eliminated: with W the free unknowns, F the fixed ones at x_F and R the rows that touch W,

    [ H_WW    J_RW^T ] [ x_W   ]   [ -c_W - H_WF x_F          ]
    [ J_RW    0      ] [ lam_R ] = [ lbg_R - g0_R - J_RF x_F  ],

factored once per set of fixed unknowns; the other rows involve x_F alone, and the answer is checked on
every row as before (a row outside R that the fixed values do not satisfy sends the solve to IPOPT).
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp

BAND_MAX = 96  # above this (lower + upper) bandwidth after RCM, SuperLU instead of banded LU
STATUS = "Solve_Succeeded"
REFINE = 1  # refinement steps always taken
DENSE_PSD_MAX = 2000  # unknowns up to which a dense Cholesky may prove the Hessian PSD (~0.1 s at 2000)


def applies(options) -> bool:
    """Whether the options allow the direct path at all (IPOPT asked for, nothing that needs IPOPT itself)."""
    return bool(getattr(options, "direct", True)) and options.name in ("ipopt", "auto") and options.compile is not True \
        and not options.verbose


def _unbounded(lbx, ubx, lbg, ubg) -> bool:
    return (not np.isfinite(lbx).any() and not np.isfinite(ubx).any() and np.array_equal(lbg, ubg)
            and bool(np.isfinite(lbg).all()))


class _Numeric:
    """A CasADi Function of one dense vector evaluated straight into numpy memory (``Function.buffer``): no
    DM round trip, which dominates small evaluations. Falls back to an ordinary call for sparse outputs."""

    def __init__(self, fun: ca.Function):
        self.fun = fun
        self.fast = (fun.n_in() == 1 and fun.n_out() == 1 and fun.sparsity_in(0).is_dense()
                     and fun.sparsity_out(0).is_dense())
        if self.fast and not hasattr(fun, "buffer"):  # CasADi without Function.buffer
            self.fast = False
        if self.fast:
            self._buf, self._run = fun.buffer()
            self._out = np.zeros(fun.nnz_out(0))
            self._buf.set_res(0, memoryview(self._out))

    def __call__(self, x: np.ndarray) -> np.ndarray:
        x = np.ascontiguousarray(x, dtype=float)
        if not self.fast:
            return np.asarray(self.fun(x), dtype=float).ravel()
        self._buf.set_arg(0, memoryview(x))
        self._run()
        return self._out.copy()


def _affine(fun: _Numeric, pattern: ca.Sparsity, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """fun(x) = A x + y0 for an affine ``fun`` whose Jacobian has ``pattern``: (rows, cols, values of A, y0),
    from fun evaluated at zero and on one seed per colour of the pattern's columns (a colour's columns
    share no row, so each entry of A is read off exactly one evaluation)."""
    colors = pattern.uni_coloring()  # n x k: column j of the pattern has colour c where colors[j, c] != 0
    ccol, crow = colors.get_ccs()
    color_of = np.zeros(n, dtype=np.intp)
    color_of[np.asarray(crow, dtype=np.intp)] = np.repeat(np.arange(colors.size2()), np.diff(ccol))
    y0 = fun(np.zeros(n))
    Y = np.column_stack([fun((color_of == c).astype(float)) for c in range(colors.size2())]) \
        if colors.size2() else np.zeros((len(y0), 0))
    colind, row = pattern.get_ccs()
    row = np.asarray(row, dtype=np.intp)
    col = np.repeat(np.arange(n), np.diff(colind))
    return row, col, Y[row, color_of[col]] - y0[row], y0


def _certainly_psd(row: np.ndarray, col: np.ndarray, val: np.ndarray, n: int) -> bool:
    """A sufficient test for H >= 0: symmetric and diagonally dominant with a nonnegative diagonal
    (Gershgorin), or else, up to ``DENSE_PSD_MAX`` unknowns, a dense Cholesky factorization of H + delta I."""
    if len(val) == 0:
        return True
    scale = float(np.abs(val).max())
    on = row == col
    if on.all():  # diagonal (the effort objective)
        return bool(np.all(val >= 0))
    H = sp.csr_matrix((val, (row, col)), shape=(n, n))
    if abs(H - H.T).max() > 1e-12 * scale:
        return False
    d = np.zeros(n)
    np.add.at(d, row[on], val[on])
    off = np.bincount(row[~on], weights=np.abs(val[~on]), minlength=n)
    if np.all(d >= off - 1e-12 * scale):
        return True
    if n > DENSE_PSD_MAX or np.any(d < -1e-12 * scale):
        return False
    # Gram matrices such as B^T B (effort in a wavelet or B-spline basis) are PSD without being diagonally
    # dominant. A Cholesky factorization of H + delta I proves H >= -delta I; delta is far below what moves
    # the optimum at the solver's tolerances.
    try:
        np.linalg.cholesky(H.toarray() + (1e-10 * scale) * np.eye(n))
    except np.linalg.LinAlgError:
        return False
    return True


class _Triplets:
    """A sparse matrix as unique (row, col, value) triplets: products without scipy.sparse's per-call overhead,
    which is most of the cost at the particle's 100 samples."""

    def __init__(self, row: np.ndarray, col: np.ndarray, val: np.ndarray, shape: tuple[int, int]):
        self.row, self.col, self.val, self.shape = row, col, val, shape

    def __matmul__(self, z: np.ndarray) -> np.ndarray:
        return np.bincount(self.row, weights=self.val * z[self.col], minlength=self.shape[0])

    def rmatvec(self, y: np.ndarray) -> np.ndarray:
        """A^T y."""
        return np.bincount(self.col, weights=self.val * y[self.row], minlength=self.shape[1])

    def csr(self) -> sp.csr_matrix:
        return sp.csr_matrix((self.val, (self.row, self.col)), shape=self.shape)


class _Factor:
    """A factorization of the (reordered) KKT matrix that can solve again (iterative refinement)."""

    def __init__(self, K: _Triplets):
        from scipy.sparse.csgraph import reverse_cuthill_mckee

        N = K.shape[0]
        self.order = np.asarray(reverse_cuthill_mckee(K.csr(), symmetric_mode=True), dtype=np.intp)
        inv = np.empty(N, dtype=np.intp)
        inv[self.order] = np.arange(N)
        i, j = inv[K.row], inv[K.col]
        kl, ku = int(np.max(i - j, initial=0)), int(np.max(j - i, initial=0))
        self.band = kl + ku
        self._splu = None
        if self.band <= BAND_MAX:
            ab = np.zeros((2 * kl + ku + 1, N), order="F")  # LAPACK's layout: no copy on the way in
            ab[kl + ku + i - j, j] = K.val  # the triplets are unique
            gbtrf, self._gbtrs = sla.get_lapack_funcs(("gbtrf", "gbtrs"), (ab,))
            self._lu, self._piv, info = gbtrf(ab, kl, ku, overwrite_ab=True)
            if info != 0:
                raise np.linalg.LinAlgError(f"singular KKT matrix (gbtrf info {info})")
            self._kl, self._ku = kl, ku
        else:
            from scipy.sparse.linalg import splu

            self._splu = splu(sp.csc_matrix((K.val, (i, j)), shape=K.shape))  # RuntimeError when singular

    def solve(self, rhs: np.ndarray) -> np.ndarray:
        b = rhs[self.order]
        if self._splu is not None:
            z = self._splu.solve(b)
        else:
            z, info = self._gbtrs(self._lu, self._kl, self._ku, b, self._piv)
            if info != 0:
                raise np.linalg.LinAlgError(f"gbtrs info {info}")
        out = np.empty_like(z)
        out[self.order] = z
        return out


class DirectQP:
    """The KKT data of an equality-constrained QP, read once from the NLP; ``solve`` per right-hand side."""

    def __init__(self, x: ca.MX, f: ca.MX, g: ca.MX, g_fun: ca.Function):
        n = x.shape[0]
        self.n, self.m = n, g.shape[0]
        self._g = _Numeric(g_fun)
        grad = ca.gradient(f, x)
        self._grad_f = _Numeric(ca.Function("grad_f", [x], [ca.densify(grad)]))
        jr, jc, jv, self.g0 = _affine(self._g, ca.jacobian_sparsity(g, x), n)
        hr, hc, hv, self.c = _affine(self._grad_f, ca.jacobian_sparsity(grad, x), n)
        if not _certainly_psd(hr, hc, hv, n):
            raise ValueError("the objective's Hessian is not certainly positive semidefinite")
        self._J = _Triplets(jr, jc, jv, (self.m, n))
        self._H = _Triplets(hr, hc, hv, (n, n))
        self._reduced: tuple | None = None  # (fixed mask, the K it was made from, factor, free, rows, reduced K)
        self._held: tuple | None = None  # (that reduced tuple, x_F, H_WF x_F, J_RF x_F)
        # K = [[H, J^T], [J, 0]]: the blocks do not overlap and each pattern entry is unique
        N = n + self.m
        self._K = _Triplets(np.concatenate([hr, jc, n + jr]), np.concatenate([hc, n + jr, jc]),
                            np.concatenate([hv, jv, jv]), (N, N))
        self._factor: _Factor | None = None

    @staticmethod
    def recognize(nlp: dict, lbx, ubx, g_fun: ca.Function) -> "DirectQP | None":
        """The direct path for this NLP, or None when it is not an unbounded equality-constrained convex QP."""
        if not _unbounded(lbx, ubx, nlp["lbg"], nlp["ubg"]) or nlp["g"].shape[0] == 0:
            return None
        x, f, g = nlp["x"], nlp["f"], nlp["g"]
        try:
            if not (ca.is_linear(g, x) and ca.is_quadratic(f, x)):
                return None
            return DirectQP(x, f, g, g_fun)
        except (RuntimeError, NotImplementedError, ValueError, TypeError, AttributeError):
            return None  # whatever CasADi cannot certify or extract goes to the NLP solver

    def solve(self, lbx, ubx, lbg, ubg, tol: float, constr_tol: float):
        """(x, lam_g, g(x), note) at the optimum, or None when the direct path cannot vouch for an answer."""
        if not _unbounded(lbx, ubx, lbg, ubg):
            lbx, ubx = np.asarray(lbx, float), np.asarray(ubx, float)
            fixed = np.isfinite(lbx) & (lbx == ubx)
            if not fixed.any() or not _unbounded(np.where(fixed, -np.inf, lbx), np.where(fixed, np.inf, ubx), lbg, ubg):
                return None
            return self._solve_fixed(fixed, lbx, np.asarray(lbg, float), tol, constr_tol)
        rhs = np.concatenate([-self.c, np.asarray(lbg, float) - self.g0])
        try:
            if self._factor is None:
                self._factor = _Factor(self._K)
            z = self._factor.solve(rhs)
            for _ in range(REFINE):  # iterative refinement: pivoting across rows of scale 1/h and h^2 loses digits
                z = z + self._factor.solve(rhs - self._K @ z)
            for _ in range(3):  # check with the NLP's own functions; refine further if needed
                x, lam = z[: self.n], z[self.n:]
                g = self._g(x)
                gradf = self._grad_f(x)
                primal = float(np.max(np.abs(g - lbg), initial=0.0))
                dual = float(np.max(np.abs(gradf + self._J.rmatvec(lam)), initial=0.0))
                gf = float(np.max(np.abs(gradf), initial=0.0))
                if np.isfinite(primal) and np.isfinite(dual) and primal <= constr_tol and dual <= tol * max(1.0, gf):
                    note = (f"{STATUS}: direct KKT solve (equality-constrained convex QP; "
                            f"primal residual {primal:.1e}, dual {dual:.1e})")
                    return x, lam, g, note
                z = z + self._factor.solve(rhs - self._K @ z)
        except (np.linalg.LinAlgError, RuntimeError, ValueError):
            return None
        return None


    def _solve_fixed(self, fixed: np.ndarray, lbx: np.ndarray, lbg: np.ndarray, tol: float, constr_tol: float):
        """``solve`` with the unknowns ``fixed`` held at ``lbx``: the reduced KKT system (module docstring)."""
        n, m, H, J = self.n, self.m, self._H, self._J
        try:
            red = self._reduced
            if red is None or red[1] is not self._K or not np.array_equal(red[0], fixed):
                free = ~fixed
                widx = np.flatnonzero(free)
                touch = np.zeros(m, bool)
                touch[J.row[free[J.col]]] = True
                ridx = np.flatnonzero(touch)
                nw, nr = len(widx), len(ridx)
                winv, rinv = np.full(n, -1), np.full(m, -1)
                winv[widx], rinv[ridx] = np.arange(nw), np.arange(nr)
                kh, kj = free[H.row] & free[H.col], touch[J.row] & free[J.col]
                Kr = _Triplets(np.concatenate([winv[H.row[kh]], winv[J.col[kj]], nw + rinv[J.row[kj]]]),
                               np.concatenate([winv[H.col[kh]], nw + rinv[J.row[kj]], winv[J.col[kj]]]),
                               np.concatenate([H.val[kh], J.val[kj], J.val[kj]]), (nw + nr, nw + nr))
                red = self._reduced = (fixed.copy(), self._K, _Factor(Kr), widx, ridx, Kr)
                # J_RW (its entries in J's order): J^T lam on W, lam being zero off R
                self._J_rw = _Triplets(J.row[kj], winv[J.col[kj]], J.val[kj], (m, nw))
            _, _, factor, widx, ridx, Kr = red
            nw = len(widx)
            xf = np.where(fixed, lbx, 0.0)
            held = self._held  # (x_F, H_WF x_F, J_RF x_F) of the last solve: a window's held motion repeats
            if held is None or held[0] is not red or not np.array_equal(held[1], xf):
                held = self._held = (red, xf, (H @ xf)[widx], (J @ xf)[ridx])
            rhs = np.concatenate([-self.c[widx] - held[2], lbg[ridx] - self.g0[ridx] - held[3]])
            z = factor.solve(rhs)
            for _ in range(REFINE):
                z = z + factor.solve(rhs - Kr @ z)
            for _ in range(3):
                x = xf.copy()
                x[widx] = z[:nw]
                lam = np.zeros(m)
                lam[ridx] = z[nw:]
                g = self._g(x)
                gradf = self._grad_f(x)
                primal = float(np.max(np.abs(g - lbg), initial=0.0))
                dual = float(np.max(np.abs(gradf[widx] + self._J_rw.rmatvec(lam)), initial=0.0))
                gf = float(np.max(np.abs(gradf[widx]), initial=0.0))
                if np.isfinite(primal) and np.isfinite(dual) and primal <= constr_tol and dual <= tol * max(1.0, gf):
                    note = (f"{STATUS}: direct KKT solve (equality-constrained convex QP, {int(fixed.sum())} "
                            f"unknowns fixed; primal residual {primal:.1e}, dual {dual:.1e})")
                    return x, lam, g, note
                z = z + factor.solve(rhs - Kr @ z)
        except (np.linalg.LinAlgError, RuntimeError, ValueError):
            return None
        return None


class _WithP:
    """A Function of (x, p) evaluated as one of x at the parameter values held in ``values[0]`` (straight
    into numpy memory, as ``_Numeric``, when both inputs and the output are dense)."""

    def __init__(self, fun: ca.Function, values: list):
        self.fun, self.values = fun, values
        self.fast = (hasattr(fun, "buffer") and fun.n_in() == 2 and fun.n_out() == 1
                     and all(fun.sparsity_in(i).is_dense() for i in range(2)) and fun.sparsity_out(0).is_dense())
        if self.fast:
            self._buf, self._run = fun.buffer()
            self._out = np.zeros(fun.nnz_out(0))
            self._buf.set_res(0, memoryview(self._out))

    def __call__(self, x: np.ndarray) -> np.ndarray:
        if not self.fast:
            return np.asarray(self.fun(x, self.values[0]), dtype=float).ravel()
        x = np.ascontiguousarray(x, dtype=float)
        p = np.ascontiguousarray(self.values[0], dtype=float)
        self._buf.set_arg(0, memoryview(x))
        self._buf.set_arg(1, memoryview(p))
        self._run()
        return self._out.copy()


class ParametricQP(DirectQP):
    """``DirectQP`` of an NLP with parameters ``p`` (``Transcription(parametric=True)``): ``set_p`` re-reads
    the constant terms g(0) and grad f(0) for new values (goal targets), and the Jacobian and the Hessian
    (weights scale the Hessian), keeping the factorization while the KKT matrix is unchanged."""

    def __init__(self, x: ca.MX, p: ca.MX, f: ca.MX, g: ca.MX, p_values: np.ndarray):
        fs, gs = ca.substitute([f, g], [p], [ca.MX(ca.DM(np.asarray(p_values, float)))])
        super().__init__(x, fs, gs, ca.Function("g", [x], [gs]))
        grad = ca.gradient(f, x)
        self._values = [np.array(p_values, float)]
        self._g = _WithP(ca.Function("g", [x, p], [g]), self._values)
        self._grad_f = _WithP(ca.Function("grad_f", [x, p], [ca.densify(grad)]), self._values)
        self._patterns = (ca.jacobian_sparsity(g, x), ca.jacobian_sparsity(grad, x))
        # which parameters the Jacobian and the Hessian depend on (weights scale the Hessian; targets are
        # constant terms): only a change of those re-reads them
        self._enters = [np.zeros(p.shape[0], bool) for _ in range(2)]
        for mask, expr in zip(self._enters, (ca.jacobian(g, x), ca.jacobian(grad, x))):
            if expr.nnz():
                cols = np.diff(np.asarray(ca.jacobian_sparsity(expr.nz[:], p).get_ccs()[0]))
                mask[:] = cols > 0
        self.p = np.array(p_values, float)

    @staticmethod
    def recognize(nlp: dict, lbx, ubx, p_values: np.ndarray) -> "ParametricQP | None":
        if not _unbounded(lbx, ubx, nlp["lbg"], nlp["ubg"]) or nlp["g"].shape[0] == 0:
            return None
        x, p, f, g = nlp["x"], nlp["p"], nlp["f"], nlp["g"]
        try:
            if not (ca.is_linear(g, x) and ca.is_quadratic(f, x)):
                return None
            return ParametricQP(x, p, f, g, p_values)
        except (RuntimeError, NotImplementedError, ValueError, TypeError, AttributeError):
            return None

    def set_p(self, p_values: np.ndarray) -> None:
        """Solve for these parameter values from now on."""
        pv = np.asarray(p_values, float)
        if np.array_equal(pv, self.p):
            return
        old = self._values[0]
        self._values[0] = pv.copy()
        n = self.n
        changed = pv != self.p
        g0, c = self._g(np.zeros(n)), self._grad_f(np.zeros(n))
        if not any((changed & mask).any() for mask in self._enters):
            self.g0, self.c, self.p = g0, c, pv.copy()
            return
        jr, jc, jv, g0 = _affine(self._g, self._patterns[0], n)
        hr, hc, hv, c = _affine(self._grad_f, self._patterns[1], n)
        K = _Triplets(np.concatenate([hr, jc, n + jr]), np.concatenate([hc, n + jr, jc]),
                      np.concatenate([hv, jv, jv]), self._K.shape)
        if not (np.array_equal(K.row, self._K.row) and np.array_equal(K.col, self._K.col)
                and np.array_equal(K.val, self._K.val)):
            if not _certainly_psd(hr, hc, hv, n):
                self._values[0] = old
                raise ValueError("the objective's Hessian is not certainly positive semidefinite")
            self._J, self._K, self._factor = _Triplets(jr, jc, jv, (self.m, n)), K, None
            self._H = _Triplets(hr, hc, hv, (n, n))
        self.g0, self.c, self.p = g0, c, pv.copy()
