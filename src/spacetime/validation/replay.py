"""Forward replays of the motion's controls in MuJoCo: open loop, closed loop (TVLQR), flight phases."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..motion import Motion, spacings
from .common import _copy_model, central, controls, model_of, one_sided, plan_velocities
from .flight import _flight_mask, _runs


@dataclass
class ReplayReport:
    max_drift: float               # worst |q_sim - q_plan| over the samples (qpos units)
    final_error: float             # |q_sim - q_plan| at the last replayed sample
    final_velocity: float          # |v_sim - v_plan| there
    timestep: float



def replay(motion: Motion, m=None, timestep: float = 1e-4, from_sample: int = 1) -> ReplayReport:
    """Forward-simulate the motion's controls in MuJoCo and compare with the planned samples.

    ``from_sample = 1`` (default) starts from the first sample that carries a Newtonian constraint, with
    its central-difference velocity, and ends at the last one (t = T - h): exactly the span the discrete
    dynamics govern, where the replay error converges at O(h^2). ``from_sample = 0`` starts from the
    first sample at rest (second-order one-sided velocity) and runs to T; the end samples carry no force of
    their own (forces there are extrapolated), so the end intervals add the extrapolation's error.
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
# An open-loop replay of a motion that ends balanced on an unstable equilibrium (an underactuated pendulum
# upright) amplifies any discrepancy between the discrete dynamics and MuJoCo's continuous ones by the norm of
# the linearized state-transition matrix Phi(T, 0) along the motion, which grows exponentially with the time
# spent near the equilibrium: an O(h^2) local error e ends the replay |Phi| e away, whatever the plan's quality
# (docs/articulated.md). Such a motion is validated the way a controller would run it: feedforward = the
# planned torques, plus time-varying LQR feedback around the plan.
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



