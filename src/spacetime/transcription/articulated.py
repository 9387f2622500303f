"""Compiling the articulated figures' joint-space terms (poses, joint values, rest, joint limits, steps,
periodicity, muscle power) into rows, bounds and costs.

Each compiler returns rows (``transcription.rows``; the transcription poses them as constraints, or as
penalties when the goal is soft); bound-like hard goals (joint limits, torque bounds) become simple bounds
on the unknowns instead, which interior-point solvers treat for free. Torque bounds, motor limits and the floor
force are compiled in ``transcription.actuators``, contacts in ``transcription.contact``, the resolution guards in ``transcription.guards``, collisions in
``transcription.collisions``.

Rest at an instant is the second-order difference q'(t) = 0 (one-sided at the ends: -3 q_0 + 4 q_1 - q_2 = 0;
velocities on the manifold when every DOF rests). With ``Formulation.ghost_rest``, rest at an end of a
contact-free figure's horizon is instead the end sample's Newtonian row with a mirrored ghost neighbour:
the one-sided row adds a boundary condition to the adjoint equations, which puts an O(1) kink into the end
forces and makes cost and replay converge at O(h); with the ghost row (and the trapezoid effort of
``MultibodyModel.effort_of``) they converge at O(h^2) (docs/decisions/022-transcription-ghost-rest.md).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from ..character.multibody import Multibody
from ..errors import SceneError
from ..terms.articulated import JointLimits, JointValue, MaxStep, MusclePower, Periodic, Pose, Rest
from ..terms.timing import At, instant_weights, nearest_sample, samples_in
from .models import Step
from .multibody import MultibodyModel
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
    if tr.grid.H is not None and not one_sided:  # free switch times: the two steps may stretch differently
        h1, h2 = tr.step_of(b), tr.step_of(a)
    if not tr.uniform and (tr.grid.H is not None and not one_sided or abs(h1 - h2) > 1e-9 * h1):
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
    forces extrapolated linearly from the neighbours (2 u_1 - u_2 on a uniform grid, ``TimeGrid.to_end``).
    Posed like the Newtonian rows (times h^2). Contact-free problems with ``Formulation.ghost_rest`` only
    (the module docstring; docs/decisions/022-transcription-ghost-rest.md)."""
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
    offset = np.zeros(c.nq)
    for pair in goal.shift:
        d, _, off = pair.partition("=")
        offset[_dof(c, d.strip(), f"{key}.shift")] = float(off)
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
        rows.append(qe[k] - sign[k] * q0[src[k]] - offset[k])
    for o in quats:  # a rotation repeats when q_end = +-q_start: the vector part of q_start^* q_end
        if not any(o + k in excl for k in range(4)):
            rows.append(_qmul(_qconj(q0[o:o + 4]), qe[o:o + 4])[1:4])
    step = _step_function(c)
    v0, ve = step(q0, q1), step(qe1, qe)
    if tr.grid.H is not None or not tr.grid.uniform:
        # Steps that differ (a refined grid, free switch times): velocities = differences / steps, in units
        # of the first nominal step so that the rows stay lengths.
        h0 = float(tr.grid.steps[0])
        v0, ve = v0 * (h0 / tr.step_of(0)), ve * (h0 / tr.step_of(n - 2))
    vexcl = {scalar[dof(d, f"{key}.exclude_velocity")] for d in goal.exclude_velocity}
    keep = [k for k in range(c.nv) if k not in vexcl]
    if keep:
        rows.append((ve - ca.DM(vsign) * v0[vsrc])[keep])
    R = ca.vertcat(*rows)
    T = tr.problem.duration
    return [_block(goal, R, 0.0, 0.0, np.full(R.shape[0], T), np.full(R.shape[0], n - 1))]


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
                  (MaxStep, _max_step),
                  (Periodic, _periodic)):
    register_goal_compiler(_cls, _fn)
register_cost_compiler(MusclePower, _muscle_power)
