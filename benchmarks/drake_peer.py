"""Drake's MathematicalProgram on the particle: the same transcription, Drake's bundled solvers.

Optional (``pip install drake``, the ``drake`` extra). The particle's NLP is a QP: the Newtonian rows and
boundary conditions are linear equalities (posed as one sparse matrix), the fuel h sum |f|^2 a quadratic
cost. Solvers: SNOPT with Drake's default options (what a user gets), and ``Solve`` (Drake picks a solver
for the program class itself: a QP solver here). The violation is recomputed from the returned numbers.
"""

from __future__ import annotations

import time

import numpy as np
import scipy.sparse as sp

M, T, G = 1.0, 1.0, np.array([0.0, -9.81])
A, B = np.array([0.0, 0.0]), np.array([1.0, 0.0])
DRAKE_MAX_SAMPLES = 1001  # the dense cost matrix of Drake's QuadraticCost grows as n^2


def available() -> bool:
    try:
        import pydrake.solvers  # noqa: F401
        return True
    except ImportError:
        return False


def _equalities(n: int):
    h = T / (n - 1)
    nx, nf = 2 * n, 2 * (n - 2)
    rows, cols, vals, b = [], [], [], []
    r = 0
    for i in range(1, n - 1):
        for d in range(2):
            for j, c in ((i - 1, M / h**2), (i, -2 * M / h**2), (i + 1, M / h**2)):
                rows.append(r); cols.append(2 * j + d); vals.append(c)
            rows.append(r); cols.append(nx + 2 * (i - 1) + d); vals.append(-1.0)
            b.append(M * G[d]); r += 1
    for d in range(2):
        for (pairs, rhs) in (([(d, 1.0)], A[d]), ([(2 * (n - 1) + d, 1.0)], B[d]),
                             ([(2 + d, 1 / h), (d, -1 / h)], 0.0),
                             ([(2 * (n - 1) + d, 1 / h), (2 * (n - 2) + d, -1 / h)], 0.0)):
            for c, v in pairs:
                rows.append(r); cols.append(c); vals.append(v)
            b.append(rhs); r += 1
    return sp.csc_matrix((vals, (rows, cols)), shape=(r, nx + nf)), np.array(b), h, nx, nf


def particle(n: int, solver: str = "snopt") -> dict:
    if n > DRAKE_MAX_SAMPLES:
        return {}
    from pydrake.solvers import MathematicalProgram, SnoptSolver, Solve

    t0 = time.perf_counter()
    Aeq, beq, h, nx, nf = _equalities(n)
    prog = MathematicalProgram()
    z = prog.NewContinuousVariables(nx + nf, "z")
    prog.AddLinearEqualityConstraint(Aeq, beq, z)
    prog.AddQuadraticCost(2 * h * np.eye(nf), np.zeros(nf), z[nx:], is_convex=True)
    t1 = time.perf_counter()
    res = SnoptSolver().Solve(prog) if solver == "snopt" else Solve(prog)
    t2 = time.perf_counter()
    x = res.GetSolution(z)
    cost = float(h * x[nx:] @ x[nx:])
    viol = float(np.abs(Aeq @ x - beq).max())
    return {"cost": cost, "violation": viol, "iterations": -1, "build_s": t1 - t0, "solve_s": t2 - t1,
            "total_s": t2 - t0, "ok": bool(res.is_success()), "status": f"{res.get_solver_id().name()}: "
            f"{res.get_solution_result()}".replace("SolutionResult.", "")}
