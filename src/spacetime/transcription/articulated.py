"""Compiling the articulated terms (``spacetime.terms.articulated``) into rows, bounds and costs.

Each compiler returns ``_Block`` rows (which the transcription poses as constraints, or as penalties when
the goal is soft); bound-like hard goals (joint limits, torque bounds, contact force signs) become simple
bounds on the unknowns instead, which interior-point solvers treat for free.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import scipy.sparse as sp

from ..character.multibody import Multibody
from ..errors import SceneError
from ..terms.articulated import (ComConsistency, Contact, JointLimits, JointValue, MaxStep, MidpointDynamics,
                                 MusclePower, NoPenetration, Periodic, Pose, Rest, TorqueBound)
from ..terms.timing import At, instant_weights, nearest_sample, samples_in
from .models import Step
from .multibody import CONTACT_PREFIX, MultibodyModel
from .quaternion import qconj as _qconj, qmul as _qmul, rotation_log as _rotation_log
from .compilers import register_cost_compiler, register_goal_compiler
from .nlp import Transcription
from .rows import Rows as _Block


def _char(tr: Transcription, goal) -> Multibody:
    c = tr.problem.character
    if not isinstance(c, Multibody):
        raise SceneError(f"goal {goal.name!r}", "an articulated (mjcf) character for this term", c.name)
    return c


def _dof(c: Multibody, name: str, key: str) -> int:
    if name in c.dof_names:
        return c.dof_index(name)
    raise SceneError(key, f"one of the character's dofs: {', '.join(c.dof_names)}", name)


def _block(goal, expr, lb, ub, times, stages) -> _Block:
    m = expr.shape[0]
    times = np.asarray(times, float)
    rep = m // max(len(times), 1)
    return _Block(expr, np.broadcast_to(np.asarray(lb, float), (m,)).copy(),
                  np.broadcast_to(np.asarray(ub, float), (m,)).copy(), goal.name,
                  np.repeat(times, rep), np.repeat(np.asarray(stages, int), rep))


def _weak_block(tr: Transcription, goal, R, samples, differences: bool = False) -> _Block:
    """Equality rows R = 0 (d x len(samples)) posed weakly for a reduced position basis (``Transcription.weak_rows``)."""
    expr, times, stages = tr.weak_rows(goal, R, samples, differences)
    return _block(goal, expr, 0.0, 0.0, times, stages)


def _values_at(tr: Transcription, goal, rows: list[int]) -> tuple[ca.MX, np.ndarray, np.ndarray]:
    """q[rows] (len(rows) x k) at the goal's instant (interpolated, k = 1) or on the k samples of its interval."""
    if isinstance(goal.when, At):
        t = goal.when.time(tr.problem.duration)
        wts = instant_weights(t, tr.times)
        v = sum(w * tr.Q[rows, i] for i, w in wts)
        return v, np.array([t]), np.array([max(i for i, _ in wts)])
    idx = samples_in(goal.when, tr.times)
    return tr.Q[rows, idx], tr.times[idx], np.asarray(idx)


def _quaternions(c: Multibody) -> list[int]:
    return [j.qadr + (3 if j.type == "free" else 0) for j in c.joints if j.type in ("ball", "free")]


def _pose_rows(c: Multibody, rows: list[int], target: np.ndarray, symbolic: bool = False) -> ca.Function:
    """Residual of a pose on one sample. A fully named quaternion contributes the 3 rows of the vector part
    of q_target^* q (zero iff q = +-q_target): with the unit-norm row of the sample, 4 component rows would
    be one too many (IPOPT: "not enough degrees of freedom"). ``symbolic``: the target is a second input
    (a parameter of a parametric transcription) rather than the numbers ``target``."""
    x = ca.SX.sym("x", len(rows))
    ts = ca.SX.sym("target", len(rows)) if symbolic else None
    pos = {r: k for k, r in enumerate(rows)}
    out, done = [], set()
    for o in _quaternions(c):
        if all(o + k in pos for k in range(4)):
            ks = [pos[o + k] for k in range(4)]
            qt = ts[ks] if symbolic else ca.DM(target[ks])
            out.append(_qmul(_qconj(qt), x[ks])[1:4])
            done |= set(ks)
    for k in range(len(rows)):
        if k not in done:
            out.append(x[k] - (ts[k] if symbolic else float(target[k])))
    return ca.Function("pose", [x, ts] if symbolic else [x], [ca.vertcat(*out)])


