"""The jet particle (rest to rest, the seed's problem) against the peers, side by side in one run.

Peers, on the same transcription (the seed's finite differences, same samples):
  opti   the transcription written directly with CasADi Opti + IPOPT (MUMPS), vectorized as an expert
         writes it (whole-matrix slices, no Python loop over samples);
  slsqp  scipy's SLSQP with exact (dense) gradients and Jacobians; skipped above 2,000 unknowns, where
         one solve takes minutes (stated limit).
Total time = build + solve + reading the result back, medians over interleaved repeats.
Ours is ``st.solve`` as a user calls it: on this problem (an equality-constrained convex QP) that is the
direct KKT path (solver "kkt", ``spacetime.solver.direct``); ``--with-ipopt`` adds ours forced through
IPOPT (``direct=False``, row "spacetime-ipopt", its ratio is to Opti).

    python benchmarks/particle.py [--repeats 7] [--samples 101 1001 10001] [--with-ipopt]
"""

from __future__ import annotations

import argparse
import sys

import casadi as ca
import numpy as np
import scipy.optimize as so

sys.path.insert(0, str(__import__("pathlib").Path(__file__).resolve().parent))
import _harness as H  # noqa: E402

import spacetime as st  # noqa: E402

M, T, G = 1.0, 1.0, np.array([0.0, -9.81])
A, B = np.array([0.0, 0.0]), np.array([1.0, 0.0])
E_STAR = M**2 * (12 * np.sum((B - A) ** 2) / T**3 + np.sum(G**2) * T)
SLSQP_MAX_UNKNOWNS = 2000  # measured: n = 1001 (4,000 unknowns) had not finished after 6 min 56 s


def ours(n: int, **options) -> dict:
    def run():
        p = st.Problem(st.Particle(mass=M, dim=2, gravity=G), duration=T, samples=n)
        p.add(st.Position(A).at_start(), st.Position(B).at_end(),
              st.Velocity((0, 0)).at_start(), st.Velocity((0, 0)).at_end())
        p.minimize(st.Effort("jet"))
        return st.solve(p, **options)
    m, total = H.timed(run)
    return {"cost": m.objective, "violation": m.max_violation, "iterations": m.solver.iterations,
            "build_s": m.solver.build_s, "solve_s": m.solver.wall_s, "total_s": total, "ok": m.ok,
            "solver": m.solver.name}


def opti(n: int) -> dict:
    def run():
        h = T / (n - 1)
        o = ca.Opti()
        X = o.variable(2, n)
        F = o.variable(2, n - 2)
        o.subject_to(M * (X[:, 2:] - 2 * X[:, 1:-1] + X[:, :-2]) / h**2 - F - M * ca.repmat(ca.DM(G), 1, n - 2) == 0)
        o.subject_to(X[:, 0] == A)
        o.subject_to(X[:, -1] == B)
        o.subject_to((X[:, 1] - X[:, 0]) / h == 0)
        o.subject_to((X[:, -1] - X[:, -2]) / h == 0)
        o.minimize(h * ca.sumsqr(F))
        o.solver("ipopt", {"print_time": False}, {"print_level": 0, "sb": "yes"})
        import time
        t = time.perf_counter()
        sol = o.solve()
        solve_s = time.perf_counter() - t
        Xv, Fv = sol.value(X), sol.value(F)
        r = M * (Xv[:, 2:] - 2 * Xv[:, 1:-1] + Xv[:, :-2]) / h**2 - Fv - M * G[:, None]
        return float(sol.value(o.f)), float(np.abs(r).max()), sol.stats()["iter_count"], solve_s, sol.stats()["success"]
    (cost, viol, iters, solve_s, ok), total = H.timed(run)
    return {"cost": cost, "violation": viol, "iterations": iters, "build_s": total - solve_s, "solve_s": solve_s,
            "total_s": total, "ok": ok, "solver": "ipopt"}


