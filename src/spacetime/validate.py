"""Check a solved articulated motion with MuJoCo, independently of Spacetime's own dynamics.

Reads only a ``Motion`` (motion.json) and the MJCF model it names; never imports the solver or CasADi.
Every check reads the motion's own ``times``: on a non-uniform grid the differences are the Newtonian
rows' non-uniform ones (``central``), replays and interpolation follow the sample times, and each interval
gets its own substeps; a grid uniform to rounding reads exactly as before (``spacings``).

- ``inverse_check``: at every interior sample, MuJoCo's inverse dynamics (``mj_inverse`` with contacts and
  constraints off, so passive forces are MuJoCo's) of (q, q', q'') -- the velocities and accelerations
  from central differences on the samples, rotations differenced with MuJoCo's own ``mj_differentiatePos``
  -- against what the motion says acts on the figure: actuator generalized forces plus J^T F of every
  contact force (MuJoCo's ``mj_jac``). The gap on unactuated dofs is the "net force from nowhere".
  A motion solved with ``discretization = "variational"`` is checked against its own discrete
  Euler-Lagrange rows instead, rebuilt from MuJoCo's mass matrix and ``mj_inverse`` (``_variational_rows``).
- ``replay``: forward simulation (``mj_step``, RK4, small timestep) of the motion's controls, linearly
  interpolated between samples, from the state at the first sample the dynamics govern; reports the drift
  from the planned trajectory and the final state error. Meaningful for contact-free motions.
- ``closed_loop``: the same forward simulation with time-varying LQR feedback around the planned states
  (gains from MuJoCo's own linearization, ``mjd_transitionFD``): the final error and how large the
  correction had to be relative to the feedforward, plus the open-loop amplification |Phi(T, 0)| that says
  whether the open-loop replay can be a verdict at all (an unstable swing-up: it cannot).
- ``flight_replays``: ``closed_loop`` over every flight phase of a motion with contacts.
- ``energy_balance``: the discrete work-energy balance on the samples (energy from nowhere, and where).
- ``flight_check``: between the samples. A cubic spline through q in each flight phase (no contact force),
  mj_inverse at every interval's midpoint: the net force the continuous motion needs on the unactuated
  dofs (the root), relative to the figure's weight, plus the COM's second difference against gravity.
  The checks above use the transcription's own differences and cannot see a motion that exploits the
  grid; this one can (see FLIGHT_WARN / FLIGHT_FAIL).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .motion import Motion, spacings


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
    from .character.multibody import compile_mjcf

    path = Path(motion.extra["model"])
    if not path.is_absolute():
        root = Path(base) if base is not None else Path(motion.extra.get("scene_file", ".")).parent
        path = root / path
    strip = motion.scene.get("character", {}).get("strip", []) if isinstance(motion.scene, dict) else []
    return compile_mjcf(path, tuple(strip))


def central(dm, dp, hm: float, hp: float):
    """Velocity and acceleration at sample i from the steps dm = q_i - q_{i-1} over h- = t_i - t_{i-1} and
    dp = q_{i+1} - q_i over h+ (tangent space: ``mj_differentiatePos``), second order on any grid -- the
    differences of the Newtonian rows:

        v = (h-^2 dp + h+^2 dm) / (h- h+ (h- + h+)),   a = 2 (dp / h+ - dm / h-) / (h- + h+).

    Written as the uniform (dp + dm) / 2h and (dp - dm) / h^2 plus terms in (h- - h+), so that on equal
    steps they are those to the last bit."""
    s = hm + hp
    v = (dp + dm) / s + (hm - hp) / s * (dp / hp - dm / hm)
    a = (dp - dm) / (hm * hp) + (hm - hp) * (dp + dm) / (hm * hp * s)
    return v, a


def one_sided(d1, d2, h1: float, h2: float):
    """Second-order one-sided velocity at sample 0 from d1 = q_1 - q_0 and d2 = q_2 - q_0 (both in the
    tangent space at q_0), h1 = t_1 - t_0, h2 = t_2 - t_1: (H^2 d1 - h1^2 d2) / (h1 h2 H), H = h1 + h2;
    on equal steps exactly the uniform (4 d1 - d2) / 2h."""
    H = h1 + h2
    return (4 * d1 - d2) / (2 * h1) + (h1 - h2) / (h1 * h2) * (d1 - (h2 + 2 * h1) / (2 * H) * d2)


def _differences(m, Q: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    import mujoco

    n = Q.shape[0]
    dt = spacings(t)
    V = np.zeros((n - 2, m.nv))
    A = np.zeros((n - 2, m.nv))
    dp, dm = np.zeros(m.nv), np.zeros(m.nv)
    for i in range(1, n - 1):
        mujoco.mj_differentiatePos(m, dp, 1.0, Q[i], Q[i + 1])
        mujoco.mj_differentiatePos(m, dm, 1.0, Q[i], Q[i - 1])
        V[i - 1], A[i - 1] = central(-dm, dp, dt[i - 1], dt[i])
    return V, A


def discretization_of(motion: Motion) -> str:
    """'central' or 'variational': how the motion's Newtonian rows read the samples (its scene says)."""
    ch = motion.scene.get("character", {}) if isinstance(motion.scene, dict) else {}
    return ch.get("discretization", "central") if isinstance(ch, dict) else "central"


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
    """MuJoCo's inverse dynamics at the samples against the motion's applied forces. A motion solved with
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
    rows = _variational_rows(m, mujoco.MjData(m), Q, t, V) \
        if discretization_of(motion) == "variational" and m.nq == m.nv and n > 2 else None
    G = np.asarray(motion.extra["generalized_forces"], float)
    contacts = [(mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, ct["body"]), np.asarray(ct["point"], float),
                 np.asarray(ct["force"], float)) for ct in motion.extra.get("contacts", {}).values()]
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


def controls(motion: Motion, m) -> np.ndarray:
    """MuJoCo ctrl on every sample [n, nu] (motors: torque / gear; muscles: the target), ends held."""
    import mujoco

    n = len(motion.times)
    C = np.zeros((n, m.nu))
    dt = spacings(motion.times)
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
        # The ends carry no force of their own: extrapolate linearly from their neighbours (in time: the
        # second term vanishes on equal steps).
        if not ok[0] and n > 3:
            C[0, a] = 2 * C[1, a] - C[2, a] + (dt[0] / dt[1] - 1) * (C[1, a] - C[2, a])
        if not ok[-1] and n > 3:
            C[-1, a] = 2 * C[-2, a] - C[-3, a] + (dt[-1] / dt[-2] - 1) * (C[-2, a] - C[-3, a])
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
    dt = spacings(t)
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
        d.qvel[:] = central(d1, d2, dt[0], dt[1])[0]
    else:
        # Second-order one-sided start velocity, as the rest terms pose it.
        mujoco.mj_differentiatePos(m, d1, 1.0, Q[0], Q[1])
        mujoco.mj_differentiatePos(m, d2, 1.0, Q[0], Q[2])
        d.qvel[:] = one_sided(d1, d2, dt[0], dt[1])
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
        v_plan = central(d1, d2, dt[n - 3], dt[n - 2])[0]
    return ReplayReport(drift, float(np.linalg.norm(dq)), float(np.linalg.norm(d.qvel - v_plan)), timestep)


# -- closed loop -------------------------------------------------------------------------------------------------
# An open-loop replay of a motion that ends balanced on an unstable equilibrium (acrobot, cart-pole upright)
# amplifies any discrepancy between the discrete dynamics and MuJoCo's continuous ones: the acrobot's
# linearized state-transition matrix along its 4 s swing-up has norm ~2e4, so an O(h^2) discretization error
# of 3e-5 lands the replay a radian away (docs/articulated.md). Practitioners validate such a motion the way a
# controller would run it: feedforward = the planned torques, plus time-varying LQR feedback around the plan.
# A physically valid plan needs only a small correction, which shrinks like the discretization error (O(h^2))
# as samples are added; a plan whose torques do not produce its motion needs a correction that does not.

#: Closed-loop replay: the feedback may add at most this fraction of the feedforward (RMS over the samples) ...
CLOSED_LOOP_MAX_CORRECTION = 0.1
#: ... and must bring the final configuration within this distance of the planned one (|dq|, rad or m).
CLOSED_LOOP_MAX_ERROR = 0.05
#: Open-loop linearized amplification |Phi(T, 0)| above which the open-loop final error is not a verdict
#: on the motion (reported, not judged): 1e-6 of discretization error would already cost 1e-4.
OPEN_LOOP_ILL_CONDITIONED = 100.0


@dataclass
class ClosedLoopReport:
    final_error: float             # |q_sim(T) - q_plan(T)| (tangent space, qpos units)
    final_velocity: float          # |v_sim(T) - v_plan(T)|
    max_drift: float               # worst |q_sim - q_plan| over the samples
    correction_rms: float          # RMS over samples and actuators of the feedback part of ctrl
    feedforward_rms: float         # RMS of the planned ctrl
    correction_max: float          # worst |feedback| on any actuator
    feedforward_max: float         # worst |planned ctrl|
    amplification: float           # |Phi(T, 0)|_2: the open-loop linearized state-transition matrix along the plan
    timestep: float                # the replay's (longest) RK4 step

    @property
    def correction_ratio(self) -> float:
        return self.correction_rms / max(self.feedforward_rms, 1e-12)

    @property
    def ok(self) -> bool:
        return self.correction_ratio <= CLOSED_LOOP_MAX_CORRECTION and self.final_error <= CLOSED_LOOP_MAX_ERROR


def plan_velocities(m, Q: np.ndarray, t: np.ndarray, half: int = 3) -> np.ndarray:
    """v on every sample from the samples alone: a not-a-knot cubic spline through the 2 half + 1 samples
    around each (fewer at the ends), in MuJoCo's tangent space at that sample (``mj_differentiatePos``, so
    quaternions are differenced on the manifold), differentiated there. More accurate than the transcription's
    central differences (O(h^2)), whose error the feedback would otherwise have to fight."""
    import mujoco
    from scipy.interpolate import CubicSpline

    n = Q.shape[0]
    V = np.zeros((n, m.nv))
    for i in range(n):
        a, b = max(0, i - half), min(n, i + half + 1)
        D = np.zeros((b - a, m.nv))
        for r, k in enumerate(range(a, b)):
            mujoco.mj_differentiatePos(m, D[r], 1.0, Q[i], Q[k])
        V[i] = CubicSpline(t[a:b], D, axis=0, bc_type="not-a-knot" if b - a >= 4 else "natural")(t[i], 1)
    return V


def closed_loop(motion: Motion, m=None, timestep: float = 1e-4, q_tol: float = 0.1, v_tol: float = 0.3,
                u_tol: float = 0.1, span: tuple[int, int] | None = None) -> ClosedLoopReport:
    """Replay the motion's controls in MuJoCo with time-varying LQR feedback around the planned states.

    Plan states x_k = (q_k, v_k) on every sample (``plan_velocities``: a local spline). MuJoCo's own linearization of one
    sample interval around each (``mjd_transitionFD``, implicit-fast Euler at <= 1 ms substeps chained over the
    interval, ctrl held at the interval's mean feedforward) gives A_k, B_k; a backward Riccati recursion with
    Bryson weights (q_tol, v_tol in qpos/qvel units, u_tol x the largest planned |ctrl| per actuator; terminal
    weight 100 x Q) gives gains K_k. Then mj_step (RK4, at most ``timestep``, a whole number of steps per interval) from x_0 with ctrl = feedforward (linear
    between samples, as ``replay``) + K_k (x_k - x(t_k)) held over [t_k, t_k+1), clipped to ctrlrange.
    ``span = (a, b)``: only samples a..b (a flight phase), as if the motion were those samples alone.
    """
    import mujoco

    m = model_of(motion) if m is None else m
    m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT) | int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT)
    t = np.asarray(motion.times, float)
    Q = np.asarray(motion.q, float)
    C = controls(motion, m)
    if span is not None:
        t, Q, C = t[span[0]:span[1] + 1], Q[span[0]:span[1] + 1], C[span[0]:span[1] + 1]
    n, nv, nu = len(t), m.nv, m.nu
    dt = spacings(t)          # each interval has its own substeps (a non-uniform grid: its own length)
    V = plan_velocities(m, Q, t)
    m.opt.integrator = int(mujoco.mjtIntegrator.mjINT_IMPLICITFAST)
    d = mujoco.MjData(m)
    As, Bs = [], []
    A, B = np.zeros((2 * nv, 2 * nv)), np.zeros((2 * nv, nu))
    phi = np.eye(2 * nv)
    for k in range(n - 1):
        nsub = max(1, int(np.ceil(dt[k] / 1e-3 - 1e-9)))
        m.opt.timestep = dt[k] / nsub
        d.qpos[:], d.qvel[:], d.ctrl[:] = Q[k], V[k], 0.5 * (C[k] + C[k + 1])
        mujoco.mjd_transitionFD(m, d, 1e-6, 1, A, B, None, None)
        Ah, Bh = np.eye(2 * nv), np.zeros((2 * nv, nu))
        for _ in range(nsub):
            Bh = A @ Bh + B
            Ah = A @ Ah
        As.append(Ah)
        Bs.append(Bh)
        phi = Ah @ phi
    u_ref = np.maximum(np.max(np.abs(C), axis=0), 1e-9)
    Qw = np.diag([1 / q_tol**2] * nv + [1 / v_tol**2] * nv)
    Rw = np.diag(1 / (u_tol * u_ref) ** 2)
    P = 100 * Qw
    K = [None] * (n - 1)
    for k in range(n - 2, -1, -1):
        A, B = As[k], Bs[k]
        K[k] = np.linalg.solve(Rw + B.T @ P @ B, B.T @ P @ A)
        P = Qw + A.T @ P @ (A - B @ K[k])
        P = 0.5 * (P + P.T)
    lo, hi = np.full(nu, -np.inf), np.full(nu, np.inf)
    lim = m.actuator_ctrllimited.astype(bool)
    lo[lim], hi[lim] = m.actuator_ctrlrange[lim, 0], m.actuator_ctrlrange[lim, 1]
    m.opt.integrator = int(mujoco.mjtIntegrator.mjINT_RK4)
    # a whole number of steps per interval, none longer than ``timestep`` (h = 6.25 ms is 62.5 steps of
    # 0.1 ms: rounding to 62 ran each interval 0.8 % short and the replay's clock ahead of the plan's)
    d = mujoco.MjData(m)
    d.qpos[:], d.qvel[:] = Q[0], V[0]
    e, dq = np.zeros(2 * nv), np.zeros(nv)
    fb, ff = [], []
    drift, substep = 0.0, 0.0
    for k in range(n - 1):
        every = max(1, int(np.ceil(dt[k] / timestep - 1e-9)))
        m.opt.timestep = dt[k] / every
        substep = max(substep, float(m.opt.timestep))
        mujoco.mj_differentiatePos(m, dq, 1.0, Q[k], d.qpos)
        e[:nv], e[nv:] = dq, d.qvel - V[k]
        drift = max(drift, float(np.max(np.abs(dq))))
        du = -K[k] @ e
        for s in range(every):
            u0 = C[k] + ((s + 0.5) / every) * (C[k + 1] - C[k])  # linear between the samples, mid-substep
            d.ctrl[:] = np.clip(u0 + du, lo, hi)
            if s == 0:
                fb.append(d.ctrl - u0)
                ff.append(u0)
            mujoco.mj_step(m, d)
    mujoco.mj_differentiatePos(m, dq, 1.0, Q[-1], d.qpos)
    drift = max(drift, float(np.max(np.abs(dq))))
    fb, ff = np.array(fb), np.array(ff)
    return ClosedLoopReport(float(np.linalg.norm(dq)), float(np.linalg.norm(d.qvel - V[-1])), drift,
                            float(np.sqrt(np.mean(fb**2))), float(np.sqrt(np.mean(ff**2))),
                            float(np.max(np.abs(fb))), float(np.max(np.abs(ff))),
                            float(np.linalg.norm(phi, 2)), substep)


#: Flight replay (closed loop over one flight phase): beyond these the "flight" is not one at all (an error,
#: ``spacetime validate`` exits 4): the feedback must supply more than the feedforward, or the figure ends
#: half a radian (or metre) away even under feedback. Between CLOSED_LOOP_* and these: a warning.
FLIGHT_REPLAY_FAIL_CORRECTION = 1.0
FLIGHT_REPLAY_FAIL_ERROR = 0.5


@dataclass
class FlightReplay:
    first: int                     # first and last sample of the flight phase
    last: int
    report: ClosedLoopReport

    @property
    def verdict(self) -> str:
        r = self.report
        if r.correction_ratio > FLIGHT_REPLAY_FAIL_CORRECTION or r.max_drift > FLIGHT_REPLAY_FAIL_ERROR:
            return "unphysical"
        return "ok" if r.ok and r.max_drift <= CLOSED_LOOP_MAX_ERROR else "under-resolved"


def flight_replays(motion: Motion, m=None, min_samples: int = 5) -> list[FlightReplay]:
    """``closed_loop`` over every flight phase (a run of samples where no contact force acts, as
    ``flight_check`` finds them) of at least ``min_samples`` samples, contacts off: MuJoCo flies the figure
    from the phase's first sample with the planned actuation plus TVLQR feedback. The root is unactuated,
    so feedback on the joints is all that can keep it on the plan: a real flight needs little, a motion that
    leans on forces the discrete dynamics invent at coarse or violent samples needs a lot."""
    import mujoco

    m0 = model_of(motion) if m is None else m
    weight = float(mujoco.mj_getTotalmass(m0)) * float(np.linalg.norm(m0.opt.gravity))
    out = []
    for a, b in _runs(_flight_mask(motion, weight)):
        if b - a + 1 >= min_samples:
            mm = _copy_model(m0)  # closed_loop changes the model's options; one compile serves every phase
            out.append(FlightReplay(a, b, closed_loop(motion, mm, span=(a, b))))
    return out


def _copy_model(m):
    import copy

    return copy.deepcopy(m)


@dataclass
class EnergyReport:
    """Discrete work-energy balance on the samples: E_k - E_1 against the work of actuators, contact forces
    and damping (trapezoid rule over each interval), with velocities by central differences. A motion that
    obeys its dynamics balances to O(h^2); what does not balance is energy from nowhere."""
    worst_step: float              # worst |dE - dW| over one interval (J)
    worst_time: float              # where (the interval's end sample)
    net: float                     # E_{n-2} - E_1 - W over the whole motion (J)
    scale: float                   # the largest |E_k - E_1| (J), for a relative reading


def energy_balance(motion: Motion, m=None) -> EnergyReport:
    import mujoco

    m = model_of(motion) if m is None else m
    m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT) | int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
    m.opt.enableflags |= int(mujoco.mjtEnableBit.mjENBL_ENERGY)
    d = mujoco.MjData(m)
    Q = np.asarray(motion.q, float)
    t = np.asarray(motion.times, float)
    n = len(t)
    dt = spacings(t)
    G = np.nan_to_num(np.asarray(motion.extra.get("generalized_forces", np.zeros((n, m.nv))), float))
    # force and point arrays once, not per sample (after Motion.load they are JSON lists)
    contacts = [(np.nan_to_num(np.asarray(ct["force"], float)), np.asarray(ct["point"], float))
                for ct in motion.extra.get("contacts", {}).values()]
    E, P = np.zeros(n), np.zeros(n)          # energy and power at the samples (velocities: ``central``)
    a, b = np.zeros(m.nv), np.zeros(m.nv)
    for k in range(1, n - 1):
        mujoco.mj_differentiatePos(m, a, 1.0, Q[k - 1], Q[k])
        mujoco.mj_differentiatePos(m, b, 1.0, Q[k], Q[k + 1])
        d.qpos[:], d.qvel[:] = Q[k], central(a, b, dt[k - 1], dt[k])[0]
        mujoco.mj_forward(m, d)
        E[k] = float(d.energy.sum())
        w = (G[k] + d.qfrc_damper) @ d.qvel
        for F, p in contacts:
            w += F[k] @ central(p[k] - p[k - 1], p[k + 1] - p[k], dt[k - 1], dt[k])[0]
        P[k] = w
    if n < 4:
        return EnergyReport(0.0, float("nan"), 0.0, 0.0)
    # the work over [t_k, t_{k+1}] by the trapezoid rule
    step = (E[2:n - 1] - E[1:n - 2]) - 0.5 * dt[1:n - 2] * (P[2:n - 1] + P[1:n - 2])
    k = int(np.argmax(np.abs(step)))
    return EnergyReport(float(abs(step[k])), float(t[k + 2]), float(step.sum()),
                        float(np.max(np.abs(E[1:n - 1] - E[1]))))


# -- between samples ---------------------------------------------------------------------------------------------
# The checks above evaluate MuJoCo at the samples with the same central differences the transcription uses, so
# a motion that satisfies the discrete dynamics passes them however coarse the grid. An optimizer can exploit
# that: in flight, fast sample-to-sample joint motion (luxo-jump's neck whipping between its limits at 41
# samples) produces a discrete trajectory whose continuous counterpart needs a large net force on the root.
# The check below reconstructs q(t) between the samples with a cubic spline -- a different, smoother
# approximation than the three-point differences -- and asks MuJoCo what force the root would need at the
# middle of every flight interval. For a resolved motion the answer is small and shrinks as O(h^2); for an
# under-resolved one it stays a sizeable fraction of the figure's weight.

#: Root force between samples, relative to the figure's weight, above which a motion is reported
#: under-resolved (a warning). Resolved motions measure ~1e-3 .. 3e-2 (luxo-jump at 161 samples: see
#: docs/articulated.md); 0.1 weight is a clear margin above that and well below what coarse cheats give.
FLIGHT_WARN = 0.1
#: ... and above which it is an error (``spacetime validate`` exits 4): the "flight" then needs ten times the
#: figure's weight of force from nowhere, i.e. it is not a flight at all between the samples. Both luxo-jump
#: solutions (41 and 161 samples) stay below it, so they validate with a warning.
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
    for ct in motion.extra.get("contacts", {}).values():
        F = np.asarray(ct["force"], float)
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
    G = np.asarray(motion.extra.get("generalized_forces", np.zeros((n, m.nv))), float)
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