def _pose(tr: Transcription, goal: Pose) -> list[_Block]:
    c = _char(tr, goal)
    key = f"goal {goal.name!r}"
    if goal.dofs:
        if len(goal.dofs) != len(goal.value):
            raise SceneError(f"{key}.value", f"{len(goal.dofs)} numbers (one per dof named)", list(goal.value))
        rows = [_dof(c, d, f"{key}.dofs") for d in goal.dofs]
    else:
        if len(goal.value) != c.nq:
            raise SceneError(f"{key}.value", f"{c.nq} numbers (all of q: {', '.join(c.dof_names)})",
                             list(goal.value))
        rows = list(range(c.nq))
    V, times, stages = _values_at(tr, goal, rows)
    if not V.shape[1]:
        return []
    if tr.parametric:  # the target a parameter (Transcription.parameter)
        f = _pose_rows(c, rows, np.asarray(goal.value, float), symbolic=True)
        T = tr.parameter(goal.name, "value", np.asarray(goal.value, float))
        R = f(V, T) if V.shape[1] == 1 else f.map(V.shape[1])(V, ca.repmat(T, 1, V.shape[1]))
    else:
        f = _pose_rows(c, rows, np.asarray(goal.value, float))
        R = f(V) if V.shape[1] == 1 else f.map(V.shape[1])(V)
    if not isinstance(goal.when, At) and tr.weak(goal):
        return [_weak_block(tr, goal, R, stages)]
    return [_block(goal, ca.vec(R), 0.0, 0.0, times, stages)]


def _joint_value(tr: Transcription, goal: JointValue) -> list[_Block]:
    c = _char(tr, goal)
    r = _dof(c, goal.joint, f"goal {goal.name!r}.joint")
    v, times, stages = _values_at(tr, goal, [r])
    if not v.shape[1]:
        return []
    value = tr.parameter(goal.name, "value", goal.value)
    if not isinstance(goal.when, At) and tr.weak(goal):
        return [_weak_block(tr, goal, v - value, stages)]
    return [_block(goal, ca.vec(v) - value, 0.0, 0.0, times, stages)]


def _step_function(c: Multibody) -> ca.Function:
    """step(a, b) in R^nv: b - a for hinges, slides and positions; log(a^* b) (body frame) for rotations."""
    qa, qb = ca.SX.sym("a", c.nq), ca.SX.sym("b", c.nq)
    out = [None] * c.nv
    for j in c.joints:
        lin = 3 if j.type == "free" else (1 if j.type in ("hinge", "slide") else 0)
        for k in range(lin):
            out[j.dadr + k] = qb[j.qadr + k] - qa[j.qadr + k]
        if j.type in ("ball", "free"):
            o, od = j.qadr + lin, j.dadr + lin
            d = _rotation_log(_qmul(_qconj(qa[o:o + 4]), qb[o:o + 4]))
            for k in range(3):
                out[od + k] = d[k]
    return ca.Function("step", [qa, qb], [ca.vertcat(*out)])


def _rest(tr: Transcription, goal: Rest) -> list[_Block]:
    c = _char(tr, goal)
    rows = [_dof(c, d, f"goal {goal.name!r}.dofs") for d in goal.dofs] or list(range(c.nq))
    Q = tr.Q
    # With every dof at rest, velocities are measured on the manifold (nv rows: rotations by their
    # logarithm), so quaternion components are not over-constrained against their unit-norm rows.
    step = None if goal.dofs else _step_function(c)
    if not isinstance(goal.when, At):
        idx = [i for i in samples_in(goal.when, tr.times) if i > 0]
        if not idx:
            return []
        prev = [i - 1 for i in idx]
        if step is None:
            D = Q[rows, idx] - Q[rows, prev]
        else:
            D = step.map(len(idx))(Q[:, prev], Q[:, idx])
        if tr.weak(goal):
            return [_weak_block(tr, goal, D, idx, differences=True)]
        return [_block(goal, ca.vec(D), 0.0, 0.0, tr.times[idx], idx)]
    t = goal.when.time(tr.problem.duration)
    i = nearest_sample(t, tr.times)
    n = tr.n
    if tr.formulation.ghost_rest and not tr.model.contacts and not goal.dofs and n >= 5 and (i <= 0 or i >= n - 1) and not goal.is_soft:
        return [_ghost_rest(tr, goal, i <= 0, t)]
    # Second-order differences (one-sided at the ends), the order of the dynamics' central differences.
    if i <= 0:
        a, b, e, st, one_sided = 0, 1, 2, 2, True
    elif i >= n - 1:
        a, b, e, st, one_sided = n - 1, n - 2, n - 3, n - 1, True
    else:
        a, b, e, st, one_sided = i, i - 1, i + 1, i + 1, False
    # the two steps of the stencil: one-sided, a -> b and b -> e; central, h- (b -> a) and h+ (a -> e)
    h1 = abs(tr.times[b] - tr.times[a])
    h2 = abs(tr.times[e] - tr.times[b]) if one_sided else abs(tr.times[e] - tr.times[a])
    if not tr.uniform and abs(h1 - h2) > 1e-9 * h1:
        # Unequal steps (a refined grid): q'(t_a) = 0 by the second-order non-uniform stencil, scaled to a
        # length as the uniform rows are (one-sided: 2 h1 q'(t_a); central: (h- + h+) q'(t_a)).
        d = (lambda x, y: Q[rows, y] - Q[rows, x]) if step is None else (lambda x, y: step(Q[:, x], Q[:, y]))
        if one_sided:
            v = 2 * (h1 + h2) / h2 * d(a, b) - 2 * h1**2 / (h2 * (h1 + h2)) * d(a, e)
        else:  # h-^2 (q+ - q) + h+^2 (q - q-) = 0, divided by h- h+
            v = (h1 / h2) * d(a, e) + (h2 / h1) * d(b, a)
        return [_block(goal, v, 0.0, 0.0, [t], [st])]
    if step is None:
        if one_sided:
            v = -3 * Q[rows, a] + 4 * Q[rows, b] - Q[rows, e]
        else:
            v = Q[rows, e] - Q[rows, b]
    else:
        v = 4 * step(Q[:, a], Q[:, b]) - step(Q[:, a], Q[:, e]) if one_sided else step(Q[:, b], Q[:, e])
    return [_block(goal, v, 0.0, 0.0, [t], [st])]


