"""One-interval replays in every phase: the local error of the discretization, measured by MuJoCo.

For every interval [t_i, t_{i+1}] MuJoCo starts at the plan's state -- q_i and the velocity the
transcription's differences give there (``central`` at interior samples, ``one_sided`` at the ends), or the
velocity the motion carries as a state (``extra["velocities"]``, a collocation's) --
applies the plan's actuation (``controls``, linear between the samples, as ``replay`` does) and, where
contacts act, the plan's contact forces as external generalized forces J^T F (``mj_jac`` at the contact's
body-fixed point, the force linear between the samples; MuJoCo's own floor contacts and constraints off),
integrates to t_{i+1} with RK4 substeps of at most ``timestep``, and compares with q_{i+1} (tangent space:
``mj_differentiatePos``) and with the velocity the differences give at t_{i+1}.

None of this reads the transcription's rows: a motion that satisfies them exactly still has a local error
here, O(h^3) in position where the forces are smooth, and large where the plan changes its acceleration
faster than its steps resolve (a limb whipped in one step, a stance step MuJoCo cannot reproduce).

Errors are read in rad for rotational dofs and in units of the figure's length L for translational ones
(metres / L), so one number covers both. A motion's errors are judged per unit time: an interval of step
h_i may err by ``tolerance * h_i / T`` at most (T the motion's duration), so that the local errors over the
whole motion add up to at most ``tolerance`` (the budget a replay of the whole motion would spend), whatever
the grid. ``IntervalReport.ok(tolerance)`` and ``exceeding(tolerance)`` read it so; ``interval_errors``
returns the per-interval estimate in the same units (what the solver's error control refines against).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..motion import Motion, spacings
from .common import central, controls, model_of, one_sided

#: Default budget (rad, or m / L for translations) of local error over the whole motion: an interval of step
#: h may err by DEFAULT_TOLERANCE * h / T. The same 0.05 the closed-loop replay allows at the end of a motion.
DEFAULT_TOLERANCE = 0.05


@dataclass
class IntervalReport:
    """One-interval replays (MuJoCo, RK4) from every sample's planned state to the next sample."""
    times: np.ndarray              # [n] the motion's sample times
    error: np.ndarray              # [n-1, nv] |q_sim(t_{i+1}) - q_{i+1}| per dof (rad or m)
    velocity_error: np.ndarray     # [n-1, nv] |v_sim(t_{i+1}) - v_{i+1}| per dof (rad/s or m/s)
    scale: np.ndarray              # [nv] 1 for rotational dofs, L (m) for translational ones
    contact: np.ndarray            # [n-1] bool: a contact force acts on the interval
    dofs: list[str]                # the dofs' names
    length: float                  # the figure's length L (m)
    timestep: float                # the longest RK4 substep used

    @property
    def normalized(self) -> np.ndarray:
        """[n-1] worst error per interval over the dofs, rotations in rad and translations in m / L."""
        if not self.error.size:
            return np.zeros(len(self.error))
        return np.max(self.error / self.scale, axis=1)

    def allowed(self, tolerance: float = DEFAULT_TOLERANCE) -> np.ndarray:
        """[n-1] the error each interval may have: tolerance * h_i / T."""
        t = np.asarray(self.times, float)
        return tolerance * spacings(t) / max(t[-1] - t[0], 1e-12)

    def ratio(self, tolerance: float = DEFAULT_TOLERANCE) -> np.ndarray:
        """[n-1] each interval's normalized error over what it may have (above 1: it exceeds)."""
        return self.normalized / self.allowed(tolerance)

    def exceeding(self, tolerance: float = DEFAULT_TOLERANCE) -> np.ndarray:
        """Indices i of the intervals [t_i, t_{i+1}] whose error exceeds the tolerance."""
        return np.flatnonzero(self.ratio(tolerance) > 1.0)

    def ok(self, tolerance: float = DEFAULT_TOLERANCE) -> bool:
        return not len(self.exceeding(tolerance))

    @property
    def worst(self) -> int:
        """The interval with the largest error per unit time (its normalized error over its step)."""
        r = self.normalized / spacings(self.times) if len(self.error) else np.zeros(0)
        return int(np.argmax(r)) if len(r) else 0

    def worst_dof(self, i: int) -> str:
        return self.dofs[int(np.argmax(self.error[i] / self.scale))]

    @property
    def total(self) -> float:
        """Sum of the normalized local errors over all intervals (compare with the tolerance)."""
        return float(self.normalized.sum())


