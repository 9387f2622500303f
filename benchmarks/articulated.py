"""Build time, solve time and iterations of every articulated example (a benchmark, not a test).

Two rows per example: one solve of the scene's NLP from the default guess (``CompiledProblem``), and the
default ``spacetime.solve`` path with the scene's strategy (multi-start etc.: what ``spacetime solve`` does),
whose time includes every build and solve it makes.

    .venv/bin/python benchmarks/articulated.py [--samples N] [--dynamics newton_euler] [example ...]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from spacetime.io.scene import load_scene
from spacetime.solver import CompiledProblem, solve

EXAMPLES = ["cartpole", "acrobot", "luxo-jump", "luxo-heavy-base", "luxo-muscles", "luxo-3d-turn"]
ROOT = Path(__file__).resolve().parents[1] / "examples"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--samples", type=int, default=None)
    ap.add_argument("--dynamics", choices=["lagrange", "newton_euler"], default=None,
                    help="override the characters' formulation")
    ap.add_argument("examples", nargs="*", default=EXAMPLES)
    args = ap.parse_args()
    print(f"{'example':18s} {'path':9s} {'samples':>7s} {'unknowns':>8s} {'build s':>8s} {'solve s':>8s} {'iters':>6s}  status  objective")
    for name in args.examples:
        sc = load_scene(ROOT / f"{name}.toml")
        p = sc.problem if args.samples is None else sc.problem.with_samples(args.samples)
        if args.dynamics is not None:
            from spacetime.character.multibody import Multibody

            c = p.character
            p = p.replaced()
            p.character = Multibody(c.path, strip=c.strip, dynamics=args.dynamics)
        t0 = time.perf_counter()
        cp = CompiledProblem(p, sc.solver)
        build = time.perf_counter() - t0
        m = cp.solve()
        print(f"{name:18s} {'single':9s} {p.n:7d} {cp.tr.nw:8d} {build:8.2f} {m.solver.wall_s:8.2f} "
              f"{m.solver.iterations:6d}  {m.status:7s} {m.objective:.6g}", flush=True)
        t0 = time.perf_counter()
        md = solve(p, sc.solver, **sc.strategy)
        total = time.perf_counter() - t0
        its = sum(s.iterations for s in md.solve_log) or md.solver.iterations
        print(f"{name:18s} {'solve()':9s} {p.n:7d} {cp.tr.nw:8d} {'-':>8s} {total:8.2f} "
              f"{its:6d}  {md.status:7s} {md.objective:.6g}", flush=True)


if __name__ == "__main__":
    main()