def _ghost_rest(tr: Transcription, goal: Rest, start: bool, t: float) -> _Block:
    """Rest at an end of the horizon as the Newtonian constraint of that end sample, with a mirrored ghost
    neighbour (zero central-difference velocity: q_{-1} = q_1, rotations q_{-1} = q_0 q_1^* q_0) and the
    forces extrapolated linearly from the neighbours (2 u_1 - u_2).

    Why: the one-sided rest condition (-3 q_0 + 4 q_1 - q_2 = 0) adds a spurious boundary condition to the
    adjoint equations, which puts an O(1) kink into the first and last forces (cart-pole: -9.4 N next to
    -6.6 N at every grid) and makes cost and replay converge at O(h). With the ghost row (and the
    trapezoid effort of MultibodyModel.effort_of) the forces are smooth to the ends and the cart-pole's
    cost (82.22, 82.34, 82.37, 82.37 at 101..801 samples) and MuJoCo replay from t = 0 (0.92, 0.26, 0.068,
    0.017 rad) converge at O(h^2). Used for contact-free problems; with contacts (the end samples in a
    contact phase, forces extrapolated into it) it slowed the Luxo solves badly, so they keep the
    one-sided rows."""
    model = tr.model
    n = tr.n
    if start:
        q0, q1 = tr.Q[:, 0], tr.Q[:, 1]
        u = tr.to_end(tr.U[:, 0], tr.U[:, 1], True)
        st = 1
    else:
        q0, q1 = tr.Q[:, n - 1], tr.Q[:, n - 2]
        u = tr.to_end(tr.U[:, n - 3], tr.U[:, n - 4], False)
        st = n - 2
    ghost = model.mirrored_neighbour(q0, q1)
    h = tr.h if tr.uniform else float(tr.steps[0] if start else tr.steps[-1])  # the end interval's step
    if tr.free_time:  # h = T / (n - 1) with T an unknown: posed times h^2 as the Newtonian rows are
        f = model.stage_residual(Step.INPUT)
        r = f(ghost, q0, q1, u, tr.hs) if start else f(q1, q0, ghost, u, tr.hs)
        b = _block(goal, tr.hs**2 * r, 0.0, 0.0, [t], [st])
        b.scale, b.scale_h2 = h**2, True
        return b
    f = model.stage_residual(Step.FIXED, h)
    r = f(ghost, q0, q1, u) if start else f(q1, q0, ghost, u)
    s = h**2
    b = _block(goal, s * r, 0.0, 0.0, [t], [st])
    b.scale = s
    return b


def _joint_limits(tr: Transcription, goal: JointLimits) -> list[_Block]:
    c = _char(tr, goal)
    joints = [c.joint(n) if n in [j.name for j in c.joints] else None for n in goal.joints] or \
        [j for j in c.joints if j.range is not None]
    for n, j in zip(goal.joints, joints):
        if j is None:
            raise SceneError(f"goal {goal.name!r}.joints", "names of the character's joints", n)
        if j.range is None:
            raise SceneError(f"goal {goal.name!r}.joints", "joints with a range in the MJCF file", n)
    idx = samples_in(goal.when, tr.times)
    blocks = []
    for j in joints:
        if j.type not in ("hinge", "slide"):
            continue
        lo, hi = j.range
        if goal.is_soft or not tr.basis_q.is_identity:
            # in a reduced basis a sample is a combination of coefficients: the limit is a row on it
            blocks.append(_block(goal, ca.vec(tr.Q[j.qadr, idx]), lo, hi, tr.times[idx], idx))
        else:
            ix = tr.q_idx[idx, j.qadr]
            tr.lbx[ix] = np.maximum(tr.lbx[ix], lo)
            tr.ubx[ix] = np.minimum(tr.ubx[ix], hi)
            tr.x_term[ix] = goal.name
    return blocks


