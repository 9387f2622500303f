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

Bases (``spacetime.basis``): in the samples basis (the default) the unknowns are the sample values
themselves, in the stage order above. In any other basis the unknowns are coefficients, w = [c_q, c_u]
(each coefficient-major: all DOFs of coefficient 0, then of coefficient 1, ...; wavelets coarse levels
first), and the sample values are Q = C_q B_q^T, U = C_u B_u^T with sparse constant B (the only place the
basis enters). Every term is still posed on the samples. When the forces are in a reduced basis the
Newtonian rows cannot all hold pointwise (more rows than force unknowns), so they are posed weakly:
tested against the force basis functions (Galerkin), R W = 0 with W the column-normalized force basis
(wavelet forces: the B-splines of its finest level, the same span but local, or the hierarchy's own functions,
``Formulation.weak_newton_finest``);
the pointwise residual is then an error indicator (``pointwise_residual``, adaptive refinement).
In a reduced position basis the hard equality rows posed on every sample of an interval (contacts held
and not sliding, poses, rest) are weak too (``weak_rows``): tested against the finest-level B-splines
active on each run of samples, as many rows as the basis has coefficients there, which a reduced basis
can satisfy (posed on every sample they outnumbered its coefficients).

Free final time (``Problem.duration_bounds``): the duration T is one more unknown, the last one, and the
step h = T / (n - 1) is symbolic in the Newtonian rows, velocities and integrals (still scaled by h^2).

Refined grids (``Problem.refine``): the steps differ from interval to interval. Sample i's Newtonian row
then takes the non-uniform three-point differences with h- = t_i - t_{i-1} and h+ = t_{i+1} - t_i,
  q'_i = (h-^2 (q_{i+1} - q_i) + h+^2 (q_i - q_{i-1})) / (h- h+ (h- + h+)),
  q''_i = 2 ((q_{i+1} - q_i) / h+ - (q_i - q_{i-1}) / h-) / (h- + h+)
(second order for q', first order for q'' where the step changes, second order elsewhere), is posed
multiplied by the base grid's h^2 (as without the refinement: see ``_add_dynamics``), and integrals weigh
sample i by (h- + h+) / 2. Reduced bases are evaluated at the samples' times (knots uniform in time, sizes
those of the base grid), and their weak rows are time integrals: the tests weigh each sample by the same
(h- + h+) / 2 (``basis.weak_test``; the weak Newtonian rows likewise).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Sequence

import casadi as ca
import numpy as np
import scipy.sparse as sp

from ..formulation import Formulation
from ..problem import Problem
from ..terms.base import Cost, Goal, Term
from ..terms.library import Duration, Effort, ForceBound, KeepOut, Position, Smoothness, Velocity
from ..terms.timing import At, instant_weights, nearest_sample, samples_in
from .basis import Operator, finest_centers, finest_space, group_operator, normalized_times, to_dm, weak_test
from .models import SymbolicModel, symbolic_model
from .shared import SharedDynamics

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
    scale_h2: bool = False  # the scale is h^2 with h free: rescale by (h / h_nominal)^2 when reporting


