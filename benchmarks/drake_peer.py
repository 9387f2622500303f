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


# -- DirectCollocation on the articulated figures ------------------------------------------------------------
DIRCOL_MAX_SAMPLES = 101  # at 400 intervals one SNOPT solve takes about 100 s (the measurement)


def dircol(s) -> dict:
    """Drake's ``DirectCollocation`` (Hermite-Simpson on a continuous ``MultibodyPlant`` parsed from the same
    MJCF file) with SNOPT, started from the straight line between the end states, as a Drake user would pose
    the swing-up: same model, duration, knots (= our samples), end states, joint and force bounds and cost
    integral of u^2. It is *not* the same NLP as ours (its own discretization and quadrature), so its cost
    agrees with ours only to the discretizations' error and its violation is of its own rows.
    Figures without contacts only (``s.contacts`` empty)."""
    if s.contacts or s.n > DIRCOL_MAX_SAMPLES:
        return {}
    from pydrake.all import DirectCollocation, MultibodyPlant, Parser, PiecewisePolynomial, SnoptSolver

    t0 = time.perf_counter()
    plant = MultibodyPlant(0.0)
    Parser(plant).AddModels(s.model_path)
    plant.Finalize()
    T = s.h * (s.n - 1)
    dc = DirectCollocation(plant, plant.CreateDefaultContext(), num_time_samples=s.n,
                           minimum_time_step=s.h, maximum_time_step=s.h,
                           input_port_index=plant.get_actuation_input_port().get_index())
    prog = dc.prog()
    dc.AddEqualTimeIntervalsConstraints()
    nv = plant.num_velocities()
    x0 = np.concatenate([s.q_start, np.zeros(nv)])
    xf = np.concatenate([s.q_end, np.zeros(nv)])
    prog.AddBoundingBoxConstraint(x0, x0, dc.initial_state())
    prog.AddBoundingBoxConstraint(xf, xf, dc.final_state())
    x, u = dc.state(), dc.input()
    for r, lo, hi in s.q_bounds:
        dc.AddConstraintToAllKnotPoints(x[r] >= lo)
        dc.AddConstraintToAllKnotPoints(x[r] <= hi)
    for k, lo, hi in s.u_bounds:
        dc.AddConstraintToAllKnotPoints(u[k] >= lo)
        dc.AddConstraintToAllKnotPoints(u[k] <= hi)
    dc.AddRunningCost(sum(u[k] ** 2 for k in s.effort_cols))
    dc.SetInitialTrajectory(PiecewisePolynomial(),
                            PiecewisePolynomial.FirstOrderHold([0.0, T], np.column_stack([x0, xf])))
    t1 = time.perf_counter()
    res = SnoptSolver().Solve(prog)
    t2 = time.perf_counter()
    z = res.GetSolution(prog.decision_variables())
    viol = 0.0
    for b in prog.GetAllConstraints():
        val = np.atleast_1d(prog.EvalBinding(b, z))
        lo, hi = b.evaluator().lower_bound(), b.evaluator().upper_bound()
        viol = max(viol, float(np.max(np.maximum(lo - val, val - hi), initial=0.0)))
    return {"cost": float(res.get_optimal_cost()), "violation": viol, "iterations": -1,
            "build_s": t1 - t0, "solve_s": t2 - t1, "total_s": t2 - t0, "ok": bool(res.is_success()),
            "status": f"snopt: {res.get_solution_result()}".replace("SolutionResult.", "")}