def _torque_bound(tr: Transcription, goal: TorqueBound) -> list[_Block]:
    c = _char(tr, goal)
    names = list(goal.actuators) or [a.name for a in c.motors]
    motors = {a.name: a for a in c.motors}
    idx = samples_in(goal.when, tr.times, 1, tr.n - 2)
    blocks = []
    for nm in names:
        if nm not in motors:
            raise SceneError(f"goal {goal.name!r}.actuators", f"motors of the character: {', '.join(motors)}", nm)
        rng = (-goal.max, goal.max) if goal.max is not None else motors[nm].torque_range()
        if rng is None:
            if goal.actuators:
                raise SceneError(f"goal {goal.name!r}.actuators", "motors with a ctrlrange (or give max)", nm)
            continue
        if not idx:
            continue
        if goal.is_soft or not tr.basis_u.is_identity:  # reduced force basis: a row on each sample value
            blocks.append(_block(goal, ca.vec(tr.channel(nm, idx)), rng[0], rng[1], tr.times[idx], idx))
        else:
            ix = tr.force_unknowns(nm, idx)
            tr.lbx[ix] = np.maximum(tr.lbx[ix], rng[0])
            tr.ubx[ix] = np.minimum(tr.ubx[ix], rng[1])
            tr.x_term[ix] = goal.name
    return blocks


def _max_step(tr: Transcription, goal: MaxStep) -> list[_Block]:
    c = _char(tr, goal)
    key = f"goal {goal.name!r}"
    if not goal.max > 0:
        raise SceneError(f"{key}.max", "a positive step (radians per sample; metres for a slide)", goal.max)
    names = [j.name for j in c.joints]
    rows: list[int] = []                     # velocity dofs (MuJoCo dof order) bounded
    for nm in goal.joints:
        if nm not in names:
            raise SceneError(f"{key}.joints", f"names of the character's joints: {', '.join(names)}", nm)
    for j in c.joints:
        if goal.joints and j.name not in goal.joints:
            continue
        if j.type == "hinge" or (j.type == "slide" and goal.joints):
            rows.append(j.dadr)
        elif j.type in ("ball", "free"):
            o = j.dadr + (3 if j.type == "free" else 0)
            rows += [o, o + 1, o + 2]
    inside = set(samples_in(goal.when, tr.times))
    idx = [i for i in range(1, tr.n) if i in inside and i - 1 in inside]   # intervals [i-1, i] of the timing
    if not rows or not idx:
        return []
    step = _step_function(c)
    D = step.map(len(idx))(tr.Q[:, [i - 1 for i in idx]], tr.Q[:, idx])[rows, :]
    return [_block(goal, ca.vec(D), -goal.max, goal.max, tr.times[idx], idx)]


def free_translations(c: Multibody) -> np.ndarray:
    """World directions (rows, orthonormal) along which nothing but gravity and contacts pushes the
    figure: the axes of unactuated, undamped, spring-free slides of the root body (on the world), or a free
    root's three. Empty for figures held by the world (a cart-pole's actuated cart, an acrobot's pin)."""
    from ..character.multibody import quat_to_matrix

    driven = {a.joint for a in c.actuators}
    axes = []
    for ji, j in enumerate(c.joints):
        b = c.bodies[j.body]
        if b.parent >= 0 or ji in driven or any(j.damping) or j.stiffness or any(j.armature):
            continue
        if j.type == "free":
            axes += list(np.eye(3))
        elif j.type == "slide":
            axes.append(quat_to_matrix(np.asarray(b.quat, float)) @ np.asarray(j.axis, float))
    if not axes:
        return np.zeros((0, 3))
    U, S, _ = np.linalg.svd(np.array(axes).T, full_matrices=False)
    return U[:, S > 1e-9].T


def _check_guard(goal, unit: str) -> None:
    if not goal.tol > 0 or goal.timescale < 0:
        raise SceneError(f"goal {goal.name!r}.tol", f"a positive tolerance ({unit}) and a timescale >= 0 (s)",
                         (goal.tol, goal.timescale))


