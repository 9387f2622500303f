"""Robustness: how often does a solve succeed from a poor start?

For each scene, N randomly perturbed initial guesses (fixed seeds), solved in every basis with and
without coarse-to-fine continuation, plus our default settings. In a reduced basis the forces of an
articulated figure take the same basis (weak Newtonian rows), with phase knots on figures with contacts;
the particle's stay on the samples. Reports success rate (status optimal AND cost within 1% of the best
cost any run of the same basis found: a reduced basis is another discretization), median cost, iterations
and time.

Perturbation (documented, reproducible): start from the default straight-line guess on the scene's
sample grid, then for run k (seed = SEED + k) add to every DOF j a smooth random curve
    sum_{m=1..5} a_m sin(m pi t / T + phi_m),  a_m ~ N(0, (sigma * L_j / m)^2),  phi_m ~ U(0, 2 pi)
plus white noise N(0, (0.05 sigma L_j)^2) per sample, where L_j is DOF j's range along the straight
line (1 when that is under 1e-3) and sigma = --sigma (default 0.5); and to every force component c
white noise N(0, (sigma F_c)^2), F_c = max(1, |guess force c| averaged over time). The ends of the motion
are perturbed like everything else: the solver must also find the boundary goals again.

Written against Problem / solve only, so articulated scenes (luxo-jump, acrobot, cartpole) plug in:
    .venv/bin/python benchmarks/robustness.py [SCENE.toml ...] [--starts 50] [--sigma 0.5]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

import spacetime as st
from spacetime.basis import Basis
from spacetime.io.scene import load_scene
from spacetime.terms.articulated import Contact
from spacetime.transcription import transcribe

ROOT = Path(__file__).resolve().parents[1]
SEED = 20260
CONFIGS = [  # (label, basis of q, continuation)
    ("samples", Basis(), False),
    ("samples+cont", Basis(), True),
    ("bspline", Basis("bspline"), False),
    ("bspline+cont", Basis("bspline"), True),
    ("wavelet", Basis("wavelet"), False),
    ("wavelet+cont", Basis("wavelet"), True),
    ("default", None, "auto"),  # the scene as written ([basis], [solver] keys), solve()'s defaults
]


def perturbed_guesses(problem: st.Problem, starts: int, sigma: float) -> list[dict]:
    tr = transcribe(problem)
    Q, U = tr.values(tr.initial_guess())
    t = tr.times
    T = t[-1]
    L = np.ptp(Q, axis=0)
    L = np.where(L < 1e-3, 1.0, L)
    F = np.maximum(1.0, np.abs(U).mean(axis=0))
    out = []
    for k in range(starts):
        rng = np.random.default_rng(SEED + k)
        Qk = Q.copy()
        for j in range(Q.shape[1]):
            for m in range(1, 6):
                Qk[:, j] += rng.normal(0, sigma * L[j] / m) * np.sin(m * np.pi * t / T + rng.uniform(0, 2 * np.pi))
            Qk[:, j] += rng.normal(0, 0.05 * sigma * L[j], len(t))
        Uk = U + rng.normal(0, 1, U.shape) * sigma * F
        forces = {}
        for name, cols in tr._channel_cols.items():
            Fn = np.full((len(t), len(cols)), np.nan)
            Fn[1:-1] = Uk[:, cols]
            forces[name] = Fn
        out.append({"q": Qk, "forces": forces, "times": t})
    return out


def run(scene_path: Path, starts: int, sigma: float, max_iter: int, samples: int | None = None,
        configs: list[str] | None = None) -> list[dict]:
    sc = load_scene(scene_path)
    if samples:
        sc.problem = sc.problem.with_samples(samples)
    guesses = perturbed_guesses(sc.problem, starts, sigma)
    opts = st.SolverOptions(**{**sc.solver.__dict__, "max_iter": max_iter})
    rows = []
    for label, basis, cont in CONFIGS:
        if configs and label not in configs:
            continue
        # Articulated figures have DOFs no force drives: positions in a reduced basis with forces on the
        # samples over-determine their Newtonian rows, so there forces take the same basis (weak rows,
        # docs/bases.md); the particle's forces stay on the samples.
        forces = Basis() if basis is None or isinstance(sc.problem.character, st.Particle) else basis
        if basis is not None and not basis.is_samples and any(isinstance(g, Contact) for g in sc.problem.goals):
            # with contacts, the reduced bases that solve a jump: a triple knot at each lift-off and
            # touch-down (uniform knots cannot let the base leave the floor, docs/bases.md "Phase knots")
            basis = forces = replace(basis, phase_knots=True)
        p = sc.problem if basis is None else sc.problem.with_basis(basis, forces)
        try:
            transcribe(p)
        except st.SceneError as exc:  # e.g. a basis too coarse for the contact phases: say so, go on
            print(f"  {scene_path.stem}: {label} not posed: {exc}", file=sys.stderr)
            continue
        for k, g in enumerate(guesses):
            t0 = time.perf_counter()
            if basis is None:  # our defaults: the scene as a user runs it (its own strategy keys too)
                m = st.solve(p, opts, **{**sc.strategy, "init": g})
            else:
                m = st.solve(p, opts, init=g, continuation=cont, multistart=False)
            wall = time.perf_counter() - t0
            its = sum(s.iterations for s in m.solve_log) or m.solver.iterations
            rows.append({"scene": f"{scene_path.stem} ({p.n} samples)", "config": label, "run": k, "ok": m.ok,
                         "cost": m.objective, "iterations": its, "time": wall,
                         "continued": any(s.strategy == "continuation" for s in m.solve_log), "basis": p.basis.type})
            print(f"  {scene_path.stem}/{p.n} {label:<13s} run {k:2d} {m.status:<15s} cost {m.objective:12.6f} "
                  f"it {its:4d} {wall:6.2f}s", file=sys.stderr, flush=True)
    return rows


def summarize(rows: list[dict]) -> str:
    lines = []
    for scene in dict.fromkeys(r["scene"] for r in rows):
        rs = [r for r in rows if r["scene"] == scene]
        # A reduced basis is another discretization (weak Newtonian rows hold only on average, and may cost
        # less): each run is judged against the best of its own basis.
        best_of = {b: min((r["cost"] for r in rs if r["ok"] and r["basis"] == b), default=float("nan"))
                   for b in dict.fromkeys(r["basis"] for r in rs)}
        found = ", ".join(f"{b} {v:.6f}" for b, v in best_of.items())
        lines.append(f"\n{scene}: best cost found per basis: {found}  (success = optimal and within 1% of "
                     "the best of its basis)")
        lines.append(f"  {'config':<14s} {'success':>8s} {'optimal':>8s} {'median cost':>13s} {'med it':>7s} "
                     f"{'med time':>9s} {'max time':>9s}")
        for cfg in dict.fromkeys(r["config"] for r in rs):
            c = [r for r in rs if r["config"] == cfg]
            succ = [r["ok"] and r["cost"] <= best_of[r["basis"]] * 1.01 + 1e-9 for r in c]
            lines.append(f"  {cfg:<14s} {100 * np.mean(succ):7.0f}% {100 * np.mean([r['ok'] for r in c]):7.0f}% "
                         f"{statistics.median(r['cost'] for r in c):13.6f} "
                         f"{statistics.median(r['iterations'] for r in c):7.0f} "
                         f"{statistics.median(r['time'] for r in c):8.2f}s {max(r['time'] for r in c):8.2f}s")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("scenes", nargs="*", type=Path)
    ap.add_argument("--starts", type=int, default=50)
    ap.add_argument("--sigma", type=float, default=0.5)
    ap.add_argument("--max-iter", type=int, default=500)
    ap.add_argument("--samples", type=int, default=None, help="override every scene's number of samples")
    ap.add_argument("--configs", nargs="*", default=None, help=f"subset of {[c[0] for c in CONFIGS]}")
    a = ap.parse_args()
    scenes = a.scenes or sorted((ROOT / "examples").glob("*.toml"))
    rows = []
    for s in scenes:
        rows += run(s, a.starts, a.sigma, a.max_iter, a.samples, a.configs)
    print(f"robustness: {a.starts} perturbed starts per scene, sigma {a.sigma}, max_iter {a.max_iter}")
    print(summarize(rows))


if __name__ == "__main__":
    main()
