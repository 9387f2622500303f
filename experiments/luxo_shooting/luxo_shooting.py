"""Luxo jump by multiple shooting: does a transcription whose interval map is an accurate integrator fly?

The hypothesis (docs/journal/articulated-experiments-2026.md): central-difference (and variational) rows at 41
samples let the optimizer hide a violent transient between two samples; a transcription that *integrates*
the dynamics over each interval cannot harvest energy from the discretization.

Transcription (built here with CasADi, same scene goals as examples/luxo-jump.toml):
- unknowns: the state (q, v) at every sample (and, lifted, at every substep node), the three joint
  torques at every sample (linear between the samples: what ``spacetime validate``'s replays feed MuJoCo,
  ``validate.controls``), and floor forces (F_x, F_z of the base's two points) where the floor holds it;
- ``--form rk4``: every interval integrated by RK4 with ``--substeps`` steps, forward dynamics
  a = M(q)^-1 (tau - f(q, v, 0)) with M = df/da of ``inverse_function()``; lifted (default: a state node
  per substep, one RK4 step per constraint; ``--no-lift``: one constraint per interval, the same solution);
- ``--form collocation`` (default, it converges from the straight line with ``--distances``): q, v, a at
  every substep node, the inverse-dynamics rows f(q, v, a) = B tau + J^T F there, and per substep the
  update exact for an acceleration linear in the substep (second order);
- contact phases (both base points held: the planar root x, z, pitch is fixed): the arm is integrated with
  the root held, root velocity zero, and the floor force an unknown fixed by the root rows
  f_root(q, v, a) = (J^T F)_root (4 unknowns, 3 rows), F_z >= 0, |F_x| <= mu F_z. The take-off leaves with
  the state the base has (continuous); the landing is a soft touchdown: the base on the floor at rest at
  the first landing sample (a plastic impact would put an impulse in the motion that neither motion.json
  nor validate's samples can represent);
- the other goals as in the scene: start / landing poses, rest at both ends (v = 0), joint limits and the
  head above the floor on every state node (the base points above it in flight), torque limits; effort =
  the integral of the piecewise-linear torques squared (also reported as h sum tau_k^2 over 1..n-2, the
  central transcription's effort).

Writes a spacetime motion directory (motion.json through spacetime's Motion and io, with the state's own
``velocity``; plot, report) and prints validate's checks plus a MuJoCo replay of every interval from the
motion's own state. The measured table is in docs/journal/articulated-experiments-2026.md. Usage:

    PYTHONPATH=src python experiments/luxo_shooting/luxo_shooting.py --form collocation --substeps 4 \
        --distances 0,0.1,0.2,0.3,0.35,0.4,0.45,0.5 --out OUT      # OUT/distance-X per step
    PYTHONPATH=src python experiments/luxo_shooting/luxo_shooting.py --form rk4 --substeps 4 --init OUT/distance-0.45 --out OUT/rk4
    PYTHONPATH=src python experiments/luxo_shooting/luxo_shooting.py --refine OUT/rk4 --substeps 4 --out OUT/fine
    spacetime validate OUT/rk4
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import casadi as ca
import numpy as np

EXPAND = False
ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "src"))

from spacetime.io.report import write_outputs  # noqa: E402
from spacetime.io.scene import attach_scene, load_scene  # noqa: E402
from spacetime.motion import Articulated, Motion, SolverInfo, Violation  # noqa: E402
from spacetime.terms.articulated import Contact, NoPenetration, Pose  # noqa: E402
from spacetime.terms.timing import samples_in  # noqa: E402
from spacetime.transcription.multibody import CONTACT_PREFIX, ContactPoint, MultibodyModel  # noqa: E402




def _adder(g_list: list, lbg: list, ubg: list, gnames: list):
    """add(expr, lo, hi, name): a named block of constraint rows, appended to the four lists."""
    def add(expr, lo, hi, name):
        expr = ca.vec(expr)
        g_list.append(expr)
        lbg.extend(np.broadcast_to(lo, expr.shape[0]).tolist())
        ubg.extend(np.broadcast_to(hi, expr.shape[0]).tolist())
        gnames.extend([name] * expr.shape[0])
    return add


def _indexers(off: dict, nv: int, na: int, nF: int):
    """Where state row ``row`` of node ``node``, torque ``row`` of sample ``k`` and force ``row`` of column
    ``col`` sit in the unknowns (the state nodes first, then the torques, then the forces at ``off``)."""
    return (lambda row, node: node * 2 * nv + row, lambda row, k: off["U"] + k * na + row,
            lambda row, col: off["F"] + col * nF + row)


def _fixed_root(p, c, root: list[int], n: int) -> np.ndarray:
    """Samples (the ends) where a pose fixes every root coordinate."""
    T, fixed = p.duration, np.zeros(n, bool)
    for g in p.goals:
        if isinstance(g, Pose):
            rows = [c.dof_index(d) for d in g.dofs] if g.dofs else list(range(c.nq))
            if set(root) <= set(rows):
                fixed[0 if g.when.time(T) < T / 2 else n - 1] = True
    return fixed


def _floor_rows(add, g, zs, runs, fixed_root: np.ndarray, L: int, node_on: np.ndarray) -> None:
    """A contact point's heights ``zs`` (one per node): on the floor at the first sample of each phase (the
    held rows carry it through the phase), except where a pose already fixes the root inside the phase (a
    row on fixed unknowns, or a dependent one, makes the constraint Jacobian rank-deficient); above it at
    the nodes of no held interval."""
    held_k = [a_ * L for a_, b_ in runs if not any(fixed_root[k] for k in range(a_, b_ + 1))]
    if held_k:
        add(zs[:, held_k] - g.height, 0, 0, f"{g.name} (on floor)")
    flight_k = [i_ for i_ in range(len(node_on)) if not node_on[i_]]
    if flight_k:
        add(zs[:, flight_k] - g.height, 0, np.inf, f"{g.name} (above floor)")


def _friction_rows(add, g, Fx, Fz) -> None:
    """The planar friction cone |F_x| <= mu F_z, as two linear rows."""
    add(g.mu * Fz - Fx, 0, np.inf, f"{g.name} (friction)")
    add(g.mu * Fz + Fx, 0, np.inf, f"{g.name} (friction)")


def _force_bounds(lbw: list, ubw: list, fx: int, fz: int, on: bool) -> None:
    """A contact force's bounds: pushing (F_z >= 0) where the point touches, zero elsewhere."""
    if on:
        lbw[fz] = 0.0
    else:
        lbw[fx] = ubw[fx] = lbw[fz] = ubw[fz] = 0.0

