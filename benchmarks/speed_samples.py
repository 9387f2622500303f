"""Build and solve time of the particle (examples/particle.toml) in the samples basis at n = 1001 / 10001.

Guards the samples basis against regressions: run before and after a change to the transcription.
    .venv/bin/python benchmarks/speed_samples.py
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

from spacetime.io.scene import load_scene
from spacetime.solver import CompiledProblem

ROOT = Path(__file__).resolve().parents[1]


def main(sizes=(1001, 10001), repeats: int = 3) -> None:
    for scene, ns in (("particle.toml", sizes), ("particle-waypoints.toml", (201,))):
        sc = load_scene(ROOT / "examples" / scene)
        for n in ns:
            best_b, best_s = float("inf"), float("inf")
            for _ in range(repeats):
                t0 = time.perf_counter()
                cp = CompiledProblem(sc.problem.with_samples(n), sc.solver)
                tb = time.perf_counter() - t0
                m = cp.solve(init=None)
                best_b, best_s = min(best_b, tb), min(best_s, m.solver.wall_s)
            print(f"{scene:<26s} n={n:<6d} build {best_b*1e3:8.1f} ms  solve {best_s*1e3:8.1f} ms  "
                  f"iters {m.solver.iterations:3d}  {m.status}  cost {m.objective:.6f}", flush=True)


if __name__ == "__main__":
    main(tuple(int(a) for a in sys.argv[1:]) or (1001, 10001))
