"""The symbolic model of an articulated figure: its Newtonian residual per sample, inputs, outputs and caches.

The residual of sample i in velocity coordinates (nv rows),

    r_i = generalized force(q_i, q'_i, q''_i) + armature q''_i + damping q'_i + stiffness (q_i - q_spring)
          - (actuator forces)_i - sum_k J_k(q_i)^T F_k,i,

with q', q'' the finite differences on the manifold (``transcription.kinematics``) and the generalized force
by Lagrange's equations (``transcription.lagrange``) or Newton-Euler (``transcription.newton_euler``),
the character's ``dynamics``; or the variational rows (``transcription.variational``). The residual comes
in the variants the transcription asks for: numeric step h, h an input (free duration, shared stage
derivatives), the two steps of a refined grid; the stage derivatives take whichever formulation has fewer
operations. Quaternions are kept unit by one equality row per sample and quaternion (|q|^2 = 1,
``sample_constraints``); the dynamics themselves read q / |q|.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import casadi as ca
import numpy as np

from ..character.base import ForceChannel
from ..character.multibody import MUSCLE_CHANNEL, Multibody
from . import lagrange, newton_euler, variational
from .kinematics import body_poses, build_frames, com_numeric, differences, mirrored_neighbour
from .models import Step, SymbolicModel, register_model
from .shared import shared_or_built

CONTACT_PREFIX = "contact:"


@dataclass(frozen=True)
class ContactPoint:
    """A body point that may receive a world force from the environment (one force channel)."""

    name: str
    body: str
    point: tuple[float, float, float]


class MultibodyModel(SymbolicModel):
    """The symbolic face of a ``Multibody``."""

    expand = True  # the solver expands the NLP to SX (see solver/solve.py)
    steps = frozenset(Step)  # (variational rows: FIXED only, a SceneError for the others)

    def __init__(self, character: Multibody, contacts: tuple[ContactPoint, ...] = ()):
        self.character = character
        self.contacts = tuple(contacts)
        c = character
        self.nv = c.nv
        self._d = ca.SX.sym("d", c.nv)
        self._zero_d = ca.DM.zeros(c.nv)
        self._M = [b.mass_moments() for b in c.bodies]
        self._quat_adrs = [j.qadr + (3 if j.type == "free" else 0) for j in c.joints if j.type in ("ball", "free")]
        self._inverse: ca.Function | None = None

    # -- the hierarchy ----------------------------------------------------------------------------------------
    def _frames(self, q, d) -> list[ca.SX]:
        """World transforms W_i(q (+) d) of every body (d only ever differentiated at 0). The last result
        is kept: the contact rows ask for the same symbols' frames once per point."""
        last = self.__dict__.get("_last_frames")
        if last is not None and last[0] is q and last[1] is d:
            return last[2]
        W = self._build_frames(q, d)
        self._last_frames = (q, d, W)
        return W

    def _build_frames(self, q, d) -> list[ca.SX]:
        return build_frames(self.character, q, d)

    @property
    def nr(self) -> int:
        return self.nv

    @property
    def channels(self) -> list[ForceChannel]:
        return list(self.character.force_channels) + [
            ForceChannel(CONTACT_PREFIX + k.name, 3, ("x", "y", "z")) for k in self.contacts]

    @property
    def effort_channels(self) -> list[ForceChannel]:
        return list(self.character.force_channels)

    def with_contacts(self, contacts: tuple[ContactPoint, ...]) -> "MultibodyModel":
        m = MultibodyModel(self.character, contacts)
        m.shared = self.shared
        return m

    def for_problem(self, problem) -> "MultibodyModel":
        """One contact force channel per ``Contact`` goal of the problem (named after the goal)."""
        from ..terms.articulated import Contact

        contacts = tuple(ContactPoint(g.name, g.body, g.point) for g in problem.goals if isinstance(g, Contact))
        return self.with_contacts(contacts) if contacts != self.contacts else self

    def guess(self, problem, times: np.ndarray):
        """q: the poses the problem asks for at instants (``Pose``/``JointValue``), linear in between
        (quaternions normalized), the character's ``rest_pose`` (its MJCF's first keyframe, else qpos0)
        elsewhere -- except for underactuated figures fixed to the world,
        which hold each keyframe until the next; a dof that a ``Periodic`` goal shifts by s and no keyframe
        names at the end goes linearly from its start value to it plus s (a gait's forward slide);
        forces: the transcription's least squares."""
        from ..terms.articulated import JointValue, Periodic, Pose
        from ..character.terrain import stand_on
        from ..terms.timing import At

        c = self.character
        rest = c.rest_pose
        keys: dict[int, list[tuple[float, float]]] = {}
        for g in problem.goals:
            if not isinstance(g.when, At) or g.is_soft:
                continue
            t = g.when.time(problem.duration)
            if isinstance(g, Pose):
                rows = [c.dof_index(d) for d in g.dofs] if g.dofs else list(range(c.nq))
                for r, v in zip(rows, g.value):
                    keys.setdefault(r, []).append((t, v))
            elif isinstance(g, JointValue) and g.joint in c.dof_names:
                keys.setdefault(c.dof_index(g.joint), []).append((t, g.value))
        for g in problem.goals:
            if not isinstance(g, Periodic) or g.is_soft:
                continue
            for pair in g.shift:
                d, _, off = pair.partition("=")
                r = c.dof_index(d.strip())
                kv = keys.setdefault(r, [])
                if not any(t >= problem.duration - 1e-12 for t, _ in kv):
                    start = min(kv)[1] if kv else float(rest[r])
                    kv.append((problem.duration, start + float(off)))
                    if not kv[:-1]:
                        kv.append((0.0, start))
        Q = np.tile(rest, (len(times), 1))
        actuated = {c.joints[a.joint].dadr for a in c.actuators}
        underactuated = len(actuated) < c.nv
        hold = underactuated and not self.contacts and not any(j.type == "free" for j in c.joints)
        # An underactuated figure fixed to the world: straight lines between keyframes ask the unactuated
        # joints for forces nobody can give. Holding each keyframe until the next one obeys Newton
        # everywhere but at the steps; start there.
        for r, kv in keys.items():
            kv.sort()
            ts, vs = np.array([t for t, _ in kv]), np.array([v for _, v in kv])
            if hold:
                k = np.clip(np.searchsorted(ts, times + 1e-9, side="right") - 1, 0, len(ts) - 1)
                Q[:, r] = vs[k]
            else:
                Q[:, r] = np.interp(times, ts, vs)
        for o in self._quat_adrs:
            Q[:, o:o + 4] /= np.linalg.norm(Q[:, o:o + 4], axis=1, keepdims=True)
        return stand_on(c, Q), None  # (on a scene's terrain: raised by its height under the root)

    # -- generalized forces -------------------------------------------------------------------------------------
    def generalized_force(self, q, v, a, dynamics: str | None = None) -> ca.SX:
        """What the joints must receive for (q, q', q''), by the character's ``dynamics`` formulation
        (or by ``dynamics`` when given: the two are the same function, written differently)."""
        if (dynamics or getattr(self.character, "dynamics", "lagrange")) == "newton_euler":
            return self.generalized_force_newton_euler(q, v, a)
        return self.generalized_force_lagrange(q, v, a)

    def generalized_force_newton_euler(self, q, v, a) -> ca.SX:
        """The same generalized force by the recursive Newton-Euler algorithm (``transcription.newton_euler``),
        checked against the Lagrangian form and mj_inverse in tests."""
        return newton_euler.generalized_force(self, q, v, a) + self._passive_and_armature(q, v, a)

    def generalized_force_lagrange(self, q, v, a) -> ca.SX:
        """What the joints must receive for the motion (q, q', q''): M(q) q'' + c(q, q') - passive forces
        (``transcription.lagrange``). Equal to MuJoCo's ``qfrc_inverse`` with contacts and constraints off
        (checked in the tests)."""
        return lagrange.generalized_force(self, q, v, a) + self._passive_and_armature(q, v, a)

    def _passive_and_armature(self, q, v, a) -> ca.SX:
        c = self.character
        arm = np.zeros(c.nv)
        damp = np.zeros(c.nv)
        out = ca.SX.zeros(c.nv)
        for j in c.joints:
            arm[j.dadr: j.dadr + j.nv] = j.armature
            damp[j.dadr: j.dadr + j.nv] = j.damping
            if j.stiffness and j.type in ("hinge", "slide"):
                out[j.dadr] += j.stiffness * (q[j.qadr] - j.springref[0])
        return out + ca.DM(arm) * a + ca.DM(damp) * v

    def actuation(self, q, v, u) -> ca.SX:
        """Generalized forces of the actuators (motors and muscles) for the force unknowns u."""
        c = self.character
        out = ca.SX.zeros(c.nv)
        k = 0
        for act in c.motors:
            out[c.joints[act.joint].dadr] += u[k]
            k += 1
        for act in c.muscles:
            j = c.joints[act.joint]
            # MuJoCo's position servo through a joint transmission: length = gear q, velocity = gear q'.
            f = act.kp * (u[k] - act.gear * q[j.qadr]) - act.kv * act.gear * v[j.dadr]
            out[j.dadr] += act.gear * f
            k += 1
        return out

    def contact_forces(self, q, u) -> ca.SX:
        """Generalized forces of the contact multipliers: sum_k J_k^T F_k."""
        c = self.character
        out = ca.SX.zeros(c.nv)
        k = sum(ch.dim for ch in c.force_channels)
        zero = ca.DM.zeros(c.nv)
        for ct in self.contacts:
            p = self._point_d(q, self._d, ct.body, ct.point)
            out += ca.substitute(ca.jtimes(p, self._d, u[k: k + 3], True), self._d, zero)
            k += 3
        return out

    def inverse_function(self) -> ca.Function:
        """f(q, v, a) -> generalized force (nv), continuous time (for checks against mj_inverse)."""
        if self._inverse is None:
            c = self.character
            q, v, a = ca.SX.sym("q", c.nq), ca.SX.sym("v", c.nv), ca.SX.sym("a", c.nv)
            self._inverse = ca.Function("inverse", [q, v, a], [self.generalized_force(q, v, a)],
                                        ["q", "v", "a"], ["f"])
        return self._inverse

    # -- finite differences on the manifold -------------------------------------------------------------------
    def differences(self, qm, q, qp, h, h_next=None) -> tuple[ca.SX, ca.SX]:
        """q' and q'' (nv each) at the middle sample (``kinematics.differences``; ``h_next``: a refined grid)."""
        return differences(self.character, qm, q, qp, h, h_next)

    def effort_of(self, grid, channel: str, F, samples, Q, U) -> ca.MX:
        """Motors: h sum tau^2. Muscles: h sum f^2 of the muscle *forces* f = kp (target - q) - kv q'
        (squaring the targets themselves would pull them to zero, not save effort)."""
        if channel != MUSCLE_CHANNEL:
            idx = list(samples)
            if len(idx) >= 3 and idx == list(range(1, grid.n - 1)) and not self.contacts:
                # Trapezoid rule over the whole horizon, the end forces extrapolated linearly: with the
                # ghost-sample rest rows (transcription/articulated.py) cost and replay converge at O(h^2)
                # instead of O(h). Contact-free figures only (docs/decisions/022-transcription-ghost-rest.md).
                u0, ue = grid.to_end(F[:, 0], F[:, 1], True), grid.to_end(F[:, -1], F[:, -2], False)
                if grid.uniform:
                    return grid.hs * (ca.sumsqr(F) + 0.5 * ca.sumsqr(u0) + 0.5 * ca.sumsqr(ue))
                st = grid.steps
                return (grid.integral_sumsqr(F, idx) + 0.5 * st[0] * ca.sumsqr(u0) + 0.5 * st[-1] * ca.sumsqr(ue))
            return grid.integral_sumsqr(F, idx)
        c = self.character
        qm, q, qp = (ca.SX.sym(s, c.nq) for s in ("qm", "q", "qp"))
        u = ca.SX.sym("u", self.nu)
        hm, hp = ca.SX.sym("hm"), ca.SX.sym("hp")
        v, _ = self.differences_on(grid, qm, q, qp, hm, hp)
        k0 = sum(ch.dim for ch in c.force_channels if ch.name != MUSCLE_CHANNEL)
        f = []
        for k, act in enumerate(c.muscles):
            j = c.joints[act.joint]
            f.append(act.kp * (u[k0 + k] - act.gear * q[j.qadr]) - act.kv * act.gear * v[j.dadr])
        F = ca.Function("muscle_effort", [qm, q, qp, u, hm, hp], [ca.sumsqr(ca.vertcat(*f))]).map(len(samples))
        idx = list(samples)
        Hm, Hp = grid.step_rows(idx)
        row = F(Q[:, [i - 1 for i in idx]], Q[:, idx], Q[:, [i + 1 for i in idx]],
                U[:, [i - 1 for i in idx]], Hm, Hp)
        return grid.integral(row, idx)

    def mirrored_neighbour(self, q0, q1):
        """The sample that makes the central-difference velocity at q0 zero, given its neighbour q1."""
        return mirrored_neighbour(self.character, q0, q1)

    def residual(self, h: float) -> ca.Function:
        # Built once per step h: the dynamics, the ghost rest rows and the force guess all ask for it, and
        # building the symbolic dynamics is most of the transcription's time.
        cache = self.__dict__.setdefault("_residuals", {})
        if h not in cache:
            cache[h] = self._residual(h)
        return cache[h]

    def differences_on(self, grid, qm, q, qp, hm, hp) -> tuple[ca.SX, ca.SX]:
        """(q', q'') of a sample of ``grid``, for a stage function whose inputs ``hm``, ``hp`` take
        ``grid.step_rows``: the grid's numeric h folded in on a uniform grid of fixed duration (``hm`` then
        unused), ``hm`` (the symbolic h) when the duration is free, both steps on a refined grid."""
        if not grid.uniform:
            return self.differences(qm, q, qp, hm, hp)
        return self.differences(qm, q, qp, hm if grid.free_time else grid.h)

    def residual_h(self) -> ca.Function:
        """r(q_prev, q, q_next, u, h): the central Newtonian row with the step an input, for a free final time
        (``Problem.duration_bounds``: h = T / (n - 1) with T an unknown). Variational rows are posed on one
        numeric h only (a SceneError)."""
        if self._variational:
            from ..errors import SceneError

            raise SceneError("time.duration", "a fixed duration with variational rows (character.discretization "
                             "= 'variational'), or the central rows with a free duration", "{min, max}")
        cache = self.__dict__.setdefault("_residuals", {})
        if "free h" not in cache:
            c = self.character
            qm, q, qp = (ca.SX.sym(s, c.nq) for s in ("q_prev", "q", "q_next"))
            u, h = ca.SX.sym("u", self.nu), ca.SX.sym("h")
            v, a = self.differences(qm, q, qp, h)
            cache["free h"] = ca.Function("newton_h", [qm, q, qp, u, h], [self._core(None)(q, v, a, u)],
                                          ["q_prev", "q", "q_next", "u", "h"], ["r"])
        return cache["free h"]

    def residual_for_derivatives(self, h: float) -> ca.Function:
        """The same residual function as ``residual(h)``, by whichever formulation (Lagrange or
        Newton-Euler) takes fewer operations: what the stage-by-stage derivatives differentiate
        (``transcription.stagewise``). Same function, so the same exact derivatives, at about half the
        cost on planar chains (docs/decisions/027-transcription-cheaper-derivative-form.md).
        Variational rows have one formulation only; figures with at most one rotational DOF keep the
        character's own (the Lagrangian form is the smaller there; ``_rotational_dofs``)."""
        cache = self.__dict__.setdefault("_dresiduals", {})
        if h not in cache:
            cache[h] = self._cheaper(self.residual(h), lambda form: self._residual(h, form))
        return cache[h]

    def _cheaper(self, own: ca.Function, build) -> ca.Function:
        """``own`` or ``build(the other formulation)``, whichever takes fewer operations (own on a tie; own
        alone for variational rows and figures with at most one rotational DOF)."""
        mine = getattr(self.character, "dynamics", "lagrange")
        self.derivative_dynamics = mine  # which formulation the stage derivatives differentiate
        if self._variational or self._rotational_dofs() <= 1:
            return own
        other = "lagrange" if mine == "newton_euler" else "newton_euler"
        alt = build(other)
        if alt.n_instructions() < own.n_instructions():
            self.derivative_dynamics = other
            return alt
        return own

    def _rotational_dofs(self) -> int:
        """Rotational velocity DOFs (hinges 1, balls and free joints 3). With at most one, the Lagrangian
        form is the smaller one: the other formulation is then not built just to be counted."""
        return sum({"hinge": 1, "ball": 3, "free": 3}.get(j.type, 0) for j in self.character.joints)

    def residual_for_derivatives_h(self) -> ca.Function | None:
        """``residual_for_derivatives`` with the step as a fifth input, r(q_prev, q, q_next, u, h): with
        ``shared`` dynamics whose ``stages`` are on, the stage derivatives are then derived once for every
        grid of a solve (``transcription.stagewise``). None without them and for variational rows (one grid,
        or nothing to share: the numeric-h path)."""
        if self.shared is None or not self.shared.stages or self._variational:
            return None

        def build():
            c = self.character
            qm, q, qp = (ca.SX.sym(s, c.nq) for s in ("q_prev", "q", "q_next"))
            u, h = ca.SX.sym("u", self.nu), ca.SX.sym("h")
            v, a = self.differences(qm, q, qp, h)
            mine = getattr(c, "dynamics", "lagrange")
            forms = [mine] + (["lagrange" if mine == "newton_euler" else "newton_euler"]
                              if self._rotational_dofs() > 1 else [])
            fs = [ca.Function("newton_h", [qm, q, qp, u, h], [self._core(d)(q, v, a, u)],
                              ["q_prev", "q", "q_next", "u", "h"], ["r"]) for d in forms]
            k = min(range(len(fs)), key=lambda i: fs[i].n_instructions())  # the first (own) on a tie
            return c, fs[k], forms[k]

        _, f, self.derivative_dynamics = self.shared.get((id(self.character), self.contacts, "residual_h"), build)
        return f

    @property
    def _variational(self) -> bool:
        return getattr(self.character, "discretization", "central") == "variational"

    def residual_steps(self) -> ca.Function:
        """r(q_prev, q, q_next, u, h_prev, h_next): the Newtonian row on a refined grid (central rows only)."""
        if self._variational:
            from ..errors import SceneError

            raise SceneError("time.refine", "a uniform grid with variational rows (character.discretization = "
                             "'variational'), or the central rows on a refined grid", "refine")
        return self._residual_steps(None)

    def residual_steps_for_derivatives(self) -> ca.Function:
        """``residual_steps`` by whichever formulation takes fewer operations (``residual_for_derivatives``):
        what the stage derivatives of a refined grid differentiate."""
        return self._cheaper(self.residual_steps(), self._residual_steps)

    def _residual_steps(self, dynamics: str | None) -> ca.Function:
        cache = self.__dict__.setdefault("_residuals", {})
        key = ("steps", dynamics)
        if key not in cache:
            c = self.character
            qm, q, qp = (ca.SX.sym(s, c.nq) for s in ("q_prev", "q", "q_next"))
            u, hm, hp = ca.SX.sym("u", self.nu), ca.SX.sym("h_prev"), ca.SX.sym("h_next")
            v, a = self.differences(qm, q, qp, hm, hp)
            r = self._core(dynamics)(q, v, a, u)
            cache[key] = ca.Function("newton_steps", [qm, q, qp, u, hm, hp], [r],
                                     ["q_prev", "q", "q_next", "u", "h_prev", "h_next"], ["r"])
        return cache[key]

    def _residual(self, h: float, dynamics: str | None = None) -> ca.Function:
        if self._variational:
            return self._residual_variational(h)
        c = self.character
        qm, q, qp = (ca.SX.sym(s, c.nq) for s in ("q_prev", "q", "q_next"))
        u = ca.SX.sym("u", self.nu)
        v, a = self.differences(qm, q, qp, h)
        r = self._core(dynamics)(q, v, a, u)  # inlined: the same expression as building it on v and a
        return ca.Function("newton", [qm, q, qp, u], [r], ["q_prev", "q", "q_next", "u"], ["r"])

    def _core(self, dynamics: str | None) -> ca.Function:
        """f(q, v, a, u) = generalized force - actuation - contact forces: the residual before the finite
        differences, independent of the step h. Built once per model and formulation, and with ``shared``
        dynamics (``transcription.shared``) once per character, contacts and formulation for all the grids
        of a solve."""
        dyn = dynamics or getattr(self.character, "dynamics", "lagrange")
        cores = self.__dict__.setdefault("_cores", {})
        if dyn in cores:
            return cores[dyn]
        def build():
            c = self.character
            q, v, a = ca.SX.sym("q", c.nq), ca.SX.sym("v", c.nv), ca.SX.sym("a", c.nv)
            u = ca.SX.sym("u", self.nu)
            r = self.generalized_force(q, v, a, dyn) - self.actuation(q, v, u) - self.contact_forces(q, u)
            # the character is held with it: its id stays its own
            return c, ca.Function("newton_core", [q, v, a, u], [r], ["q", "v", "a", "u"], ["r"])

        cores[dyn] = shared_or_built(self.shared, (id(self.character), self.contacts, dyn), build)[1]
        return cores[dyn]

    # -- variational (discrete Euler-Lagrange) rows --------------------------------------------------------------
    def lagrangian(self, q, v) -> ca.SX:
        """L = T - V for hinge/slide coordinates (``transcription.variational``)."""
        return variational.lagrangian(self, q, v)

    def discrete_lagrangian(self, qa, qb, h: float) -> ca.SX:
        """Midpoint discrete Lagrangian L_d(q_a, q_b) = h L((q_a + q_b) / 2, (q_b - q_a) / h)."""
        return variational.discrete_lagrangian(self, qa, qb, h)

    def _residual_variational(self, h: float) -> ca.Function:
        return variational.residual(self, h)

    def sample_constraints(self, q: ca.SX) -> ca.SX | None:
        """|quaternion|^2 - 1 = 0 for every ball/free joint (keeps the gauge of q / |q| fixed)."""
        if not self._quat_adrs:
            return None
        return ca.vertcat(*[ca.sumsqr(q[o: o + 4]) - 1 for o in self._quat_adrs])

    # -- kinematics -------------------------------------------------------------------------------------------
    def _point_d(self, q, d, body: str | None, point) -> ca.SX:
        W = self._frames(q, d)[self.character.body_index(body)]
        return W[:3, :3] @ ca.DM(np.asarray(point, float)) + W[:3, 3]

    def point(self, q: ca.SX, body: str | None, point: tuple[float, ...]) -> ca.SX:
        W = self._frames(q, self._zero_d)[self.character.body_index(body)]
        return W[:3, :3] @ ca.DM(np.asarray(point, float)) + W[:3, 3]

    def com(self, q: ca.SX) -> ca.SX:
        """Centre of mass of the whole figure (world)."""
        c = self.character
        W = self._frames(q, ca.DM.zeros(self.nv))
        tot = sum(b.mass for b in c.bodies)
        acc = 0
        for Wi, b in zip(W, c.bodies):
            acc = acc + b.mass * (Wi[:3, :3] @ ca.DM(b.com) + Wi[:3, 3])
        return acc / tot

    def body_poses(self, Q: np.ndarray) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """World position and orientation (w x y z) of every body on every sample (MuJoCo's kinematics)."""
        return body_poses(self.character, Q)

    def _com_numeric(self, Q: np.ndarray) -> np.ndarray:
        return com_numeric(self.character, Q)

    def default_guess(self, times, targets):
        c = self.character
        Q = np.tile(c.qpos0, (len(times), 1))
        return Q, np.zeros((len(times) - 2, self.nu))

    # -- outputs ------------------------------------------------------------------------------------------------
    def motion_extra(self, Q: np.ndarray, U: np.ndarray, times: np.ndarray) -> dict:
        """Extra motion.json fields: generalized forces, contact forces and points, muscle targets."""
        c = self.character
        n = Q.shape[0]
        steps = np.diff(np.asarray(times, float))
        h = float(steps[0]) if np.allclose(steps, steps[0], rtol=1e-9, atol=0) else None  # None: refined
        nu_act = sum(ch.dim for ch in c.force_channels)
        qs = ca.SX.sym("q", c.nq)
        # The mapped functions are kept with the model (one transcription, one grid): a solve that makes
        # several motions on the grid (the default strategy's candidates) builds them once.
        fns = self.__dict__.setdefault("_extra_functions", {})
        if (h, n) not in fns:
            us, vs = ca.SX.sym("u", self.nu), ca.SX.sym("v", c.nv)
            fa = ca.Function("act", [qs, vs, us], [self.actuation(qs, vs, us)])
            qm, qp = ca.SX.sym("qm", c.nq), ca.SX.sym("qp", c.nq)
            hm, hp = ca.SX.sym("hm"), ca.SX.sym("hp")
            vv, _ = self.differences(qm, qs, qp, h) if h is not None else self.differences(qm, qs, qp, hm, hp)
            fv = ca.Function("vel", [qm, qs, qp, hm, hp], [vv])
            fns[(h, n)] = (fv.map(n - 2), fa.map(n - 2)) if n > 2 else (None, None)
        fvm, fam = fns[(h, n)]
        G = np.full((n, c.nv), np.nan)
        if n > 2:  # all samples in one mapped call (not a Python loop of calls)
            V = fvm(Q[:-2].T, Q[1:-1].T, Q[2:].T, steps[None, :-1], steps[None, 1:])
            G[1:-1] = np.asarray(fam(Q[1:-1].T, V, np.asarray(U, float).T)).T
        extra: dict = {"generalized_forces": G, "velocity_dofs": c.velocity_names, "com": self._com_numeric(Q),
                       "model": str(Path(c.path).resolve())}
        if c.muscles:
            k0 = sum(ch.dim for ch in c.force_channels if ch.name != MUSCLE_CHANNEL)
            T = np.full((n, len(c.muscles)), np.nan)
            T[1:-1] = U[:, k0: k0 + len(c.muscles)]
            extra["muscle_targets"] = {"actuators": [a.name for a in c.muscles], "values": T}
        contacts = {}
        k = nu_act
        for ct in self.contacts:
            if (ct, n) not in fns:
                fns[(ct, n)] = ca.Function("p", [qs], [self.point(qs, ct.body, ct.point)]).map(n)
            P = np.asarray(fns[(ct, n)](Q.T)).T
            F = np.full((n, 3), np.nan)
            F[1:-1] = U[:, k: k + 3]
            contacts[ct.name] = {"body": ct.body, "point": P, "force": F}
            k += 3
        extra["contacts"] = contacts
        return extra




register_model(Multibody, MultibodyModel)