def _com_consistency(tr: Transcription, goal: ComConsistency) -> list[_Block]:
    c = _char(tr, goal)
    model: MultibodyModel = tr.model
    _check_guard(goal, "a fraction of |g|")
    A = free_translations(c)
    if not len(A):
        raise SceneError(f"goal {goal.name!r}", "a figure free to move through space (an unactuated root "
                         "slide or a free root): this one is held by the world", c.name)
    _uniform_only(tr, goal)
    idx = samples_in(goal.when, tr.times, 1, tr.n - 2)
    if not idx:
        return []
    mass = sum(b.mass for b in c.bodies)
    g = np.asarray(c.gravity, float)
    scale = mass * max(float(np.linalg.norm(g)), 1e-9)
    qm, q, qp = (ca.SX.sym(s, c.nq) for s in ("qm", "q", "qp"))
    u = ca.SX.sym("u", model.nu)
    k = sum(ch.dim for ch in c.force_channels)      # contact multipliers follow the actuators in u
    F = 0
    for _ in model.contacts:
        F = F + u[k: k + 3]
        k += 3
    h = tr.h
    acc = mass * (model.com(qp) - 2 * model.com(q) + model.com(qm)) / h**2 - mass * ca.DM(g) - F
    f = ca.Function("com_consistency", [qm, q, qp, u], [ca.DM(A) @ acc / scale])
    Q, U = tr.Q, tr.U
    R = f.map(len(idx))(Q[:, [i - 1 for i in idx]], Q[:, idx], Q[:, [i + 1 for i in idx]], U[:, [i - 1 for i in idx]])
    return [_block(goal, ca.vec(R), -goal.tolerance(h), goal.tolerance(h), tr.times[idx], idx)]


def _midpoint_dynamics(tr: Transcription, goal: MidpointDynamics) -> list[_Block]:
    import mujoco

    c = _char(tr, goal)
    model: MultibodyModel = tr.model
    _check_guard(goal, "a fraction of the weight")
    _uniform_only(tr, goal)
    driven = {c.joints[a.joint].dadr for a in c.actuators}
    free = [k for k in range(c.nv) if k not in driven]
    if not free:
        return []
    m = c.mj_model
    d = mujoco.MjData(m)
    mujoco.mj_kinematics(m, d)
    mujoco.mj_comPos(m, d)
    heavy = m.body_mass[1:] > 0
    L = max(float(np.max(np.linalg.norm(d.xipos[1:][heavy] - d.subtree_com[0], axis=1), initial=0.0)), 1e-3)
    weight = max(sum(b.mass for b in c.bodies) * float(np.linalg.norm(c.gravity)), 1e-9)
    scale = np.array([weight if _translational(c, k) else weight * L for k in free])
    # intervals [i, i+1] whose two samples carry no contact force (their second differences are the sample
    # rows' own, also on the first and last free sample of a flight)
    busy = set()
    for g in tr.problem.goals:
        if isinstance(g, Contact):
            busy |= set(samples_in(g.when, tr.times))
    inside = set(samples_in(goal.when, tr.times))
    idx = [i for i in range(1, tr.n - 2) if i in inside and i + 1 in inside
           and not busy & {i, i + 1}]
    if not idx:
        return []
    h = tr.h
    q0, q1, q2, q3 = (ca.SX.sym(s, c.nq) for s in ("q0", "q1", "q2", "q3"))
    u1, u2 = ca.SX.sym("u1", model.nu), ca.SX.sym("u2", model.nu)
    _, a1 = model.differences(q0, q1, q2, h)
    _, a2 = model.differences(q1, q2, q3, h)
    qm = (q1 + q2) / 2
    for o in _quaternions(c):
        qm[o:o + 4] = qm[o:o + 4] / ca.norm_2(qm[o:o + 4])
    v = _step_function(c)(q1, q2) / h
    a = (a1 + a2) / 2
    u = (u1 + u2) / 2
    r = model._core(None)(qm, v, a, u)  # the figure's dynamics before the finite differences
    f = ca.Function("midpoint", [q0, q1, q2, q3, u1, u2], [r[free] / ca.DM(scale)])
    Q, U = tr.Q, tr.U
    ix = np.asarray(idx)
    R = f.map(len(idx))(Q[:, (ix - 1).tolist()], Q[:, ix.tolist()], Q[:, (ix + 1).tolist()], Q[:, (ix + 2).tolist()],
                        U[:, (ix - 1).tolist()], U[:, ix.tolist()])
    return [_block(goal, ca.vec(R), -goal.tolerance(h), goal.tolerance(h), tr.times[ix] + h / 2, ix + 1)]


