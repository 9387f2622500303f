"""Finite differences against Hermite-Simpson (both forms): unknowns, iterations, time, cost, local error.

    PYTHONPATH=src python benchmarks/collocation.py [particle cartpole acrobot] [--samples=26,51,101,201]

Each example is solved by ``spacetime.solve`` (its default strategy) with each transcription at each sample
count. The error column is the worst one-interval replay error (``spacetime.validation.intervals``: MuJoCo,
RK4, from the plan's state with its forces; rad, translations in m / L) for the articulated figures, and the
cost's distance from the analytic optimum 108.2361 for the particle (which has no MuJoCo model). Read off
"unknowns and time to reach the same error" by going down each transcription's rows to the first error
below a tolerance. The articulated figures are also solved by both transcriptions from the finite differences'
optimum on the finest grid (single solves), so that the two can be compared on one local optimum.
Prints a Markdown table and writes benchmarks/results/collocation.json.
"""

from __future__ import annotations

import sys
import time
from dataclasses import replace
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _harness import write  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SCHEMES = ("finite-differences", "hermite-simpson", "hermite-simpson-separated")
PARTICLE_OPTIMUM = 108.2361


def run(name: str, samples: int, scheme: str, init=None) -> tuple[dict, object]:
    import numpy as np

    import spacetime
    from spacetime.formulation import Formulation
    from spacetime.io.scene import load_scene
    from spacetime.transcription import transcribe
    from spacetime.validation.intervals import interval_replays

    p = replace(load_scene(ROOT / "examples" / f"{name}.toml").problem, samples=samples,
                formulation=Formulation(transcription=scheme))
    t0 = time.perf_counter()
    m = spacetime.solve(p) if init is None else spacetime.solve(p, init=init, multistart=False)
    wall = time.perf_counter() - t0
    if name == "particle":
        err = abs(m.objective - PARTICLE_OPTIMUM)
    else:
        err = float(np.max(interval_replays(m).normalized))
    label = scheme if init is None else f"{scheme}, from FD's finest optimum"
    return {"example": name, "transcription": label, "samples": samples, "unknowns": int(transcribe(p).nw),
            "iterations": int(m.solver.iterations), "time_s": round(wall, 3), "status": m.status,
            "cost": float(m.objective), "error": err}, m


def main(argv: list[str]) -> None:
    names = [a for a in argv if not a.startswith("--")] or ["particle", "cartpole", "acrobot"]
    counts = [26, 51, 101, 201]
    for a in argv:
        if a.startswith("--samples"):
            counts = [int(x) for x in a.split("=", 1)[1].split(",")]
    rows = []
    print("| example | transcription | samples | unknowns | iterations | time (s) | cost | worst error |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    for name in names:
        found: dict[tuple[str, int], object] = {}
        for scheme in SCHEMES:
            for n in counts:
                r, found[scheme, n] = run(name, n, scheme)
                rows.append(r)
                _print(r)
        if name == "particle":
            continue
        # One branch: both transcriptions started from the finest finite-difference optimum on every grid
        # (a nonconvex problem's default strategy may land the two on different local optima).
        common = found["finite-differences", max(counts)]
        for scheme in SCHEMES:
            for n in counts:
                r, _ = run(name, n, scheme, init=common)
                rows.append(r)
                _print(r)
    write("collocation", rows, {"samples": counts})


def _print(r: dict) -> None:
    st = "" if r["status"] == "optimal" else f" ({r['status']})"
    print(f"| {r['example']} | {r['transcription']} | {r['samples']} | {r['unknowns']} | {r['iterations']} | "
          f"{r['time_s']:.2f} | {r['cost']:.4f}{st} | {r['error']:.2e} |", flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])