def _poses_limits_effort(p, c, nf: int, n: int, ixX, ixU, lbw: list, ubw: list, U, h: float):
    """What both forms share: end poses and rest, joint limits and torque bounds as bounds on the unknowns
    (``lbw``/``ubw``, in place), and the effort, the integral of the piecewise-linear torques squared."""
    T, nq, nv = p.duration, c.nq, c.nv
    for g in p.goals:
        if isinstance(g, Pose):
            k = 0 if g.when.time(T) < T / 2 else nf - 1
            rows = [c.dof_index(d) for d in g.dofs] if g.dofs else list(range(nq))
            for r, val in zip(rows, g.value):
                lbw[ixX(r, k)] = ubw[ixX(r, k)] = val
    for k in (0, nf - 1):
        for r in range(nv):
            lbw[ixX(nv + r, k)] = ubw[ixX(nv + r, k)] = 0.0
    for j in c.joints:
        if j.range is not None and j.type in ("hinge", "slide"):
            for k in range(nf):
                lbw[ixX(j.qadr, k)] = max(lbw[ixX(j.qadr, k)], j.range[0])
                ubw[ixX(j.qadr, k)] = min(ubw[ixX(j.qadr, k)], j.range[1])
    for i, am in enumerate(c.motors):
        rng = am.torque_range()
        if rng is not None:
            for k in range(n):
                lbw[ixU(i, k)], ubw[ixU(i, k)] = rng
    U0, U1 = U[:, :-1], U[:, 1:]
    return h / 3 * ca.sum1(ca.sum2(U0**2 + U0 * U1 + U1**2))

