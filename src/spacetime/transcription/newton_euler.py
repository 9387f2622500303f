"""The generalized force of an articulated figure by the recursive Newton-Euler algorithm (Featherstone).

World-frame spatial vectors at the world origin: a forward pass of body velocities and accelerations
(gravity as a base acceleration), a backward pass of spatial forces projected on every joint's motion
subspace. The same function as the Lagrangian form (``transcription.lagrange``), written differently.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from ..character.multibody import quat_to_matrix
from .quaternion import axis_rotation, hat, homogeneous, quat_matrix, static_frame


def generalized_force(model, q, v, a) -> ca.SX:
    """The inertial and gravity part of the generalized force (passive joint forces aside) by the recursive
    Newton-Euler algorithm (world-frame spatial vectors at the world origin, Featherstone), checked against
    the Lagrangian form and mj_inverse in tests.

    Columns S of the motion subspace: hinge (a, r x a) at anchor r; slide (0, a); ball and the free
    joint's rotation: the child frame's axes through the anchor (their rate is V x S); the free joint's
    translation: world axes (0, e_k), constant in time. Fewer operations than the Lagrangian form for
    planar chains, about the same for a free 3D root (docs/decisions/027-transcription-cheaper-derivative-form.md)."""
    c = model.character
    W = model._frames(q, ca.DM.zeros(model.nv))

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
        T = (ca.SX.eye(4) if b.parent < 0 else W[b.parent]) @ ca.DM(static_frame(b.pos, b.quat))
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
                    T = T @ homogeneous(ca.SX.eye(3), pj) @ homogeneous(axis_rotation(np.asarray(j.axis, float), th),
                                                      ca.DM.zeros(3)) @ homogeneous(ca.SX.eye(3), -pj)
                else:
                    T = T @ homogeneous(ca.SX.eye(3), ca.DM(np.asarray(j.axis, float)) * (q[j.qadr] - j.qpos0[0]))
            elif j.type == "ball":
                pj = ca.DM(np.asarray(j.pos, float))
                T = T @ homogeneous(ca.SX.eye(3), pj) @ homogeneous(quat_matrix(q[j.qadr:j.qadr + 4]), ca.DM.zeros(3)) \
                    @ homogeneous(ca.SX.eye(3), -pj)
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
        C = hat(cw)
        I6 = ca.vertcat(ca.horzcat(Ic + b.mass * (C @ C.T), b.mass * C),
                        ca.horzcat(b.mass * C.T, b.mass * ca.SX.eye(3)))
        F[i] = I6 @ Ab[i] + crf(Vb[i], I6 @ Vb[i])
    tau = [None] * model.nv
    for i in reversed(range(nb)):
        for k, S in cols[i]:
            tau[k] = ca.dot(S, F[i])
        par = c.bodies[i].parent
        if par >= 0:
            F[par] = F[par] + F[i]
    return ca.vertcat(*tau)
