"""How fine must the Luxo jump's grid be for MuJoCo to fly it? (docs/journal/articulated-experiments-2026.md)

Solves examples/luxo-jump.toml on several grids and checks every motion with the checks of
`spacetime validate` that look between the samples (closed-loop flight replay, work-energy balance,
root force at the flight midpoints, COM against gravity):

- ``uniform N``: Spacetime's own transcription on N equally spaced samples, by the default strategy
  (`spacetime.solve`, as `spacetime solve --samples N`); ``uniform N:warm``: one IPOPT solve warm-started
  from the row before it (as `--init PREVIOUS/motion.json --continuation off`).
- ``refined H/HF/A-B``: an *experimental* non-uniform grid -- step H, and HF inside [A, B] -- with the same
  rows written directly here (the central differences for unequal steps, q' = (h- d+ / h+ + h+ d- / h-) /
  (h- + h+), q'' = 2 (d+ / h+ - d- / h-) / (h- + h+), on Spacetime's residual core; the same contacts, poses,
  rest, limits and effort), warm from the uniform row ``--refined-from``. Spacetime's transcription takes uniform grids
  only; this row is the study for a local refinement, not a feature. Its motion is resampled to the
  uniform grid of step HF (cubic q, linear forces) for the checks, so only the between-samples checks are
  meaningful for it (the resampled coarse stretches no longer obey the rows at the new samples).

    .venv/bin/python benchmarks/luxo_resolution.py                      # the table in docs/articulated.md
    .venv/bin/python benchmarks/luxo_resolution.py --uniform 41 81 81:warm --refined-from 81 \
        --refined "0.025/0.0025/0.31-0.69"
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path

import casadi as ca
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _harness import write  # noqa: E402

from spacetime.io.scene import load_scene  # noqa: E402
from spacetime.motion import Motion, SolverInfo  # noqa: E402
from spacetime.solver import solve  # noqa: E402
from spacetime.solver.solve import CompiledProblem  # noqa: E402
from spacetime.terms.articulated import Contact, JointLimits, NoPenetration, Pose, Rest, TorqueBound  # noqa: E402
from spacetime.formulation import Formulation  # noqa: E402
from spacetime.transcription.contact import friction_rows  # noqa: E402
from spacetime.transcription.guess import from_motion  # noqa: E402
from spacetime.transcription.nlp import Transcription  # noqa: E402
from spacetime.validate import energy_balance, flight_check, flight_replays  # noqa: E402

SCENE = Path(__file__).resolve().parents[1] / "examples" / "luxo-jump.toml"


def checks(motion: Motion) -> dict:
    """The between-samples verdicts of ``spacetime validate`` on one motion."""
    fl = flight_check(motion)
    en = energy_balance(motion)
    fr = flight_replays(motion)
    worst = max(fr, key=lambda f: f.report.max_drift) if fr else None
    return {"drift": worst.report.max_drift if worst else float("nan"),
            "feedback_ratio": worst.report.correction_ratio if worst else float("nan"),
            "replay": worst.verdict if worst else "-",
            "work_energy_J": en.worst_step, "energy_span_J": en.scale,
            "between_x_weight": fl.max_rel, "flagged": f"{fl.flagged} of {fl.intervals}",
            "com_error": fl.com_error}


def uniform(scene, n: int, init: Motion | None, max_iter: int) -> tuple[Motion, float]:
    """The default strategy on n samples, or (``init``) one solve warm from ``init``."""
    p = scene.problem.with_samples(n)
    t = time.perf_counter()
    if init is None:
        m = solve(p, dataclasses.replace(scene.solver, max_iter=max_iter), keep_best=True, **scene.strategy)
    else:
        cp = CompiledProblem(p, dataclasses.replace(scene.solver, max_iter=max_iter))
        m = cp.solve(from_motion(cp.tr, init))
    return m, time.perf_counter() - t


def refined_times(T: float, H: float, HF: float, a: float, b: float) -> np.ndarray:
    pts = set(np.round(np.arange(0.0, T + 1e-9, H), 10)) | set(np.round(np.arange(a, b + 1e-9, HF), 10))
    return np.array(sorted(x for x in pts if 0.0 <= x <= T + 1e-12))


def solve_refined(problem, t: np.ndarray, init: Motion, max_iter: int) -> tuple[np.ndarray, np.ndarray, dict, float]:
    """The luxo-jump rows on the grid ``t`` (see the module docstring), IPOPT from ``init`` interpolated."""
    tr = Transcription(problem)
    m = tr.model
    core = m._core(None)
    nq, nu, n = m.nq, m.nu, len(t)
    Q, U = ca.MX.sym("Q", nq, n), ca.MX.sym("U", nu, n - 2)
    g, lbg, ubg = [], [], []

    def add(e, lo, hi):
        e = ca.vec(e)
        g.append(e)
        lbg.extend([lo] * e.shape[0])
        ubg.extend([hi] * e.shape[0])

    hm, hp = np.diff(t)[:-1], np.diff(t)[1:]
    h_min = float(np.diff(t).min())
    qm, q, qp = (ca.SX.sym(s, nq) for s in ("qm", "q", "qp"))
    u, a_, b_ = ca.SX.sym("u", nu), ca.SX.sym("hm"), ca.SX.sym("hp")
    v = ((qp - q) / b_ * a_ + (q - qm) / a_ * b_) / (a_ + b_)
    acc = 2 * ((qp - q) / b_ - (q - qm) / a_) / (a_ + b_)
    r = ca.Function("r", [qm, q, qp, u, a_, b_], [core(q, v, acc, u) * a_ * b_]).expand()
    add(r.map(n - 2)(Q[:, :-2], Q[:, 1:-1], Q[:, 2:], U, ca.DM(hm).T, ca.DM(hp).T), 0.0, 0.0)
    offs = dict(zip([ch.name for ch in m.channels], np.cumsum([0] + [ch.dim for ch in m.channels])))
    lbU, ubU = np.full((nu, n - 2), -np.inf), np.full((nu, n - 2), np.inf)
    lbQ, ubQ = np.full((nq, n), -np.inf), np.full((nq, n), np.inf)
    c = m.character
    for goal in problem.goals:
        if isinstance(goal, Pose):
            add(Q[:, 0 if goal.when.time(problem.duration) == 0 else -1] - ca.DM(goal.value), 0.0, 0.0)
        elif isinstance(goal, Rest):  # the one-sided form (contacts)
            add(Q[:, 1] - Q[:, 0] if goal.when.time(problem.duration) == 0 else Q[:, -2] - Q[:, -1], 0.0, 0.0)
        elif isinstance(goal, JointLimits):
            for j in c.joints:
                if j.range is not None:
                    lbQ[j.qadr], ubQ[j.qadr] = j.range
        elif isinstance(goal, TorqueBound):
            for k, act in enumerate(c.actuators):
                if act.torque_range() is not None:
                    lbU[k], ubU[k] = act.torque_range()
        elif isinstance(goal, Contact):
            o = offs["contact:" + goal.name]
            on = [i for i in range(n) if goal.when.t0 - 1e-9 <= t[i] <= goal.when.t1 + 1e-9]
            held = sorted(set(on) | {i - 1 for i in on if i > 0} | {i + 1 for i in on if i < n - 1})
            for i in range(1, n - 1):
                if i in on:
                    lbU[o + 2, i - 1] = 0.0
                    lbU[o + 1, i - 1] = ubU[o + 1, i - 1] = 0.0
                else:
                    lbU[o:o + 3, i - 1] = ubU[o:o + 3, i - 1] = 0.0
            P = m.points(Q[:, held], goal.body, goal.point)
            add(P[2, :] - goal.height, 0.0, 0.0)
            add(P[0, 1:] - P[0, :-1], 0.0, 0.0)
            F = U[o:o + 3, [i - 1 for i in on if 0 < i < n - 1]]
            linear = h_min <= Formulation().linear_cone_max_step  # the transcription's rows for this step
            add(friction_rows(F, goal.mu, True, linear), 0.0, np.inf)
            off = [i for i in range(n) if i not in set(held)]
            add(m.points(Q[:, off], goal.body, goal.point)[2, :] - goal.height, 0.0, np.inf)
        elif isinstance(goal, NoPenetration):
            add(m.points(Q, goal.body, goal.point)[2, :] - goal.height, 0.0, np.inf)
        else:
            raise ValueError(f"luxo_resolution: goal kind {goal.kind!r} is not written for the refined grid")
    w = 0.5 * (hm + hp)
    nm = len(c.actuators)
    f = ca.sum2(ca.sum1(U[:nm, :] ** 2) * ca.DM(w).T)
    t0 = time.perf_counter()
    S = ca.nlpsol("S", "ipopt", {"x": ca.veccat(Q, U), "f": f, "g": ca.vertcat(*g)},
                  {"expand": True, "print_time": False,
                   "ipopt": {"tol": 1e-8, "constr_viol_tol": 1e-8, "max_iter": max_iter, "print_level": 0,
                             "sb": "yes"}})
    build = time.perf_counter() - t0
    ti, qi = np.asarray(init.times), np.asarray(init.q)
    Qg = np.column_stack([np.interp(t, ti, qi[:, j]) for j in range(nq)]).T
    Ug = np.zeros((nu, n - 2))
    for ch in m.channels:
        if ch.name in init.forces:
            arr = np.asarray(init.forces[ch.name], float).reshape(len(ti), -1)
            for k in range(ch.dim):
                ok = ~np.isnan(arr[:, k])
                Ug[offs[ch.name] + k] = np.interp(t[1:-1], ti[ok], arr[ok, k])
    lbx = np.concatenate([lbQ.ravel(order="F"), lbU.ravel(order="F")])
    ubx = np.concatenate([ubQ.ravel(order="F"), ubU.ravel(order="F")])
    x0 = np.clip(np.concatenate([Qg.ravel(order="F"), Ug.ravel(order="F")]), lbx, ubx)
    t1 = time.perf_counter()
    sol = S(x0=x0, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
    st = dict(S.stats())
    st["build_s"], st["solve_s"], st["cost"] = build, time.perf_counter() - t1, float(sol["f"])
    gv = np.asarray(sol["g"]).ravel()
    st["violation"] = float(np.max(np.maximum(np.maximum(np.array(lbg) - gv, gv - np.array(ubg)), 0.0)))
    xs = np.asarray(sol["x"]).ravel()
    return xs[: nq * n].reshape(n, nq), xs[nq * n:].reshape(n - 2, nu), st, st["solve_s"]


def resampled(problem, t: np.ndarray, Qs: np.ndarray, Us: np.ndarray, hf: float, status: str) -> Motion:
    """The refined-grid motion on the uniform grid of step ``hf``, as a Spacetime Motion."""
    from scipy.interpolate import CubicSpline

    nf = int(round(problem.duration / hf)) + 1
    cp = CompiledProblem(dataclasses.replace(problem, samples=nf))
    tf = cp.tr.times
    x = np.zeros(cp.tr.nw)
    x[cp.tr.q_idx] = np.column_stack([CubicSpline(t, Qs[:, j])(tf) for j in range(Qs.shape[1])])
    x[cp.tr.u_idx] = np.column_stack([np.interp(tf[1:-1], t[1:-1], Us[:, k]) for k in range(Us.shape[1])])
    return cp.motion(x, status, SolverInfo("ipopt", 0, 0.0, 0.0, status))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--uniform", nargs="*", default=["41", "200", "401:warm"],
                    help="N (default strategy) or N:warm (one solve from the row before)")
    ap.add_argument("--refined-from", default="200", help="the uniform row the refined rows start from")
    ap.add_argument("--refined", nargs="*", default=["0.025/0.0025/0.31-0.39", "0.025/0.0025/0.31-0.69"],
                    help="H/HF/A-B: step H, HF inside [A, B] (several windows: A-B,C-D)")
    ap.add_argument("--max-iter", type=int, default=1000)
    args = ap.parse_args()
    scene = load_scene(SCENE)
    problem = scene.problem
    rows, prev, solved = [], None, {}
    for spec in args.uniform:
        n, _, mode = spec.partition(":")
        m, wall = uniform(scene, int(n), prev if mode == "warm" else None, args.max_iter)
        rows.append({"grid": f"uniform {spec}", "samples": int(n), "status": m.status, "cost": m.objective,
                     "iterations": m.solver.iterations, "solve_s": wall, "violation": m.max_violation, **checks(m)})
        print(rows[-1], flush=True)
        prev = solved[n] = m
    prev = solved.get(args.refined_from, prev)
    for spec in args.refined:
        H, HF, win = spec.split("/")
        H, HF = float(H), float(HF)
        t = np.array([0.0])
        for w in win.split(","):
            a, b = (float(x) for x in w.split("-"))
            t = np.union1d(t, refined_times(problem.duration, H, HF, a, b))
        Qs, Us, st, wall = solve_refined(problem, t, prev, args.max_iter)
        status = "optimal" if st["success"] else st["return_status"]
        m = resampled(problem, t, Qs, Us, HF, status)
        rows.append({"grid": f"refined {spec}", "samples": len(t), "status": status, "cost": st["cost"],
                     "iterations": st["iter_count"], "solve_s": wall, "violation": st["violation"], **checks(m)})
        print(rows[-1], flush=True)
    keys = ["grid", "samples", "status", "cost", "violation", "iterations", "solve_s", "drift", "feedback_ratio", "replay",
            "work_energy_J", "energy_span_J", "between_x_weight", "flagged", "com_error"]
    print("| " + " | ".join(keys) + " |")
    print("|" + "---|" * len(keys))
    for r in rows:
        print("| " + " | ".join(f"{r[k]:.4g}" if isinstance(r[k], float) else str(r[k]) for k in keys) + " |")
    write("luxo_resolution", rows, {"scene": str(SCENE), "max_iter": args.max_iter})


if __name__ == "__main__":
    main()
