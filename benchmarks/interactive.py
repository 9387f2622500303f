"""Interactive editing (spacetime.Editor): from a new goal value to the optimal motion, warm.

For each scene: the Editor is set up (one default-strategy solve, the parametric NLP built and solved), then
the goal is moved MOVES times in small successive steps, and each ``ed.set(...)`` is timed from the call to
the optimal Motion it returns (parameter update, warm IPOPT solve, the Motion with its report): wall time,
and the process's CPU time (which a machine shared with other work does not inflate by preempting it). Against it,
in the same run, a cold solve of the same (edited) scene, COLD times: (a) ``spacetime.solve`` with the
scene's own strategy, its build included (what a user paid before the editor: edit the TOML, solve again),
and (b) the editor's own built solver from the default initial guess (the same NLP, no warm start).

    python benchmarks/interactive.py [--moves 20] [--cold 3]

Targets (issue 22): the particle under 5 ms, the cart-pole (101 samples, the goal moved 1 cm) under 30 ms.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _harness as H  # noqa: E402

import spacetime as st  # noqa: E402
from spacetime.io.scene import load_scene  # noqa: E402

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
CASES = [  # (label, scene, goal, step of its value per move)
    ("particle", EXAMPLES / "particle.toml", "b", [0.01, 0.0]),
    ("cart-pole", EXAMPLES / "cartpole.toml", "upright", [0.01, 0.0]),
]


def run(label: str, scene: Path, goal: str, step: list[float], moves: int, cold: int) -> dict:
    sc = load_scene(scene)
    t0 = time.perf_counter()
    ed = st.Editor(scene)
    setup = time.perf_counter() - t0
    value = np.array(next(t.value for t in ed.problem.goals if t.name == goal), float)
    times, cpu, iters, ok = [], [], [], 0
    for _ in range(moves):
        value = value + np.asarray(step)
        t, c = time.perf_counter(), time.process_time()
        m = ed.set(goal, value=value.tolist())
        times.append(time.perf_counter() - t)
        cpu.append(time.process_time() - c)
        iters.append(m.solver.iterations)
        ok += m.status == "optimal"
    assert ed.stats["rebuilds"] == 0
    # Cold solves of the edited scene, in the same run.
    edited = ed.problem
    cold_default, cold_default_it, cold_built, cold_built_it = [], [], [], []
    for _ in range(cold):
        t = time.perf_counter()
        mc = st.solve(edited, sc.solver, **sc.strategy)
        cold_default.append(time.perf_counter() - t)
        cold_default_it.append(mc.solver.iterations)
        t = time.perf_counter()
        mb = ed._cp.solve()  # the editor's built NLP from the default guess, cold
        cold_built.append(time.perf_counter() - t)
        cold_built_it.append(mb.solver.iterations)
    warm = statistics.median(times)
    return {
        "scene": label, "samples": edited.samples, "moves": moves, "optimal": ok,
        "warm_ms": 1e3 * warm, "warm_min_ms": 1e3 * min(times), "warm_max_ms": 1e3 * max(times),
        "warm_cpu_ms": 1e3 * statistics.median(cpu), "warm_iters": statistics.median(iters), "setup_s": setup,
        "cold_solve_ms": 1e3 * statistics.median(cold_default), "cold_solve_iters": statistics.median(cold_default_it),
        "cold_built_ms": 1e3 * statistics.median(cold_built), "cold_built_iters": statistics.median(cold_built_it),
        "ratio_solve": statistics.median(cold_default) / warm, "ratio_built": statistics.median(cold_built) / warm,
        "end_error": float(np.max(np.abs(m.q[-1] - value))),  # (both goals are at the end, on all of q)
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--moves", type=int, default=20)
    ap.add_argument("--cold", type=int, default=3)
    args = ap.parse_args()
    rows = [run(*case, moves=args.moves, cold=args.cold) for case in CASES]
    cols = [("scene", "scene", ""), ("samples", "samples", "d"), ("optimal", "optimal", "d"),
            ("warm_ms", "warm median ms", ".2f"), ("warm_min_ms", "min ms", ".2f"), ("warm_max_ms", "max ms", ".2f"),
            ("warm_cpu_ms", "warm CPU ms", ".2f"),
            ("warm_iters", "warm iters", ".0f"), ("cold_solve_ms", "cold solve ms", ".1f"),
            ("cold_solve_iters", "its", ".0f"), ("ratio_solve", "cold/warm", ".1f"),
            ("cold_built_ms", "cold built ms", ".1f"), ("cold_built_iters", "its", ".0f"),
            ("ratio_built", "cold built/warm", ".1f"), ("end_error", "goal error", ".1e")]
    load = os.getloadavg()
    text = (f"spacetime.Editor: medians over {args.moves} successive moves (warm; each 1 cm), cold medians over "
            f"{args.cold} solves in the same run\n"
            f"cold solve = spacetime.solve of the edited scene with its own strategy, build included; "
            f"cold built = the editor's built NLP from the default guess\n"
            f"load average at the end: {load[0]:.2f} {load[1]:.2f} {load[2]:.2f} ({os.cpu_count()} cores)\n\n"
            + H.table(rows, cols) + "\n")
    print(text)
    (H.RESULTS / "interactive.txt").write_text(text)
    H.write("interactive", rows, {"moves": args.moves, "cold": args.cold, "loadavg": load})


if __name__ == "__main__":
    main()
