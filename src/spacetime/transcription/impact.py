"""The heel strike that closes a periodic gait: the plastic impact map and the left/right relabel, derived
from the model, and the ``heel_strike`` goal's rows.

A walker in single stance is a planar tree of hinges pinned to the world at its stance foot (the root
hinge). At heel strike the swing foot hits the floor and the stance foot is released, so the impact is
posed on the *extended* figure: the pinned one plus a free translation p of its root (the stance foot's
position). Its kinetic energy is T(q, q') + m p'.J_c(q) q' + m |p'|^2 / 2 (m the figure's mass, c(q) its
centre of mass, J_c = dc/dq; rotations do not depend on p), so its mass matrix is

    M_e(q) = [[m I, m J_c], [m J_c^T, M(q)]],

M(q) the pinned figure's (the Newtonian rows' own generalized force differentiated by q''), and the swing
foot's velocity is J_e v = p' + J_f(q) q'. A plastic impact with the swing foot ends with that foot at rest:

    M_e (v+ - v-) = J_e^T Lambda,   J_e v+ = 0,   v- = (0, q'-)        (the stance foot at rest before),

so Lambda = -(J_e M_e^-1 J_e^T)^-1 J_e v- and v+ = v- + M_e^-1 J_e^T Lambda (``impact_function``).

The relabel: after the strike the swing leg is the stance leg. For a planar tree with one hinge per body,
every body's angle in the plane is theta(q) = theta_0 + A (q - q_0) (A: +-1 where a hinge lies on the body's
path from the world, by its axis; theta_0 the bodies' angles at q_0). Putting every body b where its mirror
m(b) was, theta(q+) = P theta(q-) (P the mirror's permutation), gives q+ = R q- + r with R = A^-1 P A and
r = q_0 + A^-1 (P theta_0 - theta_0) - R q_0, and q'+ = R q'-: exact when mirrored bodies have the same
frame relative to their geometry (the frame may sit at either end) and the new stance foot is the old
swing foot (``relabel``).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from ..character.mirror import mirror_permutation
from ..character.multibody import Multibody
from ..errors import SceneError
from ..terms.articulated import HeelStrike
from .compilers import register_goal_compiler
from .multibody import MultibodyModel
from .nlp import Transcription
from .rows import Rows, rows_of


def mirror_of(c: Multibody, pairs: tuple[str, ...] = (), key: str = "mirror") -> list[int]:
    """The mirror as a permutation of the bodies (``character.mirror``)."""
    return mirror_permutation(c.body_names, pairs, key)


def _planar_chain(c: Multibody, key: str) -> None:
    ok = c.is_planar and all(j.type == "hinge" for j in c.joints) and all(len(b.joints) == 1 for b in c.bodies)
    if not ok or c.bodies[0].parent != -1 or sum(b.parent == -1 for b in c.bodies) != 1:
        raise SceneError(key, "a planar figure of hinge joints, one per body, pinned to the world at its "
                         "stance foot (its root hinge)", c.name)


def body_angles(c: Multibody) -> tuple[np.ndarray, np.ndarray]:
    """(A, theta_0): the bodies' angles about +y in the plane are theta_0 + A (q - q_0)."""
    nb = len(c.bodies)
    A = np.zeros((nb, c.nq))
    th0 = np.zeros(nb)
    for i, b in enumerate(c.bodies):
        w, _, y, _ = b.quat
        own = 2.0 * np.arctan2(y, w)
        j = c.joints[b.joints[0]]
        row = np.zeros(c.nq)
        row[j.qadr] = np.sign(j.axis[1])
        if b.parent >= 0:
            A[i] = A[b.parent] + row
            th0[i] = th0[b.parent] + own
        else:
            A[i], th0[i] = row, own
    return A, th0


def relabel(c: Multibody, pairs: tuple[str, ...] = (), key: str = "mirror") -> tuple[np.ndarray, np.ndarray]:
    """(R, r): the pose q+ = R q- + r that puts every body where its mirror was (the module docstring)."""
    _planar_chain(c, key)
    perm = mirror_of(c, pairs, key)
    A, th0 = body_angles(c)
    P = np.eye(len(perm))[perm]
    Ainv = np.linalg.inv(A)
    R = Ainv @ P @ A
    q0 = c.qpos0
    r = q0 + Ainv @ (P @ th0 - th0) - R @ q0
    R[np.abs(R) < 1e-15] = 0.0
    return R, r