def figure_length(m, Q: np.ndarray) -> float:
    """The figure's length L (m): the farthest body centre of mass from the figure's, over the samples, and at
    least the farthest body centre of mass from its own body's frame (a single pinned link: its lever); a
    point mass (all of it at one point) has the size of its geometry, the farthest bounding sphere's reach."""
    import mujoco

    d = mujoco.MjData(m)
    heavy = m.body_mass[1:] > 0
    length = float(np.max(np.linalg.norm(m.body_ipos[1:][heavy], axis=1))) if heavy.any() else 0.0
    for q in Q:
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        if heavy.any():
            length = max(length, float(np.max(np.linalg.norm(d.xipos[1:][heavy] - d.subtree_com[0], axis=1))))
    if length < 1e-3:  # a point mass: the size of its geometry (bounding spheres), else 1 mm
        own = m.geom_bodyid > 0
        if own.any():
            length = float(np.max(m.geom_rbound[own] + np.linalg.norm(m.geom_pos[own], axis=1)))
    return max(length, 1e-3)


def _translational(m) -> np.ndarray:
    import mujoco

    jt = m.jnt_type[m.dof_jntid]
    return (jt == mujoco.mjtJoint.mjJNT_SLIDE) | (
        (jt == mujoco.mjtJoint.mjJNT_FREE) & (np.arange(m.nv) - m.jnt_dofadr[m.dof_jntid] < 3))


def _filled(F: np.ndarray, t: np.ndarray) -> np.ndarray:
    """A contact force on every sample: the ends (which carry none of their own) extrapolated linearly from
    their neighbours, as ``controls`` does; unknown interior values (none in a solved motion) as zero."""
    F = np.array(F, float)
    n = len(F)
    dt = spacings(t)
    if n > 3:
        if np.isnan(F[0]).any():
            F[0] = 2 * F[1] - F[2] + (dt[0] / dt[1] - 1) * (F[1] - F[2])
        if np.isnan(F[-1]).any():
            F[-1] = 2 * F[-2] - F[-3] + (dt[-1] / dt[-2] - 1) * (F[-2] - F[-3])
    return np.nan_to_num(F)


def plan_state_velocities(m, Q: np.ndarray, t: np.ndarray) -> np.ndarray:
    """[n, nv] the velocity on every sample as the transcription's differences read it: ``central`` at the
    interior samples, the second-order one-sided difference at the ends (forward at 0, backward at n-1)."""
    import mujoco

    n = len(t)
    dt = spacings(t)
    V = np.zeros((n, m.nv))
    a, b = np.zeros(m.nv), np.zeros(m.nv)
    for i in range(1, n - 1):
        mujoco.mj_differentiatePos(m, a, 1.0, Q[i - 1], Q[i])
        mujoco.mj_differentiatePos(m, b, 1.0, Q[i], Q[i + 1])
        V[i] = central(a, b, dt[i - 1], dt[i])[0]
    if n >= 3:
        mujoco.mj_differentiatePos(m, a, 1.0, Q[0], Q[1])
        mujoco.mj_differentiatePos(m, b, 1.0, Q[0], Q[2])
        V[0] = one_sided(a, b, dt[0], dt[1])
        mujoco.mj_differentiatePos(m, a, 1.0, Q[-1], Q[-2])
        mujoco.mj_differentiatePos(m, b, 1.0, Q[-1], Q[-3])
        V[-1] = -one_sided(a, b, dt[-1], dt[-2])
    return V


def plan_velocities(motion: Motion, m, Q: np.ndarray, t: np.ndarray) -> np.ndarray:
    """[n, nv] the plan's velocity on every sample: the motion's own velocity states when it carries them
    (``extra["velocities"]``: a collocation transcription's), else ``plan_state_velocities``."""
    V = motion.extra.get("velocities")
    if V is not None and np.shape(V) == (len(t), m.nv):
        return np.asarray(V, float)
    return plan_state_velocities(m, Q, t)


