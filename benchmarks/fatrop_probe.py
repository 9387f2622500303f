"""Probe: can Fatrop solve our transcription, and is it faster than IPOPT on the same NLP?

The central-difference Newtonian row r(q_{k-1}, q_k, q_{k+1}, u_k) = 0 is implicit in q_{k+1}, so it is not
a gap-closing row. Lifted: state x_k = (q_k, d_k) with d_k = q_{k+1} - q_k, control w_k = (s_k, u_{k+1}) with the second
difference s_k = d_{k+1} - d_k, gap-closing x_{k+1} - (q_k + d_k, d_k + s_k) = 0 (linear), and Newton as a
stage path equality r(q_k, q_k + d_k, q_k + 2 d_k + s_k, u_{k+1}) = 0. (The state (q_k, q_{k+1}) with
q_{k+2} as control, whose gap rows only copy, is rejected by Fatrop's structure detection.) The same
feasible set and cost as the one-sided-rest transcription (a linear change of unknowns, q duplicated), so
IPOPT and Fatrop are compared on one NLP. Cart-pole (one-sided rest, h sum u^2), built stage by stage in SX.

    python benchmarks/fatrop_probe.py [--samples 101 401]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import casadi as ca
import numpy as np

from spacetime.io.scene import load_scene
from spacetime.transcription.nlp import transcribe

ROOT = Path(__file__).resolve().parents[1] / "examples"


def build(n: int):
    p = load_scene(ROOT / "cartpole.toml").problem.with_samples(n)
    tr = transcribe(p)
    h, nq, nu = p.h, tr.nq, tr.nu
    r = tr.model.residual(h)
    x0g = tr.initial_guess()
    Q0, U0 = x0g[tr.q_idx], x0g[tr.u_idx]
    w, lbw, ubw, w0, g, lbg, ubg, eq = [], [], [], [], [], [], [], []
    qlo, qhi = np.array([-2.0, -np.inf]), np.array([2.0, np.inf])
    X = [ca.SX.sym(f"x{k}", 2 * nq) for k in range(n - 1)]
    W = [ca.SX.sym(f"w{k}", nq + nu) for k in range(n - 2)]
    f = 0
    qs, qe = np.array([0.0, 0.0]), np.array([1.0, np.pi])

    def con(e, lo, hi):
        g.append(e); lbg.append(np.broadcast_to(lo, e.shape[0]).astype(float)); ubg.append(np.broadcast_to(hi, e.shape[0]).astype(float))
        eq.extend([bool(a == b) for a, b in zip(np.broadcast_to(lo, e.shape[0]), np.broadcast_to(hi, e.shape[0]))])

    for k in range(n - 1):
        x = X[k]  # (q_k, d_k), d_k = q_{k+1} - q_k
        q, d = x[:nq], x[nq:]
        w.append(x); lbw.append(np.r_[qlo, -np.inf, -np.inf]); ubw.append(np.r_[qhi, np.inf, np.inf])
        w0.append(np.r_[Q0[k], Q0[k + 1] - Q0[k]])
        if k < n - 2:
            u = W[k]  # (s_k, f_{k+1}), s_k = d_{k+1} - d_k
            sk = u[:nq]
            w.append(u); lbw.append(np.r_[-np.inf, -np.inf, -20.0]); ubw.append(np.r_[np.inf, np.inf, 20.0])
            w0.append(np.r_[(Q0[k + 2] - Q0[k + 1]) - (Q0[k + 1] - Q0[k]), U0[k]])
            con(X[k + 1] - ca.vertcat(q + d, d + sk), 0, 0)  # gap closing x_{k+1} = F(x_k, w_k), first
            con(h**2 * r(q, q + d, q + 2 * d + sk, u[nq:]), 0, 0)
            if k == 0:
                con(q - qs, 0, 0)
                con(2 * d - sk, 0, 0)
            if k == n - 3:
                con(2 * d + 3 * sk, 0, 0)
            f += h * ca.sumsqr(u[nq:])
        else:
            con(q + d - qe, 0, 0)
            con((q + d)[0], -2.0, 2.0)  # the rail on q_{n-1}
    nlp = {"x": ca.vertcat(*w), "f": f, "g": ca.vertcat(*g)}
    return nlp, np.concatenate(lbw), np.concatenate(ubw), np.concatenate(w0), np.concatenate(lbg), np.concatenate(ubg), eq


def run(n: int, solver: str) -> dict:
    t0 = time.perf_counter()
    nlp, lbx, ubx, x0, lbg, ubg, eq = build(n)
    if solver == "fatrop":
        opts = {"expand": True, "structure_detection": "auto", "equality": eq, "print_time": False,
                "fatrop": {"print_level": 0, "tol": 1e-8, "max_iter": 1000}}
    else:
        opts = {"expand": True, "print_time": False,
                "ipopt": {"print_level": 0, "sb": "yes", "tol": 1e-8, "constr_viol_tol": 1e-8}}
    S = ca.nlpsol("s", solver, nlp, opts)
    t1 = time.perf_counter()
    sol = S(x0=x0, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
    t2 = time.perf_counter()
    st = S.stats()
    gv = np.asarray(sol["g"]).ravel()
    viol = float(np.max(np.maximum(lbg - gv, gv - ubg), initial=0))
    return {"solver": solver, "n": n, "cost": float(sol["f"]), "viol": viol, "iters": st.get("iter_count"),
            "build_ms": 1e3 * (t1 - t0), "solve_ms": 1e3 * (t2 - t1), "ok": st.get("success")}


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("--samples", type=int, nargs="*", default=[101, 401])
    a = ap.parse_args()
    for n in a.samples:
        for s in ("ipopt", "fatrop", "ipopt", "fatrop"):
            print(run(n, s), flush=True)
