"""The Hermite-Simpson collocation transcription: a sibling of the finite differences (``nlp``) on the same parts.

Two forms of one scheme, with the same discrete solutions. ``"hermite-simpson"`` (``HermiteSimpson``) is
the compressed form (Kelly's): the unknowns, stage by stage (``CollocationLayout``), are at every knot t_k
(the problem's samples) the state (q_k, v_k) and the forces u_k (the end knots included), and on every
interval [t_k, t_{k+1}] of step h the midpoint's forces u_m; the accelerations are the forward dynamics'
a = -M(q)^-1 r(q, v, 0, u) of the continuous inverse-dynamics residual r(q, v, a, u) (``continuous_residual``:
m a - u - m g for the particle, M(q) a + c(q, v) - B u for an articulated figure; M = dr/da). Fewer
unknowns per interval (2 nq + 2 nu), which is the measure this scheme exists for.
``"hermite-simpson-separated"`` (``SeparatedHermiteSimpson``) keeps the accelerations a_k, a_m as unknowns
held by the rows r(q, v, a, u) = 0 at every knot and midpoint (4 nq + 2 nu per interval, no M^-1 in the
rows: for figures whose symbolic inverse would be large). In both the midpoint state is the cubic Hermite
interpolant's,

    q_m = (q_k + q_{k+1}) / 2 + h (v_k - v_{k+1}) / 8,    v_m = (v_k + v_{k+1}) / 2 + h (a_k - a_{k+1}) / 8,

and the state follows Simpson's rule across the interval,

    q_{k+1} - q_k = h (v_k + 4 v_m + v_{k+1}) / 6,        v_{k+1} - v_k = h (a_k + 4 a_m + a_{k+1}) / 6.

Rows are posed in metres as the finite differences' are: the separated form's residuals times h^2, the
velocity defects times h (reports divide back: newtons, metres, metres per second). The local error is
O(h^5) per interval and the global error O(h^4) where the motion is smooth, against O(h^2) for the
three-point differences.

Terms: the term compilers see the same ``Q`` (knots) and ``U`` (interior knots) as on the finite-difference
grid, so every term that reads positions or forces is posed at the knots. What the scheme changes: a
``Velocity`` or ``Rest`` goal holds the velocity state v_k (no difference quotient); an ``Effort`` is
Simpson's rule over knots and midpoints, (h / 6) (|u_k|^2 + 4 |u_m|^2 + |u_{k+1}|^2); a hard per-component
force box (``TorqueBound``, ``ForceBound``) bounds the end knots' and the midpoints' forces as it bounds
their neighbouring interior knots', and a hard ``ForceBound`` magnitude holds at those too. Joint limits
and the other position terms hold at the knots only.

Derivatives: the dynamics are differentiated once per interval, as one function of the interval's unknowns
(``interval_rows``), and scattered into the NLP's sparsity (``stagewise.derivative_functions``, as the
finite differences' stage rows are); the other rows and the objective by CasADi.

Not yet: contact terms (``Contact``, ``NoPenetration``), quaternion coordinates, reduced bases, refined
grids, a free duration, muscles, periodicity and the finite-difference grid guards: each is a SceneError.

The Motion has the knots as its samples (the midpoints are dropped: they are the Hermite interpolant's)
and carries the velocity states and accelerations in ``extra["velocities"]`` and ``extra["accelerations"]``
([n, nv]), which the one-interval replays (``validation.intervals``) start from and the inverse dynamics
check (``validation.inverse``) evaluates.
"""

from __future__ import annotations

from typing import Sequence

import casadi as ca
import numpy as np

from ..character.base import ForceChannel
from ..errors import SceneError
from ..formulation import Formulation
from ..problem import Problem
from ..terms.articulated import (ComConsistency, Contact, MidpointDynamics, MusclePower, NoPenetration, Periodic,
                                 Rest)
