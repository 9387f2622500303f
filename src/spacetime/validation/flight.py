"""Between the samples in flight: the net force a spline through q needs on the unactuated dofs."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..motion import Motion, spacings
from .common import central, model_of


# -- between samples ---------------------------------------------------------------------------------------------
# The checks above evaluate MuJoCo at the samples with the same central differences the transcription uses, so
# a motion that satisfies the discrete dynamics passes them however coarse the grid. An optimizer can exploit
# that: in flight, fast sample-to-sample joint motion (a light limb whipping between its joint limits in a
# few steps) produces a discrete trajectory whose continuous counterpart needs a large net force on the root.
# The check below reconstructs q(t) between the samples with a cubic spline -- a different, smoother
# approximation than the three-point differences -- and asks MuJoCo what force the root would need at the
# middle of every flight interval. For a resolved motion the answer is small and shrinks as O(h^2); for an
# under-resolved one it stays a sizeable fraction of the figure's weight.

#: Root force between samples, relative to the figure's weight, above which a motion is reported
#: under-resolved (a warning): well above what resolved motions give (the force shrinks as O(h^2); measured
#: values in docs/articulated.md, "Between samples") and well below what an under-resolved whip needs.
FLIGHT_WARN = 0.1
#: ... and above which it is an error (``spacetime validate`` exits 4): the "flight" then needs ten times the
#: figure's weight of force from nowhere, i.e. it is not a flight at all between the samples.
FLIGHT_FAIL = 10.0


@dataclass
class FlightReport:
    """Under-resolution check in flight (no contact force active). Forces in N, torques in N m."""
    intervals: int                 # flight intervals checked (both end samples free of contact force)
    weight: float                  # m g of the whole figure (N)
    gravity: float                 # |g| (m/s^2)
    length: float                  # characteristic size L (m): torques are compared with m g L
    max_force: float               # worst |net force| on unactuated translational dofs at interval midpoints
    max_torque: float              # worst |net torque| on unactuated rotational dofs there
    max_rel: float                 # worst over intervals of max(force / (m g), torque / (m g L))
    worst_time: float              # midpoint time of the worst interval
    com_samples: int               # flight samples where the COM acceleration was differenced
    com_error: float               # worst |COM second difference - gravity| at flight samples (m/s^2), along
                                   # the directions the world does not hold (none: com_samples = 0)
    com_worst_time: float
    midpoint_rel: np.ndarray = None  # [intervals] relative root residual per interval (for plots/tests)
    midpoint_times: np.ndarray = None  # [intervals] their midpoint times
    midpoint_index: np.ndarray = None  # [intervals] i of each interval [t_i, t_{i+1}]

    @property
    def flagged(self) -> int:
        """Flight intervals whose midpoint needs more than FLIGHT_WARN x weight."""
        return int(np.sum(self.midpoint_rel > FLIGHT_WARN)) if self.midpoint_rel is not None else 0

    def flagged_spans(self, h: float | None = None) -> list[tuple[float, float]]:
        """Time spans [first, last midpoint] of consecutive flagged intervals: adjacent intervals (any grid),
        or, given the sample spacing h of a uniform grid, midpoints less than 1.5 h apart."""
        if self.midpoint_rel is None:
            return []
        out: list[tuple[float, float]] = []
        flagged = self.midpoint_rel > FLIGHT_WARN
        index = self.midpoint_index if self.midpoint_index is not None and h is None \
            else np.arange(len(flagged))
        last = -2
        for tm, i in zip(self.midpoint_times[flagged], index[flagged]):
            if out and ((tm - out[-1][1] < 1.5 * h) if h is not None else i == last + 1):
                out[-1] = (out[-1][0], float(tm))
            else:
                out.append((float(tm), float(tm)))
            last = i
        return out

    @property
    def verdict(self) -> str:
        """'ok', 'under-resolved' (warning) or 'unphysical' (error), from ``max_rel``."""
        if self.max_rel > FLIGHT_FAIL:
            return "unphysical"
        return "under-resolved" if self.max_rel > FLIGHT_WARN else "ok"


def _flight_mask(motion: Motion, weight: float) -> np.ndarray:
    """Samples where no contact force acts (ends, which carry no force, take their neighbour's status)."""
    n = len(motion.times)
    busy = np.zeros(n, bool)
    for ct in motion.contacts.values():
        F = np.asarray(ct.force, float)
        mag = np.linalg.norm(F, axis=1)
        on = mag > 1e-3 * weight        # a force this small is noise, not a contact that carries the figure
        unknown = np.isnan(mag)
        if n > 1:
            on[0] = on[1] if unknown[0] else on[0]
            on[-1] = on[-2] if unknown[-1] else on[-1]
        busy |= on
    return ~busy


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """Maximal [a, b] index runs where mask is true."""
    out, a = [], None
    for i, v in enumerate(mask):
        if v and a is None:
            a = i
        if not v and a is not None:
            out.append((a, i - 1))
            a = None
    if a is not None:
        out.append((a, len(mask) - 1))
    return out


def flight_check(motion: Motion, m=None) -> FlightReport:
    """Net force on the unactuated dofs at the middle of every flight interval, from a spline through q.

    A flight phase is a maximal run of samples with no contact force. The spline uses only the phase's own
    samples: at a contact switch the true acceleration jumps (the floor lets go), which no C2 curve -- and
    no three-point difference straddling it -- represents, so those stencils are not evidence either way.
    For each interval [t_i, t_{i+1}] inside a phase, the phase's samples are mapped to MuJoCo's tangent space at q_i
    (``mj_differentiatePos``: exact for hinges and slides, the rotation vector for ball/free quaternions),
    a not-a-knot cubic spline is fitted per coordinate, and q(t) = q_i (+) spline(t) (``mj_integratePos``).
    q, q', q'' at the midpoint come from that curve (derivatives by a tiny central difference on the manifold,
    so quaternions need no special formulas), then ``mj_inverse`` (contacts and constraints off) gives the
    generalized force the continuous motion needs; on unactuated dofs in flight the answer should be zero.
    The COM error uses MuJoCo's whole-figure COM (``subtree_com`` of the world) at flight samples whose
    neighbours are in flight too: its second difference (c_{i-1} - 2 c_i + c_{i+1}) / h^2 (on a non-uniform
    grid the Newtonian rows' a_i, ``central``) against gravity.
    """
    import mujoco
    from scipy.interpolate import CubicSpline

    m = model_of(motion) if m is None else m
    m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT) | int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
    d = mujoco.MjData(m)
    Q = np.asarray(motion.q, float)
    t = np.asarray(motion.times, float)
    n = len(t)
    dt = spacings(t)
    G = motion.generalized_forces(m.nv)
    g = float(np.linalg.norm(m.opt.gravity))
    mass = float(mujoco.mj_getTotalmass(m))
    weight = mass * g
    actuated = np.zeros(m.nv, bool)
    for a in range(m.nu):
        if m.actuator_trntype[a] == mujoco.mjtTrn.mjTRN_JOINT:
            actuated[m.jnt_dofadr[m.actuator_trnid[a, 0]]] = True
    jt = m.jnt_type[m.dof_jntid]
    translational = (jt == mujoco.mjtJoint.mjJNT_SLIDE) | (
        (jt == mujoco.mjtJoint.mjJNT_FREE) & (np.arange(m.nv) - m.jnt_dofadr[m.dof_jntid] < 3))
    free_dofs = np.flatnonzero(~actuated)
    # Characteristic size: the farthest body centre of mass from the figure's, over the motion's samples.
    length = 0.0
    com = np.zeros((n, 3))
    for i in range(n):
        d.qpos[:] = Q[i]
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        com[i] = d.subtree_com[0]
        heavy = m.body_mass[1:] > 0
        if heavy.any():
            length = max(length, float(np.max(np.linalg.norm(d.xipos[1:][heavy] - com[i], axis=1))))
    length = max(length, 1e-3)

    fly = _flight_mask(motion, weight)
    # The COM is ballistic only along directions the world does not hold: unactuated slides of bodies hung
    # on the world (their axes, world = body frame for an unrotated root) or a free joint. A cart-pole's
    # cart (actuated) or an acrobot's pin (no slide) leave none, and the COM check is skipped.
    axes = []
    for j in range(m.njnt):
        dof = m.jnt_dofadr[j]
        if m.body_parentid[m.jnt_bodyid[j]] != 0 or actuated[dof]:
            continue
        if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE:
            axes += [np.eye(3)[k] for k in range(3)]
        elif m.jnt_type[j] == mujoco.mjtJoint.mjJNT_SLIDE:
            R = np.zeros(9)
            mujoco.mju_quat2Mat(R, m.body_quat[m.jnt_bodyid[j]])
            axes.append(R.reshape(3, 3) @ m.jnt_axis[j])
    P = np.zeros((3, 3))
    if axes:
        U, S, _ = np.linalg.svd(np.array(axes).T, full_matrices=False)
        U = U[:, S > 1e-9]
        P = U @ U.T                                    # projector onto the free translation directions
    # COM second difference at flight samples (both neighbours exist), against gravity, along those.
    com_err, com_t, com_k = 0.0, float("nan"), 0
    for i in range(1, n - 1):
        if axes and fly[i - 1] and fly[i] and fly[i + 1]:
            a = central(com[i] - com[i - 1], com[i + 1] - com[i], dt[i - 1], dt[i])[1]
            e = float(np.linalg.norm(P @ (a - m.opt.gravity)))
            com_k += 1
            if e > com_err:
                com_err, com_t = e, float(t[i])

    dq, v, vm, vp = (np.zeros(m.nv) for _ in range(4))
    qm, q0, qp = (np.zeros(m.nq) for _ in range(3))
    rel, mids, index, worst_f, worst_tq, worst_t = [], [], [], 0.0, 0.0, float("nan")
    for a, b in _runs(fly):
        if b <= a:
            continue
        ks = np.arange(a, b + 1)
        for i in range(a, b):
            D = np.zeros((len(ks), m.nv))
            for r, k in enumerate(ks):
                mujoco.mj_differentiatePos(m, D[r], 1.0, Q[i], Q[k])
            spline = CubicSpline(t[ks], D, axis=0, bc_type="not-a-knot" if len(ks) >= 4 else "natural")
            tm = 0.5 * (t[i] + t[i + 1])
            eps = 1e-3 * dt[i]
            for tt, out in ((tm - eps, qm), (tm, q0), (tm + eps, qp)):
                out[:] = Q[i]
                mujoco.mj_integratePos(m, out, spline(tt), 1.0)
            mujoco.mj_differentiatePos(m, vp, 1.0, q0, qp)
            mujoco.mj_differentiatePos(m, vm, 1.0, q0, qm)
            d.qpos[:] = q0
            d.qvel[:] = (vp - vm) / (2 * eps)
            d.qacc[:] = (vp + vm) / eps**2
            mujoco.mj_inverse(m, d)
            applied = np.nan_to_num(0.5 * (G[i] + G[i + 1]))   # actuation, interpolated (zero on free dofs)
            gap = (d.qfrc_inverse - applied)[free_dofs]
            tr = translational[free_dofs]
            f = float(np.max(np.abs(gap[tr]))) if tr.any() else 0.0
            tq = float(np.max(np.abs(gap[~tr]))) if (~tr).any() else 0.0
            r_ = max(f / weight, tq / (weight * length))
            rel.append(r_)
            mids.append(tm)
            index.append(i)
            worst_f, worst_tq = max(worst_f, f), max(worst_tq, tq)
            if r_ >= max(rel):
                worst_t = tm
    rel = np.asarray(rel)
    return FlightReport(len(rel), weight, g, length, worst_f, worst_tq, float(rel.max()) if len(rel) else 0.0,
                        worst_t, com_k, com_err, com_t, rel, np.asarray(mids), np.asarray(index, int))
