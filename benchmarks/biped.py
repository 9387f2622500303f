"""Kelly's five-link biped gait: build, solve, iterations and cost from the default guess (a benchmark).

Rows: the shipped scene (0.4 m in 0.8 s) as one solve (``CompiledProblem``) and by ``spacetime.solve`` (the
scene's default strategy, what ``spacetime solve`` does); then the scene at the settings of the OptimTraj
demo whose IPOPT log is in its folder (0.4 m in 0.6 s, no knee limits: commit 8c43235, 263.70) on several
grids, with and without the swing foot's floor clearance, to compare the optima.

    .venv/bin/python benchmarks/biped.py [--repeats 3] [--no-kelly]
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

from spacetime.io.scene import load_scene
from spacetime.solver import CompiledProblem, solve
from spacetime.terms.articulated import HeelStrike, JointLimits, NoPenetration

SCENE = Path(__file__).resolve().parents[1] / "examples" / "five-link-biped.toml"


def one(problem, settings) -> dict:
    t0 = time.perf_counter()
    cp = CompiledProblem(problem, settings)
    build = time.perf_counter() - t0
    m = cp.solve()
    return {"samples": problem.n, "unknowns": cp.tr.nw, "build_s": build, "solve_s": m.solver.wall_s,
            "iterations": m.solver.iterations, "status": m.status, "cost": m.objective}


def kelly(problem, samples: int, clearance: bool):
    """The demo's problem: 0.6 s, the knees free, the swing foot's clearance on or off."""
    goals = [g for g in problem.goals if not isinstance(g, JointLimits)
             and (clearance or not isinstance(g, NoPenetration))]
    assert any(isinstance(g, HeelStrike) and g.step_length == 0.4 for g in goals)
    return problem.replaced(goals=goals, duration=0.6).with_samples(samples)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--no-kelly", action="store_true", help="only the shipped scene")
    args = ap.parse_args()
    sc = load_scene(SCENE)
    print(f"{'case':34s} {'samples':>7s} {'unknowns':>8s} {'build s':>8s} {'solve s':>8s} {'iters':>6s}  status   cost")
    rows = [one(sc.problem, sc.solver) for _ in range(args.repeats)]
    r = rows[0]
    b, s = statistics.median(x["build_s"] for x in rows), statistics.median(x["solve_s"] for x in rows)
    print(f"{'shipped, one solve (median)':34s} {r['samples']:7d} {r['unknowns']:8d} {b:8.2f} {s:8.2f} "
          f"{r['iterations']:6d}  {r['status']:8s} {r['cost']:.6g}", flush=True)
    walls = []
    for _ in range(args.repeats):
        t0 = time.perf_counter()
        md = solve(sc.problem, sc.solver, **sc.strategy)
        walls.append(time.perf_counter() - t0)
    its = sum(x.iterations for x in md.solve_log) or md.solver.iterations
    print(f"{'shipped, spacetime.solve (median)':34s} {sc.problem.n:7d} {r['unknowns']:8d} {'-':>8s} "
          f"{statistics.median(walls):8.2f} {its:6d}  {md.status:8s} {md.objective:.6g}", flush=True)
    if args.no_kelly:
        return
    for clearance in (True, False):
        for n in (31, 61, 121, 241):
            r = one(kelly(sc.problem, n, clearance), sc.solver)
            case = "0.4 m in 0.6 s, " + ("foot above floor" if clearance else "no clearance")
            print(f"{case:34s} {r['samples']:7d} {r['unknowns']:8d} {r['build_s']:8.2f} {r['solve_s']:8.2f} "
                  f"{r['iterations']:6d}  {r['status']:8s} {r['cost']:.6g}", flush=True)


if __name__ == "__main__":
    main()