from ..terms.base import Cost, Goal
from ..terms.library import Effort, ForceBound, Velocity
from ..terms.timing import At, instant_weights, nearest_sample, samples_in
from .basis import Operator
from .grid import TimeGrid
from .layout import Layout
from .models import ParticleModel, SymbolicModel
from .multibody import MUSCLE_CHANNEL, MultibodyModel
from .nlp import Transcription, register_scheme
from .rows import DYNAMICS, Rows, rows_of
from .shared import SharedDynamics

NAME = "hermite-simpson"
SEPARATED = "hermite-simpson-separated"
_UNSUPPORTED_GOALS = {Contact: "contact terms", NoPenetration: "contact terms", Periodic: "periodic goals",
                      MidpointDynamics: "the finite-difference grid guards",
                      ComConsistency: "the finite-difference grid guards"}


def continuous_residual(model: SymbolicModel) -> ca.Function:
    """r(q, v, a, u) -> the continuous-time Newtonian residual (nr), zero on a valid motion: the particle's
    m a - u - m g, an articulated figure's generalized force of (q, v, a) minus its actuators' (the same
    functions the finite-difference residual evaluates at its differences)."""
    nq, nu = model.nq, model.nu
    q, v, a, u = ca.SX.sym("q", nq), ca.SX.sym("v", nq), ca.SX.sym("a", nq), ca.SX.sym("u", nu)
    if isinstance(model, ParticleModel):
        p = model.character
        r = p.mass * a - u - p.mass * ca.DM(p.g)
    elif isinstance(model, MultibodyModel):
        r = model.generalized_force(q, v, a) - model.actuation(q, v, u)
    else:
        raise SceneError("formulation.transcription", f'"finite-differences": {NAME} has no continuous dynamics '
                         f"of {type(model).__name__} yet", NAME)
    return ca.Function("inverse_dynamics", [q, v, a, u], [r], ["q", "v", "a", "u"], ["r"])


def check_supported(problem: Problem, model: SymbolicModel) -> None:
    """A SceneError naming what the problem asks that this transcription does not handle yet."""
    def refuse(what: str, detail: str = "") -> None:
        raise SceneError("formulation.transcription", f'"finite-differences": {NAME} does not handle {what} '
                         f"yet{detail}", NAME)

    for g in problem.goals:
        for cls, what in _UNSUPPORTED_GOALS.items():
            if isinstance(g, cls):
                refuse(what, f" (goal {g.name!r})")
    for c in problem.costs:
        if isinstance(c, MusclePower):
            refuse("muscle power", f" (objective {c.name!r})")
    if any(ch.name == MUSCLE_CHANNEL for ch in model.channels):
        refuse("muscles")
    if isinstance(model, MultibodyModel) and model.character.nq != model.character.nv:
        refuse("ball or free joints (quaternion coordinates)")
    if problem.duration_bounds is not None:
        refuse("a free duration")
    if not problem.uniform:
        refuse("refined grids ([time] refine)")
    if problem.basis.type != "samples" or problem.force_basis.type != "samples":
        refuse("reduced bases (basis.q and basis.forces must be \"samples\")")
    if problem.samples < 2:
        refuse("fewer than 2 samples")


