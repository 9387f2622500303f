"""The articulated examples written by hand, as the peers would, and an independent checker.

Every peer solves the *same* NLP as Spacetime on the same samples: unknowns q_0..q_{n-1} and the forces on
the interior samples; the central-difference Newtonian constraint h^2 r(q_{i-1}, q_i, q_{i+1}, u_i) = 0;
the same boundary poses, rest conditions (contact-free: Newton on the end samples with a mirrored ghost
neighbour and extrapolated forces, trapezoid effort; with contacts: second-order one-sided differences), joint and torque bounds, contact rows and
effort h sum |u|^2; the same initial guess (computed once, outside the timings) and the same IPOPT
tolerances.

  opti   CasADi Opti + IPOPT (MUMPS), written as an expert writes it: whole-matrix slices, the per-sample
         dynamics one CasADi Function mapped over time (Spacetime's residual Function, so the NLPs are
         identical: the comparison measures the transcription and the solver plumbing, not the physics),
         ``expand`` on (faster for SX stage functions), bounds as ``subject_to`` rows (as Opti is used).
  slsqp  scipy SLSQP with exact dense gradients and Jacobians of the same f and g (CasADi Functions),
         skipped above SLSQP_MAX_UNKNOWNS unknowns (stated limit: one solve takes minutes beyond).

``check`` recomputes the largest constraint violation of a returned trajectory with MuJoCo and numpy only
(inverse dynamics ``mj_inverse``, point Jacobians ``mj_jac``, kinematics ``mj_kinematics``), independently
of both codes: dynamics in N (N m), positions in m, velocities in m/s, bounds in their units.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

import casadi as ca
import numpy as np

from spacetime.io.scene import load_scene
from spacetime.terms.articulated import NoPenetration
from spacetime.transcription.nlp import transcribe

ROOT = Path(__file__).resolve().parents[1] / "examples"
SLSQP_MAX_UNKNOWNS = 160  # cart-pole and acrobot up to 50 intervals; 301 unknowns take minutes
IPOPT = {"tol": 1e-8, "constr_viol_tol": 1e-8, "max_iter": 1000, "print_level": 0, "sb": "yes"}
_EPS = 1e-9


@dataclass
class ContactSpec:
    channel: int        # column of the contact force in U (x, y, z follow)
    body: str
    point: tuple
    mu: float
    on: list            # samples of the phase


@dataclass
class Spec:
    """What the hand-written version knows about a problem (read off the scene file once)."""

    name: str
    n: int
    h: float
    nq: int
    nu: int
    q_start: np.ndarray
    q_end: np.ndarray
    q_bounds: list      # (row, lo, hi) on every sample
    u_bounds: list      # (column, lo, hi) on every interior sample
    effort_cols: list
    contacts: list = field(default_factory=list)
    above: list = field(default_factory=list)   # (body, point): z >= 0 on every sample
    planar: bool = True
    gear: dict = field(default_factory=dict)     # U column -> MuJoCo dof index (motors)
    model_path: str = ""
    problem: object = None
    physics: object = None    # () -> (Spacetime's per-sample residual Function, (body, point) -> point Function)
    unused: object = None
    Q0: np.ndarray | None = None
    U0: np.ndarray | None = None


def spec_of(example: str, samples: int) -> Spec:
    sc = load_scene(ROOT / f"{example}.toml")
    p = sc.problem.with_samples(samples)
    tr = transcribe(p)
    c, model = p.character, tr.model
    n, h = p.samples, p.h
    x0 = tr.initial_guess()
    Q0, U0 = x0[tr.q_idx], x0[tr.u_idx]
    goals = {g.name: g for g in p.goals}
    pose = [g for g in p.goals if type(g).__name__ == "Pose"]
    starts = [g for g in pose if g.when.time(p.duration) == 0.0]
    ends = [g for g in pose if g.when.time(p.duration) == p.duration]
    limits = any(type(g).__name__ == "JointLimits" for g in p.goals)
    q_bounds = [(j.qadr, *j.range) for j in c.joints
                if limits and j.range is not None and j.type in ("hinge", "slide")]
    off, u_bounds, gear = 0, [], {}
    for ch in model.channels:
        if ch.name in {a.name for a in c.motors}:
            a = next(a for a in c.motors if a.name == ch.name)
            rng = a.torque_range()
            if rng is not None:
                u_bounds.append((off, *rng))
            gear[off] = c.joints[a.joint].dadr
        off += ch.dim
    contacts = []
    off = 0
    for ch in model.channels:
        if ch.name.startswith("contact:"):
            g = goals[ch.name[len("contact:"):]]
            on = [int(i) for i in np.nonzero((p.times >= g.when.t0 - _EPS) & (p.times <= g.when.t1 + _EPS))[0]]
            contacts.append(ContactSpec(off, g.body, tuple(g.point), g.mu, on))
        off += ch.dim
    above = [(g.body, tuple(g.point)) for g in p.goals if isinstance(g, NoPenetration)]

    def physics():
        """The peer's dynamics and kinematics, built afresh on every run (inside its timing, as ours are):
        a new model instance (no cached residual), its residual Function and point Functions."""
        fresh = model.with_contacts(model.contacts)
        qs = ca.SX.sym("q", c.nq)
        fns = {}

        def point_fn(body, point):
            key = (body, tuple(point))
            if key not in fns:
                fns[key] = ca.Function("pt", [qs], [fresh.point(qs, body, point)])
            return fns[key]

        return fresh.residual(h), point_fn

    return Spec(example, n, h, c.nq, model.nu, np.asarray(starts[0].value), np.asarray(ends[0].value),
                q_bounds, u_bounds, [0 + k for k in range(sum(ch.dim for ch in model.effort_channels))],
                contacts, above, c.is_planar, gear, str(c.path), p, physics, None, Q0, U0)


# -- Opti ------------------------------------------------------------------------------------------------
def opti_build(s: Spec, init: tuple[np.ndarray, np.ndarray] | None = None) -> tuple:
    o = ca.Opti()
    n, h = s.n, s.h
    residual, point_fn = s.physics()
    X = o.variable(s.nq, n)
    U = o.variable(s.nu, n - 2)
    R = residual.map(n - 2)(X[:, :-2], X[:, 1:-1], X[:, 2:], U)
    o.subject_to(h**2 * R == 0)
    o.subject_to(X[:, 0] == s.q_start)
    o.subject_to(X[:, -1] == s.q_end)
    E = U[s.effort_cols, :]
    if s.contacts:  # rest at the ends: second-order one-sided differences
        o.subject_to(-3 * X[:, 0] + 4 * X[:, 1] - X[:, 2] == 0)
        o.subject_to(3 * X[:, -1] - 4 * X[:, -2] + X[:, -3] == 0)
        cost = h * ca.sumsqr(E)
    else:  # rest as Newton on the end samples with a mirrored ghost neighbour, forces extrapolated
        u0, ue = 2 * U[:, 0] - U[:, 1], 2 * U[:, -1] - U[:, -2]
        o.subject_to(h**2 * residual(X[:, 1], X[:, 0], X[:, 1], u0) == 0)
        o.subject_to(h**2 * residual(X[:, -2], X[:, -1], X[:, -2], ue) == 0)
        cost = h * (ca.sumsqr(E) + 0.5 * ca.sumsqr(u0[s.effort_cols]) + 0.5 * ca.sumsqr(ue[s.effort_cols]))
    for r, lo, hi in s.q_bounds:
        o.subject_to(o.bounded(lo, X[r, :], hi))
    for k, lo, hi in s.u_bounds:
        o.subject_to(o.bounded(lo, U[k, :], hi))
    for ct in s.contacts:
        on = set(ct.on)
        held = sorted(on | {i - 1 for i in on if i > 0} | {i + 1 for i in on if i < n - 1})
        off = [i for i in range(n) if i not in set(held)]
        fin = [i for i in ct.on if 0 < i < n - 1]
        out = [i for i in range(1, n - 1) if i not in on]
        F = U[ct.channel:ct.channel + 3, :]
        pf = point_fn(ct.body, ct.point)
        P = pf.map(len(held))(X[:, held])
        o.subject_to(P[2, :] == 0)
        pairs = [k for k in range(1, len(held)) if held[k] == held[k - 1] + 1]
        ax = [0] if s.planar else [0, 1]
        o.subject_to(P[ax, pairs] - P[ax, [k - 1 for k in pairs]] == 0)
        Fi = F[:, [i - 1 for i in fin]]
        o.subject_to(ct.mu**2 * Fi[2, :] ** 2 - Fi[0, :] ** 2 - Fi[1, :] ** 2 >= 0)
        o.subject_to(Fi[2, :] >= 0)
        if s.planar:
            o.subject_to(Fi[1, :] == 0)
        if out:
            o.subject_to(ca.vec(F[:, [i - 1 for i in out]]) == 0)
        if off:
            o.subject_to(pf.map(len(off))(X[:, off])[2, :] >= 0)
    for body, point in s.above:
        o.subject_to(point_fn(body, point).map(n)(X)[2, :] >= 0)
    o.minimize(cost)
    Q0, U0 = init if init is not None else (s.Q0, s.U0)
    o.set_initial(X, Q0.T)
    o.set_initial(U, U0.T)
    # detect_simple_bounds: rows on a single unknown become bounds, as Spacetime poses them. Without it IPOPT
    # walks the same feasible set on another path (bounds as rows), and on the acrobot it lands in another
    # local optimum (101 samples: 101.08 vs 63.95, both feasible).
    o.solver("ipopt", {"print_time": False, "expand": True, "detect_simple_bounds": True}, dict(IPOPT))
    return o, X, U


def opti_run(s: Spec, init: tuple[np.ndarray, np.ndarray] | None = None) -> dict:
    """One Opti + IPOPT solve from the benchmark's guess, or from ``init`` = (Q [n][nq], U [n-2][nu])."""
    t0 = time.perf_counter()
    o, X, U = opti_build(s, init)
    t1 = time.perf_counter()
    try:
        sol = o.solve()
        st, val = sol.stats(), sol.value
    except RuntimeError:  # Opti raises on failure; the last iterate is in o.debug
        st, val = o.stats(), o.debug.value
    t2 = time.perf_counter()
    Q, Uv = np.atleast_2d(val(X)).reshape(s.nq, s.n).T, np.atleast_2d(val(U)).reshape(s.nu, s.n - 2).T
    cost = float(val(o.f))
    t3 = time.perf_counter()
    ipopt_s = float(st.get("t_wall_total", t2 - t1))
    return {"cost": cost, "violation": check(s, Q, Uv), "iterations": int(st.get("iter_count", -1)),
            "build_s": (t3 - t0) - ipopt_s, "solve_s": ipopt_s, "total_s": t3 - t0, "ok": bool(st.get("success")),
            "status": str(st.get("return_status"))}