def slsqp(n: int) -> dict:
    h = T / (n - 1)
    nx, nf = 2 * n, 2 * (n - 2)
    if nx + nf > SLSQP_MAX_UNKNOWNS:
        return {}

    def run():
        rows = []
        # Linear equality constraints A z = b (the whole problem is a QP): exact dense Jacobian.
        Aeq = np.zeros((2 * (n - 2) + 8, nx + nf))
        beq = np.zeros(Aeq.shape[0])
        r = 0
        for i in range(1, n - 1):
            for d in range(2):
                Aeq[r, 2 * (i - 1) + d] += M / h**2
                Aeq[r, 2 * i + d] += -2 * M / h**2
                Aeq[r, 2 * (i + 1) + d] += M / h**2
                Aeq[r, nx + 2 * (i - 1) + d] = -1.0
                beq[r] = M * G[d]
                r += 1
        for d in range(2):
            Aeq[r, d] = 1; beq[r] = A[d]; r += 1
            Aeq[r, 2 * (n - 1) + d] = 1; beq[r] = B[d]; r += 1
            Aeq[r, 2 + d], Aeq[r, d] = 1 / h, -1 / h; r += 1
            Aeq[r, 2 * (n - 1) + d], Aeq[r, 2 * (n - 2) + d] = 1 / h, -1 / h; r += 1
        del rows
        z0 = np.zeros(nx + nf)
        res = so.minimize(lambda z: h * z[nx:] @ z[nx:], z0, jac=lambda z: np.r_[np.zeros(nx), 2 * h * z[nx:]],
                          method="SLSQP", constraints=[{"type": "eq", "fun": lambda z: Aeq @ z - beq, "jac": lambda z: Aeq}],
                          options={"maxiter": 500, "ftol": 1e-10})
        return res, float(np.abs(Aeq @ res.x - beq).max())
    (res, viol), total = H.timed(run)
    return {"cost": float(res.fun), "violation": viol, "iterations": int(res.nit), "build_s": 0.0, "solve_s": total,
            "total_s": total, "ok": bool(res.success), "solver": "slsqp"}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--samples", type=int, nargs="*", default=[101, 1001, 10001])
    ap.add_argument("--with-ipopt", action="store_true", help="also time ours forced through IPOPT (direct=False)")
    args = ap.parse_args()
    rows = []
    for n in args.samples:
        ours(n), opti(n)  # warm-up: imports, plugin loading
        runners = {"spacetime": lambda: ours(n), "opti": lambda: opti(n), "slsqp": lambda: slsqp(n)}
        if args.with_ipopt:
            runners["spacetime-ipopt"] = lambda: ours(n, direct=False)
            runners["spacetime-ipopt"]()  # warm-up
        res = H.interleaved(runners, args.repeats, skip={"slsqp"})
        base = res["spacetime"]["total_s"]
        for peer, r in res.items():
            if "cost" not in r:
                rows.append({"n": n, "peer": peer, "note": f"skipped: more than {SLSQP_MAX_UNKNOWNS} unknowns"})
                continue
            ratio = r["total_s"] / res["opti"]["total_s"] if peer == "spacetime-ipopt" else base / r["total_s"]
            rows.append({"n": n, "peer": peer, **r, "ours_over_peer": ratio,
                         "cost_rel_diff": abs(r["cost"] - res["spacetime"]["cost"]) / res["spacetime"]["cost"]})
    cols = [("n", "samples", ""), ("peer", "peer", ""), ("solver", "solver", ""), ("cost", "cost", ".8g"), ("violation", "max viol", ".1e"),
            ("iterations", "iters", ".0f"), ("build_s", "build ms", ".1f"), ("solve_s", "solve ms", ".1f"),
            ("total_s", "total ms", ".1f"), ("ours_over_peer", "ours/peer", ".3f"), ("note", "note", "")]
    for r in rows:
        for k in ("build_s", "solve_s", "total_s"):
            if k in r:
                r[k.replace("_s", "_ms")] = r[k] * 1e3
    cols = [(k.replace("_s", "_ms") if k.endswith("_s") else k, h, f) for k, h, f in cols]
    print(f"jet particle, rest to rest, analytic continuous optimum {E_STAR:.6f}")
    print(H.table(rows, cols))
    print("wrote", H.write("particle", rows, {"repeats": args.repeats, "analytic_optimum": E_STAR}))


if __name__ == "__main__":
    main()
