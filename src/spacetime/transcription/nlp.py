"""The finite-difference transcription: a Problem assembled into one sparse NLP over all samples (CasADi MX).

The parts, each in its own module: the time grid (``grid``: steps, quadrature, stage lookup), the layout
of the unknowns (``layout``: indices, pack/unpack), the rows (``rows``: Newtonian rows, weak rows), the
term compilers (``compilers``, the registry every term type registers with: ``library``, ``articulated``,
``contact``, ``collisions``), the model of the character (``models.Model``), the stage-wise derivatives
(``stagewise``) and the guesses (``guess``). This module puts them together: the unknowns w, the sample
values Q = Q(w) and U = U(w), every goal's rows (hard: constraints; soft: weighted penalties) and every
cost, and the NLP dict with its row metadata. Another transcription (collocation) is a sibling of this
one that reuses those parts.

Rows are sorted by the sample (stage) they belong to, and in the samples basis the unknowns are ordered
stage by stage (``layout``), so the Jacobian and the Lagrangian Hessian are banded and a structure-exploiting
solver can use the stages. Every row remembers the term and the time it came from, which is how a failed
solve can say what it could not satisfy. The graph is made of a few whole-horizon operations (a mapped
per-sample residual, slices, sums), never one node per sample.

Free final time (``Problem.duration_bounds``): the duration T is one more unknown, the last one, and the
step h = T / (n - 1) is symbolic in the Newtonian rows, velocities and integrals (still scaled by h^2).

Refined grids (``Problem.refine``): sample i's Newtonian row takes the non-uniform three-point differences
with h- = t_i - t_{i-1} and h+ = t_{i+1} - t_i,
  q'_i = (h-^2 (q_{i+1} - q_i) + h+^2 (q_i - q_{i-1})) / (h- h+ (h- + h+)),
  q''_i = 2 ((q_{i+1} - q_i) / h+ - (q_i - q_{i-1}) / h-) / (h- + h+)
(second order for q', first order for q'' where the step changes, second order elsewhere), and integrals
weigh sample i by (h- + h+) / 2. Reduced bases are evaluated at the samples' times (knots uniform in time,
sizes those of the base grid), and their weak rows are time integrals (quadrature-weighted tests).
"""

from __future__ import annotations

from typing import Sequence

import casadi as ca
import numpy as np

from ..formulation import Formulation
from ..problem import Problem
from ..terms.base import Cost, Goal
from ..terms.timing import At, nearest_sample, samples_in
from . import library as _library  # noqa: F401  (registers the library's term compilers)
from .basis import Operator, group_operator, normalized_times, to_dm
from .compilers import cost_compiler, goal_compiler, register_cost_compiler, register_goal_compiler  # noqa: F401
from .grid import TimeGrid
from .layout import Layout
from .models import Step, SymbolicModel, symbolic_model
from .parametric import WithParameters
from .rows import DYNAMICS, MANIFOLD, Rows, add_dynamics, inverse_dynamics, residuals  # noqa: F401
from .rows import weak_block, weak_rows, weak_test_of
from .shared import SharedDynamics

