"""The grid-resolution guards of a scene read on its motion: how close the motion comes to each guard.

The guards (``max_step``, ``com_consistency``, ``midpoint_dynamics`` constraints) bound what the grid can
get wrong; ``guard_readings(motion)`` measures each with MuJoCo from the motion alone and says on how many
samples the motion presses against it (within ``rel``). An active guard means the grid shapes the motion:
the optimum would change with more samples. ``io.report`` words the readings.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..motion import Motion, spacings
from .common import central

GUARD_TYPES = ("max_step", "com_consistency", "midpoint_dynamics")


@dataclass(frozen=True)
class GuardReading:
    """One guard on one motion: its worst value, its limit (one per sample or interval on a non-uniform grid:
    ``limit_min`` .. ``limit_max``) in ``unit``, and at how many of its ``of`` samples the motion is within
    ``rel`` of the limit (``active``)."""

    name: str
    type: str
    worst: float
    limit_min: float
    limit_max: float
    unit: str
    active: int
    of: int


def guard_readings(motion: Motion, rel: float = 1e-2) -> list[GuardReading]:
    """Every grid-resolution guard of the motion's scene, read on the motion (empty for a motion without
    guards, without a model, or whose model cannot be read)."""
    guards = [c for c in motion.scene.get("constraint", []) if c.get("type") in GUARD_TYPES]
    path = motion.model_path() if motion.articulated is not None else None
    if not guards or path is None:
        return []
    try:
        import mujoco

        m = mujoco.MjModel.from_xml_path(str(path))
    except Exception:  # noqa: BLE001 - a report must not fail on a moved model
        return []
    Q = np.asarray(motion.q, float)
    n, dt = len(Q), spacings(motion.times)
    out = []
    for c in guards:
        name = c.get("name", c["type"])
        if c["type"] == "max_step":
            lim = float(c.get("max", 0.35))
            joints = set(c.get("joints", []) or [])
            cols = []
            for j in range(m.njnt):
                nm, t, a = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, j), m.jnt_type[j], m.jnt_dofadr[j]
                if joints and nm not in joints:
                    continue
                if t == mujoco.mjtJoint.mjJNT_HINGE or (t == mujoco.mjtJoint.mjJNT_SLIDE and joints):
                    cols.append(a)
                elif t in (mujoco.mjtJoint.mjJNT_BALL, mujoco.mjtJoint.mjJNT_FREE):
                    o = a + (3 if t == mujoco.mjtJoint.mjJNT_FREE else 0)
                    cols += [o, o + 1, o + 2]
            D = np.zeros((n - 1, m.nv))
            for i in range(n - 1):
                mujoco.mj_differentiatePos(m, D[i], 1.0, Q[i], Q[i + 1])
            val = np.abs(D[:, cols]).max(axis=1) if cols else np.zeros(n - 1)
            unit = "rad"
        elif c["type"] == "midpoint_dynamics":
            val, at = midpoint_residuals(motion, m, Q, dt)
            lim = tolerance(c, dt[at])                       # each interval's own step
            unit = "x weight"
        else:
            from ..character.multibody import Multibody
            from ..transcription.guards import free_translations

            lim = tolerance(c, np.maximum(dt[:-1], dt[1:]))  # each sample's longer step
            A = free_translations(Multibody(path))
            com = motion.articulated.com
            com = np.zeros((n, 3)) if com is None else np.asarray(com, float)
            mass, g = float(mujoco.mj_getTotalmass(m)), np.asarray(m.opt.gravity, float)
            F = np.zeros((n, 3))
            for ct in motion.contacts.values():
                F += np.nan_to_num(np.asarray(ct.force, float))
            acc = central(com[1:-1] - com[:-2], com[2:] - com[1:-1], dt[:-1, None], dt[1:, None])[1] \
                - g - F[1:-1] / mass
            val = np.abs(acc @ A.T).max(axis=1) / max(np.linalg.norm(g), 1e-9) if len(A) else np.zeros(n - 2)
            unit = "x |g|"
        lim = np.broadcast_to(np.asarray(lim, float), val.shape) if len(val) else np.asarray([tolerance(c, dt[0])])
        hit = int(np.sum(val >= lim * (1 - rel)))
        out.append(GuardReading(name, c["type"], float(val.max(initial=0.0)), float(lim.min()), float(lim.max()),
                                unit, hit, len(val)))
    return out


def tolerance(c: dict, h):
    """The guard's budget: ``tol``, or (h / timescale)^2 (h: a step, or one per sample on a non-uniform grid)."""
    tau = float(c.get("timescale", 0.0))
    return (np.asarray(h, float) / tau) ** 2 if tau > 0 else float(c.get("tol", 0.05))


def midpoint_residuals(motion: Motion, m, Q: np.ndarray, dt: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """MuJoCo's inverse dynamics on the unactuated dofs at the linear midpoint of every interval whose two
    samples carry no contact force (what the ``midpoint_dynamics`` guard bounds), relative to the weight
    (torques: weight x L); and the index i of each interval [t_i, t_{i+1}]. q' = the step over h_i, q'' the
    mean of the samples' central second differences (non-uniform ones on a non-uniform grid)."""
    import mujoco

    m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT) | int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
    d = mujoco.MjData(m)
    n = len(Q)
    G = np.nan_to_num(motion.generalized_forces(m.nv))
    busy = np.zeros(n, bool)
    for ct in motion.contacts.values():
        busy |= np.linalg.norm(np.nan_to_num(np.asarray(ct.force, float)), axis=1) > 0
    driven = {int(m.jnt_dofadr[m.actuator_trnid[a, 0]]) for a in range(m.nu)}
    free = [k for k in range(m.nv) if k not in driven]
    mujoco.mj_kinematics(m, d)
    mujoco.mj_comPos(m, d)
    heavy = m.body_mass[1:] > 0
    L = max(float(np.max(np.linalg.norm(d.xipos[1:][heavy] - d.subtree_com[0], axis=1), initial=0.0)), 1e-3)
    weight = float(mujoco.mj_getTotalmass(m)) * float(np.linalg.norm(m.opt.gravity))
    jt = m.jnt_type[m.dof_jntid]
    lin = (jt == mujoco.mjtJoint.mjJNT_SLIDE) | ((jt == mujoco.mjtJoint.mjJNT_FREE) &
                                                 (np.arange(m.nv) - m.jnt_dofadr[m.dof_jntid] < 3))
    scale = np.where(lin, weight, weight * L)[free]
    step = np.zeros((n - 1, m.nv))
    for i in range(n - 1):
        mujoco.mj_differentiatePos(m, step[i], 1.0, Q[i], Q[i + 1])
    out, at = [], []
    for i in range(1, n - 2):
        if busy[i] or busy[i + 1] or not free:
            continue
        a = 0.5 * (central(step[i - 1], step[i], dt[i - 1], dt[i])[1]
                   + central(step[i], step[i + 1], dt[i], dt[i + 1])[1])
        d.qpos[:] = Q[i]
        mujoco.mj_integratePos(m, d.qpos, step[i], 0.5)
        d.qvel[:], d.qacc[:] = step[i] / dt[i], a
        mujoco.mj_inverse(m, d)
        out.append(float(np.max(np.abs((d.qfrc_inverse - 0.5 * (G[i] + G[i + 1]))[free]) / scale)))
        at.append(i)
    return np.asarray(out), np.asarray(at, int)