def check_relabel(c: Multibody, perm: list[int], R: np.ndarray, r: np.ndarray, body: str,
                  point: tuple[float, ...], key: str, seed: int = 0) -> None:
    """Refuse a mirror ``perm`` under which the relabel (R, r) does not put the figure where it was: every
    body's mirror must carry the same mass and inertia and, at a random pose q and the pose R q + r, have its
    centre of mass where the body's was, moved by the step from the swing foot (``body``/``point``, the
    new stance foot) to the stance foot (MuJoCo's kinematics)."""
    import mujoco

    m = c.mj_model
    d = mujoco.MjData(m)
    q = c.qpos0 + np.random.default_rng(seed).uniform(-0.3, 0.3, c.nq)
    d.qpos[:] = q
    mujoco.mj_kinematics(m, d)
    com = d.xipos[1:].copy()
    b = c.body_index(body) + 1
    foot = d.xpos[b] + d.xmat[b].reshape(3, 3) @ np.asarray(point, float)
    pin = d.xpos[1] + d.xmat[1].reshape(3, 3) @ np.asarray(c.joints[c.bodies[0].joints[0]].pos, float)
    d.qpos[:] = R @ q + r
    mujoco.mj_kinematics(m, d)
    for i, k in enumerate(perm):
        a, o = c.bodies[i], c.bodies[k]
        same = np.isclose(a.mass, o.mass) and np.allclose(a.inertia, o.inertia)
        if not same or np.linalg.norm(d.xipos[k + 1] - (com[i] + pin - foot)) > 1e-9 * (1 + np.linalg.norm(com[i])):
            raise SceneError(key, f"a mirror under which every body takes its mirror's place, the swing foot "
                             f"{body!r} {list(point)} becoming the stance foot (mirrored bodies alike, with the same "
                             f"frame relative to their link); {a.name!r} -> {o.name!r} is not", c.name)


def plane_axes(c: Multibody) -> list[int]:
    """The world axes the figure moves along: x and z for a planar figure, else all three."""
    return [0, 2] if c.is_planar else [0, 1, 2]


def extended_mass_matrix(model: MultibodyModel, q: ca.SX) -> ca.SX:
    """M_e(q) of the figure with a free translation of its root along ``plane_axes`` (first), then q."""
    c = model.character
    a = ca.SX.sym("a", c.nv)
    M = ca.jacobian(model.generalized_force(q, ca.DM.zeros(c.nv), a), a)
    ax = plane_axes(c)
    m = sum(b.mass for b in c.bodies)
    Jc = ca.jacobian(model.com(q)[ax], q)
    k = len(ax)
    return ca.blockcat([[m * ca.DM.eye(k), m * Jc], [m * Jc.T, M]])


def impact_function(model: MultibodyModel, body: str, point: tuple[float, ...]) -> ca.Function:
    """impact(q, v-) -> (v+, Lambda, p'+): the plastic impact of the point ``body``/``point`` with the
    floor, the root released (module docstring). v+ is the figure's joint velocity after it, p'+ the
    released root's, Lambda the impulse on the point (along ``plane_axes``). Linear in v-, so v- may be
    given in any unit of time (Lambda and v+ come in the same)."""
    c = model.character
    q, vm = ca.SX.sym("q", c.nq), ca.SX.sym("v", c.nv)
    ax = plane_axes(c)
    k = len(ax)
    Me = extended_mass_matrix(model, q)
    Je = ca.horzcat(ca.DM.eye(k), ca.jacobian(model.point(q, body, point)[ax], q))
    ve = ca.vertcat(ca.DM.zeros(k), vm)
    X = ca.solve(Me, Je.T)
    lam = -ca.solve(Je @ X, Je @ ve)
    vp = ve + X @ lam
    return ca.Function("impact", [q, vm], [vp[k:], lam, vp[:k]], ["q", "v"], ["v_plus", "impulse", "root_v"])