def _uniform_only(tr: Transcription, goal) -> None:
    if not tr.uniform:
        raise SceneError(f"goal {goal.name!r}", "a uniform grid: this resolution guard's tolerance is posed on "
                         "one step h (no time.refine)", goal.kind)
    if tr.free_time:
        raise SceneError(f"goal {goal.name!r}", "a fixed duration: this resolution guard's tolerance is posed on "
                         "one numeric step h (time.duration a number)", goal.kind)


def _translational(c: Multibody, k: int) -> bool:
    for j in c.joints:
        if j.dadr <= k < j.dadr + j.nv:
            return j.type == "slide" or (j.type == "free" and k - j.dadr < 3)
    return False


def _periodic(tr: Transcription, goal: Periodic) -> list[_Block]:
    c = _char(tr, goal)
    key = f"goal {goal.name!r}"
    scalar = {j.qadr: j.dadr for j in c.joints if j.type in ("hinge", "slide")}

    def dof(d: str, k: str) -> int:
        r = _dof(c, d, k)
        if r not in scalar:
            raise SceneError(k, "hinge or slide joints (rotations cannot be swapped or negated)", d)
        return r

    src = list(range(c.nq))
    for pair in goal.swap:
        a, _, b = pair.partition("=")
        ia, ib = dof(a.strip(), f"{key}.swap"), dof(b.strip(), f"{key}.swap")
        src[ia], src[ib] = ib, ia
    sign = np.ones(c.nq)
    for d in goal.negate:
        sign[dof(d, f"{key}.negate")] = -1.0
    excl = {_dof(c, d, f"{key}.exclude") for d in goal.exclude}
    # In velocity space: the same permutation and signs on hinge/slide dofs, identity elsewhere.
    vsrc = list(range(c.nv))
    vsign = np.ones(c.nv)
    for r, dr in scalar.items():
        vsrc[dr] = scalar[src[r]]
        vsign[dr] = sign[r]
    n = tr.n
    Q = tr.Q
    q0, q1, qe, qe1 = Q[:, 0], Q[:, 1], Q[:, n - 1], Q[:, n - 2]
    rows = []
    quats = _quaternions(c)
    qcomp = {o + k for o in quats for k in range(4)}
    for k in range(c.nq):
        if k in excl or k in qcomp:
            continue
        rows.append(qe[k] - sign[k] * q0[src[k]])
    for o in quats:  # a rotation repeats when q_end = +-q_start: the vector part of q_start^* q_end
        if not any(o + k in excl for k in range(4)):
            rows.append(_qmul(_qconj(q0[o:o + 4]), qe[o:o + 4])[1:4])
    step = _step_function(c)
    v0, ve = step(q0, q1), step(qe1, qe)
    rows.append(ve - ca.DM(vsign) * v0[vsrc])
    R = ca.vertcat(*rows)
    T = tr.problem.duration
    return [_block(goal, R, 0.0, 0.0, np.full(R.shape[0], T), np.full(R.shape[0], n - 1))]


def _heights(tr: Transcription, body, point, idx) -> ca.MX:
    return tr.model.points(tr.Q[:, list(idx)], body, point)


def pushes_on_samples(tr: Transcription) -> bool:
    """Whether a reduced force basis holds F_z >= 0 by rows on the samples (``Formulation.reduced_push_*``)."""
    return not tr.basis_u.is_identity and tr.formulation.reduced_push(tr.basis_u.basis.type) == "samples"


def friction_rows(F, mu: float, planar: bool, linear: bool, facets: int = 8):
    """The friction cone of the forces F (3 x k, one column per sample) as rows that must be >= 0, sample by
    sample: ``linear``, mu F_z -+ F_x (planar) or the ``facets``-sided pyramid inscribed in the cone (3D,
    mu cos(pi / facets) F_z - n_k . (F_x, F_y) for the facet normals n_k); else mu^2 F_z^2 - F_x^2 - F_y^2."""
    if not linear:
        return (mu**2 * F[2, :] ** 2 - F[0, :] ** 2 - F[1, :] ** 2).T
    if planar:
        return ca.vec(ca.vertcat(mu * F[2, :] - F[0, :], mu * F[2, :] + F[0, :]))
    th = np.pi * (2 * np.arange(facets) + 1) / facets  # facet normals in the x-y plane
    N = ca.DM(np.column_stack([np.cos(th), np.sin(th)]))
    return ca.vec(mu * np.cos(np.pi / facets) * ca.repmat(F[2, :], facets, 1) - ca.mtimes(N, F[0:2, :]))