def closed_loop(motion: Motion, m=None, timestep: float = 1e-4, q_tol: float = 0.1, v_tol: float = 0.3,
                u_tol: float = 0.1, span: tuple[int, int] | None = None) -> ClosedLoopReport:
    """Replay the motion's controls in MuJoCo with time-varying LQR feedback around the planned states.

    Plan states x_k = (q_k, v_k) on every sample (``plan_velocities``: a local spline). MuJoCo's own linearization of one
    sample interval around each (``mjd_transitionFD``, implicit-fast Euler at <= 1 ms substeps chained over the
    interval, ctrl held at the interval's mean feedforward) gives A_k, B_k; a backward Riccati recursion with
    Bryson weights (q_tol, v_tol in qpos/qvel units, u_tol x the largest planned |ctrl| per actuator; terminal
    weight 100 x Q) gives gains K_k (``tvlqr``). Then mj_step (RK4, at most ``timestep``, a whole number of steps per interval) from x_0 with ctrl = feedforward (linear
    between samples, as ``replay``) + K_k (x_k - x(t_k)) held over [t_k, t_k+1), clipped to ctrlrange (``rollout``).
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
    V = plan_velocities(m, Q, t)
    K, phi = tvlqr(m, t, Q, V, C, q_tol, v_tol, u_tol)
    r = rollout(m, t, Q, V, C, K, Q[0], V[0], timestep)
    fb, ff = r.feedback, r.feedforward
    return ClosedLoopReport(float(np.linalg.norm(r.final_dq)), float(np.linalg.norm(r.qvel - V[-1])), r.drift,
                            float(np.sqrt(np.mean(fb**2))), float(np.sqrt(np.mean(ff**2))),
                            float(np.max(np.abs(fb))), float(np.max(np.abs(ff))),
                            float(np.linalg.norm(phi, 2)), r.substep)


def tvlqr(m, t: np.ndarray, Q: np.ndarray, V: np.ndarray, C: np.ndarray, q_tol: float = 0.1, v_tol: float = 0.3,
          u_tol: float = 0.1) -> tuple[list[np.ndarray], np.ndarray]:
    """(K_k per interval, Phi(T, 0)): time-varying LQR gains around the plan (t, Q, V, C) from MuJoCo's
    linearization of each interval (``closed_loop``), and the open-loop state-transition matrix."""
    As, Bs, phi = linearize(m, t, Q, V, C)
    K, _ = riccati(As, Bs, C, q_tol, v_tol, u_tol)
    return K, phi


def linearize(m, t: np.ndarray, Q: np.ndarray, V: np.ndarray, C: np.ndarray
              ) -> tuple[list[np.ndarray], list[np.ndarray], np.ndarray]:
    """(A_k, B_k per interval, Phi(T, 0)): MuJoCo's linearization of each sample interval around the plan
    (``mjd_transitionFD``, implicit-fast Euler at <= 1 ms substeps chained, ctrl at the interval's mean)."""
    import mujoco

    n, nv, nu = len(t), m.nv, m.nu
    dt = spacings(t)          # each interval has its own substeps (a non-uniform grid: its own length)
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
    return As, Bs, phi


def riccati(As: list[np.ndarray], Bs: list[np.ndarray], C: np.ndarray, q_tol: float = 0.1, v_tol: float = 0.3,
            u_tol: float = 0.1, terminal: np.ndarray | None = None) -> tuple[list[np.ndarray], np.ndarray]:
    """(K_k, P_0): the backward Riccati recursion with Bryson weights (q_tol, v_tol in qpos/qvel units, u_tol
    x the largest planned |ctrl| per actuator) from the terminal cost-to-go ``terminal`` (default 100 x Q)."""
    nv = As[0].shape[0] // 2
    u_ref = np.maximum(np.max(np.abs(C), axis=0), 1e-9)
    Qw = np.diag([1 / q_tol**2] * nv + [1 / v_tol**2] * nv)
    Rw = np.diag(1 / (u_tol * u_ref) ** 2)
    P = 100 * Qw if terminal is None else terminal
    K = [None] * len(As)
    for k in range(len(As) - 1, -1, -1):
        A, B = As[k], Bs[k]
        K[k] = np.linalg.solve(Rw + B.T @ P @ B, B.T @ P @ A)
        P = Qw + A.T @ P @ (A - B @ K[k])
        P = 0.5 * (P + P.T)
    return K, P


@dataclass
class Rollout:
    qpos: np.ndarray               # the simulated state at T
    qvel: np.ndarray
    final_dq: np.ndarray           # q_plan(T) -> q_sim(T) in the tangent space
    drift: float                   # worst |q_sim - q_plan| over the samples
    feedback: np.ndarray           # the feedback part of ctrl at the start of every interval [n-1, nu]
    feedforward: np.ndarray        # the planned ctrl there
    substep: float                 # the longest RK4 step


def rollout(m, t: np.ndarray, Q: np.ndarray, V: np.ndarray, C: np.ndarray, K: list[np.ndarray], q0: np.ndarray,
            v0: np.ndarray, timestep: float = 1e-4) -> Rollout:
    """mj_step (RK4) from (q0, v0) over the plan with ctrl = feedforward (linear between the samples) +
    K_k (x_k - x(t_k)) held over each interval, clipped to ctrlrange (``closed_loop``)."""
    import mujoco

    n, nv, nu = len(t), m.nv, m.nu
    dt = spacings(t)
    lo, hi = np.full(nu, -np.inf), np.full(nu, np.inf)
    lim = m.actuator_ctrllimited.astype(bool)
    lo[lim], hi[lim] = m.actuator_ctrlrange[lim, 0], m.actuator_ctrlrange[lim, 1]
    m.opt.integrator = int(mujoco.mjtIntegrator.mjINT_RK4)
    # a whole number of steps per interval, none longer than ``timestep`` (h = 6.25 ms is 62.5 steps of
    # 0.1 ms: rounding to 62 ran each interval 0.8 % short and the replay's clock ahead of the plan's)
    d = mujoco.MjData(m)
    d.qpos[:], d.qvel[:] = q0, v0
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
    return Rollout(d.qpos.copy(), d.qvel.copy(), dq.copy(), drift, np.array(fb), np.array(ff), substep)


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
