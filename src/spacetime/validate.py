"""Check a solved articulated motion with MuJoCo, independently of Spacetime's own dynamics.

Reads only a ``Motion`` (motion.json) and the MJCF model it names; never imports the solver or CasADi.

- ``inverse_check``: at every interior sample, MuJoCo's inverse dynamics (``mj_inverse`` with contacts and
  constraints off, so passive forces are MuJoCo's) of (q, q', q'') -- the velocities and accelerations
  from central differences on the samples, rotations differenced with MuJoCo's own ``mj_differentiatePos``
  -- against what the motion says acts on the figure: actuator generalized forces plus J^T F of every
  contact force (MuJoCo's ``mj_jac``). The gap on unactuated dofs is the "net force from nowhere".
- ``replay``: forward simulation (``mj_step``, RK4, small timestep) of the motion's controls, linearly
  interpolated between samples, from the state at the first sample the dynamics govern; reports the drift
  from the planned trajectory and the final state error. Meaningful for contact-free motions.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .motion import Motion


@dataclass
class InverseReport:
    max_abs: float                 # worst |qfrc_inverse - applied| over samples and dofs
    max_rel: float                 # the same, relative to the largest |qfrc_inverse|
    max_unactuated: float          # worst gap on dofs no actuator drives (net force from nowhere)
    worst_time: float
    per_sample: np.ndarray         # [n-2] worst gap per interior sample


@dataclass
class ReplayReport:
    max_drift: float               # worst |q_sim - q_plan| over the samples (qpos units)
    final_error: float             # |q_sim - q_plan| at the last replayed sample
    final_velocity: float          # |v_sim - v_plan| there
    timestep: float


def model_of(motion: Motion, base: str | Path | None = None):
    """The compiled MuJoCo model a motion was solved with (``model`` relative to its scene file)."""
    import mujoco

    path = Path(motion.extra["model"])
    if not path.is_absolute():
        root = Path(base) if base is not None else Path(motion.extra.get("scene_file", ".")).parent
        path = root / path
    strip = motion.scene.get("character", {}).get("strip", []) if isinstance(motion.scene, dict) else []
    if strip:
        spec = mujoco.MjSpec.from_file(str(path))
        for t in list(spec.tendons):
            spec.delete(t)
        return spec.compile()
    return mujoco.MjModel.from_xml_path(str(path))


def _differences(m, Q: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    import mujoco

    n = Q.shape[0]
    V = np.zeros((n - 2, m.nv))
    A = np.zeros((n - 2, m.nv))
    dp, dm = np.zeros(m.nv), np.zeros(m.nv)
    for i in range(1, n - 1):
        mujoco.mj_differentiatePos(m, dp, 1.0, Q[i], Q[i + 1])
        mujoco.mj_differentiatePos(m, dm, 1.0, Q[i], Q[i - 1])
        dm_ = -dm
        V[i - 1] = (dp + dm_) / (2 * h)
        A[i - 1] = (dp - dm_) / h**2
    return V, A


def inverse_check(motion: Motion, m=None) -> InverseReport:
    import mujoco

    m = model_of(motion) if m is None else m
    m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT) | int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
    d = mujoco.MjData(m)
    Q = np.asarray(motion.q, float)
    n = Q.shape[0]
    h = float(motion.times[1] - motion.times[0])
    V, A = _differences(m, Q, h)
    G = np.asarray(motion.extra["generalized_forces"], float)
    contacts = motion.extra.get("contacts", {})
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
        for ct in contacts.values():
            b = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, ct["body"])
            p = np.asarray(ct["point"], float)[i]
            mujoco.mj_jac(m, d, jacp, None, p, b)
            applied += jacp.T @ np.asarray(ct["force"], float)[i]
        gaps[i - 1] = d.qfrc_inverse - applied
        ref_scale = max(ref_scale, float(np.max(np.abs(d.qfrc_inverse))))
    per = np.max(np.abs(gaps), axis=1) if gaps.size else np.zeros(0)
    k = int(np.argmax(per)) if len(per) else 0
    mx = float(per.max()) if len(per) else 0.0
    un = float(np.max(np.abs(gaps[:, ~actuated]))) if (~actuated).any() and gaps.size else 0.0
    return InverseReport(mx, mx / max(ref_scale, 1e-12), un, float(motion.times[k + 1]), per)


def controls(motion: Motion, m) -> np.ndarray:
    """MuJoCo ctrl on every sample [n, nu] (motors: torque / gear; muscles: the target), ends held."""
    import mujoco

    n = len(motion.times)
    C = np.zeros((n, m.nu))
    targets = motion.extra.get("muscle_targets")
    for a in range(m.nu):
        name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_ACTUATOR, a)
        if name in motion.forces:
            col = np.asarray(motion.forces[name], float)[:, 0] / m.actuator_gear[a, 0]
        elif targets is not None and name in targets["actuators"]:
            col = np.asarray(targets["values"], float)[:, targets["actuators"].index(name)]
        else:
            continue
        ok = ~np.isnan(col)
        C[:, a] = np.interp(motion.times, motion.times[ok], col[ok])
        # The ends carry no force of their own: extrapolate linearly from their neighbours.
        if not ok[0] and n > 3:
            C[0, a] = 2 * C[1, a] - C[2, a]
        if not ok[-1] and n > 3:
            C[-1, a] = 2 * C[-2, a] - C[-3, a]
    return C


def replay(motion: Motion, m=None, timestep: float = 1e-4, from_sample: int = 1) -> ReplayReport:
    """Forward-simulate the motion's controls in MuJoCo and compare with the planned samples.

    ``from_sample = 1`` (default) starts from the first sample that carries a Newtonian constraint, with
    its central-difference velocity, and ends at the last one (t = T - h): exactly the span the discrete
    dynamics govern, where the replay error converges at O(h^2). ``from_sample = 0`` starts from the
    first sample at rest (second-order one-sided velocity) and runs to T; the end samples carry no force of
    their own (forces there are extrapolated), which costs O(h) (measured on the cart-pole).
    """
    import mujoco

    m = model_of(motion) if m is None else m
    m.opt.timestep = timestep
    m.opt.integrator = int(mujoco.mjtIntegrator.mjINT_RK4)
    m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT) | int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT)
    d = mujoco.MjData(m)
    Q = np.asarray(motion.q, float)
    t = np.asarray(motion.times, float)
    h = float(t[1] - t[0])
    n = len(t)
    C = controls(motion, m)
    k0 = 1 if from_sample >= 1 else 0
    k1 = n - 2 if k0 == 1 else n - 1
    d.qpos[:] = Q[k0]
    d1, d2 = np.zeros(m.nv), np.zeros(m.nv)
    if k0 == 1:
        mujoco.mj_differentiatePos(m, d1, 1.0, Q[0], Q[1])
        mujoco.mj_differentiatePos(m, d2, 1.0, Q[1], Q[2])
        # central difference at sample 1 (as the dynamics see it): (q2 - q0) / 2h through q1
        d.qvel[:] = (d1 + d2) / (2 * h)
    else:
        # Second-order one-sided start velocity, as the rest terms pose it.
        mujoco.mj_differentiatePos(m, d1, 1.0, Q[0], Q[1])
        mujoco.mj_differentiatePos(m, d2, 1.0, Q[0], Q[2])
        d.qvel[:] = (4 * d1 - d2) / (2 * h)
    drift = 0.0
    k = k0
    steps = int(round((t[k1] - t[k0]) / timestep))
    dq = np.zeros(m.nv)
    for s in range(steps + 1):
        ts = t[k0] + s * timestep
        while k <= k1 and t[k] <= ts + 1e-12:
            mujoco.mj_differentiatePos(m, dq, 1.0, Q[k], d.qpos)
            drift = max(drift, float(np.max(np.abs(dq))))
            k += 1
        if s == steps:
            break
        d.ctrl[:] = [np.interp(ts + 0.5 * timestep, t, C[:, a]) for a in range(m.nu)]
        mujoco.mj_step(m, d)
    mujoco.mj_differentiatePos(m, dq, 1.0, Q[k1], d.qpos)
    v_plan = np.zeros(m.nv)
    if k1 == n - 2:
        mujoco.mj_differentiatePos(m, d1, 1.0, Q[n - 3], Q[n - 2])
        mujoco.mj_differentiatePos(m, d2, 1.0, Q[n - 2], Q[n - 1])
        v_plan = (d1 + d2) / (2 * h)
    return ReplayReport(drift, float(np.linalg.norm(dq)), float(np.linalg.norm(d.qvel - v_plan)), timestep)
