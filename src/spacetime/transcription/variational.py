"""Variational (discrete Euler-Lagrange) Newtonian rows of an articulated figure with hinge and slide joints.

The midpoint discrete Lagrangian L_d(q_a, q_b) = h L((q_a + q_b) / 2, (q_b - q_a) / h) with L = T - V; the
row of sample i is the forced discrete Euler-Lagrange equation divided by -h. Conservative forces come from
L, so the discrete motion has no energy drift from the discretization.
"""

from __future__ import annotations

import casadi as ca
import numpy as np


def lagrangian(model, q, v) -> ca.SX:
    """L = T - V for hinge/slide coordinates: T = 1/2 sum_i tr(W_i' M_i W_i'^T) + 1/2 armature v^2,
    V = -sum_i m_i g . (world COM of i) + 1/2 stiffness (q - springref)^2."""
    c = model.character
    d, zero = model._d, ca.DM.zeros(c.nv)
    Wq = model._frames(q, d)  # W(q (+) d): W' = dW/dd v at d = 0 (q itself may be an expression)
    W = [ca.substitute(Wi, d, zero) for Wi in Wq]
    g = np.zeros(4)
    g[:3] = c.gravity
    T = 0
    V = 0
    for Wqi, Wi, Mi in zip(Wq, W, model._M):
        Wd = ca.reshape(ca.substitute(ca.jtimes(ca.vec(Wqi), d, v), d, zero), 4, 4)
        T = T + 0.5 * ca.trace(Wd @ ca.DM(Mi) @ Wd.T)
        V = V - ca.dot(ca.DM(g), Wi @ ca.DM(Mi[:, 3]))
    for j in c.joints:
        k = j.dadr
        T = T + 0.5 * j.armature[0] * v[k] ** 2
        if j.stiffness:
            V = V + 0.5 * j.stiffness * (q[j.qadr] - j.springref[0]) ** 2
    return T - V


def discrete_lagrangian(model, qa, qb, h: float) -> ca.SX:
    """Midpoint discrete Lagrangian L_d(q_a, q_b) = h L((q_a + q_b) / 2, (q_b - q_a) / h)."""
    return h * lagrangian(model, 0.5 * (qa + qb), (qb - qa) / h)


def residual(model, h: float) -> ca.Function:
    """The Newtonian row as the forced discrete Euler-Lagrange equation of the midpoint L_d, divided by -h:

        -(D2 L_d(q_{i-1}, q_i) + D1 L_d(q_i, q_{i+1})) / h + damping q'_i - actuation_i - J^T F_i = 0,

    the first term d/dq_i [L_d(q_{i-1}, q_i) + L_d(q_i, q_{i+1})]. Same signature, units (force) and sign
    as the central row (which it approaches at O(h^2) on a smooth motion); inertia, gravity, armature
    and joint springs come from L (conservative, so the discrete motion has no energy drift from the
    discretization), damping, actuators and contacts are forces at sample i with the central q'_i."""
    c = model.character
    if model._quat_adrs:
        raise ValueError("variational discretization: hinge and slide joints only")
    qm, q, qp = (ca.SX.sym(s, c.nq) for s in ("q_prev", "q", "q_next"))
    u = ca.SX.sym("u", model.nu)
    v, _ = model.differences(qm, q, qp, h)
    S = discrete_lagrangian(model, qm, q, h) + discrete_lagrangian(model, q, qp, h)
    damp = np.zeros(c.nv)
    for j in c.joints:
        damp[j.dadr: j.dadr + j.nv] = j.damping
    r = -ca.gradient(S, q) / h + ca.DM(damp) * v - model.actuation(q, v, u) - model.contact_forces(q, u)
    return ca.Function("newton", [qm, q, qp, u], [r], ["q_prev", "q", "q_next", "u"], ["r"])
