"""Compiling the resolution guards (``ComConsistency``, ``MidpointDynamics``): rows that keep a grid from
resolving less than the motion needs.

``ComConsistency``: on every interior sample, the centre of mass's second difference obeys Newton along the
figure's free translations A (``free_translations``): A (m (c_{i+1} - 2 c_i + c_{i-1}) / h^2 - m g - sum F) /
(m |g|) within the goal's tolerance. ``MidpointDynamics``: on every interval whose two samples carry no
contact force, the unactuated DOFs' residual at the interval's midpoint (mean pose, step velocity, mean
accelerations and forces), scaled by the weight (times the figure's length for rotations), within the
tolerance. Both are posed on one numeric step (uniform grid, fixed duration).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from ..character.multibody import Multibody
from ..errors import SceneError
from ..terms.articulated import ComConsistency, Contact, MidpointDynamics
from ..terms.timing import samples_in
from .articulated import _block, _char, _quaternions, _step_function
from .compilers import register_goal_compiler
from .multibody import MultibodyModel
from .nlp import Transcription
from .rows import Rows as _Block


def free_translations(c: Multibody) -> np.ndarray:
    """World directions (rows, orthonormal) along which nothing but gravity and contacts pushes the
    figure: the axes of unactuated, undamped, spring-free slides of the root body (on the world), or a free
    root's three. Empty for figures held by the world (an actuated root slide, a pinned root)."""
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


register_goal_compiler(ComConsistency, _com_consistency)
register_goal_compiler(MidpointDynamics, _midpoint_dynamics)