def build(scene_path: Path, substeps: int, samples: int | None = None, lift: bool = True, form: str = "rk4",
          distance: float | None = None):
    import dataclasses

    scene = load_scene(scene_path)
    p = scene.problem
    # the shooting intervals are a uniform grid: ``samples`` of them, else the scene's base grid (a refined
    # scene's refinement does not apply: the substeps refine every interval)
    p = p.with_samples(samples or p.samples)
    if distance is not None:  # the landing pose's root_x (continuation in the jump's length)
        goals = [dataclasses.replace(g, value=(distance,) + tuple(g.value[1:]))
                 if isinstance(g, Pose) and g.when.time(p.duration) > p.duration / 2 and not g.dofs else g
                 for g in p.goals]
        p = dataclasses.replace(p, goals=goals)
    c = p.character
    contacts = [g for g in p.goals if isinstance(g, Contact)]
    model = MultibodyModel(c, tuple(ContactPoint(g.name, g.body, g.point) for g in contacts))
    n, T = p.samples, p.duration
    h = T / (n - 1)
    times = np.linspace(0, T, n)
    nq, nv = c.nq, c.nv
    assert nq == nv, "planar hinge/slide figures only"
    act = [c.joints[a.joint].dadr for a in c.motors]
    root = [k for k in range(nv) if k not in act]
    na = len(act)

    # -- continuous dynamics ---------------------------------------------------------------------------------
    f = model.inverse_function()
    q, v, a = ca.SX.sym("q", nq), ca.SX.sym("v", nv), ca.SX.sym("a", nv)
    tau = ca.SX.sym("tau", na)
    M = ca.jacobian(f(q, v, a), a)
    M = ca.substitute(M, a, ca.DM.zeros(nv))
    bias = f(q, v, ca.DM.zeros(nv))
    B = np.zeros((nv, na))
    for k, d in enumerate(act):
        B[d, k] = 1.0
    gen = ca.DM(B) @ tau
    acc_free = ca.solve(M, gen - bias)
    fd_free = ca.Function("fd_free", [q, v, tau], [acc_free])
    # held root: root velocity and acceleration zero, arm accelerations from the arm block
    Maa = M[act, act]
    acc_arm = ca.solve(Maa, tau - bias[act])
    fd_held = ca.Function("fd_held", [q, v, tau], [acc_arm])

    def rk4(fdyn, held: bool, steps: int, length: float):
        x = ca.SX.sym("x", 2 * nv if not held else 2 * na)
        qr = ca.SX.sym("qr", len(root))
        t0, t1 = ca.SX.sym("t0", na), ca.SX.sym("t1", na)
        dt = length / steps

        def rhs(xx, s):
            tt = t0 + s * (t1 - t0)
            if held:
                qq = ca.SX.zeros(nq)
                vv = ca.SX.zeros(nv)
                for i, r in enumerate(root):
                    qq[r] = qr[i]
                for i, d in enumerate(act):
                    qq[d] = xx[i]
                    vv[d] = xx[na + i]
                return ca.vertcat(xx[na:], fdyn(qq, vv, tt))
            return ca.vertcat(xx[nv:], fdyn(xx[:nv], xx[nv:], tt))

        xx = x
        for s in range(steps):
            s0 = s / steps
            ds = 1.0 / steps
            k1 = rhs(xx, s0)
            k2 = rhs(xx + 0.5 * dt * k1, s0 + 0.5 * ds)
            k3 = rhs(xx + 0.5 * dt * k2, s0 + 0.5 * ds)
            k4 = rhs(xx + dt * k3, s0 + ds)
            xx = xx + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        args = [x, t0, t1] if not held else [x, qr, t0, t1]
        return ca.Function("phi_held" if held else "phi_free", args, [xx])

    phi_free = rk4(fd_free, False, substeps, h)   # one interval, for tests and checks
    phi_held = rk4(fd_held, True, substeps, h)

    # contact points and the floor's generalized force
    nF = 2 * len(contacts)  # planar: (F_x, F_z) per point
    Fs = ca.SX.sym("F", nF)
    u3 = ca.SX.zeros(model.nu)
    for i in range(len(contacts)):
        u3[na + 3 * i + 0] = Fs[2 * i]
        u3[na + 3 * i + 2] = Fs[2 * i + 1]
    JtF = model.contact_forces(q, u3)
    a_full = ca.SX.zeros(nv)
    for i, d in enumerate(act):
        a_full[d] = acc_arm[i]
    vr = ca.SX.zeros(nv)
    for d in act:
        vr[d] = v[d]
    root_rows = ca.Function("root_rows", [q, v, tau, Fs], [ca.substitute(
        (f(q, v, a_full) - JtF)[root], v, vr)])
    # floor force at a sample as the transcription sees it (arm accel from the held dynamics)
    pts = ca.Function("pts", [q], [ca.horzcat(*[model.point(q, g.body, g.point) for g in contacts])])
    nopen = [g for g in p.goals if isinstance(g, NoPenetration)]
    head = ca.Function("head", [q], [ca.vertcat(*[model.point(q, g.body, g.point)[2] for g in nopen])])

    # -- phases ------------------------------------------------------------------------------------------------
    on = np.zeros(n, bool)
    for g in contacts:
        on[samples_in(g.when, times)] = True
    runs = []
    k = 0
    while k < n:
        if on[k]:
            j = k
            while j + 1 < n and on[j + 1]:
                j += 1
            runs.append((k, j))
            k = j + 1
        else:
            k += 1
    # which contacts carry force on which sample
    act_on = {g.name: set(samples_in(g.when, times)) for g in contacts}

    if form == "collocation":
        return _collocation(locals())
    # -- NLP ------------------------------------------------------------------------------------------------
    # State nodes: the samples, and with ``lift`` also every RK4 substep inside an interval (lifted multiple
    # shooting: the same solution, one RK4 step per constraint, much sparser derivatives).
    L = substeps if lift else 1
    nf = (n - 1) * L + 1
    X = ca.MX.sym("X", 2 * nv, nf)
    U = ca.MX.sym("U", na, n)
    csamp = [k for k in range(n) if on[k]]
    Fm = ca.MX.sym("F", nF, len(csamp))
    w = ca.veccat(X, U, Fm)
    smp = list(range(0, nf, L))
    Q, V = X[:nv, smp], X[nv:, smp]
    lbw, ubw = -np.inf * np.ones(w.shape[0]), np.inf * np.ones(w.shape[0])
    off = {"X": 0, "U": 2 * nv * nf, "F": 2 * nv * nf + na * n}

    ixX, ixU, ixF = _indexers(off, nv, na, nF)

    g_list, lbg, ubg, gnames = [], [], [], []
    add = _adder(g_list, lbg, ubg, gnames)

    step_free = rk4(fd_free, False, 1 if lift else substeps, h / L)
    step_held = rk4(fd_held, True, 1 if lift else substeps, h / L)
    node_on = np.zeros(nf, bool)  # nodes of held intervals (and contact samples)
    for k in range(n - 1):
        if on[k] and on[k + 1]:
            node_on[k * L:(k + 1) * L + 1] = True
    for k in csamp:
        node_on[k * L] = True
    steps = [(k, j) for k in range(n - 1) for j in range(L)]
    for held in (False, True):
        sel = [(k, j) for k, j in steps if bool(on[k] and on[k + 1]) == held]
        if not sel:
            continue
        i0 = [k * L + j for k, j in sel]
        i1 = [i + 1 for i in i0]
        ks = [k for k, _ in sel]
        fa = ca.DM([[j / L for _, j in sel]])
        fb = ca.DM([[(j + 1) / L for _, j in sel]])
        Uk, Uk1 = U[:, ks], U[:, [k + 1 for k in ks]]
        Ta = Uk + ca.repmat(fa, na, 1) * (Uk1 - Uk)
        Tb = Uk + ca.repmat(fb, na, 1) * (Uk1 - Uk)
        if not held:
            Xn = step_free.map(len(sel))(X[:, i0], Ta, Tb)
            add(Xn - X[:, i1], 0, 0, "dynamics")
        else:
            arm = act + [nv + d for d in act]
            Xn = step_held.map(len(sel))(X[arm, :][:, i0], X[root, :][:, i0], Ta, Tb)
            add(Xn - X[arm, :][:, i1], 0, 0, "dynamics")
            add(X[root, :][:, i1] - X[root, :][:, i0], 0, 0, "contact (held)")
    for i in np.flatnonzero(node_on):
        for r in root:
            lbw[ixX(nv + r, i)] = ubw[ixX(nv + r, i)] = 0.0
    # contact samples: floor force from the root rows, points on the floor, cone
    RR = root_rows.map(len(csamp))(Q[:, csamp], V[:, csamp], U[:, csamp], Fm)
    add(RR, 0, 0, "contact (floor force)")
    Xq = X[:nv, :]
    fixed_root = _fixed_root(p, c, root, n)
    P = pts.map(nf)(Xq)  # [3, npts * nf]
    npt = len(contacts)
    for i, g in enumerate(contacts):
        _floor_rows(add, g, ca.horzcat(*[P[2, k * npt + i] for k in range(nf)]), runs, fixed_root, L, node_on)
        for j, k in enumerate(csamp):
            fx, fz = ixF(2 * i, j), ixF(2 * i + 1, j)
            _force_bounds(lbw, ubw, fx, fz, k in act_on[g.name])
        _friction_rows(add, g, Fm[2 * i, :], Fm[2 * i + 1, :])
    if nopen:  # the head above the floor at every node
        add(head.map(nf)(Xq), 0, np.inf, "head above floor")
    J = _poses_limits_effort(p, c, nf, n, ixX, ixU, lbw, ubw, U, h)
    G = ca.vertcat(*g_list)
    info = dict(problem=p, scene=scene, model=model, n=n, h=h, times=times, act=act, root=root, on=on,
                csamp=csamp, contacts=contacts, off=off, L=L, nf=nf, nF=nF, fd_free=fd_free, fd_held=fd_held,
                root_rows=root_rows, phi_free=phi_free, phi_held=phi_held, runs=runs, gnames=gnames)
    return dict(x=w, f=J, g=G), np.array(lbw), np.array(ubw), np.array(lbg), np.array(ubg), info