class Transcription:
    """The NLP of a problem on its sample grid. Build it with ``transcribe(problem)``.

    Expert escape hatch: ``w`` (all unknowns), ``Q`` (nq x n positions), ``U`` (nu x n-2 forces) are CasADi
    MX; ``add_constraint`` and ``add_cost`` take any expression of them before the NLP is solved.

    ``parametric``: goal targets and term weights become parameters of the NLP (``parameter``; the NLP
    dict's ``p``, their current values ``p_values``), so that one built solver re-solves for new values
    (``spacetime.editor``). Without it (the default) they are constants, as they always were.
    """

    def __init__(self, problem: Problem, model: SymbolicModel | None = None, parametric: bool = False,
                 formulation: Formulation | None = None, shared: SharedDynamics | None = None):
        self.problem = problem
        self.parametric = parametric
        self._params: list[tuple[tuple[str, str], ca.MX, np.ndarray]] = []
        #: the formulation choices, resolved for this problem (``spacetime.formulation``)
        self.formulation: Formulation = (formulation or problem.formulation).resolve(problem)
        self.weak_newton_finest = bool(self.formulation.weak_newton_finest)
        #: the dynamics shared with the other grids of the solve (``transcription.shared``), or None
        self.shared = shared
        model = model or symbolic_model(problem.character)
        model.shared = shared
        self.model = model.for_problem(problem)
        self.times = problem.times
        self.h = problem.h  # the base step: every interval's unless the grid is refined (``steps``)
        self.uniform = problem.uniform
        self.steps = np.diff(self.times)  # of every interval [t_i, t_{i+1}]
        n, nq, nu = len(self.times), self.model.nq, self.model.nu
        self.n, self.nq, self.nu = n, nq, nu
        knots = self.phase_knots() if problem.basis.phase_knots or problem.force_basis.phase_knots else ()
        # Reduced bases live in time: on a refined grid their functions (knots uniform in time, plus the
        # phase knots) are evaluated at the samples' own times, and their default sizes are the base grid's
        # (``Basis.resolved(problem.samples)``, as continuation and adaptive refinement resolve them): the
        # refinement adds samples, not coefficients, so a refined grid and its base grid have one basis.
        grid = {} if self.uniform else {"times": self.times, "resolve": problem.samples}
        self.basis_q: Operator = group_operator(problem.basis, n, interior=False, knots=knots, **grid)
        self._knots = knots
        self.basis_u: Operator = group_operator(problem.force_basis, n, interior=True, knots=knots, **grid)
        self.free_time = problem.duration_bounds is not None
        if self.free_time and type(self.model).residual_h is SymbolicModel.residual_h:
            from ..errors import SceneError

            raise SceneError("time.duration", f"a number of seconds: the duration of {problem.character.name!r} "
                             f"({type(problem.character).__name__}) cannot float yet", "{min, max}")
        mq, mu = self.basis_q.size, self.basis_u.size

        # Layout of the unknowns. q_idx [mq, nq] and u_idx [mu, nu] index the coefficients of each group
        # in w; in the samples basis a coefficient is a sample value and the order is stage by stage.
        q_idx = np.zeros((mq, nq), dtype=int)
        u_idx = np.zeros((mu, nu), dtype=int)
        k = 0
        if self.basis_q.is_identity and self.basis_u.is_identity:
            offset = np.r_[0, nq + np.arange(n - 1) * (nq + nu)]  # where each stage starts in w
            q_idx[:] = offset[:, None] + np.arange(nq)
            u_idx[:] = offset[1:-1, None] + nq + np.arange(nu)
            k = n * nq + (n - 2) * nu
        else:
            q_idx[:] = np.arange(mq * nq).reshape(mq, nq)
            k = mq * nq
            u_idx[:] = k + np.arange(mu * nu).reshape(mu, nu)
            k += mu * nu
        self.T_idx = k if self.free_time else None
        if self.free_time:
            k += 1
        self.q_idx, self.u_idx, self.nw = q_idx, u_idx, k
        self.w = ca.MX.sym("w", k)
        Cq = ca.reshape(self.w[q_idx.ravel().tolist()], nq, mq)
        Cu = ca.reshape(self.w[u_idx.ravel().tolist()], nu, mu)
        self.Q = Cq if self.basis_q.is_identity else ca.mtimes(Cq, to_dm(self.basis_q.matrix.T))
        # The step: a number, or (free final time) a symbol of the duration unknown.
        self.T = self.w[self.T_idx] if self.free_time else problem.duration
        self.hs = self.T / (n - 1) if self.free_time else self.h
        if self.basis_u.is_derived:
            self.U = self._inverse_dynamics()
        else:
            self.U = Cu if self.basis_u.is_identity else ca.mtimes(Cu, to_dm(self.basis_u.matrix.T))
        self._U_fun = None if self.basis_u.is_identity else ca.Function("U", [self.w], [self.U])
        self.x_stage = np.zeros(k, dtype=int)
        self.x_stage[q_idx] = self._stage_at(self.basis_q.centers)[:, None]
        self.x_stage[u_idx] = self._stage_at(self.basis_u.centers)[:, None] if not self.basis_u.is_identity \
            else np.arange(1, n - 1)[:, None]
        if self.free_time:
            self.x_stage[self.T_idx] = n - 1

        self.lbx = np.full(k, -np.inf)
        self.ubx = np.full(k, np.inf)
        self.x_term = np.full(k, None, dtype=object)  # which term bounds each unknown, if any
        if self.free_time:
            lo, hi = problem.duration_bounds
            self.lbx[self.T_idx], self.ubx[self.T_idx] = lo, hi
            self.x_term[self.T_idx] = "duration"

        self._blocks: list[_Block] = []
        self._stage_block: int | None = None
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

    def phase_knots(self) -> np.ndarray:
        """Normalized times where a hard contact's held samples (its phases and one sample either side) end
        or begin inside the horizon: lift-off and touch-down, the knots of ``Basis(phase_knots=True)``."""
        from ..terms.articulated import Contact

        n, out = self.n, set()
        for g in self.problem.goals:
            if not isinstance(g, Contact) or g.is_soft:
                continue
            on = samples_in(g.when, self.times)
            held = np.array(sorted(set(on) | {i - 1 for i in on if i > 0} | {i + 1 for i in on if i < n - 1}), int)
            for run in np.split(held, np.flatnonzero(np.diff(held) != 1) + 1) if len(held) else []:
                out |= {int(run[0])} if run[0] > 0 else set()
                out |= {int(run[-1])} if run[-1] < n - 1 else set()
        if self.uniform:
            return np.array(sorted(out), float) / (n - 1)
        return normalized_times(n, self.times)[np.array(sorted(out), int)]

    def _stage_at(self, centers: np.ndarray) -> np.ndarray:
        """The sample nearest each normalized time of ``centers`` (a basis function's centre)."""
        if self.uniform:
            last = self.n - 1
            return np.clip(np.rint(np.asarray(centers) * last).astype(int), 0, last)
        t = self.times
        c = t[0] + np.asarray(centers, float) * (t[-1] - t[0])
        j = np.clip(np.searchsorted(t, c), 1, self.n - 1)
        return np.where(np.abs(t[j - 1] - c) <= np.abs(t[j] - c), j - 1, j).astype(int)

    # -- expert API -------------------------------------------------------------------------------
    def add_constraint(self, name: str, expr: ca.MX, lb=0.0, ub=0.0, time: float = 0.0, stage: int | None = None) -> None:
        """Add rows lb <= expr <= ub, reported under ``name`` at ``time``."""
        expr = ca.vec(expr)
        m = expr.shape[0]
        st = nearest_sample(time, self.times) if stage is None else stage
        self._push(expr, lb, ub, name, np.full(m, float(time)), np.full(m, st))

    def add_cost(self, name: str, expr: ca.MX) -> None:
        """Add a scalar expression of ``w`` to the objective, reported under ``name``."""
        self._costs.append((name, expr))
        self._nlp = None

    def parameter(self, term: str, field: str, value):
        """``value`` (a number or a vector) as it enters the NLP: the value itself, or in a ``parametric``
        transcription a new parameter of its size (a scalar for a number) whose default is ``value``,
        known as (term, field) in ``param_slices``."""
        if not self.parametric:
            return value
        v = np.atleast_1d(np.asarray(value, float)).ravel().copy()
        sym = ca.MX.sym(f"{term}.{field}", len(v))
        self._params.append(((term, field), sym, v))
        self._nlp = None
        return sym[0] if np.ndim(value) == 0 else sym

    @property
    def param_slices(self) -> dict[tuple[str, str], slice]:
        """Where each parameter's entries are in ``p`` / ``p_values``."""
        out, k = {}, 0
        for key, sym, _ in self._params:
            out[key] = slice(k, k + sym.shape[0])
            k += sym.shape[0]
        return out

    # -- helpers ------------------------------------------------------------------------------------
    def _push(self, expr, lb, ub, term, times, stages, scale: float = 1.0, scale_h2: bool = False) -> None:
        m = expr.shape[0]
        self._blocks.append(_Block(expr, np.broadcast_to(np.asarray(lb, float), (m,)).copy(),
                                   np.broadcast_to(np.asarray(ub, float), (m,)).copy(), term,
                                   np.asarray(times, float), np.asarray(stages, int), scale, scale_h2))
        self._nlp = None

    def channel(self, name: str, samples: Sequence[int]) -> ca.MX:
        """Force ``name`` on the given interior samples, as a (dim x len(samples)) matrix."""
        cols = self._channel_cols[name]
        if len(cols) == self.nu and len(samples) == self.n - 2 and np.array_equal(cols, np.arange(self.nu)) \
                and np.array_equal(samples, np.arange(1, self.n - 1)):  # all of U (e.g. the particle's jet): no gather
            return self.U
        return self.U[cols.tolist(), [i - 1 for i in samples]]

    def force_unknowns(self, name: str, samples: Sequence[int]) -> np.ndarray:
        """Indices into ``w`` of force ``name`` on interior samples: [len(samples), dim] (samples basis)."""
        assert self.basis_u.is_identity, "force unknowns are sample values only in the samples basis"
        return self.u_idx[np.asarray(samples, int) - 1][:, self._channel_cols[name]]

    def _points(self, body, point, samples: Sequence[int]) -> ca.MX:
        """World positions (dim x len(samples)) of a body point on the given samples."""
        return self.model.points(self.Q[:, list(samples)], body, point)

    def _instant(self, body, point, t: float) -> ca.MX:
        wts = instant_weights(t, self.times)
        P = self._points(body, point, [i for i, _ in wts])
        if len(wts) == 1 and wts[0][1] == 1.0:
            return P  # on a sample: nothing to interpolate (an MX product costs ~0.1 ms to build)
        return P @ ca.DM([wk for _, wk in wts])

    def _velocity_instant(self, body, point, t: float) -> tuple[ca.MX, int]:
        if self.uniform:
            s = t / self.h
            i = int(round(s)) if abs(s - round(s)) < 1e-7 else int(np.ceil(s))
        else:
            j = nearest_sample(t, self.times)
            i = j if abs(t - self.times[j]) < 1e-7 * self.steps.min() else int(np.searchsorted(self.times, t))
        i = min(max(i, 1), self.n - 1)
        p = self._points(body, point, [i - 1, i])
        return (p[:, 1] - p[:, 0]) / self.step_of(i - 1), i

    # -- the grid's steps ------------------------------------------------------------------------------
    def step_of(self, interval: int):
        """The step of interval [t_k, t_{k+1}]: a number, or MX when the duration floats."""
        return self.hs if self.uniform else float(self.steps[interval])

    def divided(self, D: ca.MX, intervals: Sequence[int]) -> ca.MX:
        """Columns of D (differences over the given intervals [t_k, t_{k+1}]) divided by their steps."""
        if self.uniform:
            return D / self.hs
        return D * ca.repmat(ca.DM(1.0 / self.steps[np.asarray(intervals, int)]).T, D.shape[0], 1)

    def weights(self, samples: Sequence[int]) -> np.ndarray:
        """Quadrature weights of samples (h on a uniform grid; (h- + h+) / 2 on a refined one; the end
        samples their one half-step)."""
        i = np.asarray(samples, int)
        pad = np.r_[0.0, self.steps, 0.0]
        return 0.5 * (pad[i] + pad[i + 1])

    def integral_sumsqr(self, X: ca.MX, samples: Sequence[int]) -> ca.MX:
        """The quadrature of |X[:, k]|^2 over ``samples`` (X's columns): h sum |X|^2 on a uniform grid."""
        if self.uniform:
            return self.hs * ca.sumsqr(X)
        return ca.mtimes(ca.sum1(X * X), ca.DM(self.weights(samples)))

    def integral(self, row: ca.MX, samples: Sequence[int]) -> ca.MX:
        """The quadrature of a 1 x len(samples) row over ``samples``: h sum on a uniform grid."""
        if self.uniform:
            return self.hs * ca.sum2(row)
        return ca.mtimes(row, ca.DM(self.weights(samples)))

    def to_end(self, first, second, start: bool):
        """The linear extrapolation in time to an end sample (0 with ``start``, else n-1) of the values at the
        two interior samples next to it, ``first`` the nearer: 2 first - second on a uniform grid."""
        if self.uniform:
            return 2 * first - second
        k = (0, 1) if start else (-1, -2)
        return first + (first - second) * float(self.steps[k[0]] / self.steps[k[1]])

    def interior_steps(self, samples: Sequence[int] | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(h-, h+) of interior samples (all of them by default)."""
        i = np.arange(1, self.n - 1) if samples is None else np.asarray(samples, int)
        return self.steps[i - 1], self.steps[i]

    def step_rows(self, samples: Sequence[int]) -> tuple:
        """(h-, h+) of ``samples`` as 1 x len(samples) rows for a mapped stage function: h (symbolic,
        T / (n - 1), when the duration is free) on a uniform grid, the grid's own steps on a refined one."""
        if self.uniform:
            row = ca.repmat(self.hs, 1, len(samples))
            return row, row
        hm, hp = self.interior_steps(samples)
        return ca.DM(hm).T, ca.DM(hp).T

    # -- kinematic rows in a reduced basis ------------------------------------------------------------
    def weak(self, goal: Goal) -> bool:
        """Whether a hard goal's per-sample rows are posed weakly: positions in a reduced basis (``weak_rows``)."""
        return not self.basis_q.is_identity and not goal.is_soft

    def _weak_expr(self, goal: Goal, R: ca.MX, samples, differences: bool) -> tuple:
        expr, times, stages = self.weak_rows(goal, R, samples, differences)
        m = expr.shape[0]
        return expr, np.zeros(m), np.zeros(m), goal.name, times, stages

    def _weak_test(self, goal: Goal, samples: Sequence[int], differences: bool = False):
        """``basis.weak_test`` on this grid's finest-level B-splines; a SceneError when two runs of ``samples``
        share one (the basis cannot hold the term on both and release it in between)."""
        from ..errors import SceneError

        if not hasattr(self, "_test_space"):
            self._test_space = finest_space(self.basis_q, self.n, knots=self._knots,
                                            times=None if self.uniform else self.times)
        wts = None
        if not self.uniform:  # tests are time integrals (``weak_test``): quadrature weights, h / step for differences
            i = np.asarray(samples, int)
            wts = self.h / self.steps[i - 1] if differences else self.weights(i)
        wt = weak_test(self._test_space, samples, differences, weights=wts)
        if wt.shared:
            samples = np.asarray(samples, int)
            runs = np.split(samples, np.flatnonzero(np.diff(samples) != 1) + 1)
            a, b, _ = wt.shared[0]
            t_end, t_start = self.times[runs[a][-1]], self.times[runs[b][0] - (1 if differences else 0)]
            gap = max(t_start - t_end, self.h if self.uniform else float(self.steps.min()))
            K = int(np.ceil(4 * self.problem.duration / gap))
            b0 = self.basis_q.basis
            need = (f"at least {K + 3} control points" if b0.type == "bspline" else
                    f"levels >= {int(np.ceil(np.log2(max(K / b0.coarse, 1))))} (coarse = {b0.coarse})")
            raise SceneError(f"goal {goal.name!r}", f"a position basis fine enough to let the term go between "
                             f"its phases (it holds on t <= {t_end:g} s and t >= {t_start:g} s: a B-spline of the "
                             f"finest level spans both, so the basis cannot release it in the {gap:g} s between; "
                             f"{need})", b0.describe())
        return wt

    def weak_rows(self, goal: Goal, R: ca.MX, samples: Sequence[int], differences: bool = False
                  ) -> tuple[ca.MX, np.ndarray, np.ndarray]:
        """Rows R (d x m, column k on sample ``samples[k]``; with ``differences`` on the interval
        [samples[k] - 1, samples[k]]) as weak rows vec(R T) for a reduced position basis: weighted means of
        the residual against the local B-splines of the basis' finest level active on each run of samples
        (``basis.weak_test``), as many as the basis has coefficients there (one fewer for differences). A
        motion of the basis cannot satisfy more independent rows than that: posed on every sample, the
        contact, pose and rest rows alone outnumbered the coefficients (IPOPT: "too few degrees of
        freedom"). Returns (rows, times, stages) for ``_block`` (d rows per test function)."""
        wt = self._weak_test(goal, samples, differences)
        d = R.shape[0]
        expr = ca.vec(ca.mtimes(R, to_dm(wt.matrix))) if wt.matrix.shape[1] else ca.MX(0, 1)
        st = wt.stages
        return expr, np.repeat(self.times[st], d), np.repeat(st, d)

    # -- dynamics -------------------------------------------------------------------------------------
    def _stage_residual(self) -> ca.Function:
        """r(q_prev, q, q_next, u, h) of one sample (h an input whether or not the duration floats)."""
        m = self.model
        qm, q, qp = (ca.SX.sym(s, self.nq) for s in ("qm", "q", "qp"))
        u, h = ca.SX.sym("u", self.nu), ca.SX.sym("h")
        if self.free_time:
            r = m.residual_h()(qm, q, qp, u, h)
        else:
            r = m.residual(self.h)(qm, q, qp, u)
        return ca.Function("r", [qm, q, qp, u, h], [r])

    def _inverse_dynamics(self) -> ca.MX:
        """Forces (nu x n-2) that make every sample's Newtonian residual vanish: u = -J^-1 r(q, 0), with
        J = dr/du; exact for residuals linear in u (every character we know), fully actuated only."""
        from ..errors import SceneError

        if self.nu != self.nq:
            raise SceneError("basis.forces", "'derived' only for fully actuated characters (as many force "
                             f"components as DOFs); {self.problem.character.name!r} has {self.nq} DOFs and "
                             f"{self.nu} force components", "derived")
        qm, q, qp = (ca.SX.sym(s, self.nq) for s in ("qm", "q", "qp"))
        u, h = ca.SX.sym("u", self.nu), ca.SX.sym("h")
        hp = ca.SX.sym("hp")  # a refined grid: h is the step before the sample, hp the one after
        r = self._stage_residual()(qm, q, qp, u, h) if self.uniform else self.model.residual_steps()(qm, q, qp, u, h, hp)
        J = ca.substitute(ca.jacobian(r, u), u, ca.DM.zeros(self.nu))
        r0 = ca.substitute(r, u, ca.DM.zeros(self.nu))
        if not ca.depends_on(J, ca.vertcat(qm, q, qp, h, hp)):
            Jn = np.asarray(ca.evalf(J))
            if np.linalg.matrix_rank(Jn) < self.nu:
                raise SceneError("basis.forces", "'derived' only when the forces move every DOF", "derived")
            ustar = -ca.mtimes(ca.DM(np.linalg.inv(Jn)), r0)
        else:
            ustar = -ca.solve(J, r0)
        n = self.n
        g = ca.Function("inverse_dynamics", [qm, q, qp, h, hp], [ustar])  # (hp unused on a uniform grid)
        return g.map(n - 2)(self.Q[:, : n - 2], self.Q[:, 1 : n - 1], self.Q[:, 2:n], *self.step_rows(range(1, n - 1)))

    def _residuals(self) -> ca.MX:
        """The Newtonian residuals of all interior samples (nr x n-2)."""
        n = self.n
        Qm, Q, Qp = self.Q[:, : n - 2], self.Q[:, 1 : n - 1], self.Q[:, 2:n]
        if self.uniform:
            return self.model.residual_horizon(self.hs, Qm, Q, Qp, self.U)
        hm, hp = self.interior_steps()
        return self.model.residual_steps().map(n - 2)(Qm, Q, Qp, self.U, ca.DM(hm).T, ca.DM(hp).T)

    def _add_dynamics(self) -> None:
        n = self.n
        if not self.basis_u.is_derived:  # derived forces satisfy every Newtonian row by construction
            R = self._residuals()
            # The base grid's h^2 on a refined grid too (samples basis, fixed duration): times each sample's
            # own h- h+, the rows of a 10x refined stretch were 100x smaller than the others, and IPOPT took
            # 948 iterations (21 s) on the Luxo jump with its flight refined, against 3.8 s
            # (docs/articulated.md, "Refined grids").
            s = self.h**2
            S = self.hs**2  # symbolic when the duration is free: the rows stay polynomial in h
            nr = self.model.nr
            if self.basis_u.is_identity:
                stages = np.repeat(np.arange(1, n - 1), nr)
                if not self.free_time and n > 2:
                    self._stage_block = len(self._blocks)  # rows s * r(z_i): see stagewise_derivatives()
                self._push(S * ca.vec(R), 0.0, 0.0, DYNAMICS, self.times[stages], stages, scale=s,
                           scale_h2=self.free_time)
            else:
                # Weak (Galerkin) rows: each is a weighted mean of the residual over one force basis function
                # (wavelets: over one B-spline of the finest level, which span the same functions: the same
                # rows up to an invertible combination, but local, where coarse functions span the motion).
                fine = self.weak_newton_finest and self.basis_u.basis.type == "wavelet"
                W = (finest_space(self.basis_u, n, interior=True, knots=self._knots,
                                  times=None if self.uniform else self.times)
                     if fine else self.basis_u.matrix).tocsc().astype(float)
                if not self.uniform:  # a time integral: each sample weighs its quadrature weight (h- + h+) / 2
                    W = (sp.diags(self.weights(np.arange(1, n - 1))) @ W).tocsc()
                W = W @ sp.diags(1.0 / np.maximum(np.asarray(W.sum(axis=0)).ravel(), 1e-300))
                self._W = W
                Rw = ca.mtimes(S * R, to_dm(W))  # nr x (test functions)
                st = self._stage_at(finest_centers(self.basis_u, self._knots)) if fine else self.x_stage[self.u_idx[:, 0]]
                stages = np.repeat(st, nr)
                if not self.free_time and n > 2:
                    self._stage_block = len(self._blocks)  # rows (W^T x I) s r(z_i): see stagewise_derivatives()
                self._push(ca.vec(Rw), 0.0, 0.0, DYNAMICS, self.times[stages], stages, scale=s,
                           scale_h2=self.free_time)
        qs = ca.SX.sym("q", self.nq)
        c = self.model.sample_constraints(qs)
        if c is not None:  # e.g. unit quaternions, on every sample whatever the force basis
            C = ca.Function("manifold", [qs], [c]).map(n)(self.Q)
            st = np.repeat(np.arange(n), c.shape[0])
            self._push(ca.vec(C), 0.0, 0.0, MANIFOLD, self.times[st], st)

    def pointwise_residual(self, x: np.ndarray) -> np.ndarray:
        """The Newtonian residual on every interior sample [n-2, nr], in the seed's units (newtons for a
        particle). Zero up to tolerance in the samples force basis; the error of the weak form otherwise."""
        if not hasattr(self, "_pointwise"):
            R = self._residuals()
            self._pointwise = ca.Function("pointwise", [self.w], [R])
        return np.asarray(self._pointwise(np.asarray(x, float))).T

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
            target = ca.DM(goal.center if isinstance(goal, KeepOut) else goal.value) if not self.parametric \
                else self.parameter(goal.name, "center" if isinstance(goal, KeepOut) else "value",
                                    goal.center if isinstance(goal, KeepOut) else goal.value)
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
                if isinstance(goal, Velocity) and self.weak(goal):
                    # reduced position basis: weak rows on the intervals [i - 1, i] the velocities are taken on
                    ends = sorted({max(i, 1) for i in idx})
                    V = self.divided(self._points(goal.body, goal.point, ends)
                                     - self._points(goal.body, goal.point, [e - 1 for e in ends]), [e - 1 for e in ends])
                    blocks.append(_Block(*self._weak_expr(goal, V - ca.repmat(target, 1, len(ends)), ends, True)))
                    return blocks
                if isinstance(goal, Velocity):
                    a = np.array([0 if i == 0 else i - 1 for i in idx])
                    b = np.array([1 if i == 0 else i for i in idx])
                    cols = sorted(set(a) | set(b))
                    P = self._points(goal.body, goal.point, cols)
                    pos = {c: j for j, c in enumerate(cols)}
                    V = self.divided(P[:, [pos[i] for i in b]] - P[:, [pos[i] for i in a]], a)
                    block(ca.vec(V - ca.repmat(target, 1, len(idx))), 0.0, 0.0, self.times[idx], np.maximum(idx, 1))
                    return blocks
                P = self._points(goal.body, goal.point, idx)
                times, stages = self.times[idx], idx
            D = P - ca.repmat(target, 1, len(times))
            if isinstance(goal, KeepOut):
                block(ca.sum1(D * D).T, goal.radius**2, np.inf, times, stages)
            elif not isinstance(goal.when, At) and self.weak(goal):
                blocks.append(_Block(*self._weak_expr(goal, D, stages, False)))
            else:
                block(D if D.shape[1] == 1 else ca.vec(D), 0.0, 0.0, times, stages)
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
        # Instants weigh 1, samples of an interval weigh h: an interval goal is an integral. (On a refined
        # grid each row weighs its sample's step: sqrt of it on the residual, before squaring.)
        dt = 1.0 if isinstance(goal.when, At) or not self.uniform else self.hs
        penalty = 0
        for b in blocks:
            eq = b.lb == b.ub
            lo = np.isfinite(b.lb) & ~eq
            hi = np.isfinite(b.ub) & ~eq
            e = b.expr
            if not self.uniform and not isinstance(goal.when, At):
                wr = np.sqrt(self.weights(np.asarray(b.stages, int)))
                e = e * ca.DM(wr)
                b = _Block(e, b.lb * wr, b.ub * wr, b.term, b.times, b.stages)
            penalty += ca.sumsqr(ca.DM(eq.astype(float)) * (e - ca.DM(np.where(eq, b.lb, 0.0))))
            if lo.any():
                penalty += ca.sumsqr(ca.DM(lo.astype(float)) * ca.fmax(ca.DM(np.where(lo, b.lb, 0.0)) - e, 0))
            if hi.any():
                penalty += ca.sumsqr(ca.DM(hi.astype(float)) * ca.fmax(e - ca.DM(np.where(hi, b.ub, 0.0)), 0))
        if isinstance(goal, ForceBound) and (goal.lower is not None or goal.upper is not None or goal.form == "box"):
            penalty += self._soft_box_penalty(goal)
        self.add_cost(goal.name, self.parameter(goal.name, "weight", goal.weight) * dt * penalty)

    def _soft_box_penalty(self, goal: ForceBound):
        idx = samples_in(goal.when, self.times, 1, self.n - 2)
        if not idx:
            return 0
        Fm = self.channel(goal.force, idx)
        lo, hi = self._box_of(goal, Fm.shape[0])
        if not self.uniform:  # each sample weighs its step (the caller's dt is 1 on a refined grid)
            wr = ca.DM(np.sqrt(self.weights(idx))).T
            Fm = Fm * ca.repmat(wr, Fm.shape[0], 1)
            lo_row = [lo[j] * wr for j in range(Fm.shape[0])]
            hi_row = [hi[j] * wr for j in range(Fm.shape[0])]
        else:
            lo_row, hi_row = list(lo), list(hi)
        pen = 0
        for j in range(Fm.shape[0]):
            if np.isfinite(lo[j]):
                pen += ca.sumsqr(ca.fmax(lo_row[j] - Fm[j, :], 0))
            if np.isfinite(hi[j]):
                pen += ca.sumsqr(ca.fmax(Fm[j, :] - hi_row[j], 0))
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
        lo, hi = self._box_of(goal, len(self._channel_cols[goal.force]))
        if not self.basis_u.is_identity:
            # Bounds on coefficients are not bounds on values in every basis: pose rows on the samples.
            Fm = self.channel(goal.force, idx)
            for j in range(Fm.shape[0]):
                if np.isfinite(lo[j]) or np.isfinite(hi[j]):
                    self._push(Fm[j, :].T, lo[j], hi[j], goal.name, self.times[idx], idx)
            return
        ix = self.force_unknowns(goal.force, idx)
        self.lbx[ix] = np.maximum(self.lbx[ix], lo)
        self.ubx[ix] = np.minimum(self.ubx[ix], hi)
        self.x_term[ix] = goal.name

    # -- costs ------------------------------------------------------------------------------------------
    def _add_cost_term(self, cost: Cost) -> None:
        idx = samples_in(cost.when, self.times, 1, self.n - 2)
        if type(cost) in _COST_COMPILERS:
            self.add_cost(cost.name, self.parameter(cost.name, "weight", cost.weight)
                          * _COST_COMPILERS[type(cost)](self, cost))
            return
        force = getattr(cost, "force", None)
        names = [force] if force is not None else [c.name for c in self.model.effort_channels]
        if isinstance(cost, Effort):
            val = sum(self.model.effort_of(self, nm, idx) for nm in names) if idx else 0
        elif isinstance(cost, Smoothness):
            val = 0
            for nm in names:
                if len(idx) > 1:
                    Fm = self.channel(nm, idx)
                    if self.uniform:
                        val += self.hs * ca.sumsqr((Fm[:, 1:] - Fm[:, :-1]) / self.hs)
                    else:  # sum over consecutive samples of |dF|^2 / (t_b - t_a)
                        dtab = self.times[np.asarray(idx[1:])] - self.times[np.asarray(idx[:-1])]
                        D = Fm[:, 1:] - Fm[:, :-1]
                        val += ca.mtimes(ca.sum1(D * D), ca.DM(1.0 / dtab))
        elif isinstance(cost, Duration):
            val = self.T  # time-optimal; with Effort, effort-plus-time (a constant when T is fixed)
        else:
            raise TypeError(f"the transcription does not know costs of kind {cost.kind!r}")
        self.add_cost(cost.name, self.parameter(cost.name, "weight", cost.weight) * val)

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
            "g_scale_h2": cat([np.full(len(b.lb), b.scale_h2) for b in blocks]).astype(bool) if blocks else np.zeros(0, bool),
            "cost_names": cost_names, "perm": perm,
            "costs": ca.Function("costs", [self.w], [ca.vertcat(*cost_vals) if cost_vals else ca.MX(0, 1)])
            if not self._params else _WithParameters(ca.Function(
                "costs", [self.w, self.p], [ca.vertcat(*cost_vals) if cost_vals else ca.MX(0, 1)]), self),
        }
        if self._params:
            self._nlp["p"] = self.p
        return self._nlp

    @property
    def p(self) -> ca.MX:
        """All parameters (``parametric``), in ``param_slices`` order (0 x 1 when there are none)."""
        if not hasattr(self, "_p") or self._p.shape[0] != sum(s.shape[0] for _, s, _ in self._params):
            self._p = ca.vertcat(*[s for _, s, _ in self._params]) if self._params else ca.MX(0, 1)
            self.p_values = np.concatenate([v for _, _, v in self._params]) if self._params else np.zeros(0)
        return self._p

    def stagewise_derivatives(self, expand: bool = True, compile_fn=None) -> dict[str, ca.Function] | None:
        """``jac_g`` and ``hess_lag`` for ``nlpsol``, the Newtonian rows differentiated once per stage
        (``transcription.stagewise``); None where that does not apply (derived forces, free duration). In
        reduced bases (Q = C_q B_q^T, U = C_u B_u^T; weak Newtonian rows R W for a reduced force basis) the
        derivatives are taken per stage in the sample values and mapped to the coefficients through the
        sparse operators (``stagewise`` module docstring).
        ``compile_fn`` turns the two stage functions into compiled ones (``solver.codegen``)."""
        if self._stage_block is None:
            return None
        nlp = self.nlp()
        key = ("stagewise", bool(expand), compile_fn is not None)
        if key not in nlp:  # cached with the NLP (adding rows or costs rebuilds both)
            nlp[key] = self._stagewise(nlp, expand, compile_fn)
        return nlp[key]

    def _stagewise(self, nlp: dict, expand: bool, compile_fn=None) -> dict[str, ca.Function]:
        from .stagewise import StageRows, derivative_functions

        blocks = self._blocks
        sizes = [len(b.lb) for b in blocks]
        start = int(np.sum(sizes[: self._stage_block]))
        perm = nlp["perm"]
        where = np.empty(len(perm), int)
        where[perm] = np.arange(len(perm))  # concatenated row -> row of g
        n, nq, nr = self.n, self.nq, self.model.nr
        weak = not self.basis_u.is_identity  # rows vec(s R W): weights (W^T x I) on the stage rows s r(z_i)
        nblock = len(blocks[self._stage_block].lb)
        rows = where[start + np.arange(nblock)].reshape(-1, nr)
        weights = sp.kron(sp.csr_matrix(self._W).T, sp.identity(nr), format="csr") if weak else None
        i = np.arange(1, n - 1)
        if self.basis_q.is_identity and not weak:
            P, q_of, u_of = None, self.q_idx, self.u_idx
        else:
            # Sample values y = P w: y = [vec(Q), vec(U)], sample by sample.
            nu, nw = self.nu, self.nw

            def group(op, idx, dim, offset):
                # (coo_matrix(csr_array) scrambles the entries with this scipy: through csr_matrix)
                B = sp.csr_matrix(op.matrix).tocoo()  # samples x coefficients: V[d, i] = sum_j B[i, j] w[idx[j, d]]
                d = np.arange(dim)
                return ((offset + B.row[:, None] * dim + d).ravel(), idx[B.col].ravel(), np.repeat(B.data, dim))

            qr, qc, qv = group(self.basis_q, self.q_idx, nq, 0)
            ur, uc, uv = group(self.basis_u, self.u_idx, nu, n * nq)
            P = sp.csr_matrix((np.r_[qv, uv], (np.r_[qr, ur], np.r_[qc, uc])), shape=(n * nq + (n - 2) * nu, nw))
            q_of = np.arange(n * nq).reshape(n, nq)
            u_of = n * nq + np.arange((n - 2) * nu).reshape(n - 2, nu)
        inputs = np.hstack([q_of[i - 1], q_of[i], q_of[i + 1], u_of[i - 1]])
        # The other rows, in their order in g, built without the Newtonian block.
        others = [b for k, b in enumerate(blocks) if k != self._stage_block]
        cat = np.r_[np.arange(start), np.arange(start + nblock, len(perm))]  # their concatenated rows
        order = np.argsort(where[cat], kind="stable")
        rest_rows = where[cat][order]
        g = nlp["g"]
        g_rest = ca.vertcat(*[b.expr for b in others])[order.tolist()] if len(cat) else ca.MX(0, 1)
        model = self.model
        # With shared stage derivatives (the grids of one solve): the residual with the step as an input,
        # whose stage derivatives are derived once for every grid; else this grid's own.
        r_h = model.residual_for_derivatives_h() if hasattr(model, "residual_for_derivatives_h") else None
        r = r_h if r_h is not None else (
            model.residual_for_derivatives(self.h) if hasattr(model, "residual_for_derivatives") else model.residual(self.h))
        params = None
        if not self.uniform:  # a refined grid: r(z, h-, h+), the steps per stage
            r = model.residual_steps_for_derivatives() if hasattr(model, "residual_steps_for_derivatives") \
                else model.residual_steps()
            r_h, params = None, np.column_stack(self.interior_steps())
        rest_y = None
        if P is not None:
            # The other rows and the objective as functions of the sample values too (where they are local:
            # their derivatives in the coefficients would couple every coefficient a sample touches).
            Y = ca.MX.sym("y", P.shape[0])
            Qy = ca.reshape(Y[: n * nq], nq, n)
            Uy = ca.reshape(Y[n * nq :], self.nu, n - 2)
            fy, gy = ca.graph_substitute([nlp["f"], g_rest], [self.Q, self.U], [Qy, Uy])
            if not ca.depends_on(ca.vertcat(fy, gy), self.w):  # else (an expert's term on w) CasADi's on w
                rest_y = (Y, fy, gy)
        if weak and rest_y is None:
            return None  # (the weighted rows are assembled on the sample-value path only)
        stages = StageRows(r, inputs, rows, float(blocks[self._stage_block].scale), P, rest_y, weights,
                           step=self.h if r_h is not None else None, params=params, shared=self.shared)
        return derivative_functions(self.w, nlp["f"], g, g_rest, rest_rows, len(perm), stages, expand, compile_fn)

    # -- numbers ----------------------------------------------------------------------------------------
    def duration_of(self, x: np.ndarray) -> float:
        return float(np.asarray(x).ravel()[self.T_idx]) if self.free_time else self.problem.duration

    def times_of(self, x: np.ndarray) -> np.ndarray:
        """The sample times of a solution (they stretch with the duration when it is free)."""
        if not self.uniform:
            return self.times.copy()
        return np.linspace(0.0, self.duration_of(x), self.n)

    def row_scale(self, x: np.ndarray) -> np.ndarray:
        """What each constraint row was multiplied by, at ``x`` (h^2 moves with a free duration)."""
        nlp = self.nlp()
        sc = nlp["g_scale"].copy()
        if self.free_time and len(sc):
            sc[nlp["g_scale_h2"]] *= (self.duration_of(x) / self.problem.duration) ** 2
        return sc

    def initial_guess(self) -> np.ndarray:
        """The default start: straight lines between the root's position goals (see ``guess``)."""
        from .guess import linear

        return linear(self)

    def force_guess(self, Q: np.ndarray) -> np.ndarray:
        """Forces that best explain the positions Q: per sample, the (lightly regularized) least-squares
        solution of the Newtonian residual, which is linear in the forces, over the unknowns not fixed
        by bounds. With these, a guess is as close to obeying Newton as its positions allow."""
        n, nu = self.n, self.nu
        if n < 3 or nu == 0 or self.basis_u.is_derived:  # derived forces are no unknowns: nothing to guess
            return np.zeros((max(n - 2, 0), nu))
        u = ca.SX.sym("u", nu)
        qs = [ca.SX.sym(k, self.nq) for k in ("qm", "q", "qp")]
        if self.uniform:
            r = self.model.residual(self.h)(*qs, u)
            lin = ca.Function("lin", qs, [ca.substitute(r, u, ca.DM.zeros(nu)), ca.jacobian(r, u)]).map(n - 2)
            R0, J = lin(Q[:-2].T, Q[1:-1].T, Q[2:].T)
        else:
            hs = [ca.SX.sym("hm"), ca.SX.sym("hp")]
            r = self.model.residual_steps()(*qs, u, *hs)
            lin = ca.Function("lin", qs + hs, [ca.substitute(r, u, ca.DM.zeros(nu)), ca.jacobian(r, u)]).map(n - 2)
            hm, hp = self.interior_steps()
            R0, J = lin(Q[:-2].T, Q[1:-1].T, Q[2:].T, hm[None, :], hp[None, :])
        R0, J = np.asarray(R0), np.asarray(J)
        nr = R0.shape[0]
        U = np.zeros((n - 2, nu))
        sampled = self.basis_u.is_identity  # else the bounds are on coefficients, not on these samples
        for i in range(n - 2):
            if sampled:
                lo, hi = self.lbx[self.u_idx[i]], self.ubx[self.u_idx[i]]
            else:
                lo, hi = np.full(nu, -np.inf), np.full(nu, np.inf)
            free = lo < hi
            A = J[:, i * nu:(i + 1) * nu][:, free]
            if A.size:
                scale = max(1.0, float(np.abs(A).max()))
                sol = np.linalg.lstsq(np.vstack([A, 1e-6 * scale * np.eye(A.shape[1])]),
                                      np.concatenate([-R0[:, i], np.zeros(A.shape[1])]), rcond=None)[0]
                U[i, free] = sol
            U[i] = np.clip(U[i], lo, hi)
        return U

    def pack(self, Q: np.ndarray, U: np.ndarray, duration: float | None = None) -> np.ndarray:
        """Unknowns from sample values: Q [n, nq], U [n-2, nu] (least squares in a reduced basis)."""
        x = np.zeros(self.nw)
        wq = wu = None
        if not self.uniform:  # least squares in time (quadrature weights), not per sample
            wq, wu = self.weights(np.arange(self.n)), self.weights(np.arange(1, self.n - 1))
        x[self.q_idx] = self.basis_q.fit(Q, wq)
        x[self.u_idx] = self.basis_u.fit(U, wu)
        if self.free_time:
            x[self.T_idx] = self.problem.duration if duration is None else duration
        return np.clip(x, self.lbx, self.ubx)

    def values(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Sample values of ``x``: Q [n, nq] and U [n-2, nu]."""
        x = np.asarray(x, float).ravel()
        Q, U = x[self.q_idx], x[self.u_idx]
        if not self.basis_q.is_identity:
            Q = self.basis_q.matrix @ Q
        if self._U_fun is not None:
            U = np.asarray(self._U_fun(x)).T
        return Q, U

    def unpack(self, x: np.ndarray) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """Positions [n, nq] and forces {name: [n, dim]} (NaN on samples 0 and n-1, which carry none)."""
        Q, U = self.values(x)
        return Q, self.forces_of(U)

    def forces_of(self, U: np.ndarray) -> dict[str, np.ndarray]:
        """Interior force values U [n-2, nu] as channels {name: [n, dim]}, NaN on samples 0 and n-1."""
        forces = {}
        for name, cols in self._channel_cols.items():
            F = np.full((self.n, len(cols)), np.nan)
            F[1:-1] = U[:, cols]
            forces[name] = F
        return forces

    def basis_report(self) -> dict:
        """How the DOFs were represented: basis per group and how many coefficients (unknowns) it took, and
        (``capped``) where a bspline got fewer control points than asked (``Basis.resolved``: at most one per
        sample of the base grid), so that the smaller basis is not a surprise."""
        rep = {"q": self.basis_q.basis.describe(), "forces": self.basis_u.basis.describe(),
               "coefficients": {"q": int(self.q_idx.size), "forces": int(self.u_idx.size)},
               "unknowns": int(self.nw), "samples": int(self.n)}
        capped = []
        for group, asked, op in (("q", self.problem.basis, self.basis_q), ("forces", self.problem.force_basis, self.basis_u)):
            if asked.type == "bspline" and asked.control_points is not None \
                    and op.basis.control_points < asked.control_points:
                capped.append(f"{group}: {asked.control_points} control points asked, {op.basis.control_points} "
                              f"used (at most one per sample of the {self.problem.samples}-sample base grid)")
        if capped:
            rep["capped"] = capped
        return rep


class _WithParameters:
    """A Function of (w, p) called as one of w: p is the transcription's current ``p_values``."""

    def __init__(self, fun: ca.Function, tr: Transcription):
        self.fun, self.tr = fun, tr

    def __call__(self, x):
        return self.fun(x, self.tr.p_values)


def transcribe(problem: Problem, formulation: Formulation | None = None,
               shared: SharedDynamics | None = None) -> Transcription:
    """The sparse NLP of ``problem`` on its sample grid (``formulation``: instead of ``problem.formulation``;
    ``shared``: the dynamics the solve's other grids share, ``transcription.shared``)."""
    return Transcription(problem, formulation=formulation, shared=shared)
