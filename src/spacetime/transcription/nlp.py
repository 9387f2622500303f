"""From a Problem to one sparse nonlinear program over all samples (CasADi MX over mapped SX functions).

Unknowns are ordered stage by stage, w = [q_0, q_1, u_1, q_2, u_2, ..., q_{n-1}], and constraint rows are
sorted by the sample they belong to, so the Jacobian and the Lagrangian Hessian are banded and a
structure-exploiting solver can use the stages. Every row remembers the term and the time it came from,
which is how a failed solve can say what it could not satisfy.

The graph is MX made of a few whole-horizon operations (a mapped per-sample residual, slices, sums),
never one node per sample: CasADi then differentiates a handful of matrix operations instead of tens of
thousands of scalars, which is what makes building the NLP cheap (measured in benchmarks/).

The Newtonian rows are posed multiplied by h^2 (so they are O(1) in metres rather than O(1/h^2) in
newtons); reported violations are divided back into the seed's units.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Sequence

import casadi as ca
import numpy as np

from ..problem import Problem
from ..terms.base import Cost, Goal, Term
from ..terms.library import Effort, ForceBound, KeepOut, Position, Smoothness, Velocity
from ..terms.timing import At, instant_weights, samples_in
from .models import SymbolicModel, symbolic_model

DYNAMICS = "dynamics"
MANIFOLD = "unit quaternions"

# Later layers teach the transcription new term kinds: fn(transcription, term) -> list[_Block] for goals
# (a hard goal may also set bounds on the unknowns and return no rows), fn(transcription, cost) -> MX.
_GOAL_COMPILERS: dict[type, Callable] = {}
_COST_COMPILERS: dict[type, Callable] = {}


def register_goal_compiler(cls: type, fn: Callable) -> None:
    _GOAL_COMPILERS[cls] = fn


def register_cost_compiler(cls: type, fn: Callable) -> None:
    _COST_COMPILERS[cls] = fn


@dataclass
class _Block:
    expr: ca.MX
    lb: np.ndarray
    ub: np.ndarray
    term: str
    times: np.ndarray
    stages: np.ndarray
    scale: float = 1.0  # rows are posed as scale * residual


class Transcription:
    """The NLP of a problem on its sample grid. Build it with ``transcribe(problem)``.

    Expert escape hatch: ``w`` (all unknowns), ``Q`` (nq x n positions), ``U`` (nu x n-2 forces) are CasADi
    MX; ``add_constraint`` and ``add_cost`` take any expression of them before the NLP is solved.
    """

    def __init__(self, problem: Problem, model: SymbolicModel | None = None):
        self.problem = problem
        self.model = (model or symbolic_model(problem.character)).for_problem(problem)
        self.times = problem.times
        self.h = problem.h
        n, nq, nu = problem.samples, self.model.nq, self.model.nu
        self.n, self.nq, self.nu = n, nq, nu

        # Stage-ordered layout of the unknowns.
        offset = np.r_[0, nq + np.arange(n - 1) * (nq + nu)]  # where each stage starts in w
        q_idx = offset[:, None] + np.arange(nq)
        u_idx = offset[1:-1, None] + nq + np.arange(nu)
        k = n * nq + (n - 2) * nu
        self.q_idx, self.u_idx, self.nw = q_idx, u_idx, k
        self.w = ca.MX.sym("w", k)
        self.Q = ca.reshape(self.w[q_idx.ravel().tolist()], nq, n)
        self.U = ca.reshape(self.w[u_idx.ravel().tolist()], nu, n - 2)
        self.x_stage = np.zeros(k, dtype=int)
        self.x_stage[q_idx] = np.arange(n)[:, None]
        self.x_stage[u_idx] = np.arange(1, n - 1)[:, None]

        self.lbx = np.full(k, -np.inf)
        self.ubx = np.full(k, np.inf)
        self.x_term = np.full(k, None, dtype=object)  # which term bounds each unknown, if any

        self._blocks: list[_Block] = []
        self._costs: list[tuple[str, ca.MX]] = []
        self._channel_cols: dict[str, np.ndarray] = {}
        c = 0
        for ch in self.model.channels:
            self._channel_cols[ch.name] = np.arange(c, c + ch.dim)
            c += ch.dim

        self._add_dynamics()
        for goal in problem.goals:
            self._add_goal(goal)
        for cost in problem.costs:
            self._add_cost_term(cost)
        self._nlp: dict | None = None

    # -- expert API -------------------------------------------------------------------------------
    def add_constraint(self, name: str, expr: ca.MX, lb=0.0, ub=0.0, time: float = 0.0, stage: int | None = None) -> None:
        """Add rows lb <= expr <= ub, reported under ``name`` at ``time``."""
        expr = ca.vec(expr)
        m = expr.shape[0]
        st = int(round(time / self.h)) if stage is None else stage
        self._push(expr, lb, ub, name, np.full(m, float(time)), np.full(m, st))

    def add_cost(self, name: str, expr: ca.MX) -> None:
        """Add a scalar expression of ``w`` to the objective, reported under ``name``."""
        self._costs.append((name, expr))
        self._nlp = None

    # -- helpers ------------------------------------------------------------------------------------
    def _push(self, expr, lb, ub, term, times, stages, scale: float = 1.0) -> None:
        m = expr.shape[0]
        self._blocks.append(_Block(expr, np.broadcast_to(np.asarray(lb, float), (m,)).copy(),
                                   np.broadcast_to(np.asarray(ub, float), (m,)).copy(), term,
                                   np.asarray(times, float), np.asarray(stages, int), scale))
        self._nlp = None

    def channel(self, name: str, samples: Sequence[int]) -> ca.MX:
        """Force ``name`` on the given interior samples, as a (dim x len(samples)) matrix."""
        cols = self._channel_cols[name]
        return self.U[cols.tolist(), [i - 1 for i in samples]]

    def force_unknowns(self, name: str, samples: Sequence[int]) -> np.ndarray:
        """Indices into ``w`` of force ``name`` on interior samples: [len(samples), dim]."""
        return self.u_idx[np.asarray(samples, int) - 1][:, self._channel_cols[name]]

    def _points(self, body, point, samples: Sequence[int]) -> ca.MX:
        """World positions (dim x len(samples)) of a body point on the given samples."""
        return self.model.points(self.Q[:, list(samples)], body, point)

    def _instant(self, body, point, t: float) -> ca.MX:
        wts = instant_weights(t, self.times)
        P = self._points(body, point, [i for i, _ in wts])
        return P @ ca.DM([wk for _, wk in wts])

    def _velocity_instant(self, body, point, t: float) -> tuple[ca.MX, int]:
        s = t / self.h
        i = int(round(s)) if abs(s - round(s)) < 1e-7 else int(np.ceil(s))
        i = min(max(i, 1), self.n - 1)
        p = self._points(body, point, [i - 1, i])
        return (p[:, 1] - p[:, 0]) / self.h, i

    # -- dynamics -------------------------------------------------------------------------------------
    def _add_dynamics(self) -> None:
        n = self.n
        R = self.model.residual_horizon(self.h, self.Q[:, : n - 2], self.Q[:, 1 : n - 1], self.Q[:, 2:n], self.U)
        stages = np.repeat(np.arange(1, n - 1), self.model.nr)
        s = self.h**2
        self._push(s * ca.vec(R), 0.0, 0.0, DYNAMICS, self.times[stages], stages, scale=s)
        qs = ca.SX.sym("q", self.nq)
        c = self.model.sample_constraints(qs)
        if c is not None:
            C = ca.Function("manifold", [qs], [c]).map(n)(self.Q)
            st = np.repeat(np.arange(n), c.shape[0])
            self._push(ca.vec(C), 0.0, 0.0, MANIFOLD, self.times[st], st)

    # -- goals --------------------------------------------------------------------------------------
    def _goal_blocks(self, goal: Goal) -> list[_Block]:
        """The rows of a goal, vectorized over the samples where it applies."""
        blocks: list[_Block] = []

        def block(expr, lb, ub, times, stages):
            m = expr.shape[0]
            k = len(times)
            rep = m // max(k, 1)
            blocks.append(_Block(expr, np.broadcast_to(np.asarray(lb, float), (m,)).copy(),
                                 np.broadcast_to(np.asarray(ub, float), (m,)).copy(), goal.name,
                                 np.repeat(np.asarray(times, float), rep), np.repeat(np.asarray(stages, int), rep)))

        if isinstance(goal, (Position, Velocity, KeepOut)):
            target = ca.DM(goal.center if isinstance(goal, KeepOut) else goal.value)
            if isinstance(goal.when, At):
                t = goal.when.time(self.problem.duration)
                if isinstance(goal, Velocity):
                    v, st = self._velocity_instant(goal.body, goal.point, t)
                    block(v - target, 0.0, 0.0, [t], [st])
                    return blocks
                P = self._instant(goal.body, goal.point, t)
                times, stages = [t], [max(i for i, _ in instant_weights(t, self.times))]
            else:
                idx = samples_in(goal.when, self.times)
                if not idx:
                    return blocks
                if isinstance(goal, Velocity):
                    a = np.array([0 if i == 0 else i - 1 for i in idx])
                    b = np.array([1 if i == 0 else i for i in idx])
                    cols = sorted(set(a) | set(b))
                    P = self._points(goal.body, goal.point, cols)
                    pos = {c: j for j, c in enumerate(cols)}
                    V = (P[:, [pos[i] for i in b]] - P[:, [pos[i] for i in a]]) / self.h
                    block(ca.vec(V - ca.repmat(target, 1, len(idx))), 0.0, 0.0, self.times[idx], np.maximum(idx, 1))
                    return blocks
                P = self._points(goal.body, goal.point, idx)
                times, stages = self.times[idx], idx
            D = P - ca.repmat(target, 1, len(times))
            if isinstance(goal, KeepOut):
                block(ca.sum1(D * D).T, goal.radius**2, np.inf, times, stages)
            else:
                block(ca.vec(D), 0.0, 0.0, times, stages)
        elif isinstance(goal, ForceBound):
            idx = samples_in(goal.when, self.times, 1, self.n - 2)
            if idx and goal.form == "squared" and goal.max is not None:
                Fm = self.channel(goal.force, idx)
                block(ca.sum1(Fm * Fm).T, -np.inf, goal.max**2, self.times[idx], idx)
            # per-component and box bounds are posed as bounds on the unknowns (_bound_force)
        elif type(goal) in _GOAL_COMPILERS:
            return _GOAL_COMPILERS[type(goal)](self, goal)
        else:
            raise TypeError(f"the transcription does not know goals of kind {goal.kind!r}")
        return blocks

    def _add_goal(self, goal: Goal) -> None:
        if isinstance(goal, ForceBound) and not goal.is_soft:
            self._bound_force(goal)
        blocks = self._goal_blocks(goal)
        if not goal.is_soft:
            for b in blocks:
                self._push(b.expr, b.lb, b.ub, b.term, b.times, b.stages)
            return
        # Instants weigh 1, samples of an interval weigh h: an interval goal is an integral.
        dt = 1.0 if isinstance(goal.when, At) else self.h
        penalty = 0
        for b in blocks:
            eq = b.lb == b.ub
            lo = np.isfinite(b.lb) & ~eq
            hi = np.isfinite(b.ub) & ~eq
            e = b.expr
            penalty += ca.sumsqr(ca.DM(eq.astype(float)) * (e - ca.DM(np.where(eq, b.lb, 0.0))))
            if lo.any():
                penalty += ca.sumsqr(ca.DM(lo.astype(float)) * ca.fmax(ca.DM(np.where(lo, b.lb, 0.0)) - e, 0))
            if hi.any():
                penalty += ca.sumsqr(ca.DM(hi.astype(float)) * ca.fmax(e - ca.DM(np.where(hi, b.ub, 0.0)), 0))
        if isinstance(goal, ForceBound) and (goal.lower is not None or goal.upper is not None or goal.form == "box"):
            penalty += self._soft_box_penalty(goal)
        self.add_cost(goal.name, goal.weight * dt * penalty)

    def _soft_box_penalty(self, goal: ForceBound):
        idx = samples_in(goal.when, self.times, 1, self.n - 2)
        if not idx:
            return 0
        Fm = self.channel(goal.force, idx)
        lo, hi = self._box_of(goal, Fm.shape[0])
        pen = 0
        for j in range(Fm.shape[0]):
            if np.isfinite(lo[j]):
                pen += ca.sumsqr(ca.fmax(lo[j] - Fm[j, :], 0))
            if np.isfinite(hi[j]):
                pen += ca.sumsqr(ca.fmax(Fm[j, :] - hi[j], 0))
        return pen

    @staticmethod
    def _box_of(goal: ForceBound, dim: int) -> tuple[np.ndarray, np.ndarray]:
        lo = np.full(dim, -np.inf) if goal.lower is None else np.asarray(goal.lower, float)
        hi = np.full(dim, np.inf) if goal.upper is None else np.asarray(goal.upper, float)
        if goal.form == "box" and goal.max is not None:
            lo, hi = np.maximum(lo, -goal.max), np.minimum(hi, goal.max)
        return lo, hi

    def _bound_force(self, goal: ForceBound) -> None:
        idx = samples_in(goal.when, self.times, 1, self.n - 2)
        if not idx:
            return
        ix = self.force_unknowns(goal.force, idx)
        lo, hi = self._box_of(goal, ix.shape[1])
        self.lbx[ix] = np.maximum(self.lbx[ix], lo)
        self.ubx[ix] = np.minimum(self.ubx[ix], hi)
        self.x_term[ix] = goal.name

    # -- costs ------------------------------------------------------------------------------------------
    def _add_cost_term(self, cost: Cost) -> None:
        idx = samples_in(cost.when, self.times, 1, self.n - 2)
        if type(cost) in _COST_COMPILERS:
            self.add_cost(cost.name, cost.weight * _COST_COMPILERS[type(cost)](self, cost))
            return
        names = [cost.force] if cost.force is not None else [c.name for c in self.model.effort_channels]
        if isinstance(cost, Effort):
            val = sum(self.model.effort_of(self, nm, idx) for nm in names) if idx else 0
        elif isinstance(cost, Smoothness):
            val = 0
            for nm in names:
                if len(idx) > 1:
                    Fm = self.channel(nm, idx)
                    val += self.h * ca.sumsqr((Fm[:, 1:] - Fm[:, :-1]) / self.h)
        else:
            raise TypeError(f"the transcription does not know costs of kind {cost.kind!r}")
        self.add_cost(cost.name, cost.weight * val)

    # -- the NLP ----------------------------------------------------------------------------------------
    def nlp(self) -> dict:
        """The NLP dict for ``casadi.nlpsol`` plus bounds and row metadata (built once, cached)."""
        if self._nlp is not None:
            return self._nlp
        blocks = self._blocks
        g = ca.vertcat(*[b.expr for b in blocks]) if blocks else ca.MX(0, 1)
        stages = np.concatenate([b.stages for b in blocks]) if blocks else np.zeros(0, int)
        perm = np.argsort(stages, kind="stable")
        if not np.array_equal(perm, np.arange(len(perm))):
            g = g[perm.tolist()]
        cat = lambda xs: np.concatenate(xs)[perm] if blocks else np.zeros(0)  # noqa: E731
        g_term = np.concatenate([np.full(len(b.lb), b.term, dtype=object) for b in blocks])[perm] if blocks else np.zeros(0, object)
        cost_names = [nm for nm, _ in self._costs]
        cost_vals = [e for _, e in self._costs]
        f = ca.sum1(ca.vertcat(*cost_vals)) if cost_vals else ca.MX(0)
        self._nlp = {
            "x": self.w, "f": f, "g": g,
            "lbg": cat([b.lb for b in blocks]), "ubg": cat([b.ub for b in blocks]),
            "g_term": g_term,
            "g_scale": cat([np.full(len(b.lb), b.scale) for b in blocks]), "g_time": cat([b.times for b in blocks]), "g_stage": stages[perm],
            "cost_names": cost_names,
            "costs": ca.Function("costs", [self.w], [ca.vertcat(*cost_vals) if cost_vals else ca.MX(0, 1)]),
        }
        return self._nlp

    # -- numbers ----------------------------------------------------------------------------------------
    def initial_guess(self) -> np.ndarray:
        targets = []
        for g in self.problem.goals:
            if isinstance(g, Position) and g.body is None and isinstance(g.when, At):
                targets.append((g.when.time(self.problem.duration), np.asarray(g.value)))
        guess = self.model.guess(self.problem, self.times)
        Q0, U0 = guess if guess is not None else self.model.default_guess(self.times, targets)
        if U0 is None:
            U0 = self.force_guess(Q0)
        return self.pack(Q0, U0)

    def force_guess(self, Q: np.ndarray) -> np.ndarray:
        """Forces that best explain the positions Q: per sample, the (lightly regularized) least-squares
        solution of the Newtonian residual, which is linear in the forces, over the unknowns not fixed
        by bounds. With these, a guess is as close to obeying Newton as its positions allow."""
        n, nu = self.n, self.nu
        if n < 3 or nu == 0:
            return np.zeros((max(n - 2, 0), nu))
        f = self.model.residual(self.h)
        u = ca.SX.sym("u", nu)
        qs = [ca.SX.sym(k, self.nq) for k in ("qm", "q", "qp")]
        r = f(*qs, u)
        lin = ca.Function("lin", qs, [ca.substitute(r, u, ca.DM.zeros(nu)), ca.jacobian(r, u)]).map(n - 2)
        R0, J = lin(Q[:-2].T, Q[1:-1].T, Q[2:].T)
        R0, J = np.asarray(R0), np.asarray(J)
        nr = R0.shape[0]
        U = np.zeros((n - 2, nu))
        for i in range(n - 2):
            lo, hi = self.lbx[self.u_idx[i]], self.ubx[self.u_idx[i]]
            free = lo < hi
            A = J[:, i * nu:(i + 1) * nu][:, free]
            if A.size:
                scale = max(1.0, float(np.abs(A).max()))
                sol = np.linalg.lstsq(np.vstack([A, 1e-6 * scale * np.eye(A.shape[1])]),
                                      np.concatenate([-R0[:, i], np.zeros(A.shape[1])]), rcond=None)[0]
                U[i, free] = sol
            U[i] = np.clip(U[i], lo, hi)
        return U

    def pack(self, Q: np.ndarray, U: np.ndarray) -> np.ndarray:
        x = np.zeros(self.nw)
        x[self.q_idx] = Q
        x[self.u_idx] = U
        return np.clip(x, self.lbx, self.ubx)

    def unpack(self, x: np.ndarray) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """Positions [n, nq] and forces {name: [n, dim]} (NaN on samples 0 and n-1, which carry none)."""
        x = np.asarray(x, float).ravel()
        Q = x[self.q_idx]
        U = x[self.u_idx]
        forces = {}
        for name, cols in self._channel_cols.items():
            F = np.full((self.n, len(cols)), np.nan)
            F[1:-1] = U[:, cols]
            forces[name] = F
        return Q, forces


def transcribe(problem: Problem) -> Transcription:
    """The sparse NLP of ``problem`` on its sample grid."""
    return Transcription(problem)