def _one_sided(t: np.ndarray, start: bool) -> np.ndarray:
    """Weights of the second-order one-sided difference q'(t_0) from samples 0, 1, 2 (the last three,
    reversed, at the end), times the first step, so both ends are in the same unit on equal end steps."""
    if start:
        h1, h2 = t[1] - t[0], t[2] - t[1]
        w = np.array([-(2 * h1 + h2) / (h1 * (h1 + h2)), (h1 + h2) / (h1 * h2), -h1 / (h2 * (h1 + h2))])
    else:
        h1, h2 = t[-1] - t[-2], t[-2] - t[-3]
        w = np.array([(2 * h1 + h2) / (h1 * (h1 + h2)), -(h1 + h2) / (h1 * h2), h1 / (h2 * (h1 + h2))])
    return w


def end_velocities(tr: Transcription) -> tuple[ca.MX, ca.MX]:
    """(h q'(0), h q'(T)) by second-order one-sided differences, h the first step (a free duration: the
    uniform step, in whatever unit T takes)."""
    Q, n = tr.Q, tr.n
    if tr.free_time:
        w0, wT = np.array([-1.5, 2.0, -0.5]), np.array([1.5, -2.0, 0.5])
    else:
        t = np.asarray(tr.times, float)
        h = t[1] - t[0]
        w0, wT = h * _one_sided(t, True), h * _one_sided(t, False)
    v0 = w0[0] * Q[:, 0] + w0[1] * Q[:, 1] + w0[2] * Q[:, 2]
    vT = wT[0] * Q[:, n - 1] + wT[1] * Q[:, n - 2] + wT[2] * Q[:, n - 3]
    return v0, vT


def _heel_strike(tr: Transcription, goal: HeelStrike) -> list[Rows]:
    """The goal's rows at T (``terms.articulated.HeelStrike``), each reported under the goal's name."""
    c = tr.problem.character
    key = f"goal {goal.name!r}"
    if not isinstance(c, Multibody):
        raise SceneError(key, "an articulated (mjcf) character for this term", c.name)
    if goal.body not in c.body_names:
        raise SceneError(f"{key}.body", f"one of the character's bodies: {', '.join(c.body_names)}", goal.body)
    if tr.n < 4:
        raise SceneError("time.samples", "at least 4 samples for a heel strike", tr.n)
    if goal.mu < 0:
        raise SceneError(f"{key}.mu", "a friction coefficient >= 0 (0: no friction limit)", goal.mu)
    R, r = relabel(c, goal.mirror, f"{key}.mirror")
    check_relabel(c, mirror_of(c, goal.mirror, f"{key}.mirror"), R, r, goal.body, goal.point, f"{key}.mirror")
    model: MultibodyModel = tr.model
    impact = impact_function(model, goal.body, goal.point)
    qs = ca.SX.sym("q", c.nq)
    foot = ca.Function("foot", [qs], [model.point(qs, goal.body, goal.point)])
    root = c.bodies[0]
    pin = ca.Function("pin", [qs], [model.point(qs, root.name, c.joints[root.joints[0]].pos)])
    anchor = np.asarray(pin(c.qpos0)).ravel()  # the stance foot: the root hinge's anchor, fixed
    n, T = tr.n, tr.problem.duration
    q0, qT = tr.Q[:, 0], tr.Q[:, n - 1]
    v0, vT = end_velocities(tr)
    v_plus, lam, _ = impact(qT, vT)
    p = foot(qT)
    ax = plane_axes(c)
    zi = ax.index(2)
    blocks = []

    def add(expr, lb, ub) -> None:
        m = expr.shape[0]
        blocks.append(rows_of(goal.name, expr, lb, ub, np.full(m, T), np.full(m, n - 1)))

    add(q0 - (ca.DM(R) @ qT + ca.DM(r)), 0.0, 0.0)              # the pose, relabelled
    add(v0 - ca.DM(R) @ v_plus, 0.0, 0.0)                        # the velocity after the strike, relabelled
    add(p[2] - goal.height, 0.0, 0.0)                            # the swing foot touches down
    if goal.step_length is not None:
        add(p[0] - anchor[0] - goal.step_length, 0.0, 0.0)      # ... at the step length
    add(lam[zi], 0.0, np.inf)                                    # the impulse pushes
    if goal.mu > 0:                                              # ... within the friction cone
        for k, i in enumerate(ax):
            if i != 2:
                add(ca.vertcat(goal.mu * lam[zi] - lam[k], goal.mu * lam[zi] + lam[k]), 0.0, np.inf)
    return blocks


register_goal_compiler(HeelStrike, _heel_strike)