def _collocation(e):
    """Implicit collocation on a fine grid (``substeps`` nodes per sample interval): unknowns q, v, a at
    every node (two accelerations at a contact switch, one per side), the inverse-dynamics rows
    f(q, v, a) = B tau(t) + J^T F at every node, and per node step (dt = h / substeps), exact for an
    acceleration linear over the step:
        v+ = v + dt (a + a+) / 2,    q+ = q + dt v + dt^2 (2 a + a+) / 6,
    so q is a C1 piecewise cubic whose acceleration is continuous except at the switches. Torques linear
    between the samples (as validate's replays feed them); floor forces at every held node."""
    p, c, n, h, T = e["p"], e["c"], e["n"], e["h"], e["T"]
    nq, nv, na, nF = e["nq"], e["nv"], e["na"], e["nF"]
    act, root, on, runs, contacts, act_on = e["act"], e["root"], e["on"], e["runs"], e["contacts"], e["act_on"]
    f, B, model, pts, head, nopen = e["f"], e["B"], e["model"], e["pts"], e["head"], e["nopen"]
    L = e["substeps"]
    nf = (n - 1) * L + 1
    dt = h / L
    q, v, a, tau, Fs = e["q"], e["v"], e["a"], e["tau"], e["Fs"]
    JtF = e["JtF"]
    dyn_free = ca.Function("dyn_free", [q, v, a, tau], [f(q, v, a) - ca.DM(B) @ tau])
    dyn_held = ca.Function("dyn_held", [q, v, a, tau, Fs], [f(q, v, a) - ca.DM(B) @ tau - JtF])
    # regime of every step: held when both its samples are contact samples
    held_step = np.array([bool(on[i // L] and on[i // L + 1]) for i in range(nf - 1)])
    # accelerations: one per node, and a second one at nodes where the regime changes
    acc = []  # (node, held)
    left, right = {}, {}
    for i in range(nf):
        rb = held_step[i - 1] if i > 0 else None
        ra = held_step[i] if i < nf - 1 else None
        regs = []
        for r_ in (rb, ra):
            if r_ is not None and r_ not in regs:
                regs.append(bool(r_))
        for r_ in regs:
            acc.append((i, r_))
        k = {r_: len(acc) - len(regs) + j for j, r_ in enumerate(regs)}
        if rb is not None:
            left[i] = k[bool(rb)]
        if ra is not None:
            right[i] = k[bool(ra)]
    # a contact sample that ends a phase and starts a flight (take-off): its samples' force is the held one
    held_acc = [j for j, (i, r_) in enumerate(acc) if r_]
    for k in range(n):
        if on[k] and not any(acc[j][0] == k * L for j in held_acc):
            held_acc.append(len(acc))  # an isolated contact sample (both steps free): force carried there
            acc.append((k * L, True))
    held_acc = sorted(held_acc, key=lambda j: acc[j][0])
    na_ = len(acc)
    X = ca.MX.sym("X", 2 * nv, nf)
    U = ca.MX.sym("U", na, n)
    csamp = [k for k in range(n) if on[k]]
    # forces: the contact samples first (what motion.json reports), then the other held nodes
    samp_j = [next(j for j in held_acc if acc[j][0] == k * L) for k in csamp]
    other_j = [j for j in held_acc if j not in samp_j]
    Fm = ca.MX.sym("F", nF, len(samp_j) + len(other_j))
    fcol = {j: r_ for r_, j in enumerate(samp_j + other_j)}
    A = ca.MX.sym("A", nv, na_)
    w = ca.veccat(X, U, Fm, A)
    lbw, ubw = -np.inf * np.ones(w.shape[0]), np.inf * np.ones(w.shape[0])
    off = {"X": 0, "U": 2 * nv * nf, "F": 2 * nv * nf + na * n}
    off["A"] = off["F"] + nF * Fm.shape[1]

    ixX, ixU, ixF = _indexers(off, nv, na, nF)

    def ixA(row, j):
        return off["A"] + j * nv + row

    g_list, lbg, ubg, gnames = [], [], [], []
    add = _adder(g_list, lbg, ubg, gnames)

    def tau_at(nodes):
        ks = [min(i // L, n - 2) for i in nodes]
        fr = ca.DM([[(i - k * L) / L for i, k in zip(nodes, ks)]])
        Uk, Uk1 = U[:, ks], U[:, [k + 1 for k in ks]]
        return Uk + ca.repmat(fr, na, 1) * (Uk1 - Uk)

    # dynamics rows
    fj = [j for j in range(na_) if not acc[j][1]]
    if fj:
        nodes = [acc[j][0] for j in fj]
        add(dyn_free.map(len(fj))(X[:nv, nodes], X[nv:, nodes], A[:, fj], tau_at(nodes)), 0, 0, "dynamics")
    if held_acc:
        nodes = [acc[j][0] for j in held_acc]
        Fh = ca.horzcat(*[Fm[:, fcol[j]] for j in held_acc])
        add(dyn_held.map(len(held_acc))(X[:nv, nodes], X[nv:, nodes], A[:, held_acc], tau_at(nodes), Fh),
            0, 0, "dynamics")
        for j in held_acc:
            for r_ in root:
                lbw[ixA(r_, j)] = ubw[ixA(r_, j)] = 0.0
            for r_ in range(nF):
                pass
    # node steps
    for held in (False, True):
        steps = [i for i in range(nf - 1) if held_step[i] == held]
        if not steps:
            continue
        a0 = ca.horzcat(*[A[:, right[i]] for i in steps])
        a1 = ca.horzcat(*[A[:, left[i + 1]] for i in steps])
        Q0, V0 = X[:nv, steps], X[nv:, steps]
        Q1, V1 = X[:nv, [i + 1 for i in steps]], X[nv:, [i + 1 for i in steps]]
        dq = Q1 - Q0 - dt * V0 - dt**2 / 6 * (2 * a0 + a1)
        dv = V1 - V0 - dt / 2 * (a0 + a1)
        if held:  # the root is at rest: its v rows hold by the bounds (rows on fixed unknowns: left out)
            add(dq, 0, 0, "dynamics")
            add(dv[act, :], 0, 0, "dynamics")
        else:
            add(ca.vertcat(dq, dv), 0, 0, "dynamics")
    node_on = np.zeros(nf, bool)
    for i in range(nf - 1):
        if held_step[i]:
            node_on[i] = node_on[i + 1] = True
    for k in csamp:
        node_on[k * L] = True
    for i in np.flatnonzero(node_on):
        for r_ in root:
            lbw[ixX(nv + r_, i)] = ubw[ixX(nv + r_, i)] = 0.0
    Xq = X[:nv, :]
    fixed_root = _fixed_root(p, c, root, n)
    P = pts.map(nf)(Xq)
    npt = len(contacts)
    for i, g in enumerate(contacts):
        _floor_rows(add, g, ca.horzcat(*[P[2, k * npt + i] for k in range(nf)]), runs, fixed_root, L, node_on)
        on_nodes = {k * L for k in act_on[g.name]}
        for j in held_acc:
            col = fcol[j]
            fx, fz = ixF(2 * i, col), ixF(2 * i + 1, col)
            node = acc[j][0]
            # a held node inside the phase (or its sample) carries this point's force
            inside = any(k * L <= node <= (k + 1) * L for k in act_on[g.name] if k + 1 in act_on[g.name]) \
                or node in on_nodes
            _force_bounds(lbw, ubw, fx, fz, inside)
        _friction_rows(add, g, Fm[2 * i, :], Fm[2 * i + 1, :])
    if nopen:
        add(head.map(nf)(Xq), 0, np.inf, "head above floor")
    J = _poses_limits_effort(p, c, nf, n, ixX, ixU, lbw, ubw, U, h)
    G = ca.vertcat(*g_list)
    info = dict(problem=p, scene=e["scene"], model=model, n=n, h=h, times=e["times"], act=act, root=root, on=on,
                csamp=csamp, contacts=contacts, off=off, L=L, nf=nf, nF=nF, fd_free=e["fd_free"],
                fd_held=e["fd_held"], root_rows=e["root_rows"], phi_free=e["phi_free"], phi_held=e["phi_held"],
                runs=runs, gnames=gnames, form="collocation", acc=acc, nacc=na_, nFcols=Fm.shape[1])
    return dict(x=w, f=J, g=G), np.array(lbw), np.array(ubw), np.array(lbg), np.array(ubg), info


def unpack(x, info, nodes: bool = False):
    """Q, V at the samples (or, ``nodes``, at every state node), U at the samples, F at the contact samples."""
    c = info["problem"].character
    n, nv, na, nf, L = info["n"], c.nv, len(info["act"]), info["nf"], info["L"]
    o = info["off"]
    X = x[:o["U"]].reshape(nf, 2 * nv)
    if not nodes:
        X = X[::L]
    U = x[o["U"]:o["F"]].reshape(n, na)
    F = x[o["F"]:o["F"] + len(info["csamp"]) * info["nF"]].reshape(len(info["csamp"]), info["nF"])
    return X[:, :nv], X[:, nv:], U, F


def guess(info, prev: Motion | None = None):
    """The straight line between the start and landing poses (the transcription's default guess),
    velocities by differences, torques holding each pose against gravity, floor forces from the root rows
    (least squares); or, with ``prev``, a solved motion interpolated onto the grid."""
    p, model = info["problem"], info["model"]
    c = p.character
    times, n, h = info["times"], info["n"], info["h"]
    if prev is None:
        Q, _ = model.guess(p, times)
    else:
        Q = np.column_stack([np.interp(times, prev.times, prev.q[:, j]) for j in range(c.nq)])
    V = np.gradient(Q, h, axis=0)
    V[0] = V[-1] = 0
    for k in info["csamp"]:
        V[k, info["root"]] = 0
    f = model.inverse_function()
    U = np.array([np.asarray(f(Q[k], 0 * V[k], np.zeros(c.nv))).ravel()[info["act"]] for k in range(n)])
    if prev is not None and "velocity" in prev.extra:
        V = np.column_stack([np.interp(times, prev.times, np.asarray(prev.extra["velocity"])[:, j])
                             for j in range(c.nv)])
    if prev is not None:
        G = np.asarray(prev.articulated.generalized_forces, float)
        ok = ~np.isnan(G[:, info["act"][0]])
        U = np.column_stack([np.interp(times, prev.times[ok], G[ok, d]) for d in info["act"]])
    F = np.zeros((len(info["csamp"]), info["nF"]))
    rr = info["root_rows"]
    for j, k in enumerate(info["csamp"]):
        r0 = np.asarray(rr(Q[k], V[k], U[k], np.zeros(info["nF"]))).ravel()
        Jm = np.column_stack([np.asarray(rr(Q[k], V[k], U[k], e)).ravel() - r0 for e in np.eye(info["nF"])])
        F[j] = np.linalg.lstsq(Jm, -r0, rcond=None)[0]
    # every state node: linear between the samples
    tf = np.linspace(0, times[-1], info["nf"])
    Xf = np.column_stack([np.interp(tf, times, col) for col in np.hstack([Q, V]).T])
    parts = [Xf.ravel(), U.ravel(), F.ravel()]
    if info.get("form") == "collocation":
        Fo = np.zeros((info["nFcols"] - len(info["csamp"]), info["nF"]))
        Af = np.gradient(Xf[:, c.nv:], times[-1] / (info["nf"] - 1), axis=0)
        parts += [Fo.ravel(), np.array([Af[i] for i, _ in info["acc"]]).ravel()]
    return np.concatenate(parts)


def to_motion(x, info, stats, build_s, solve_s) -> Motion:
    p, model, c = info["problem"], info["model"], info["problem"].character
    Q, V, U, F = unpack(x, info)
    n, h = info["n"], info["h"]
    forces = {}
    for i, am in enumerate(c.motors):
        forces[am.name] = U[:, [i]].copy()
    Gf = np.zeros((n, c.nv))
    Gf[:, info["act"]] = U
    contacts = {}
    qs = ca.SX.sym("q", c.nq)
    for i, g in enumerate(info["contacts"]):
        pf = ca.Function("p", [qs], [model.point(qs, g.body, g.point)])
        P = np.array([np.asarray(pf(Q[k])).ravel() for k in range(n)])
        Fw = np.zeros((n, 3))
        for j, k in enumerate(info["csamp"]):
            Fw[k] = [F[j, 2 * i], 0.0, F[j, 2 * i + 1]]
        contacts[g.name] = {"body": g.body, "point": P, "force": Fw}
        forces[CONTACT_PREFIX + g.name] = Fw.copy()
    poses = model.body_poses(Q)
    bodies = {b: {"position": pos, "orientation": quat} for b, (pos, quat) in poses.items()}
    Jc = h * float(np.sum(U[1:-1] ** 2))
    status = "optimal" if stats["success"] else stats["return_status"]
    articulated = Articulated.of({"generalized_forces": Gf, "velocity_dofs": c.velocity_names,
                                  "com": model._com_numeric(Q), "model": str(Path(c.path).resolve()),
                                  "contacts": contacts})
    extra = {"velocity": V, "shooting": {"substeps": info["substeps"], "effort_h_sum_interior": Jc}}
    return Motion(status=status, times=info["times"], dofs=list(c.dof_names), q=Q, forces=forces, bodies=bodies,
                  objective=float(stats["f"]), objective_terms={"effort": float(stats["f"])},
                  max_violation=float(stats["viol"]), violations=[Violation("dynamics", 0.0, float(stats["viol"]))],
                  solver=SolverInfo("ipopt", int(stats["iter_count"]), solve_s, build_s, stats["return_status"]),
                  articulated=articulated, extra=extra)


def solve(scene_path, substeps, samples=None, prev=None, max_iter=3000, verbose=False, lift=True, form="rk4",
          distance=None, ipopt=None, max_speed=None):
    t0 = time.perf_counter()
    nlp, lbw, ubw, lbg, ubg, info = build(scene_path, substeps, samples, lift, form, distance)
    if max_speed:  # not a scene term: |joint speed| <= max_speed on every state node (an experiment)
        nv = info["problem"].character.nv
        for i in range(info["nf"]):
            for r in info["act"]:
                lbw[i * 2 * nv + nv + r] = max(lbw[i * 2 * nv + nv + r], -max_speed)
                ubw[i * 2 * nv + nv + r] = min(ubw[i * 2 * nv + nv + r], max_speed)
    info["substeps"] = substeps
    opts = {"ipopt.max_iter": max_iter, "ipopt.tol": 1e-8, "ipopt.constr_viol_tol": 1e-8,
            "ipopt.print_level": 5 if verbose else 0, "print_time": False, "expand": EXPAND, **(ipopt or {})}
    S = ca.nlpsol("S", "ipopt", nlp, opts)
    x0 = guess(info, prev)
    x0 = np.clip(x0, lbw, ubw)
    build_s = time.perf_counter() - t0
    t1 = time.perf_counter()
    r = S(x0=x0, lbx=lbw, ubx=ubw, lbg=lbg, ubg=ubg)
    solve_s = time.perf_counter() - t1
    st = S.stats()
    x = np.asarray(r["x"]).ravel()
    g = np.asarray(r["g"]).ravel()
    viol = float(max(np.max(np.maximum(lbg - g, 0)), np.max(np.maximum(g - ubg, 0)),
                     np.max(np.maximum(lbw - x, 0)), np.max(np.maximum(x - ubw, 0))))
    stats = {"success": st["success"], "return_status": st["return_status"], "iter_count": st["iter_count"],
             "f": float(r["f"]), "viol": viol}
    m = to_motion(x, info, stats, build_s, solve_s)
    import copy

    raw = copy.deepcopy(info["scene"].raw)
    raw.setdefault("character", {})["discretization"] = "shooting"
    if samples:
        raw.setdefault("time", {})["samples"] = samples
    attach_scene(m, raw, scene_path)
    return m, info


def mujoco_intervals(mo: Motion) -> tuple[float, float, list[tuple[int, float]]]:
    """MuJoCo's forward simulation (RK4, <= 0.1 ms, contacts off) of every interval that is not held (flight,
    take-off, landing) from the motion's own state (q_k, v_k) with its torques (linear between samples),
    against (q_k+1, v_k+1): is the transcription's interval map MuJoCo's? Returns max |dq|, max |dv| and
    |dq| per interval."""
    import mujoco

    from spacetime.validate import controls, model_of

    m = model_of(mo)
    m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT) | int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT)
    m.opt.integrator = int(mujoco.mjtIntegrator.mjINT_RK4)
    Q, V, t = mo.q, np.asarray(mo.extra["velocity"]), mo.times
    every = int(np.ceil((t[1] - t[0]) / 1e-4 - 1e-9))  # a whole number of steps of at most 0.1 ms
    m.opt.timestep = (t[1] - t[0]) / every
    d = mujoco.MjData(m)
    C = controls(mo, m)
    F = sum(np.linalg.norm(np.nan_to_num(np.asarray(c.force, float)), axis=1) for c in mo.contacts.values())
    per, dv = [], 0.0
    for k in range(len(t) - 1):
        if F[k] > 1e-6 and F[k + 1] > 1e-6:
            continue  # held interval: the root is fixed by the floor, which this replay has switched off
        d.qpos[:], d.qvel[:] = Q[k], V[k]
        for s in range(every):
            d.ctrl[:] = C[k] + (s + 0.5) / every * (C[k + 1] - C[k])
            mujoco.mj_step(m, d)
        per.append((k, float(np.max(np.abs(d.qpos - Q[k + 1])))))
        dv = max(dv, float(np.max(np.abs(d.qvel - V[k + 1]))))
    return max(e for _, e in per), dv, per


def refine(mo: Motion, scene_path: Path, substeps: int) -> Motion:
    """The same motion written at every RK4 substep (``substeps`` per sample interval): each interval
    integrated again from the motion's own state with its torques (free, or with the root held where both
    samples are contact samples), torques linear, floor forces at held nodes from the root rows (least
    squares: the 4 unknowns of 2 points for 3 rows; the generalized force J^T F is what validate uses).
    For an RK4 (lifted) optimum with the same substeps these are its own state nodes, to the solver's
    tolerance. Lets validate's sample-based checks see what happens between the 41 samples."""
    import copy

    _, _, _, _, _, info = build(scene_path, substeps, len(mo.times), form="rk4")
    c, model = info["problem"].character, info["model"]
    nv, act, root, on = c.nv, info["act"], info["root"], info["on"]
    h, n = info["h"], info["n"]
    Q, V = np.asarray(mo.q, float), np.asarray(mo.extra["velocity"], float)
    G = np.asarray(mo.articulated.generalized_forces, float)
    U = G[:, act]
    dt = h / substeps
    fd_free, fd_held = info["fd_free"], info["fd_held"]

    def rhs(x, tau, held):
        q_, v_ = x[:nv].copy(), x[nv:].copy()
        if held:
            v_[root] = 0.0
            aa = np.zeros(nv)
            aa[act] = np.asarray(fd_held(q_, v_, tau)).ravel()
            return np.concatenate([v_, aa])
        return np.concatenate([v_, np.asarray(fd_free(q_, v_, tau)).ravel()])

    Xs, Us, held_node = [np.concatenate([Q[0], V[0]])], [U[0]], [bool(on[0])]
    for k in range(n - 1):
        held = bool(on[k] and on[k + 1])
        x = np.concatenate([Q[k], V[k]])
        for s_ in range(substeps):
            ta = U[k] + s_ / substeps * (U[k + 1] - U[k])
            tm = U[k] + (s_ + 0.5) / substeps * (U[k + 1] - U[k])
            tb = U[k] + (s_ + 1) / substeps * (U[k + 1] - U[k])
            k1 = rhs(x, ta, held)
            k2 = rhs(x + 0.5 * dt * k1, tm, held)
            k3 = rhs(x + 0.5 * dt * k2, tm, held)
            k4 = rhs(x + dt * k3, tb, held)
            x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            if s_ == substeps - 1:
                x = np.concatenate([Q[k + 1], V[k + 1]])  # the motion's own sample (continuity of the file)
            Xs.append(x)
            Us.append(tb)
            held_node.append(held or (s_ == substeps - 1 and bool(on[k + 1])))
    X, Uf = np.array(Xs), np.array(Us)
    nf = len(X)
    rr = info["root_rows"]
    nF = info["nF"]
    Ff = np.zeros((nf, nF))
    for i in range(nf):
        if held_node[i]:
            r0 = np.asarray(rr(X[i, :nv], X[i, nv:], Uf[i], np.zeros(nF))).ravel()
            Jm = np.column_stack([np.asarray(rr(X[i, :nv], X[i, nv:], Uf[i], e)).ravel() - r0 for e in np.eye(nF)])
            Ff[i] = np.linalg.lstsq(Jm, -r0, rcond=None)[0]
    out = copy.deepcopy(mo)
    out.times = np.linspace(mo.times[0], mo.times[-1], nf)
    out.q = X[:, :nv]
    Gf = np.zeros((nf, nv))
    Gf[:, act] = Uf
    out.forces = {am.name: Uf[:, [i]] for i, am in enumerate(c.motors)}
    qs = ca.SX.sym("q", c.nq)
    contacts = {}
    for i, g in enumerate(info["contacts"]):
        pf = ca.Function("p", [qs], [model.point(qs, g.body, g.point)])
        P = np.array([np.asarray(pf(X[k, :nv])).ravel() for k in range(nf)])
        Fw = np.zeros((nf, 3))
        Fw[:, 0], Fw[:, 2] = Ff[:, 2 * i], Ff[:, 2 * i + 1]
        contacts[g.name] = {"body": g.body, "point": P, "force": Fw}
        out.forces[CONTACT_PREFIX + g.name] = Fw.copy()
    poses = model.body_poses(out.q)
    out.bodies = {b: {"position": pos, "orientation": quat} for b, (pos, quat) in poses.items()}
    out.articulated = Articulated.of({**out.articulated.to_dict(), "generalized_forces": Gf, "contacts": contacts,
                                      "com": model._com_numeric(out.q)})
    out.extra["velocity"] = X[:, nv:]
    out.extra["shooting"] = dict(out.extra.get("shooting", {}), refined_from=len(mo.times), substeps=substeps)
    out.scene = copy.deepcopy(mo.scene)
    out.scene.setdefault("time", {})["samples"] = nf
    return out


def report(m: Motion, info) -> dict:
    from spacetime.validate import energy_balance, flight_check, flight_replays, inverse_check

    fl = flight_check(m)
    en = energy_balance(m)
    fr = flight_replays(m)
    ic = inverse_check(m)
    F = sum(np.linalg.norm(np.nan_to_num(np.asarray(c_.force, float)), axis=1) for c_ in m.contacts.values())
    first_flight = int(np.argmax(F < 1e-9))  # the first sample no contact force acts on
    com = np.asarray(m.articulated.com)
    out = {
        "status": m.status, "iterations": m.solver.iterations, "cost": m.objective,
        "effort_h_sum_interior": m.extra["shooting"]["effort_h_sum_interior"],
        "build_s": m.solver.build_s, "solve_s": m.solver.wall_s,
        "crouch_min_com_z": float(com[:first_flight, 2].min()), "com_z0": float(com[0, 2]),
        "com_error": fl.com_error, "com_samples": fl.com_samples, "between_samples_rel": fl.max_rel,
        "energy_worst_step": en.worst_step, "energy_worst_t": en.worst_time,
        "flight_replays": [(fr_.first, fr_.last, fr_.verdict, fr_.report.max_drift, fr_.report.correction_ratio)
                           for fr_ in fr],
        "inverse_max_rel": ic.max_rel, "inverse_max_abs": ic.max_abs,
    }
    dq, dv, per = mujoco_intervals(m)
    out["mujoco_interval_dq"], out["mujoco_interval_dv"] = dq, dv
    out["mujoco_interval_dq_per"] = " ".join(f"{k}:{e:.1e}" for k, e in per)
    out["max_joint_speed"] = float(np.max(np.abs(np.asarray(m.extra["velocity"]))))
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scene", type=Path, default=ROOT / "examples" / "luxo-jump.toml")
    ap.add_argument("--substeps", type=int, default=4)
    ap.add_argument("--samples", type=int, default=None)
    ap.add_argument("--coarse", type=int, default=None, help="solve on this many samples first, then warm-start")
    ap.add_argument("--init", type=Path, default=None, help="start from this motion directory (e.g. the central optimum)")
    ap.add_argument("--max-iter", type=int, default=3000)
    ap.add_argument("--form", choices=["rk4", "collocation"], default="collocation")
    ap.add_argument("--distances", type=str, default=None,
                    help="continuation in the landing root_x, e.g. 0,0.25,0.5 (each solve warm from the last)")
    ap.add_argument("--distance", type=float, default=None, help="the final solve's landing root_x (default: the scene's)")
    ap.add_argument("--max-speed", type=float, default=None,
                    help="bound |joint speed| (rad/s) on every state node: not a scene term, an experiment")
    ap.add_argument("--report-all", action="store_true", help="validate checks after every continuation step")
    ap.add_argument("--adaptive", action="store_true", help="IPOPT mu_strategy adaptive")
    ap.add_argument("--no-lift", action="store_true", help="one constraint per interval (all substeps inside)")
    ap.add_argument("--out", type=Path, default=Path("out/luxo-shooting"))
    ap.add_argument("--verbose", action="store_true")
    ap.add_argument("--refine", type=Path, default=None,
                    help="write this motion directory's motion at every RK4 substep into --out, and check it")
    a = ap.parse_args(argv)
    if a.refine:
        fine = refine(Motion.load(a.refine), a.scene, a.substeps)
        write_outputs(fine, a.out, "luxo-jump, multiple shooting, written at every substep")
        n0 = fine.extra["shooting"]["refined_from"]
        r = report(fine, None)
        for k, v in r.items():
            print(f"{k:24s} {v}")
        print(f"wrote {a.out} ({len(fine.times)} samples from {n0})")
        return
    prev = Motion.load(a.init) if a.init else None
    if a.coarse:
        prev, _ = solve(a.scene, a.substeps, a.coarse, prev=prev, max_iter=a.max_iter, verbose=a.verbose, lift=not a.no_lift, form=a.form)
        print(f"coarse {a.coarse}: {prev.status} cost {prev.objective:.4g} it {prev.solver.iterations}")
    ip = {"ipopt.mu_strategy": "adaptive"} if a.adaptive else {}
    kw = dict(max_speed=a.max_speed, max_iter=a.max_iter, verbose=a.verbose, lift=not a.no_lift, form=a.form, ipopt=ip)
    total_it, total_s = 0, 0.0
    if a.distances:
        for dist in [float(x) for x in a.distances.split(",")][:-1]:
            prev, _ = solve(a.scene, a.substeps, a.samples, prev=prev, distance=dist, **kw)
            total_it += prev.solver.iterations
            total_s += prev.solver.wall_s
            write_outputs(prev, a.out / f"distance-{dist:g}", f"luxo-jump, multiple shooting, landing x {dist:g}")
            print(f"distance {dist}: {prev.status} cost {prev.objective:.4g} it {prev.solver.iterations} "
                  f"{prev.solver.wall_s:.1f} s", flush=True)
            if a.report_all:
                for k_, v_ in report(prev, _).items():
                    print(f"    {k_:24s} {v_}", flush=True)
    m, info = solve(a.scene, a.substeps, a.samples, prev=prev, distance=a.distance, **kw)
    print(f"continuation total: {total_it + m.solver.iterations} iterations, {total_s + m.solver.wall_s:.1f} s")
    write_outputs(m, a.out, "luxo-jump, multiple shooting")
    r = report(m, info)
    for k, v in r.items():
        print(f"{k:24s} {v}")
    print(f"wrote {a.out}")


if __name__ == "__main__":
    main()