def interval_replays(motion: Motion, m=None, timestep: float = 1e-4) -> IntervalReport:
    """MuJoCo's one-interval replays of every interval of the motion (module docstring)."""
    import mujoco

    m = model_of(motion) if m is None else m
    m.opt.integrator = int(mujoco.mjtIntegrator.mjINT_RK4)
    m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT) | int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT)
    Q = np.asarray(motion.q, float)
    t = np.asarray(motion.times, float)
    n = len(t)
    dt = spacings(t)
    C = controls(motion, m)
    V = plan_velocities(motion, m, Q, t)
    weight = float(mujoco.mj_getTotalmass(m)) * float(np.linalg.norm(m.opt.gravity))
    contacts = []
    for ct in motion.contacts.values():
        b = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, ct.body)
        contacts.append((b, np.asarray(ct.point, float), _filled(ct.force, t)))
    busy = np.zeros(n - 1, bool)
    for _, _, F in contacts:
        mag = np.linalg.norm(F, axis=1)
        busy |= (mag[:-1] > 1e-3 * weight) | (mag[1:] > 1e-3 * weight)
    d = mujoco.MjData(m)
    jac = np.zeros((3, m.nv))
    dq = np.zeros(m.nv)
    E = np.zeros((max(n - 1, 0), m.nv))
    EV = np.zeros((max(n - 1, 0), m.nv))
    substep = 0.0
    every_of = [max(1, int(np.ceil(dt[i] / timestep - 1e-9))) for i in range(n - 1)]
    done = np.zeros(n - 1, bool)
    if m.na == 0:  # (activations would carry from interval to interval: those figures replay one by one)
        for k, idx in _batches(dt, every_of, busy).items():
            end = _rollout(m, d, Q[idx], V[idx], C, idx, k[0], dt[idx[0]] / k[0])
            for j, i in enumerate(idx):
                mujoco.mj_differentiatePos(m, dq, 1.0, Q[i + 1], end[j, :m.nq])
                E[i] = np.abs(dq)
                EV[i] = np.abs(end[j, m.nq:] - V[i + 1])
            substep = max(substep, dt[idx[0]] / k[0])
            done[idx] = True
    for i in range(n - 1):
        if done[i]:
            continue
        d.qpos[:], d.qvel[:] = Q[i], V[i]
        d.qfrc_applied[:] = 0.0
        local = []
        if busy[i]:
            mujoco.mj_kinematics(m, d)
            for b, p, F in contacts:
                R = d.xmat[b].reshape(3, 3)
                local.append((b, R.T @ (p[i] - d.xpos[b]), F[i], F[i + 1]))
        every = every_of[i]
        m.opt.timestep = dt[i] / every
        substep = max(substep, float(m.opt.timestep))
        for s in range(every):
            w = (s + 0.5) / every
            d.ctrl[:] = C[i] + w * (C[i + 1] - C[i])
            if local:
                mujoco.mj_kinematics(m, d)
                mujoco.mj_comPos(m, d)
                f = np.zeros(m.nv)
                for b, r, F0, F1 in local:
                    point = d.xpos[b] + d.xmat[b].reshape(3, 3) @ r
                    mujoco.mj_jac(m, d, jac, None, point, b)
                    f += jac.T @ (F0 + w * (F1 - F0))
                d.qfrc_applied[:] = f
            mujoco.mj_step(m, d)
        mujoco.mj_differentiatePos(m, dq, 1.0, Q[i + 1], d.qpos)
        E[i] = np.abs(dq)
        EV[i] = np.abs(d.qvel - V[i + 1])
    tr = _translational(m)
    length = figure_length(m, Q)
    scale = np.where(tr, length, 1.0)
    names = list(motion.dofs) if len(motion.dofs) == m.nv else [_dof_name(m, k) for k in range(m.nv)]
    return IntervalReport(t, E, EV, scale, busy, names, length, substep)


def _batches(dt: np.ndarray, every_of: list[int], busy: np.ndarray) -> dict[tuple[int, float], np.ndarray]:
    """The contact-free intervals grouped by (substeps, step to 1e-12 s): each group one batched rollout."""
    groups: dict[tuple[int, float], list[int]] = {}
    for i, k in enumerate(every_of):
        if not busy[i]:
            groups.setdefault((k, round(float(dt[i]) / k, 12)), []).append(i)
    return {k: np.array(v) for k, v in groups.items()}


def _rollout(m, d, Q0: np.ndarray, V0: np.ndarray, C: np.ndarray, idx: np.ndarray, every: int,
             step: float) -> np.ndarray:
    """[len(idx), nq + nv] MuJoCo's state after ``every`` RK4 steps of ``step`` from each (Q0, V0), the
    control of interval i linear from C[i] to C[i+1], held at each step's midpoint (what the one-by-one
    replay does), in one ``mujoco.rollout`` call."""
    import mujoco
    from mujoco import rollout

    m.opt.timestep = step
    spec = int(mujoco.mjtState.mjSTATE_FULLPHYSICS)
    size = mujoco.mj_stateSize(m, spec)
    x0 = np.zeros((len(idx), size))
    d.qfrc_applied[:] = 0.0
    for j, i in enumerate(idx):
        d.time = 0.0
        d.qpos[:], d.qvel[:] = Q0[j], V0[j]
        mujoco.mj_getState(m, d, x0[j], spec)
    w = (np.arange(every) + 0.5) / every
    ctrl = C[idx][:, None, :] + w[None, :, None] * (C[idx + 1] - C[idx])[:, None, :]
    state, _ = rollout.rollout(m, d, x0, ctrl, nstep=every)
    return state[:, -1, 1:1 + m.nq + m.nv]


def _dof_name(m, k: int) -> str:
    """MuJoCo's name of velocity dof k: its joint's, with the index inside a ball or free joint."""
    import mujoco

    j = int(m.dof_jntid[k])
    name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, j) or f"joint{j}"
    width = {int(mujoco.mjtJoint.mjJNT_FREE): 6, int(mujoco.mjtJoint.mjJNT_BALL): 3}.get(int(m.jnt_type[j]), 1)
    return name if width == 1 else f"{name}[{k - int(m.jnt_dofadr[j])}]"


def interval_errors(motion: Motion, m=None, timestep: float = 1e-4) -> np.ndarray:
    """[n-1] the local error estimate of every interval [t_i, t_{i+1}] (rad, translations in m / L): the
    worst dof of its one-interval replay (``interval_replays``)."""
    return interval_replays(motion, m, timestep).normalized
