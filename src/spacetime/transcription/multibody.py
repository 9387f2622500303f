"""Symbolic dynamics of articulated figures: Lagrange's equations over the transformation hierarchy.

Every body i has a world transform W_i(q) (4x4), the product of the static frames and joint transforms
from the root down. With M_i the body's 4x4 mass-moment matrix (integral of [x;1][x;1]^T dm in its
frame), the kinetic energy is T = 1/2 sum_i tr(W_i' M_i W_i'^T) and Lagrange's equations give, for every
velocity coordinate j (Witkin & Kass's Newtonian constraint of a transformation hierarchy),

    sum_i tr(dW_i/dq_j M_i W_i''^T) - sum_i m_i g . dW_i/dq_j c_i
        + armature_j q_j'' + damping_j q_j' + stiffness_j (q_j - q_spring,j)
        - (actuator forces)_j - sum_k (J_k^T F_k)_j = 0.

Coordinates that are unit quaternions (ball and free joints) are handled on their manifold: W_i is
written as a function of the configuration *and* a tangent perturbation d in R^nv,
q (+) d (hinges and slides add d; a rotation R becomes R Exp(d), d in the body frame, as MuJoCo's qvel),
so dW/dq_j is the derivative with respect to d_j at d = 0, W' = J v and W'' = J a + (d/dd (J v)) v
(CasADi ``jtimes``, forward mode), and the generalized force is J^T vec(W'' M - g c^T) (``jtimes``,
reverse mode). Only first and second derivatives at d = 0 are ever taken, so Exp(d) is written as its
second-order expansion I + [d] + [d]^2/2, which is exact for them and free of the sin(|d|)/|d| singularity.

Finite differences on the samples (default, central): q'_i = (q_{i+1} - q_{i-1}) / 2h and
q''_i = (q_{i+1} - 2 q_i + q_{i-1}) / h^2. For a rotation, the steps to the neighbours are measured in the
body frame of sample i, d+ = log(q_i^* q_{i+1}) and d- = -log(q_i^* q_{i-1}), and q' = (d+ + d-) / 2h,
q'' = (d+ - d-) / h^2. The logarithm is written as a polynomial in g = v / w (``_rotation_log``): smooth,
no square root, invariant under q -> -q and under scaling of q, and equal to MuJoCo's differences. Quaternions are kept unit by one equality row per
sample and quaternion (|q|^2 = 1, ``sample_constraints``); the dynamics themselves read q / |q|.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import casadi as ca
import numpy as np

from ..character.base import ForceChannel
from ..character.multibody import MUSCLE_CHANNEL, Multibody, quat_to_matrix
from .models import SymbolicModel, register_model, unequal_step_differences
from .shared import shared_or_built

CONTACT_PREFIX = "contact:"
# -- small SX helpers ------------------------------------------------------------------------------------
def _hat(v) -> ca.SX:
    return ca.vertcat(ca.horzcat(0, -v[2], v[1]), ca.horzcat(v[2], 0, -v[0]), ca.horzcat(-v[1], v[0], 0))


def _quat_matrix(q) -> ca.SX:
    """Rotation of a (not necessarily unit) quaternion w x y z: the rotation of q / |q|."""
    w, v = q[0], q[1:4]
    n = ca.sumsqr(q)
    K = _hat(v)
    return ca.SX.eye(3) + 2.0 / n * (w * K + K @ K)


def _exp2(d) -> ca.SX:
    """Exp(d) to second order: exact for first and second derivatives at d = 0 (all we take)."""
    K = _hat(d)
    return ca.SX.eye(3) + K + 0.5 * (K @ K)


def _axis_rotation(a: np.ndarray, theta) -> ca.SX:
    K = ca.DM(_hat_np(a))
    return ca.SX.eye(3) + ca.sin(theta) * K + (1 - ca.cos(theta)) * (K @ K)


def _hat_np(v) -> np.ndarray:
    return np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]], float)


def _H(R, p) -> ca.SX:
    return ca.vertcat(ca.horzcat(R, p), ca.horzcat(ca.DM.zeros(1, 3), ca.DM.ones(1, 1)))


def _qmul(a, b) -> ca.SX:
    aw, av, bw, bv = a[0], a[1:4], b[0], b[1:4]
    return ca.vertcat(aw * bw - ca.dot(av, bv), aw * bv + bw * av + ca.cross(av, bv))


def _qconj(a) -> ca.SX:
    return ca.vertcat(a[0], -a[1:4])


_LOG_TERMS = 16


def _rotation_log(q) -> ca.SX:
    """Rotation vector of a relative rotation (the logarithm, as MuJoCo's ``mj_differentiatePos``).

    With g = v / w (invariant under q -> -q and under scaling), log q = 2 g atan(|g|) / |g|, and
    atan(r)/r = sum_k (-1)^k r^2k / (2k + 1): a polynomial in g, smooth at 0 where the textbook
    formula has a 0/0. 16 terms are exact to 1e-10 for steps up to 1 rad between samples."""
    g = q[1:4] / q[0]
    x = ca.sumsqr(g)
    acc = 0
    for k in reversed(range(_LOG_TERMS)):
        acc = (-1) ** k / (2 * k + 1) + x * acc if k < _LOG_TERMS - 1 else (-1) ** k / (2 * k + 1)
    return 2.0 * g * acc


@dataclass(frozen=True)
class ContactPoint:
    """A body point that may receive a world force from the environment (one force channel)."""

    name: str
    body: str
    point: tuple[float, float, float]


class MultibodyModel(SymbolicModel):
    """The symbolic face of a ``Multibody``."""

    expand = True  # the solver expands the NLP to SX (see solver/solve.py)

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
        is kept: the contact rows ask for the same symbols' frames once per point (Luxo: 21 times a build)."""
        last = self.__dict__.get("_last_frames")
        if last is not None and last[0] is q and last[1] is d:
            return last[2]
        W = self._build_frames(q, d)
        self._last_frames = (q, d, W)
        return W

    def _build_frames(self, q, d) -> list[ca.SX]:
        c = self.character
        W: list[ca.SX] = []
        for b in c.bodies:
            T = ca.SX.eye(4) if b.parent < 0 else W[b.parent]
            free = [j for j in b.joints if c.joints[j].type == "free"]
            if free:
                j = c.joints[free[0]]
                R = _quat_matrix(q[j.qadr + 3: j.qadr + 7]) @ _exp2(d[j.dadr + 3: j.dadr + 6])
                W.append(_H(R, q[j.qadr: j.qadr + 3] + d[j.dadr: j.dadr + 3]))
                continue
            T = T @ ca.DM(_static(b.pos, b.quat))
            for ji in b.joints:
                j = c.joints[ji]
                a, p = np.asarray(j.axis, float), np.asarray(j.pos, float)
                if j.type == "hinge":
                    th = q[j.qadr] - j.qpos0[0] + d[j.dadr]
                    T = T @ _H(ca.SX.eye(3), ca.DM(p)) @ _H(_axis_rotation(a, th), ca.DM.zeros(3)) \
                        @ _H(ca.SX.eye(3), ca.DM(-p))
                elif j.type == "slide":
                    s = q[j.qadr] - j.qpos0[0] + d[j.dadr]
                    T = T @ _H(ca.SX.eye(3), ca.DM(a) * s)
                else:  # ball
                    R = _quat_matrix(q[j.qadr: j.qadr + 4]) @ _exp2(d[j.dadr: j.dadr + 3])
                    T = T @ _H(ca.SX.eye(3), ca.DM(p)) @ _H(R, ca.DM.zeros(3)) @ _H(ca.SX.eye(3), ca.DM(-p))
            W.append(T)
        return W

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
        (quaternions normalized), qpos0 elsewhere -- except for underactuated figures fixed to the world,
        which hold each keyframe until the next; forces: the transcription's least squares."""
        from ..terms.articulated import JointValue, Pose
        from ..terms.timing import At

        c = self.character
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
        Q = np.tile(c.qpos0, (len(times), 1))
        actuated = {c.joints[a.joint].dadr for a in c.actuators}
        underactuated = len(actuated) < c.nv
        hold = underactuated and not self.contacts and not any(j.type == "free" for j in c.joints)
        # An underactuated figure fixed to the world (cart-pole, acrobot): straight lines between keyframes
        # ask the unactuated joints for forces nobody can give, and IPOPT often gets lost (acrobot: declared
        # infeasible). Holding each keyframe until the next one obeys Newton everywhere but at the steps;
        # start there (acrobot: 63.9 at 101 samples, 53.0 at 201).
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
        return Q, None

    # -- generalized forces -------------------------------------------------------------------------------------
    def generalized_force(self, q, v, a, dynamics: str | None = None) -> ca.SX:
        """What the joints must receive for (q, q', q''), by the character's ``dynamics`` formulation
        (or by ``dynamics`` when given: the two are the same function, written differently)."""
        if (dynamics or getattr(self.character, "dynamics", "lagrange")) == "newton_euler":
            return self.generalized_force_newton_euler(q, v, a)
        return self.generalized_force_lagrange(q, v, a)

    def generalized_force_newton_euler(self, q, v, a) -> ca.SX:
        """The same generalized force by the recursive Newton-Euler algorithm (world-frame spatial vectors
        at the world origin, Featherstone), checked against the Lagrangian form and mj_inverse in tests.

        Columns S of the motion subspace: hinge (a, r x a) at anchor r; slide (0, a); ball and the free
        joint's rotation: the child frame's axes through the anchor (their rate is V x S); the free joint's
        translation: world axes (0, e_k), constant in time. Fewer operations than the Lagrangian form for
        planar chains (luxo: 342 vs 811 per sample), about the same for a free 3D root."""
        c = self.character
        W = self._frames(q, ca.DM.zeros(self.nv))

        def crm(V, X):  # spatial motion cross product V x X
            w, u = V[0:3], V[3:6]
            return ca.vertcat(ca.cross(w, X[0:3]), ca.cross(w, X[3:6]) + ca.cross(u, X[0:3]))

        def crf(V, F):  # spatial force cross product V x* F
            w, u = V[0:3], V[3:6]
            return ca.vertcat(ca.cross(w, F[0:3]) + ca.cross(u, F[3:6]), ca.cross(w, F[3:6]))

        g = ca.DM(c.gravity)
        nb = len(c.bodies)
        Vb, Ab = [None] * nb, [None] * nb
        cols: list[list[tuple[int, ca.SX]]] = [[] for _ in range(nb)]
        for i, b in enumerate(c.bodies):
            V = ca.SX.zeros(6) if b.parent < 0 else Vb[b.parent]
            A = ca.vertcat(0, 0, 0, -g) if b.parent < 0 else Ab[b.parent]
            # Walk the body's joints in order, as MuJoCo does: each joint's axis and anchor live in the
            # frame accumulated before it (a hinge or slide does not move its own axis).
            T = (ca.SX.eye(4) if b.parent < 0 else W[b.parent]) @ ca.DM(_static(b.pos, b.quat))
            for ji in b.joints:
                j = c.joints[ji]
                R0, p0 = T[:3, :3], T[:3, 3]
                group = []  # (column, dof, constant-in-time?)
                if j.type in ("hinge", "slide"):
                    ax = R0 @ ca.DM(j.axis)
                    r = R0 @ ca.DM(j.pos) + p0
                    S = ca.vertcat(ax, ca.cross(r, ax)) if j.type == "hinge" else ca.vertcat(ca.DM.zeros(3), ax)
                    group.append((S, j.dadr, False))
                    if j.type == "hinge":
                        th = q[j.qadr] - j.qpos0[0]
                        pj = ca.DM(np.asarray(j.pos, float))
                        T = T @ _H(ca.SX.eye(3), pj) @ _H(_axis_rotation(np.asarray(j.axis, float), th),
                                                          ca.DM.zeros(3)) @ _H(ca.SX.eye(3), -pj)
                    else:
                        T = T @ _H(ca.SX.eye(3), ca.DM(np.asarray(j.axis, float)) * (q[j.qadr] - j.qpos0[0]))
                elif j.type == "ball":
                    pj = ca.DM(np.asarray(j.pos, float))
                    T = T @ _H(ca.SX.eye(3), pj) @ _H(_quat_matrix(q[j.qadr:j.qadr + 4]), ca.DM.zeros(3)) \
                        @ _H(ca.SX.eye(3), -pj)
                    R1 = T[:3, :3]
                    r = R0 @ pj + p0
                    for k in range(3):
                        group.append((ca.vertcat(R1[:, k], ca.cross(r, R1[:, k])), j.dadr + k, False))
                else:  # free: world translation, then rotation about the body origin in the body's axes
                    T = W[i]
                    R1, p1 = T[:3, :3], T[:3, 3]
                    for k in range(3):
                        e = ca.DM.zeros(3)
                        e[k] = 1
                        group.append((ca.vertcat(ca.DM.zeros(3), e), j.dadr + k, True))
                    for k in range(3):
                        group.append((ca.vertcat(R1[:, k], ca.cross(p1, R1[:, k])), j.dadr + 3 + k, False))
                # A joint's columns move with the frame after the whole joint: their rate is V_after x S.
                for S, k, _ in group:
                    V = V + S * v[k]
                for S, k, const in group:
                    A = A + S * a[k] + (0 if const else crm(V, S) * v[k])
                cols[i] += [(k, S) for S, k, _ in group]
            Vb[i], Ab[i] = V, A
        # Spatial inertias at the world origin and the backward pass.
        F = [None] * nb
        for i, b in enumerate(c.bodies):
            R, p = W[i][:3, :3], W[i][:3, 3]
            Rc = R @ ca.DM(quat_to_matrix(np.asarray(b.iquat)))
            Ic = Rc @ ca.DM(np.diag(b.inertia)) @ Rc.T
            cw = R @ ca.DM(b.com) + p
            C = _hat(cw)
            I6 = ca.vertcat(ca.horzcat(Ic + b.mass * (C @ C.T), b.mass * C),
                            ca.horzcat(b.mass * C.T, b.mass * ca.SX.eye(3)))
            F[i] = I6 @ Ab[i] + crf(Vb[i], I6 @ Vb[i])
        tau = [None] * self.nv
        for i in reversed(range(nb)):
            for k, S in cols[i]:
                tau[k] = ca.dot(S, F[i])
            par = c.bodies[i].parent
            if par >= 0:
                F[par] = F[par] + F[i]
        return ca.vertcat(*tau) + self._passive_and_armature(q, v, a)

    def generalized_force_lagrange(self, q, v, a) -> ca.SX:
        """What the joints must receive for the motion (q, q', q''): M(q) q'' + c(q, q') - passive forces.

        Equal to MuJoCo's ``qfrc_inverse`` with contacts and constraints off (checked in the tests).
        """
        c = self.character
        d = self._d
        W = self._frames(q, d)
        Wv = ca.vertcat(*[ca.vec(Wi) for Wi in W])
        Wd = ca.jtimes(Wv, d, v)
        Wdd = ca.jtimes(Wd, d, v) + ca.jtimes(Wv, d, a)
        zero = ca.DM.zeros(c.nv)
        Wdd = ca.substitute(Wdd, d, zero)
        g = np.zeros(4)
        g[:3] = c.gravity
        E = []
        for i, (Mi, b) in enumerate(zip(self._M, c.bodies)):
            Wdd_i = ca.reshape(Wdd[16 * i: 16 * (i + 1)], 4, 4)
            E.append(ca.vec(Wdd_i @ ca.DM(Mi) - ca.DM(np.outer(g, Mi[3, :]))))
        Q = ca.substitute(ca.jtimes(Wv, d, ca.vertcat(*E), True), d, zero)
        return Q + self._passive_and_armature(q, v, a)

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
        """q' and q'' (nv each) at the middle sample by central differences (rotations: Cayley steps).
        With ``h_next``, ``h`` is the step to the previous sample and ``h_next`` to the next one (a refined
        grid): the non-uniform differences of ``transcription.nlp``, which equal the central ones when the
        two steps do."""
        c = self.character
        v = [None] * c.nv
        a = [None] * c.nv

        def diff(dp, dm):  # dp = q_{i+1} - q_i, dm = q_i - q_{i-1}
            if h_next is None:
                return (dp + dm) / (2 * h), (dp - dm) / h**2
            return unequal_step_differences(dp, dm, h, h_next)

        for j in c.joints:
            lin = 3 if j.type == "free" else (1 if j.type in ("hinge", "slide") else 0)
            for k in range(lin):
                if h_next is None:  # (the uniform expressions as they always were: the same rounding)
                    v[j.dadr + k] = (qp[j.qadr + k] - qm[j.qadr + k]) / (2 * h)
                    a[j.dadr + k] = (qp[j.qadr + k] - 2 * q[j.qadr + k] + qm[j.qadr + k]) / h**2
                else:
                    v[j.dadr + k], a[j.dadr + k] = diff(qp[j.qadr + k] - q[j.qadr + k], q[j.qadr + k] - qm[j.qadr + k])
            if j.type in ("ball", "free"):
                o = j.qadr + (3 if j.type == "free" else 0)
                od = j.dadr + (3 if j.type == "free" else 0)
                qi = q[o: o + 4]
                dp = _rotation_log(_qmul(_qconj(qi), qp[o: o + 4]))
                dm = -_rotation_log(_qmul(_qconj(qi), qm[o: o + 4]))
                for k in range(3):
                    v[od + k], a[od + k] = diff(dp[k], dm[k])
        return ca.vertcat(*v), ca.vertcat(*a)

    def effort_of(self, tr, channel: str, samples) -> ca.MX:
        """Motors: h sum tau^2. Muscles: h sum f^2 of the muscle *forces* f = kp (target - q) - kv q'
        (squaring the targets themselves would pull them to zero, not save effort)."""
        if channel != MUSCLE_CHANNEL:
            F = tr.channel(channel, samples)
            idx = list(samples)
            if len(idx) >= 3 and idx == list(range(1, tr.n - 1)) and not self.contacts:
                # Trapezoid rule over the whole horizon, the end forces extrapolated linearly. With the
                # ghost-sample rest conditions (transcription/articulated.py) this makes the cart-pole's
                # cost and MuJoCo replay converge at O(h^2) instead of O(h). Not used with contacts,
                # where it made the Luxo solves slower (173 -> 430 iterations).
                u0, ue = tr.to_end(F[:, 0], F[:, 1], True), tr.to_end(F[:, -1], F[:, -2], False)
                if tr.uniform:
                    return tr.hs * (ca.sumsqr(F) + 0.5 * ca.sumsqr(u0) + 0.5 * ca.sumsqr(ue))
                st = tr.steps
                return (tr.integral_sumsqr(F, idx) + 0.5 * st[0] * ca.sumsqr(u0) + 0.5 * st[-1] * ca.sumsqr(ue))
            return tr.integral_sumsqr(F, idx)
        c = self.character
        qm, q, qp = (ca.SX.sym(s, c.nq) for s in ("qm", "q", "qp"))
        u = ca.SX.sym("u", self.nu)
        hm, hp = ca.SX.sym("hm"), ca.SX.sym("hp")
        v, _ = self.differences_on(tr, qm, q, qp, hm, hp)
        k0 = sum(ch.dim for ch in c.force_channels if ch.name != MUSCLE_CHANNEL)
        f = []
        for k, act in enumerate(c.muscles):
            j = c.joints[act.joint]
            f.append(act.kp * (u[k0 + k] - act.gear * q[j.qadr]) - act.kv * act.gear * v[j.dadr])
        F = ca.Function("muscle_effort", [qm, q, qp, u, hm, hp], [ca.sumsqr(ca.vertcat(*f))]).map(len(samples))
        idx = list(samples)
        Hm, Hp = tr.step_rows(idx)
        row = F(tr.Q[:, [i - 1 for i in idx]], tr.Q[:, idx], tr.Q[:, [i + 1 for i in idx]],
                tr.U[:, [i - 1 for i in idx]], Hm, Hp)
        return tr.integral(row, idx)

    def mirrored_neighbour(self, q0, q1):
        """The sample that makes the central-difference velocity at q0 zero, given its neighbour q1."""
        c = self.character
        parts = []
        for j in c.joints:
            if j.type in ("hinge", "slide"):
                parts.append(q1[j.qadr])
            else:
                lin = 3 if j.type == "free" else 0
                if lin:
                    parts.append(q1[j.qadr: j.qadr + 3])
                o = j.qadr + lin
                a, b = q0[o: o + 4], q1[o: o + 4]
                parts.append(_qmul(_qmul(a, _qconj(b)), a))
        return ca.vertcat(*parts)

    def residual(self, h: float) -> ca.Function:
        # Built once per step h: the dynamics, the ghost rest rows and the force guess all ask for it, and
        # building the symbolic dynamics is most of the transcription's time (cart-pole: 4 x 7 ms).
        cache = self.__dict__.setdefault("_residuals", {})
        if h not in cache:
            cache[h] = self._residual(h)
        return cache[h]

    def differences_on(self, tr, qm, q, qp, hm, hp) -> tuple[ca.SX, ca.SX]:
        """(q', q'') of a sample of ``tr``'s grid, for a stage function whose inputs ``hm``, ``hp`` take
        ``tr.step_rows``: the grid's numeric h folded in on a uniform grid of fixed duration (``hm`` then
        unused), ``hm`` (the symbolic h) when the duration is free, both steps on a refined grid."""
        if not tr.uniform:
            return self.differences(qm, q, qp, hm, hp)
        return self.differences(qm, q, qp, hm if tr.free_time else tr.h)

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
        cost on planar chains (luxo: stage Hessian 8,729 -> 5,102 instructions; acrobot 1,423 -> 753).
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
        form is the smaller one (cart-pole: 59 instructions against Newton-Euler's 79): the other
        formulation is then not built just to be counted (4-5 ms of a 17 ms cart-pole build)."""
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
        what the stage derivatives of a refined grid differentiate (luxo: its stage Hessian took twice the
        uniform grid's time per stage in the Lagrangian form)."""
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
        """L = T - V for hinge/slide coordinates: T = 1/2 sum_i tr(W_i' M_i W_i'^T) + 1/2 armature v^2,
        V = -sum_i m_i g . (world COM of i) + 1/2 stiffness (q - springref)^2."""
        c = self.character
        d, zero = self._d, ca.DM.zeros(c.nv)
        Wq = self._frames(q, d)  # W(q (+) d): W' = dW/dd v at d = 0 (q itself may be an expression)
        W = [ca.substitute(Wi, d, zero) for Wi in Wq]
        g = np.zeros(4)
        g[:3] = c.gravity
        T = 0
        V = 0
        for Wqi, Wi, Mi in zip(Wq, W, self._M):
            Wd = ca.reshape(ca.substitute(ca.jtimes(ca.vec(Wqi), d, v), d, zero), 4, 4)
            T = T + 0.5 * ca.trace(Wd @ ca.DM(Mi) @ Wd.T)
            V = V - ca.dot(ca.DM(g), Wi @ ca.DM(Mi[:, 3]))
        for j in c.joints:
            k = j.dadr
            T = T + 0.5 * j.armature[0] * v[k] ** 2
            if j.stiffness:
                V = V + 0.5 * j.stiffness * (q[j.qadr] - j.springref[0]) ** 2
        return T - V

    def discrete_lagrangian(self, qa, qb, h: float) -> ca.SX:
        """Midpoint discrete Lagrangian L_d(q_a, q_b) = h L((q_a + q_b) / 2, (q_b - q_a) / h)."""
        return h * self.lagrangian(0.5 * (qa + qb), (qb - qa) / h)

    def _residual_variational(self, h: float) -> ca.Function:
        """The Newtonian row as the forced discrete Euler-Lagrange equation of the midpoint L_d, divided by -h:

            -(D2 L_d(q_{i-1}, q_i) + D1 L_d(q_i, q_{i+1})) / h + damping q'_i - actuation_i - J^T F_i = 0,

        the first term d/dq_i [L_d(q_{i-1}, q_i) + L_d(q_i, q_{i+1})]. Same signature, units (force) and sign
        as the central row (which it approaches at O(h^2) on a smooth motion); inertia, gravity, armature
        and joint springs come from L (conservative, so the discrete motion has no energy drift from the
        discretization), damping, actuators and contacts are forces at sample i with the central q'_i."""
        c = self.character
        if self._quat_adrs:
            raise ValueError("variational discretization: hinge and slide joints only")
        qm, q, qp = (ca.SX.sym(s, c.nq) for s in ("q_prev", "q", "q_next"))
        u = ca.SX.sym("u", self.nu)
        v, _ = self.differences(qm, q, qp, h)
        S = self.discrete_lagrangian(qm, q, h) + self.discrete_lagrangian(q, qp, h)
        damp = np.zeros(c.nv)
        for j in c.joints:
            damp[j.dadr: j.dadr + j.nv] = j.damping
        r = -ca.gradient(S, q) / h + ca.DM(damp) * v - self.actuation(q, v, u) - self.contact_forces(q, u)
        return ca.Function("newton", [qm, q, qp, u], [r], ["q_prev", "q", "q_next", "u"], ["r"])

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
        import mujoco

        m = self.character.mj_model
        d = mujoco.MjData(m)
        n = Q.shape[0]
        pos = np.zeros((m.nbody - 1, n, 3))
        quat = np.zeros((m.nbody - 1, n, 4))
        for i in range(n):
            d.qpos[:] = Q[i]
            mujoco.mj_kinematics(m, d)
            pos[:, i] = d.xpos[1:]
            quat[:, i] = d.xquat[1:]
        return {b: (pos[k], quat[k]) for k, b in enumerate(self.character.body_names)}

    def _com_numeric(self, Q: np.ndarray) -> np.ndarray:
        import mujoco

        m = self.character.mj_model
        d = mujoco.MjData(m)
        out = np.zeros((Q.shape[0], 3))
        for i in range(Q.shape[0]):
            d.qpos[:] = Q[i]
            mujoco.mj_kinematics(m, d)
            mujoco.mj_comPos(m, d)
            out[i] = d.subtree_com[0]
        return out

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
        if n > 2:  # all samples in one mapped call (a Python loop of calls cost 20 ms at 100 samples)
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


def _static(pos, quat) -> np.ndarray:
    H = np.eye(4)
    H[:3, :3] = quat_to_matrix(np.asarray(quat, float))
    H[:3, 3] = pos
    return H


register_model(Multibody, MultibodyModel)