# -- scipy SLSQP --------------------------------------------------------------------------------------------
def slsqp_run(s: Spec) -> dict:
    import scipy.optimize as so

    nw = s.nq * s.n + s.nu * (s.n - 2)
    if nw > SLSQP_MAX_UNKNOWNS:
        return {}
    t0 = time.perf_counter()
    o, X, U = opti_build(s)
    x, f, g = o.x, o.f, o.g
    lbg, ubg = np.asarray(ca.evalf(o.lbg)).ravel(), np.asarray(ca.evalf(o.ubg)).ravel()
    F = ca.Function("f", [x], [f, ca.gradient(f, x)]).expand()
    G = ca.Function("g", [x], [g, ca.jacobian(g, x)]).expand()
    eq = np.nonzero(lbg == ubg)[0]
    lo = np.nonzero((lbg != ubg) & np.isfinite(lbg))[0]
    hi = np.nonzero((lbg != ubg) & np.isfinite(ubg))[0]

    def gj(z):
        gv, J = G(z)
        return np.asarray(gv).ravel(), np.asarray(J.full())

    cons = [{"type": "eq", "fun": lambda z: gj(z)[0][eq] - lbg[eq], "jac": lambda z: gj(z)[1][eq]},
            {"type": "ineq", "fun": lambda z: np.r_[gj(z)[0][lo] - lbg[lo], ubg[hi] - gj(z)[0][hi]],
             "jac": lambda z: np.vstack([gj(z)[1][lo], -gj(z)[1][hi]])}]
    z0 = np.r_[s.Q0.ravel(), s.U0.ravel()]  # Opti orders x as [vec(X), vec(U)]: sample after sample
    res = so.minimize(lambda z: float(F(z)[0]), z0, jac=lambda z: np.asarray(F(z)[1]).ravel(), method="SLSQP",
                      constraints=cons, options={"maxiter": 1000, "ftol": 1e-10})
    t1 = time.perf_counter()
    Q = res.x[: s.nq * s.n].reshape(s.n, s.nq)
    Uv = res.x[s.nq * s.n:].reshape(s.n - 2, s.nu)
    return {"cost": float(res.fun), "violation": check(s, Q, Uv), "iterations": int(res.nit), "build_s": 0.0,
            "solve_s": t1 - t0, "total_s": t1 - t0, "ok": bool(res.success), "status": str(res.message)}


