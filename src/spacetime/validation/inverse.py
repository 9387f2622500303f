"""MuJoCo's inverse dynamics at the samples against the motion's applied forces."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..motion import Motion, spacings
from .common import _differences, discretization_of, model_of


@dataclass
class InverseReport:
    max_abs: float                 # worst |qfrc_inverse - applied| over samples and dofs
    max_rel: float                 # the same, relative to the largest |qfrc_inverse|
    max_unactuated: float          # worst gap on dofs no actuator drives (net force from nowhere)
    worst_time: float
    per_sample: np.ndarray         # [n-2] worst gap per interior sample



def _variational_rows(m, d, Q: np.ndarray, t: np.ndarray, V: np.ndarray) -> np.ndarray:
    """MuJoCo's side of the variational rows (hinge/slide figures, nq = nv): with the midpoint discrete
    Lagrangian h_k L(c_k, w_k) on each interval k (midpoint c_k, velocity w_k = (q_{k+1} - q_k) / h_k),
    -(D2 L_d(q_{i-1}, q_i) + D1 L_d(q_i, q_{i+1})) / hbar_i with hbar_i = (h_{i-1} + h_i) / 2:

        (M(c_i) w_i - M(c_{i-1}) w_{i-1}) / hbar - (h_{i-1} L_q(c_{i-1}, w_{i-1}) + h_i L_q(c_i, w_i)) / 2 hbar
        + damping q'_i

    (on a uniform grid: ... / h - (L_q(c_{i-1}, w_{i-1}) + L_q(c_i, w_i)) / 2 + damping q'_i),

    L_q = dT/dq - dV/dq: dV/dq is mj_inverse at zero velocity and acceleration (gravity and springs),
    dT/dq = 1/2 w^T dM/dq w by central differences of mj_fullM (step 1e-6: ~1e-10 relative)."""
    import mujoco

    nv = m.nv
    Mf = np.zeros((nv, nv))

    def mass(q):
        d.qpos[:] = q
        mujoco.mj_fwdPosition(m, d)
        mujoco.mj_fullM(m, d, Mf)
        return Mf.copy()

    def lq(q, w):
        d.qpos[:], d.qvel[:], d.qacc[:] = q, 0.0, 0.0
        mujoco.mj_inverse(m, d)
        dV = d.qfrc_inverse.copy()
        dT = np.zeros(nv)
        eps = 1e-6
        for k in range(nv):
            e = np.zeros(nv)
            e[k] = eps
            dT[k] = 0.5 * w @ ((mass(q + e) - mass(q - e)) / (2 * eps)) @ w
        return dT - dV

    n = Q.shape[0]
    dt = spacings(t)
    C = 0.5 * (Q[1:] + Q[:-1])
    W = (Q[1:] - Q[:-1]) / dt[:, None]
    P = np.array([mass(C[k]) @ W[k] for k in range(n - 1)])
    LQ = np.array([lq(C[k], W[k]) for k in range(n - 1)])
    damp = np.asarray(m.dof_damping, float)
    hm, hp = dt[:-1, None], dt[1:, None]
    wm, wp = hm / (hm + hp), hp / (hm + hp)     # 1/2 each on equal steps (then exactly the uniform row)
    return (P[1:] - P[:-1]) / ((hm + hp) / 2) - (wm * LQ[:-1] + wp * LQ[1:]) + damp * V


def inverse_check(motion: Motion, m=None) -> InverseReport:
    """MuJoCo's inverse dynamics at the samples against the motion's applied forces, at the velocities and
    accelerations the motion carries as states (``extra["velocities"]``, ``extra["accelerations"]``: a
    collocation's) or else its central differences. A motion solved with
    ``discretization = "variational"`` is checked against the same discrete Euler-Lagrange rows, built
    from MuJoCo's mass matrix and mj_inverse (``_variational_rows``), not against central differences."""
    import mujoco

    m = model_of(motion) if m is None else m
    m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT) | int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
    d = mujoco.MjData(m)
    Q = np.asarray(motion.q, float)
    n = Q.shape[0]
    t = np.asarray(motion.times, float)
    V, A = _differences(m, Q, t)
    own = motion.extra.get("velocities"), motion.extra.get("accelerations")
    if all(x is not None and np.shape(x) == (n, m.nv) for x in own):  # a collocation's own states
        V, A = np.asarray(own[0], float)[1:-1], np.asarray(own[1], float)[1:-1]
    rows = _variational_rows(m, mujoco.MjData(m), Q, t, V) \
        if discretization_of(motion) == "variational" and m.nq == m.nv and n > 2 else None
    G = motion.generalized_forces(m.nv)
    contacts = [(mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, ct.body), np.asarray(ct.point, float),
                 np.asarray(ct.force, float)) for ct in motion.contacts.values()]
    actuated = np.zeros(m.nv, bool)
    for a in range(m.nu):
        actuated[m.jnt_dofadr[m.actuator_trnid[a, 0]]] = True
    gaps = np.zeros((n - 2, m.nv))
    ref_scale = 0.0
    jacp = np.zeros((3, m.nv))
    for i in range(1, n - 1):
        d.qpos[:], d.qvel[:], d.qacc[:] = Q[i], V[i - 1], A[i - 1]
        mujoco.mj_inverse(m, d)
        applied = G[i].copy()
        for b, p, F in contacts:
            mujoco.mj_jac(m, d, jacp, None, p[i], b)
            applied += jacp.T @ F[i]
        ref = d.qfrc_inverse if rows is None else rows[i - 1]
        gaps[i - 1] = ref - applied
        ref_scale = max(ref_scale, float(np.max(np.abs(ref))))
    per = np.max(np.abs(gaps), axis=1) if gaps.size else np.zeros(0)
    k = int(np.argmax(per)) if len(per) else 0
    mx = float(per.max()) if len(per) else 0.0
    un = float(np.max(np.abs(gaps[:, ~actuated]))) if (~actuated).any() and gaps.size else 0.0
    return InverseReport(mx, mx / max(ref_scale, 1e-12), un, float(motion.times[k + 1]), per)
