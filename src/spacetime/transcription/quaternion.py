"""Rotations in CasADi SX: skew matrices, quaternion products, exponential and logarithm, rigid frames.

Quaternions are w x y z (MuJoCo's order) and need not be unit: ``quat_matrix`` is the rotation of q / |q|.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from ..character.multibody import quat_to_matrix


def hat(v) -> ca.SX:
    return ca.vertcat(ca.horzcat(0, -v[2], v[1]), ca.horzcat(v[2], 0, -v[0]), ca.horzcat(-v[1], v[0], 0))


def quat_matrix(q) -> ca.SX:
    """Rotation of a (not necessarily unit) quaternion w x y z: the rotation of q / |q|."""
    w, v = q[0], q[1:4]
    n = ca.sumsqr(q)
    K = hat(v)
    return ca.SX.eye(3) + 2.0 / n * (w * K + K @ K)


def exp2(d) -> ca.SX:
    """Exp(d) to second order: exact for first and second derivatives at d = 0 (all we take)."""
    K = hat(d)
    return ca.SX.eye(3) + K + 0.5 * (K @ K)


def axis_rotation(a: np.ndarray, theta) -> ca.SX:
    K = ca.DM(hat_np(a))
    return ca.SX.eye(3) + ca.sin(theta) * K + (1 - ca.cos(theta)) * (K @ K)


def hat_np(v) -> np.ndarray:
    return np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]], float)


def homogeneous(R, p) -> ca.SX:
    return ca.vertcat(ca.horzcat(R, p), ca.horzcat(ca.DM.zeros(1, 3), ca.DM.ones(1, 1)))


def qmul(a, b) -> ca.SX:
    aw, av, bw, bv = a[0], a[1:4], b[0], b[1:4]
    return ca.vertcat(aw * bw - ca.dot(av, bv), aw * bv + bw * av + ca.cross(av, bv))


def qconj(a) -> ca.SX:
    return ca.vertcat(a[0], -a[1:4])


LOG_TERMS = 16


def rotation_log(q) -> ca.SX:
    """Rotation vector of a relative rotation (the logarithm, as MuJoCo's ``mj_differentiatePos``).

    With g = v / w (invariant under q -> -q and under scaling), log q = 2 g atan(|g|) / |g|, and
    atan(r)/r = sum_k (-1)^k r^2k / (2k + 1): a polynomial in g, smooth at 0 where the textbook
    formula has a 0/0. 16 terms are exact to 1e-10 for steps up to 1 rad between samples."""
    g = q[1:4] / q[0]
    x = ca.sumsqr(g)
    acc = 0
    for k in reversed(range(LOG_TERMS)):
        acc = (-1) ** k / (2 * k + 1) + x * acc if k < LOG_TERMS - 1 else (-1) ** k / (2 * k + 1)
    return 2.0 * g * acc


def static_frame(pos, quat) -> np.ndarray:
    """The 4x4 rigid transform of a body frame placed at ``pos`` with orientation ``quat`` (numbers)."""
    H = np.eye(4)
    H[:3, :3] = quat_to_matrix(np.asarray(quat, float))
    H[:3, 3] = pos
    return H