# -- the independent check -----------------------------------------------------------------------------------
def check(s: Spec, Q: np.ndarray, U: np.ndarray) -> float:
    """Largest violation of the problem's constraints by (Q [n, nq], U [n-2, nu]), from MuJoCo and numpy."""
    import mujoco

    m = mujoco.MjModel.from_xml_path(s.model_path)
    m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT) | int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
    d = mujoco.MjData(m)
    n, h = s.n, s.h
    worst = 0.0

    def upd(v):
        nonlocal worst
        worst = max(worst, float(np.max(np.abs(v), initial=0.0)))

    def world(body, point, i):
        d.qpos[:] = Q[i]
        mujoco.mj_kinematics(m, d)
        b = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, body)
        return d.xpos[b] + d.xmat[b].reshape(3, 3) @ np.asarray(point), b

    jacp = np.zeros((3, m.nv))
    ends = [] if s.contacts else [(0, Q[1], Q[0], Q[1], 2 * U[0] - U[1]), (n - 1, Q[-2], Q[-1], Q[-2], 2 * U[-1] - U[-2])]
    for i, qm, q, qp, u in [(i, Q[i - 1], Q[i], Q[i + 1], U[i - 1]) for i in range(1, n - 1)] + ends:
        d.qpos[:] = q
        d.qvel[:] = (qp - qm) / (2 * h)  # hinges and slides only (all three examples)
        d.qacc[:] = (qp - 2 * q + qm) / h**2
        mujoco.mj_inverse(m, d)
        applied = np.zeros(m.nv)
        for col, dof in s.gear.items():
            applied[dof] += u[col]
        for ct in s.contacts:
            p, b = world(ct.body, ct.point, i)
            mujoco.mj_jac(m, d, jacp, None, p, b)
            applied += jacp.T @ u[ct.channel:ct.channel + 3]
        upd(d.qfrc_inverse - applied)
    upd(Q[0] - s.q_start)
    upd(Q[-1] - s.q_end)
    if s.contacts:
        upd((-3 * Q[0] + 4 * Q[1] - Q[2]) / (2 * h))
        upd((3 * Q[-1] - 4 * Q[-2] + Q[-3]) / (2 * h))
    for r, lo, hi in s.q_bounds:
        upd(np.maximum(np.maximum(lo - Q[:, r], Q[:, r] - hi), 0))
    for k, lo, hi in s.u_bounds:
        upd(np.maximum(np.maximum(lo - U[:, k], U[:, k] - hi), 0))
    for ct in s.contacts:
        on = set(ct.on)
        held = sorted(on | {i - 1 for i in on if i > 0} | {i + 1 for i in on if i < n - 1})
        P = {i: world(ct.body, ct.point, i)[0] for i in range(n)}
        for i in range(n):
            upd(P[i][2]) if i in held else upd(min(P[i][2], 0.0))
            if i in held and i - 1 in held:
                upd((P[i][:2] - P[i - 1][:2]) / h)
        for i in range(1, n - 1):
            F = U[i - 1, ct.channel:ct.channel + 3]
            if i in on:
                upd(min(F[2], 0.0))
                upd(min(ct.mu * F[2] - np.hypot(F[0], F[1]), 0.0))
                if s.planar:
                    upd(F[1])
            else:
                upd(F)
    for body, point in s.above:
        upd(min(min(world(body, point, i)[0][2] for i in range(n)), 0.0))
    return worst
