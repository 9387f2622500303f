"""The generalized force of an articulated figure by Lagrange's equations over the transformation hierarchy.

With M_i the body's 4x4 mass-moment matrix (integral of [x;1][x;1]^T dm in its frame), the kinetic energy is
T = 1/2 sum_i tr(W_i' M_i W_i'^T), and Lagrange's equations give, for every velocity coordinate j (Witkin &
Kass's Newtonian constraint of a transformation hierarchy),

    sum_i tr(dW_i/dq_j M_i W_i''^T) - sum_i m_i g . dW_i/dq_j c_i   (+ the passive, actuator and contact forces).

With W = W(q (+) d) (``transcription.kinematics``), W' = J v and W'' = J a + (d/dd (J v)) v (CasADi
``jtimes``, forward mode), and the generalized force is J^T vec(W'' M - g c^T) (``jtimes``, reverse mode).
"""

from __future__ import annotations

import casadi as ca
import numpy as np


def generalized_force(model, q, v, a) -> ca.SX:
    """The inertial and gravity part of what the joints must receive for (q, q', q''): M(q) q'' + c(q, q').

    Equal to MuJoCo's ``qfrc_inverse`` with contacts and constraints off (checked in the tests).
    """
    c = model.character
    d = model._d
    W = model._frames(q, d)
    Wv = ca.vertcat(*[ca.vec(Wi) for Wi in W])
    Wd = ca.jtimes(Wv, d, v)
    Wdd = ca.jtimes(Wd, d, v) + ca.jtimes(Wv, d, a)
    zero = ca.DM.zeros(c.nv)
    Wdd = ca.substitute(Wdd, d, zero)
    g = np.zeros(4)
    g[:3] = c.gravity
    E = []
    for i, (Mi, b) in enumerate(zip(model._M, c.bodies)):
        Wdd_i = ca.reshape(Wdd[16 * i: 16 * (i + 1)], 4, 4)
        E.append(ca.vec(Wdd_i @ ca.DM(Mi) - ca.DM(np.outer(g, Mi[3, :]))))
    Q = ca.substitute(ca.jtimes(Wv, d, ca.vertcat(*E), True), d, zero)
    return Q