class CollocationLayout(Layout):
    """The unknowns of Hermite-Simpson, stage by stage: knot k holds [q_k, v_k, a_k, u_k], followed (k < n-1)
    by its interval's midpoint [a_m, u_m]. ``q_idx`` [n, nq] and ``u_idx`` [n-2, nu] (interior knots) are
    what the term compilers read; ``v_idx``, ``a_idx`` [n, nq], ``uk_idx`` [n, nu] (every knot),
    ``am_idx`` [n-1, nq] and ``um_idx`` [n-1, nu] the scheme's own."""

    def __init__(self, grid: TimeGrid, nq: int, channels: Sequence[ForceChannel], basis_q: Operator,
                 basis_u: Operator, accelerations: bool = True):
        n = grid.n
        nu = sum(ch.dim for ch in channels)
        self.n, self.nq, self.nu = n, nq, nu
        self.basis_q, self.basis_u = basis_q, basis_u
        na = nq if accelerations else 0  # acceleration unknowns per knot and midpoint (separated form)
        knot, mid = 2 * nq + na + nu, na + nu
        #: unknowns of one interval's stage function (z_k, m_k, z_{k+1}), contiguous in w from knot k's first
        self.stage_width = 2 * knot + mid
        start = np.arange(n) * (knot + mid)  # knot k's first unknown
        self.q_idx = start[:, None] + np.arange(nq)
        self.v_idx = self.q_idx + nq
        self.a_idx = self.q_idx + 2 * nq if accelerations else None
        self.uk_idx = start[:, None] + 2 * nq + na + np.arange(nu)
        self.am_idx = start[:-1, None] + knot + np.arange(nq) if accelerations else None
        self.um_idx = start[:-1, None] + knot + na + np.arange(nu)
        self.u_idx = self.uk_idx[1:-1]
        self.nw = n * knot + (n - 1) * mid
        self.free_time, self.T_idx = False, None
        self.x_stage = np.zeros(self.nw, dtype=int)
        for idx in (self.q_idx, self.v_idx, self.a_idx, self.uk_idx):
            if idx is not None:
                self.x_stage[idx] = np.arange(n)[:, None]
        for idx in (self.am_idx, self.um_idx):  # the midpoint sits with its interval's defect rows
            if idx is not None:
                self.x_stage[idx] = np.arange(1, n)[:, None]
        self.channel_cols = {}
        c = 0
        for ch in channels:
            self.channel_cols[ch.name] = np.arange(c, c + ch.dim)
            c += ch.dim