def _contact(tr: Transcription, goal: Contact) -> list[_Block]:
    c = _char(tr, goal)
    if goal.body not in c.body_names:
        raise SceneError(f"goal {goal.name!r}.body", f"one of the character's bodies: {', '.join(c.body_names)}",
                         goal.body)
    if not goal.mu >= 0:
        raise SceneError(f"goal {goal.name!r}.mu", "a friction coefficient >= 0", goal.mu)
    n = tr.n
    on = samples_in(goal.when, tr.times)
    on_set = set(on)
    off = [i for i in range(n) if i not in on_set]
    blocks: list[_Block] = []
    ch = CONTACT_PREFIX + goal.name
    # Multiplier forces: zero outside the phase, pushing (F_z >= 0) inside; planar figures get F_y = 0.
    inner = [i for i in range(1, n - 1)]
    if tr.basis_u.is_identity:
        ix = tr.force_unknowns(ch, inner)
        for r, i in enumerate(inner):
            if i in on_set:
                tr.lbx[ix[r, 2]] = 0.0
                if c.is_planar:
                    tr.lbx[ix[r, 1]] = tr.ubx[ix[r, 1]] = 0.0
            else:
                tr.lbx[ix[r]] = tr.ubx[ix[r]] = 0.0
            tr.x_term[ix[r]] = goal.name
    else:
        _reduced_contact_force(tr, goal, ch, np.array([i in on_set for i in inner]), c.is_planar)
    if on:
        # The floor must do no work: the contact point's central-difference velocity, the one the
        # dynamics use, is zero on every sample that carries a force. So the point is held (on the floor,
        # not sliding) from one sample before the phase to one sample after it.
        held = sorted(set(on) | {i - 1 for i in on if i > 0} | {i + 1 for i in on if i < n - 1})
        off = [i for i in off if i not in set(held)]
        fin = [i for i in on if 0 < i < n - 1]
        on = held
        P = _heights(tr, goal.body, goal.point, on)
        weak = tr.weak(goal)  # a reduced position basis: weak rows, as many as it has coefficients there
        if weak:
            # the same point held by other contacts too (a take-off and a landing): the basis must separate them
            same = [g for g in tr.problem.goals if isinstance(g, Contact) and g.body == goal.body
                    and np.allclose(g.point, goal.point) and not g.is_soft]
            if len(same) > 1:
                tr._weak_test(goal, sorted(set().union(*(_held(tr, g) for g in same))))
            blocks.append(_weak_block(tr, goal, P[2, :] - goal.height, on))
        else:
            blocks.append(_block(goal, ca.vec(P[2, :]) - goal.height, 0.0, 0.0, tr.times[on], on))
        # Sticking: the point does not slide while it touches (consecutive samples of the phase).
        # Points of one rigid body share its motion: in 3D, once an earlier contact of the problem holds a
        # point of the same body, this one only needs the row that stops the body turning about it, and a
        # third point none; the full rows would be linearly dependent (luxo-3d-turn: 451 -> 398 iterations).
        pairs = [k for k in range(1, len(on)) if on[k] == on[k - 1] + 1]
        earlier = [g for g in tr.problem.goals if isinstance(g, Contact) and g.body == goal.body]
        earlier = earlier[: earlier.index(goal)]
        held_by = [(g, set(_held(tr, g))) for g in earlier]
        full, turn = [], []
        redundant = c.is_planar and tr.formulation.redundant_sticking
        for k in pairs:
            i, im = on[k], on[k - 1]
            firsts = [g for g, hs in held_by if i in hs and im in hs]
            if not firsts or (redundant and not weak):  # reduced bases: left out (the row count decides)
                full.append(k)
            elif c.is_planar:
                continue  # both points' height rows fix the body's pitch, the first one's row its x
            elif len(firsts) == 1:
                turn.append((k, firsts[0]))
        if full:
            ax = [0] if c.is_planar else [0, 1]  # a planar figure's y never moves: no empty rows
            D = P[ax, full] - P[ax, [k - 1 for k in full]]
            st = [on[k] for k in full]
            if weak:
                blocks.append(_weak_block(tr, goal, D, st, differences=True))
            else:
                blocks.append(_block(goal, ca.vec(D), 0.0, 0.0, tr.times[st], st))
        for other in {id(g): g for _, g in turn}.values():
            ks = [k for k, g in turn if g is other]
            Po = _heights(tr, other.body, other.point, [on[k - 1] for k in ks])
            dP = P[0:2, ks] - P[0:2, [k - 1 for k in ks]]
            e = P[0:2, [k - 1 for k in ks]] - Po[0:2, :]
            row = e[0, :] * dP[1, :] - e[1, :] * dP[0, :]  # no turning about the other point
            st = [on[k] for k in ks]
            if weak:
                blocks.append(_weak_block(tr, goal, row, st, differences=True))
            else:
                blocks.append(_block(goal, row.T, 0.0, 0.0, tr.times[st], st))
        if fin:
            F = tr.channel(ch, fin)
            fm = tr.formulation  # (linear_cone resolved on the grid's finest step)
            blocks.append(_block(goal, friction_rows(F, goal.mu, c.is_planar, fm.linear_cone, fm.cone_facets), 0.0,
                                 np.inf, tr.times[fin], fin))
            if pushes_on_samples(tr) and not (fm.linear_cone and goal.mu > 0):
                # F_z >= 0 (``_reduced_contact_force``): the linear cone's rows imply it when mu > 0 (their sum
                # is a multiple of F_z), the quadratic cone's do not
                blocks.append(_block(goal, F[2, :].T, 0.0, np.inf, tr.times[fin], fin))
    if off:
        P = _heights(tr, goal.body, goal.point, off)
        blocks.append(_block(goal, ca.vec(P[2, :]) - goal.height, 0.0, np.inf, tr.times[off], off))
    return blocks