_Block = Rows  # (the name the term compilers knew)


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
        #: the time grid (``transcription.grid``): what the model and the quadrature see
        self.grid = grid = TimeGrid(problem)
        self.times, self.h, self.uniform, self.steps, self.free_time = (
            grid.times, grid.h, grid.uniform, grid.steps, grid.free_time)
        n, nq, nu = grid.n, self.model.nq, self.model.nu
        self.n, self.nq, self.nu = n, nq, nu
        knots = self.phase_knots() if problem.basis.phase_knots or problem.force_basis.phase_knots else ()
        # Reduced bases live in time: on a refined grid their functions (knots uniform in time, plus the
        # phase knots) are evaluated at the samples' own times, and their default sizes are the base grid's
        # (``Basis.resolved(problem.samples)``, as continuation and adaptive refinement resolve them): the
        # refinement adds samples, not coefficients, so a refined grid and its base grid have one basis.
        on = {} if self.uniform else {"times": self.times, "resolve": problem.samples}
        self.basis_q: Operator = group_operator(problem.basis, n, interior=False, knots=knots, **on)
        self._knots = knots
        self.basis_u: Operator = group_operator(problem.force_basis, n, interior=True, knots=knots, **on)
        if self.free_time and Step.INPUT not in self.model.steps:
            from ..errors import SceneError

            raise SceneError("time.duration", f"a number of seconds: the duration of {problem.character.name!r} "
                             f"({type(problem.character).__name__}) cannot float yet", "{min, max}")

        #: where every unknown sits in w (``transcription.layout``)
        self.layout = lay = self._make_layout(grid, nq, self.model.channels, self.basis_q, self.basis_u)
        self.q_idx, self.u_idx, self.nw, self.T_idx, self.x_stage = lay.q_idx, lay.u_idx, lay.nw, lay.T_idx, lay.x_stage
        self.channel_cols = self._channel_cols = lay.channel_cols
        k = lay.nw
        self.w = ca.MX.sym("w", k)
        Cq = ca.reshape(self.w[self.q_idx.ravel().tolist()], nq, self.basis_q.size)
        Cu = ca.reshape(self.w[self.u_idx.ravel().tolist()], nu, self.basis_u.size)
        self.Q = Cq if self.basis_q.is_identity else ca.mtimes(Cq, to_dm(self.basis_q.matrix.T))
        # The step: a number, or (free final time) a symbol of the duration unknown.
        if self.free_time:
            grid.bind_duration(self.w[self.T_idx])
        self.S_idx = getattr(lay, "S_idx", np.zeros(0, int))  # (a sibling scheme's layout may have none)
        self.switching = grid.switching
        if self.switching:
            if not (self.basis_q.is_identity and self.basis_u.is_identity):  # (the warp is posed per sample)
                from ..errors import SceneError

                raise SceneError("basis", "the samples basis (positions and forces) when contact times are free",
                                 problem.basis.describe())
            grid.bind_switches(self.w[self.S_idx.tolist()])
        self.T, self.hs = grid.T, grid.hs
        if self.basis_u.is_derived:
            self.U = inverse_dynamics(self)
        else:
            self.U = Cu if self.basis_u.is_identity else ca.mtimes(Cu, to_dm(self.basis_u.matrix.T))
        self._U_fun = None if self.basis_u.is_identity else ca.Function("U", [self.w], [self.U])

        self.lbx = np.full(k, -np.inf)
        self.ubx = np.full(k, np.inf)
        self.x_term = np.full(k, None, dtype=object)  # which term bounds each unknown, if any
        if self.free_time:
            lo, hi = problem.duration_bounds
            self.lbx[self.T_idx], self.ubx[self.T_idx] = lo, hi
            self.x_term[self.T_idx] = "duration"
        for k, sw in zip(self.S_idx, grid.switches):
            self.lbx[k], self.ubx[k] = sw.min, sw.max
            self.x_term[k] = "switch times"

        self._blocks: list[Rows] = []
        self._stage_block: int | None = None
        self._costs: list[tuple[str, ca.MX]] = []

        self._add_dynamics()
        for goal in problem.goals:
            self._add_goal(goal)
        for cost in problem.costs:
            self._add_cost_term(cost)
        self._nlp: dict | None = None

    def _make_layout(self, grid: TimeGrid, nq: int, channels, basis_q: Operator, basis_u: Operator) -> Layout:
        """Where the unknowns sit (``transcription.layout``); a sibling transcription adds its own unknowns."""
        return Layout(grid, nq, channels, basis_q, basis_u)

    def motion_extra(self, x: np.ndarray) -> dict:
        """Fields of the Motion (``Motion.extra``) this transcription adds for the unknowns ``x`` (none here)."""
        return {}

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
        """The sample nearest each normalized time of ``centers`` (``TimeGrid.stage_at``)."""
        return self.grid.stage_at(centers)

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
        self._blocks.append(Rows(expr, np.broadcast_to(np.asarray(lb, float), (m,)).copy(),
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
        return self.layout.force_unknowns(name, samples)




    # -- the grid's steps and quadrature (``TimeGrid``) ----------------------------------------------------
    def step_of(self, interval: int):
        """The step of interval [t_k, t_{k+1}]: a number, or MX when the duration floats."""
        return self.grid.step_of(interval)

    def divided(self, D: ca.MX, intervals: Sequence[int]) -> ca.MX:
        """Columns of D (differences over the given intervals) divided by their steps."""
        return self.grid.divided(D, intervals)

    def weights(self, samples: Sequence[int]) -> np.ndarray:
        """Quadrature weights of samples (``TimeGrid.weights``)."""
        return self.grid.weights(samples)

    def integral_sumsqr(self, X: ca.MX, samples: Sequence[int]) -> ca.MX:
        """The quadrature of |X[:, k]|^2 over ``samples`` (``TimeGrid.integral_sumsqr``)."""
        return self.grid.integral_sumsqr(X, samples)

    def integral(self, row: ca.MX, samples: Sequence[int]) -> ca.MX:
        """The quadrature of a 1 x len(samples) row over ``samples`` (``TimeGrid.integral``)."""
        return self.grid.integral(row, samples)

    def to_end(self, first, second, start: bool):
        """The linear extrapolation to an end sample (``TimeGrid.to_end``)."""
        return self.grid.to_end(first, second, start)

    def interior_steps(self, samples: Sequence[int] | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(h-, h+) of interior samples (all of them by default)."""
        return self.grid.interior_steps(samples)

    def step_rows(self, samples: Sequence[int]) -> tuple:
        """(h-, h+) of ``samples`` as rows for a mapped stage function (``TimeGrid.step_rows``)."""
        return self.grid.step_rows(samples)

    # -- kinematic rows in a reduced basis ------------------------------------------------------------
    def weak(self, goal: Goal) -> bool:
        """Whether a hard goal's per-sample rows are posed weakly: positions in a reduced basis (``weak_rows``)."""
        return not self.basis_q.is_identity and not goal.is_soft

    def weak_block(self, goal: Goal, R: ca.MX, samples: Sequence[int], differences: bool = False) -> Rows:
        """Equality rows R = 0 posed weakly for a reduced position basis (``rows.weak_block``)."""
        return weak_block(self, goal, R, samples, differences)

    def _weak_test(self, goal: Goal, samples: Sequence[int], differences: bool = False):
        """``basis.weak_test`` on this grid's finest-level B-splines (``rows.weak_test_of``)."""
        return weak_test_of(self, goal, samples, differences)

    def weak_rows(self, goal: Goal, R: ca.MX, samples: Sequence[int], differences: bool = False
                  ) -> tuple[ca.MX, np.ndarray, np.ndarray]:
        """Rows R (d x m) as weak rows vec(R T) for a reduced position basis (``rows.weak_rows``)."""
        return weak_rows(self, goal, R, samples, differences)

    # -- dynamics -------------------------------------------------------------------------------------


    def _add_dynamics(self) -> None:
        """The scheme's dynamics rows: here the finite-difference Newtonian rows (``rows.add_dynamics``)."""
        add_dynamics(self)

    def _residuals(self) -> ca.MX:
        """The Newtonian residuals of all interior samples (nr x n-2)."""
        return residuals(self)


    def pointwise_residual(self, x: np.ndarray) -> np.ndarray:
        """The Newtonian residual on every interior sample [n-2, nr], in the seed's units (newtons for a
        particle). Zero up to tolerance in the samples force basis; the error of the weak form otherwise."""
        if not hasattr(self, "_pointwise"):
            R = self._residuals()
            self._pointwise = ca.Function("pointwise", [self.w], [R])
        return np.asarray(self._pointwise(np.asarray(x, float))).T

    # -- goals --------------------------------------------------------------------------------------
    def _goal_blocks(self, goal: Goal) -> list[Rows]:
        """The rows of a goal, vectorized over the samples where it applies (its registered compiler)."""
        return goal_compiler(goal).rows(self, goal)

    def _add_goal(self, goal: Goal) -> None:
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
            if self.switching and not isinstance(goal.when, At):  # each row weighs its sample's (free) weight
                wr = ca.sqrt(self.grid.weight_row(np.asarray(b.stages, int)).T)
                e = e * wr
                b = Rows(e, b.lb, b.ub, b.term, b.times, b.stages)
                penalty += ca.sumsqr(ca.DM(eq.astype(float)) * (e - wr * ca.DM(np.where(eq, b.lb, 0.0))))
                if lo.any():
                    penalty += ca.sumsqr(ca.DM(lo.astype(float)) * ca.fmax(wr * ca.DM(np.where(lo, b.lb, 0.0)) - e, 0))
                if hi.any():
                    penalty += ca.sumsqr(ca.DM(hi.astype(float)) * ca.fmax(e - wr * ca.DM(np.where(hi, b.ub, 0.0)), 0))
                continue
            if not self.uniform and not isinstance(goal.when, At):
                wr = np.sqrt(self.weights(np.asarray(b.stages, int)))
                e = e * ca.DM(wr)
                b = Rows(e, b.lb * wr, b.ub * wr, b.term, b.times, b.stages)
            penalty += ca.sumsqr(ca.DM(eq.astype(float)) * (e - ca.DM(np.where(eq, b.lb, 0.0))))
            if lo.any():
                penalty += ca.sumsqr(ca.DM(lo.astype(float)) * ca.fmax(ca.DM(np.where(lo, b.lb, 0.0)) - e, 0))
            if hi.any():
                penalty += ca.sumsqr(ca.DM(hi.astype(float)) * ca.fmax(e - ca.DM(np.where(hi, b.ub, 0.0)), 0))
        extra = goal_compiler(goal).soft_penalty
        extra = extra(self, goal) if extra is not None else None
        if extra is not None:  # what the goal penalizes beyond its rows (a force bound's box)
            penalty += extra
        self.add_cost(goal.name, self.parameter(goal.name, "weight", goal.weight) * dt * penalty)

    # -- costs ------------------------------------------------------------------------------------------
    def _add_cost_term(self, cost: Cost) -> None:
        val = cost_compiler(cost)(self, cost)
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
            if not self._params else WithParameters(ca.Function(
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

    def _stagewise(self, nlp: dict, expand: bool, compile_fn=None) -> dict[str, ca.Function] | None:
        from .stagewise import transcription_derivatives

        return transcription_derivatives(self, nlp, expand, compile_fn)

    # -- numbers ----------------------------------------------------------------------------------------
    def duration_of(self, x: np.ndarray) -> float:
        return float(np.asarray(x).ravel()[self.T_idx]) if self.free_time else self.problem.duration

    def switches_of(self, x: np.ndarray) -> np.ndarray:
        """The free switch times of a solution (``grid.switches`` order; empty with fixed timing)."""
        return np.asarray(x, float).ravel()[self.S_idx]

    def times_of(self, x: np.ndarray) -> np.ndarray:
        """The sample times of a solution (they stretch with the duration when it is free, and move with the
        switch times when those are)."""
        return self.grid.times_for(self.duration_of(x), self.switches_of(x) if self.switching else None)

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
        """Forces that best explain the positions Q (``guess.force_guess``)."""
        from .guess import force_guess

        return force_guess(self, Q)

    def pack(self, Q: np.ndarray, U: np.ndarray, duration: float | None = None,
             switches: np.ndarray | None = None) -> np.ndarray:
        """Unknowns from sample values: Q [n, nq], U [n-2, nu] (least squares in a reduced basis); free switch
        times ``switches`` (default: their nominal samples' times)."""
        wq = wu = None
        if not self.uniform:  # least squares in time (quadrature weights), not per sample
            wq, wu = self.weights(np.arange(self.n)), self.weights(np.arange(1, self.n - 1))
        x = self.layout.pack(Q, U, self.problem.duration if duration is None else duration, wq, wu, switches)
        return np.clip(x, self.lbx, self.ubx)

    def values(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Sample values of ``x``: Q [n, nq] and U [n-2, nu]."""
        Q, U = self.layout.coefficients(x)
        if not self.basis_q.is_identity:
            Q = self.basis_q.matrix @ Q
        if self._U_fun is not None:
            U = np.asarray(self._U_fun(np.asarray(x, float).ravel())).T
        return Q, U

    def unpack(self, x: np.ndarray) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """Positions [n, nq] and forces {name: [n, dim]} (NaN on samples 0 and n-1, which carry none)."""
        Q, U = self.values(x)
        return Q, self.forces_of(U)

    def forces_of(self, U: np.ndarray) -> dict[str, np.ndarray]:
        """Interior force values U [n-2, nu] as channels {name: [n, dim]}, NaN on samples 0 and n-1."""
        return self.layout.forces_of(U)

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


def transcribe(problem: Problem, formulation: Formulation | None = None,
               shared: SharedDynamics | None = None) -> Transcription:
    """The sparse NLP of ``problem`` on its sample grid (``formulation``: instead of ``problem.formulation``;
    ``shared``: the dynamics the solve's other grids share, ``transcription.shared``), by the scheme the
    formulation's ``transcription`` names (``register_scheme``: finite differences here,
    ``transcription.collocation`` registers Hermite-Simpson)."""
    scheme = _SCHEMES[(formulation or problem.formulation).transcription]
    return scheme(problem, formulation=formulation, shared=shared)


_SCHEMES: dict[str, type[Transcription]] = {"finite-differences": Transcription}


def register_scheme(name: str, cls: type[Transcription]) -> None:
    """Teach ``transcribe`` another transcription, selected by ``Formulation.transcription == name``."""
    _SCHEMES[name] = cls
