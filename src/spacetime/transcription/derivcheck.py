"""A derivative checker that ships with the library: CasADi's exact derivatives against finite differences.

Every term compiles to CasADi expressions whose Jacobians and Hessians CasADi derives; this checks them
(and so our transcription of every term) against central differences at any point, by the rows and
columns that are actually nonzero. Where the solver uses the stage-by-stage Jacobian and Hessian
(``transcription.stagewise``, articulated figures), those are the ones checked.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from .nlp import Transcription


@dataclass
class DerivativeCheck:
    """Largest relative errors, |exact - fd| / max(1, |exact|), of each derivative the solver uses."""

    gradient_error: float
    jacobian_error: float
    hessian_error: float
    columns_checked: int
    worst: list[tuple[str, int, int, float, float]] = field(default_factory=list)

    def ok(self, tol: float = 1e-5) -> bool:
        return max(self.gradient_error, self.jacobian_error, self.hessian_error) <= tol

    def __str__(self) -> str:
        return (f"gradient {self.gradient_error:.2e}, jacobian {self.jacobian_error:.2e}, "
                f"hessian {self.hessian_error:.2e} over {self.columns_checked} columns")


def check_derivatives(tr: Transcription, x: np.ndarray | None = None, *, eps: float = 1e-6, seed: int = 0,
                      max_columns: int = 400, stagewise: bool = True) -> DerivativeCheck:
    """Compare the NLP's gradient, constraint Jacobian and Lagrangian Hessian with central differences.

    ``x`` defaults to the initial guess plus a random perturbation (so no term sits at a kink or a zero).
    At most ``max_columns`` unknowns (chosen at random) are perturbed. ``stagewise=False`` checks CasADi's
    derivatives of the whole graph even where the solver would use the stage-by-stage ones.
    """
    rng = np.random.default_rng(seed)
    nlp = tr.nlp()
    w, f, g = nlp["x"], nlp["f"], nlp["g"]
    if x is None:
        x0 = np.nan_to_num(tr.initial_guess(), posinf=1.0, neginf=-1.0)
        x = x0 + 0.1 * rng.standard_normal(tr.nw) * (1.0 + np.abs(x0))
    lam = rng.standard_normal(g.shape[0])
    lam_s = ca.MX.sym("lam", g.shape[0])
    lagr = f + ca.dot(lam_s, g)
    F = ca.Function("fg", [w], [f, g])
    grad_l = ca.gradient(lagr, w)
    D = ca.Function("d", [w, lam_s], [ca.gradient(f, w), ca.jacobian(g, w), ca.jacobian(grad_l, w), grad_l])
    gf, J, H, _ = (np.asarray(ca.DM(v).full()) for v in D(x, lam))
    fns = tr.stagewise_derivatives() if stagewise and tr.model.expand else None
    if fns is not None:  # what the solver is handed: jac_g, and the upper triangle of the Hessian
        J = np.asarray(ca.DM(fns["jac_g"](x, ca.DM(0, 1))[1]).full())
        Hu = np.asarray(ca.DM(fns["hess_lag"](x, ca.DM(0, 1), 1.0, lam)).full())
        H = Hu + Hu.T - np.diag(np.diag(Hu))
    GL = ca.Function("gl", [w, lam_s], [grad_l])

    cols = np.arange(tr.nw) if tr.nw <= max_columns else np.sort(rng.choice(tr.nw, max_columns, replace=False))
    worst: list[tuple[str, int, int, float, float]] = []
    eg = ej = eh = 0.0
    for j in cols:
        step = eps * max(1.0, abs(x[j]))
        xp, xm = x.copy(), x.copy()
        xp[j] += step
        xm[j] -= step
        fp, gp = F(xp)
        fm, gm = F(xm)
        d_f = (float(fp) - float(fm)) / (2 * step)
        d_g = (np.asarray(gp).ravel() - np.asarray(gm).ravel()) / (2 * step)
        d_l = (np.asarray(GL(xp, lam)).ravel() - np.asarray(GL(xm, lam)).ravel()) / (2 * step)
        e = abs(gf[j, 0] - d_f) / max(1.0, abs(gf[j, 0]))
        if e > eg:
            eg = e
            worst.append(("gradient", 0, int(j), float(gf[j, 0]), d_f))
        rel = np.abs(J[:, j] - d_g) / np.maximum(1.0, np.abs(J[:, j]))
        if rel.size and rel.max() > ej:
            r = int(rel.argmax())
            ej = float(rel.max())
            worst.append(("jacobian", r, int(j), float(J[r, j]), float(d_g[r])))
        rel = np.abs(H[:, j] - d_l) / np.maximum(1.0, np.abs(H[:, j]))
        if rel.size and rel.max() > eh:
            r = int(rel.argmax())
            eh = float(rel.max())
            worst.append(("hessian", r, int(j), float(H[r, j]), float(d_l[r])))
    worst.sort(key=lambda t: -abs(t[3] - t[4]) / max(1.0, abs(t[3])))
    return DerivativeCheck(eg, ej, eh, len(cols), worst[:10])
