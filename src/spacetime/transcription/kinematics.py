"""Kinematics of an articulated figure in CasADi: body frames, finite differences on the manifold, poses.

Every body i has a world transform W_i(q) (4x4), the product of the static frames and joint transforms
from the root down. Coordinates that are unit quaternions (ball and free joints) are handled on their
manifold: W_i is written as a function of the configuration and a tangent perturbation d in R^nv,
q (+) d (hinges and slides add d; a rotation R becomes R Exp(d), d in the body frame, as MuJoCo's qvel), so
dW/dq_j is the derivative with respect to d_j at d = 0. Only first and second derivatives at d = 0 are ever
taken, so Exp(d) is its second-order expansion I + [d] + [d]^2/2 (``quaternion.exp2``), exact for them.

Finite differences on the samples (central): q'_i = (q_{i+1} - q_{i-1}) / 2h and
q''_i = (q_{i+1} - 2 q_i + q_{i-1}) / h^2. For a rotation, the steps to the neighbours are measured in the
body frame of sample i, d+ = log(q_i^* q_{i+1}) and d- = -log(q_i^* q_{i-1}), and q' = (d+ + d-) / 2h,
q'' = (d+ - d-) / h^2 (``quaternion.rotation_log``, equal to MuJoCo's differences). On a refined grid the
non-uniform three-point differences (``models.unequal_step_differences``).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from ..character.multibody import Multibody
from .models import unequal_step_differences
from .quaternion import axis_rotation, exp2, homogeneous, qconj, qmul, quat_matrix, rotation_log, static_frame


def build_frames(c: Multibody, q, d) -> list[ca.SX]:
    """World transforms W_i(q (+) d) of every body: the static frames and joint transforms from the root
    down, a rotation R as R Exp(d) (``exp2``; d only ever differentiated at 0)."""
    W: list[ca.SX] = []
    for b in c.bodies:
        T = ca.SX.eye(4) if b.parent < 0 else W[b.parent]
        free = [j for j in b.joints if c.joints[j].type == "free"]
        if free:
            j = c.joints[free[0]]
            R = quat_matrix(q[j.qadr + 3: j.qadr + 7]) @ exp2(d[j.dadr + 3: j.dadr + 6])
            W.append(homogeneous(R, q[j.qadr: j.qadr + 3] + d[j.dadr: j.dadr + 3]))
            continue
        T = T @ ca.DM(static_frame(b.pos, b.quat))
        for ji in b.joints:
            j = c.joints[ji]
            a, p = np.asarray(j.axis, float), np.asarray(j.pos, float)
            if j.type == "hinge":
                th = q[j.qadr] - j.qpos0[0] + d[j.dadr]
                T = T @ homogeneous(ca.SX.eye(3), ca.DM(p)) @ homogeneous(axis_rotation(a, th), ca.DM.zeros(3)) \
                    @ homogeneous(ca.SX.eye(3), ca.DM(-p))
            elif j.type == "slide":
                s = q[j.qadr] - j.qpos0[0] + d[j.dadr]
                T = T @ homogeneous(ca.SX.eye(3), ca.DM(a) * s)
            else:  # ball
                R = quat_matrix(q[j.qadr: j.qadr + 4]) @ exp2(d[j.dadr: j.dadr + 3])
                T = T @ homogeneous(ca.SX.eye(3), ca.DM(p)) @ homogeneous(R, ca.DM.zeros(3)) @ homogeneous(ca.SX.eye(3), ca.DM(-p))
        W.append(T)
    return W


def differences(c: Multibody, qm, q, qp, h, h_next=None) -> tuple[ca.SX, ca.SX]:
    """q' and q'' (nv each) at the middle sample by central differences (rotations: Cayley steps).
    With ``h_next``, ``h`` is the step to the previous sample and ``h_next`` to the next one (a refined
    grid): the non-uniform differences of ``transcription.nlp``, which equal the central ones when the
    two steps do."""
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
            dp = rotation_log(qmul(qconj(qi), qp[o: o + 4]))
            dm = -rotation_log(qmul(qconj(qi), qm[o: o + 4]))
            for k in range(3):
                v[od + k], a[od + k] = diff(dp[k], dm[k])
    return ca.vertcat(*v), ca.vertcat(*a)


def mirrored_neighbour(c: Multibody, q0, q1):
    """The sample that makes the central-difference velocity at q0 zero, given its neighbour q1."""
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
            parts.append(qmul(qmul(a, qconj(b)), a))
    return ca.vertcat(*parts)


def body_poses(c: Multibody, Q: np.ndarray) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """World position and orientation (w x y z) of every body on every sample (MuJoCo's kinematics)."""
    import mujoco

    m = c.mj_model
    d = mujoco.MjData(m)
    n = Q.shape[0]
    pos = np.zeros((m.nbody - 1, n, 3))
    quat = np.zeros((m.nbody - 1, n, 4))
    for i in range(n):
        d.qpos[:] = Q[i]
        mujoco.mj_kinematics(m, d)
        pos[:, i] = d.xpos[1:]
        quat[:, i] = d.xquat[1:]
    return {b: (pos[k], quat[k]) for k, b in enumerate(c.body_names)}


def com_numeric(c: Multibody, Q: np.ndarray) -> np.ndarray:
    """The figure's centre of mass on every sample [n, 3] (MuJoCo's kinematics)."""
    import mujoco

    m = c.mj_model
    d = mujoco.MjData(m)
    out = np.zeros((Q.shape[0], 3))
    for i in range(Q.shape[0]):
        d.qpos[:] = Q[i]
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        out[i] = d.subtree_com[0]
    return out