def _reduced_contact_force(tr: Transcription, goal: Contact, ch: str, on: np.ndarray, planar: bool) -> None:
    """A contact force in a reduced force basis (bspline, wavelet: nonnegative functions): a function may
    carry force only if it vanishes on every sample outside the phase (else its coefficients are 0);
    planar figures: F_y = 0. That it pushes is c_z >= 0 (bspline) or a row F_z >= 0 on every sample of the
    phase (wavelet, in ``_contact``): ``Formulation.reduced_push_*``. ``on``: which interior samples are in the phase."""
    B = sp.csc_matrix(tr.basis_u.matrix)
    ix = tr.u_idx[:, tr._channel_cols[ch]]  # [coefficients, 3]
    bounded = not pushes_on_samples(tr)
    for j in range(B.shape[1]):
        rows = B.indices[B.indptr[j]:B.indptr[j + 1]][B.data[B.indptr[j]:B.indptr[j + 1]] != 0]
        if len(rows) and on[rows].all():
            if bounded:
                tr.lbx[ix[j, 2]] = 0.0
            if planar:
                tr.lbx[ix[j, 1]] = tr.ubx[ix[j, 1]] = 0.0
        else:
            tr.lbx[ix[j]] = tr.ubx[ix[j]] = 0.0
        tr.x_term[ix[j]] = goal.name


def _held(tr: Transcription, goal: Contact) -> list[int]:
    """Samples on which a contact holds its point: the phase, one sample either side."""
    on = samples_in(goal.when, tr.times)
    n = tr.n
    return sorted(set(on) | {i - 1 for i in on if i > 0} | {i + 1 for i in on if i < n - 1}) if on else []


def _no_penetration(tr: Transcription, goal: NoPenetration) -> list[_Block]:
    c = _char(tr, goal)
    if goal.body not in c.body_names:
        raise SceneError(f"goal {goal.name!r}.body", f"one of the character's bodies: {', '.join(c.body_names)}",
                         goal.body)
    idx = samples_in(goal.when, tr.times)
    if not idx:
        return []
    P = _heights(tr, goal.body, goal.point, idx)
    return [_block(goal, ca.vec(P[2, :]) - goal.height, 0.0, np.inf, tr.times[idx], idx)]


def _muscle_power(tr: Transcription, cost: MusclePower) -> ca.MX:
    model: MultibodyModel = tr.model
    c = model.character
    qm, q, qp = (ca.SX.sym(s, c.nq) for s in ("qm", "q", "qp"))
    u = ca.SX.sym("u", model.nu)
    hm, hp = ca.SX.sym("hm"), ca.SX.sym("hp")
    v, _ = model.differences_on(tr.grid, qm, q, qp, hm, hp)
    tau = model.actuation(q, v, u)
    f = ca.Function("power", [qm, q, qp, u, hm, hp], [ca.sumsqr(tau * v)])
    idx = samples_in(cost.when, tr.times, 1, tr.n - 2)
    if not idx:
        return ca.MX(0)
    Hm, Hp = tr.step_rows(idx)
    P = f.map(len(idx))(tr.Q[:, [i - 1 for i in idx]], tr.Q[:, idx], tr.Q[:, [i + 1 for i in idx]],
                        tr.U[:, [i - 1 for i in idx]], Hm, Hp)
    return tr.integral(P, idx)


for _cls, _fn in ((Pose, _pose), (JointValue, _joint_value), (Rest, _rest), (JointLimits, _joint_limits),
                  (TorqueBound, _torque_bound), (MaxStep, _max_step), (ComConsistency, _com_consistency),
                  (MidpointDynamics, _midpoint_dynamics), (Periodic, _periodic), (Contact, _contact),
                  (NoPenetration, _no_penetration)):
    register_goal_compiler(_cls, _fn)
register_cost_compiler(MusclePower, _muscle_power)