class HermiteSimpson(Transcription):
    """The Hermite-Simpson NLP of a problem on its knots (the module docstring). Build it with
    ``transcribe(problem)`` and ``Formulation(transcription="hermite-simpson")`` (a scene's
    ``[formulation] transcription = "hermite-simpson"``). ``V`` (nq x n), ``Uk`` (nu x n) and ``Um``
    (nu x n-1) are the scheme's own unknowns as MX, beside ``Q`` and ``U``; ``A`` (nq x n) and ``Am``
    (nq x n-1) the accelerations (unknowns in the separated form, the forward dynamics' otherwise)."""

    scheme = NAME
    #: separated form: accelerations are unknowns held by inverse-dynamics rows (False, here: compressed,
    #: the accelerations are the forward dynamics' a = -M(q)^-1 r(q, v, 0, u))
    separated = False

    def __init__(self, problem: Problem, model: SymbolicModel | None = None, parametric: bool = False,
                 formulation: Formulation | None = None, shared: SharedDynamics | None = None):
        from .models import symbolic_model

        model = model or symbolic_model(problem.character)
        check_supported(problem, model.for_problem(problem))
        super().__init__(problem, model=model, parametric=parametric, formulation=formulation, shared=shared)
        self._extend_force_bounds()

    def _make_layout(self, grid, nq, channels, basis_q, basis_u) -> Layout:
        return CollocationLayout(grid, nq, channels, basis_q, basis_u, accelerations=self.separated)

    def _mat(self, idx: np.ndarray) -> ca.MX:
        """The unknowns at ``idx`` [columns, rows] as a (rows x columns) MX matrix."""
        return ca.reshape(self.w[idx.ravel().tolist()], idx.shape[1], idx.shape[0])

    # -- dynamics ---------------------------------------------------------------------------------------
    def _add_dynamics(self) -> None:
        """Inverse dynamics at the knots and midpoints, Simpson's defects on every interval: knot 0's rows,
        then the other knots', the midpoints', the position and the velocity defects (``_dyn_blocks``: where
        each block starts among the rows, for the stage-wise derivatives)."""
        lay, n, h = self.layout, self.n, self.h
        self.V, self.Uk, self.Um = self._mat(lay.v_idx), self._mat(lay.uk_idx), self._mat(lay.um_idx)
        self._inverse = f = continuous_residual(self.model)
        nr = f.size1_out(0)
        self._dyn_blocks: list[int] = []
        if not self.separated:
            self._add_compressed_dynamics()
            return
        self.A, self.Am = self._mat(lay.a_idx), self._mat(lay.am_idx)
        Q, V, A, Uk = self.Q, self.V, self.A, self.Uk
        R0 = f(Q[:, 0], V[:, 0], A[:, 0], Uk[:, 0])
        self._push(h**2 * R0, 0.0, 0.0, DYNAMICS, np.full(nr, self.times[0]), np.zeros(nr, int), scale=h**2)
        if n < 2:
            return
        Rk = f.map(n - 1)(Q[:, 1:], V[:, 1:], A[:, 1:], Uk[:, 1:])
        Qm, Vm = self._midpoint_state(Q, V, A)
        Rm = f.map(n - 1)(Qm, Vm, self.Am, self.Um)
        Dq = Q[:, 1:] - Q[:, :-1] - h / 6 * (V[:, :-1] + 4 * Vm + V[:, 1:])
        Dv = V[:, 1:] - V[:, :-1] - h / 6 * (A[:, :-1] + 4 * self.Am + A[:, 1:])
        tm = self.times[:-1] + 0.5 * np.diff(self.times)
        for R, scale, t in ((Rk, h**2, self.times[1:]), (Rm, h**2, tm), (Dq, 1.0, tm), (Dv, h, tm)):
            m = R.shape[0]
            self._dyn_blocks.append(len(self._blocks))
            self._push(scale * ca.vec(R), 0.0, 0.0, DYNAMICS, np.repeat(t, m), np.repeat(np.arange(1, n), m),
                       scale=scale)

    def _add_compressed_dynamics(self) -> None:
        """Simpson's defects only, the accelerations those of the forward dynamics at the knots and the
        midpoints."""
        n, h = self.n, self.h
        fd = self.forward_dynamics()
        Q, V = self.Q, self.V
        self.A = A = fd.map(n)(Q, V, self.Uk)
        Qm, Vm = self._midpoint_state(Q, V, A)
        self.Am = fd.map(n - 1)(Qm, Vm, self.Um)
        Dq = Q[:, 1:] - Q[:, :-1] - h / 6 * (V[:, :-1] + 4 * Vm + V[:, 1:])
        Dv = V[:, 1:] - V[:, :-1] - h / 6 * (A[:, :-1] + 4 * self.Am + A[:, 1:])
        tm = self.times[:-1] + 0.5 * np.diff(self.times)
        for R, scale in ((Dq, 1.0), (Dv, h)):
            m = R.shape[0]
            self._dyn_blocks.append(len(self._blocks))
            self._push(scale * ca.vec(R), 0.0, 0.0, DYNAMICS, np.repeat(tm, m), np.repeat(np.arange(1, n), m),
                       scale=scale)

    def forward_dynamics(self) -> ca.Function:
        """a(q, v, u) = -M^-1 r(q, v, 0, u), M = dr/da (constant in a: the residual is linear in it)."""
        f = self._inverse
        q, v, a, u = (ca.SX.sym(k, f.size1_in(i)) for i, k in enumerate("qvau"))
        r = f(q, v, a, u)
        M = ca.jacobian(r, a)
        r0 = ca.substitute(r, a, ca.DM.zeros(a.shape[0]))
        return ca.Function("forward_dynamics", [q, v, u], [-ca.solve(M, r0)], ["q", "v", "u"], ["a"])

    def interval_rows(self) -> ca.Function:
        """The rows of interval k as one function of its unknowns (z_k, m_k, z_{k+1}), z = (q, v, a, u) of a
        knot and m = (a_m, u_m) of the midpoint: knot k+1's inverse dynamics, the midpoint's, the position
        and the velocity defects, each times its scale (what the stage-wise derivatives differentiate)."""
        nq, nu, h = self.nq, self.nu, self.h
        f = self._inverse
        if not self.separated:
            return self._compressed_interval_rows()
        za, zb = ca.SX.sym("z_k", 3 * nq + nu), ca.SX.sym("z_next", 3 * nq + nu)
        mm = ca.SX.sym("m_k", nq + nu)
        split = lambda z: (z[:nq], z[nq:2 * nq], z[2 * nq:3 * nq], z[3 * nq:])  # noqa: E731
        qa, va, aa, ua = split(za)
        qb, vb, ab, ub = split(zb)
        am, um = mm[:nq], mm[nq:]
        qm = 0.5 * (qa + qb) + h / 8 * (va - vb)
        vm = 0.5 * (va + vb) + h / 8 * (aa - ab)
        out = ca.vertcat(h**2 * f(qb, vb, ab, ub), h**2 * f(qm, vm, am, um),
                         qb - qa - h / 6 * (va + 4 * vm + vb), h * (vb - va - h / 6 * (aa + 4 * am + ab)))
        return ca.Function("interval", [za, mm, zb], [out], ["z_k", "m_k", "z_next"], ["r"])

    def _midpoint_state(self, Q, V, A):
        """(q_m, v_m) on every interval: the cubic Hermite interpolant's at the midpoint."""
        h = self.h
        Qm = 0.5 * (Q[:, :-1] + Q[:, 1:]) + h / 8 * (V[:, :-1] - V[:, 1:])
        Vm = 0.5 * (V[:, :-1] + V[:, 1:]) + h / 8 * (A[:, :-1] - A[:, 1:])
        return Qm, Vm

    def _residuals(self) -> ca.MX:
        """The inverse-dynamics residuals at the interior knots (nr x n-2), as ``pointwise_residual`` reads them."""
        return self._inverse.map(self.n)(self.Q, self.V, self.A, self.Uk)[:, 1:-1]

    def _compressed_interval_rows(self) -> ca.Function:
        """``interval_rows`` of the compressed form: z = (q, v, u), m = u_m; the two defects."""
        nq, nu, h = self.nq, self.nu, self.h
        fd = self.forward_dynamics()
        za, zb, um = ca.SX.sym("z_k", 2 * nq + nu), ca.SX.sym("z_next", 2 * nq + nu), ca.SX.sym("m_k", nu)
        qa, va, ua = za[:nq], za[nq:2 * nq], za[2 * nq:]
        qb, vb, ub = zb[:nq], zb[nq:2 * nq], zb[2 * nq:]
        aa, ab = fd(qa, va, ua), fd(qb, vb, ub)
        qm = 0.5 * (qa + qb) + h / 8 * (va - vb)
        vm = 0.5 * (va + vb) + h / 8 * (aa - ab)
        am = fd(qm, vm, um)
        out = ca.vertcat(qb - qa - h / 6 * (va + 4 * vm + vb), h * (vb - va - h / 6 * (aa + 4 * am + ab)))
        return ca.Function("interval", [za, um, zb], [out], ["z_k", "m_k", "z_next"], ["r"])

    def stagewise_derivatives(self, expand: bool = True, compile_fn=None) -> dict[str, ca.Function] | None:
        """``jac_g`` and ``hess_lag`` for ``nlpsol`` with the dynamics differentiated once per interval
        (``interval_rows``, mapped and scattered by ``stagewise.derivative_functions``; the rows are disjoint
        per interval, their Hessians sum where intervals share a knot); knot 0's rows, the other rows and the
        objective by CasADi. None with ``Formulation.stagewise`` off."""
        if not self.formulation.stagewise or self.n < 2:
            return None
        nlp = self.nlp()
        key = ("stagewise", bool(expand), compile_fn is not None)
        if key not in nlp:
            nlp[key] = self._interval_derivatives(nlp, expand, compile_fn)
        return nlp[key]

    def _interval_derivatives(self, nlp: dict, expand: bool, compile_fn) -> dict[str, ca.Function]:
        from .stagewise import StageRows, derivative_functions

        blocks, n, nq = self._blocks, self.n, self.nq
        starts = np.r_[0, np.cumsum([len(b.lb) for b in blocks])]
        perm = nlp["perm"]
        where = np.empty(len(perm), int)
        where[perm] = np.arange(len(perm))  # concatenated row -> row of g
        k = np.arange(n - 1)
        rows = np.hstack([where[starts[b] + k[:, None] * nq + np.arange(nq)] for b in self._dyn_blocks])
        lay = self.layout
        inputs = lay.q_idx[:-1, :1] + np.arange(lay.stage_width)  # z_k, m_k, z_{k+1}: contiguous
        stage = set(self._dyn_blocks)
        cat = np.concatenate([np.arange(starts[b], starts[b + 1]) for b in range(len(blocks)) if b not in stage])
        order = np.argsort(where[cat], kind="stable")
        rest_rows = where[cat][order]
        others = [b.expr for i, b in enumerate(blocks) if i not in stage]
        g_rest = ca.vertcat(*others)[order.tolist()] if len(cat) else ca.MX(0, 1)
        stages = StageRows(self.interval_rows(), inputs, rows, 1.0)
        return derivative_functions(self.w, nlp["f"], nlp["g"], g_rest, rest_rows, len(perm), stages, expand,
                                    compile_fn)

    # -- goals and costs that read the state ------------------------------------------------------------
    def _goal_blocks(self, goal: Goal) -> list[Rows]:
        if isinstance(goal, Velocity):
            return self._velocity(goal)
        if isinstance(goal, Rest):
            return self._rest(goal)
        blocks = super()._goal_blocks(goal)
        if isinstance(goal, ForceBound) and not goal.is_soft and goal.form == "squared" and goal.max is not None:
            blocks += self._magnitude_beyond_interior(goal)
        return blocks

    def _magnitude_beyond_interior(self, goal: ForceBound) -> list[Rows]:
        """|f|^2 <= max^2 also on the end knots and the midpoints the goal's timing reaches (the compiler
        poses it on the interior knots)."""
        n = self.n
        inside = set(samples_in(goal.when, self.times))
        cols = self.layout.channel_cols[goal.force].tolist()
        out = []
        ends = [i for i in (0, n - 1) if i in inside]
        if ends:
            F = self.Uk[cols, ends]
            out.append(rows_of(goal.name, ca.sum1(F * F).T, -np.inf, goal.max**2, self.times[ends], ends))
        mids = [k for k in range(n - 1) if k in inside or k + 1 in inside]
        if mids:
            F = self.Um[cols, mids]
            t = self.times[mids] + 0.5 * np.diff(self.times)[mids]
            out.append(rows_of(goal.name, ca.sum1(F * F).T, -np.inf, goal.max**2, t, np.asarray(mids) + 1))
        return out

    def point_velocities(self, body, point, samples: Sequence[int]) -> ca.MX:
        """World velocities (dim x len(samples)) of a body point at the given knots: (dp/dq) v_k."""
        cache = self.__dict__.setdefault("_point_velocity", {})
        key = (body, tuple(float(x) for x in point))
        if key not in cache:
            q, v = ca.SX.sym("q", self.nq), ca.SX.sym("v", self.nq)
            p = self.model.point(q, body, point)
            cache[key] = ca.Function("point_velocity", [q, v], [ca.jtimes(p, q, v)])
        s = list(samples)
        return cache[key].map(len(s))(self.Q[:, s], self.V[:, s])

    def _velocity(self, goal: Velocity) -> list[Rows]:
        target = ca.DM(goal.value) if not self.parametric else self.parameter(goal.name, "value", goal.value)
        if isinstance(goal.when, At):
            t = goal.when.time(self.problem.duration)
            wts = instant_weights(t, self.times)
            Vp = self.point_velocities(goal.body, goal.point, [i for i, _ in wts])
            v = Vp @ ca.DM([wk for _, wk in wts]) if len(wts) > 1 else Vp
            return [rows_of(goal.name, self.h * (v - target), 0.0, 0.0, [t], [max(i for i, _ in wts)])]
        idx = samples_in(goal.when, self.times)
        if not idx:
            return []
        D = self.point_velocities(goal.body, goal.point, idx) - ca.repmat(target, 1, len(idx))
        return [rows_of(goal.name, self.h * ca.vec(D), 0.0, 0.0, self.times[idx], idx)]

    def _rest(self, goal: Rest) -> list[Rows]:
        c = self.problem.character
        rows = [c.dof_index(d) for d in goal.dofs] if goal.dofs else list(range(self.nq))
        if isinstance(goal.when, At):
            idx = [nearest_sample(goal.when.time(self.problem.duration), self.times)]
        else:
            idx = samples_in(goal.when, self.times)
        if not idx:
            return []
        return [rows_of(goal.name, self.h * ca.vec(self.V[rows, idx]), 0.0, 0.0, self.times[idx], idx)]

    def _add_cost_term(self, cost: Cost) -> None:
        if isinstance(cost, Effort):
            self.add_cost(cost.name, self.parameter(cost.name, "weight", cost.weight) * self._effort(cost))
            return
        super()._add_cost_term(cost)

    def _effort(self, cost: Effort) -> ca.MX:
        """Simpson's rule of |u|^2 over the intervals whose two knots the cost's timing covers."""
        inside = set(samples_in(cost.when, self.times))
        ks = np.array([k for k in range(self.n - 1) if k in inside and k + 1 in inside], int)
        if not len(ks):
            return ca.MX(0)
        wk, wm = np.zeros(self.n), np.zeros(self.n - 1)
        np.add.at(wk, ks, self.h / 6)
        np.add.at(wk, ks + 1, self.h / 6)
        wm[ks] = 4 * self.h / 6
        names = [cost.force] if cost.force is not None else [ch.name for ch in self.model.effort_channels]
        val = 0
        for nm in names:
            cols = self.layout.channel_cols[nm].tolist()
            F, Fm = self.Uk[cols, :], self.Um[cols, :]
            val += ca.mtimes(ca.sum1(F * F), ca.DM(wk)) + ca.mtimes(ca.sum1(Fm * Fm), ca.DM(wm))
        return val

    def _extend_force_bounds(self) -> None:
        """Box bounds on the interior knots' forces carried to the end knots (their neighbours') and to the
        midpoints (the tighter of their two knots')."""
        lay = self.layout
        if self.n < 3:
            return
        lo, hi = self.lbx[lay.uk_idx], self.ubx[lay.uk_idx]
        term = self.x_term[lay.uk_idx]
        for end, nb in ((0, 1), (self.n - 1, self.n - 2)):
            lo[end], hi[end], term[end] = lo[nb], hi[nb], term[nb]
        self.lbx[lay.uk_idx], self.ubx[lay.uk_idx], self.x_term[lay.uk_idx] = lo, hi, term
        self.lbx[lay.um_idx] = np.maximum(lo[:-1], lo[1:])
        self.ubx[lay.um_idx] = np.minimum(hi[:-1], hi[1:])
        self.x_term[lay.um_idx] = np.where(term[:-1] != None, term[:-1], term[1:])  # noqa: E711

    # -- numbers ----------------------------------------------------------------------------------------
    def pack(self, Q: np.ndarray, U: np.ndarray, duration: float | None = None) -> np.ndarray:
        """Unknowns from knot values Q [n, nq], U [n-2, nu]: velocities and accelerations by second-order
        differences of Q, the end forces extrapolated linearly, midpoints the mean of their knots."""
        lay, n, t = self.layout, self.n, self.times
        Q = np.asarray(Q, float).reshape(n, self.nq)
        U = np.asarray(U, float).reshape(max(n - 2, 0), self.nu)
        order = 2 if n >= 3 else 1
        V = np.gradient(Q, t, axis=0, edge_order=order) if n >= 2 else np.zeros_like(Q)
        A = np.gradient(V, t, axis=0, edge_order=order) if n >= 2 else np.zeros_like(Q)
        if n >= 4:
            Uk = np.vstack([2 * U[0] - U[1], U, 2 * U[-1] - U[-2]])
        elif n == 3:
            Uk = np.vstack([U, U, U])
        else:
            Uk = np.zeros((n, self.nu))
        x = np.zeros(self.nw)
        x[lay.q_idx], x[lay.v_idx], x[lay.uk_idx] = Q, V, Uk
        if self.separated:
            x[lay.a_idx], x[lay.am_idx] = A, 0.5 * (A[:-1] + A[1:])
        x[lay.um_idx] = 0.5 * (Uk[:-1] + Uk[1:])
        return np.clip(x, self.lbx, self.ubx)

    def velocities(self, x: np.ndarray) -> np.ndarray:
        """The velocity states [n, nq] of ``x``."""
        return np.asarray(x, float).ravel()[self.layout.v_idx]

    def midpoints(self, x: np.ndarray) -> dict[str, np.ndarray]:
        """The midpoint values of ``x``: times [n-1], q, v [n-1, nq] (Hermite) and forces u [n-1, nu]."""
        x = np.asarray(x, float).ravel()
        lay, h = self.layout, self.h
        Q, V, A = x[lay.q_idx], x[lay.v_idx], self.accelerations(x)
        return {"times": self.times[:-1] + 0.5 * np.diff(self.times),
                "q": 0.5 * (Q[:-1] + Q[1:]) + h / 8 * (V[:-1] - V[1:]),
                "v": 0.5 * (V[:-1] + V[1:]) + h / 8 * (A[:-1] - A[1:]), "u": x[lay.um_idx]}

    def motion_extra(self, x: np.ndarray) -> dict:
        """The velocity states and accelerations at the knots (``extra["velocities"]``,
        ``extra["accelerations"]``, [n, nv]): what the one-interval replays start from and the inverse
        dynamics check evaluates."""
        x = np.asarray(x, float).ravel()
        return {"velocities": self.velocities(x).tolist(), "accelerations": self.accelerations(x).tolist()}

    def accelerations(self, x: np.ndarray) -> np.ndarray:
        """The accelerations [n, nq] at the knots of ``x`` (unknowns, or the forward dynamics' values)."""
        x = np.asarray(x, float).ravel()
        if self.separated:
            return x[self.layout.a_idx]
        if not hasattr(self, "_accel_fun"):
            self._accel_fun = ca.Function("accelerations", [self.w], [self.A])
        return np.asarray(self._accel_fun(x)).T

    def basis_report(self) -> dict:
        rep = super().basis_report()
        rep["transcription"] = NAME
        return rep


class SeparatedHermiteSimpson(HermiteSimpson):
    """Hermite-Simpson separated in the accelerations: per knot (q, v, a, u), per midpoint (a_m, u_m), and
    inverse-dynamics rows r(q, v, a, u) = 0 at the knots and midpoints beside Simpson's defects: the same
    discrete solution as the compressed form, with 4 nq + 2 nu unknowns per interval instead of 2 nq + 2 nu,
    but no M(q)^-1 in the rows (for figures whose symbolic inverse would be large)."""

    scheme = SEPARATED
    separated = True


register_scheme(NAME, HermiteSimpson)
register_scheme(SEPARATED, SeparatedHermiteSimpson)
