"""Time per iteration against the number of samples: Fatrop (stage-ordered lifting, Riccati recursion) vs
IPOPT + MUMPS on the same NLP and start, interleaved in one process, with the fitted exponents.

The horizon grows at a fixed step (the cart-pole: h = 20 ms, the swing-up's 2 s at 101 samples stretched,
instants at the ends; the Luxo jump: h = 25 ms with every instant and phase stretched, as
benchmarks/scaling_samples.py). Both solvers stop after ``--iters`` iterations (time per iteration does not
need the optimum); the build is not counted.

    python benchmarks/fatrop_scaling.py [--only cartpole luxo-jump] [--sizes 101 201 501 1001 2001] [--iters 10]
"""

from __future__ import annotations

import argparse
import statistics
import sys
from pathlib import Path


sys.path.insert(0, str(Path(__file__).resolve().parent))
import _harness as H  # noqa: E402

import spacetime as st  # noqa: E402
from spacetime.io.scene import load_scene  # noqa: E402
from spacetime.solver import CompiledProblem, SolverOptions  # noqa: E402

ROOT = Path(__file__).resolve().parents[1] / "examples"


def stretched(example: str, n: int):
    # the scene's uniform base grid (a refined scene, the shipped luxo-jump, on its base step's grid)
    p0 = load_scene(ROOT / f"{example}.toml").problem
    p0 = p0.with_samples(41 if example.startswith("luxo") else p0.samples)
    return p0.stretched((n - 1) * p0.h, n)


def per_iteration(cp: CompiledProblem, x0) -> tuple[float, int]:
    m = cp.solve(x0=x0)
    return m.solver.wall_s / max(m.solver.iterations, 1), m.solver.iterations


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", nargs="*", default=["cartpole", "luxo-jump"])
    ap.add_argument("--sizes", type=int, nargs="*", default=[101, 201, 501, 1001, 2001])
    ap.add_argument("--iters", type=int, default=10)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    rows = []
    for ex in args.only:
        for n in args.sizes:
            p = stretched(ex, n)
            cps = {name: CompiledProblem(p, SolverOptions(name=name, max_iter=args.iters)) for name in ("ipopt", "fatrop")}
            x0 = cps["ipopt"].tr.initial_guess()
            times = {k: [] for k in cps}
            its = {}
            for _ in range(args.repeats):
                for name, cp in cps.items():
                    t, its[name] = per_iteration(cp, x0)
                    times[name].append(t)
            for name in cps:
                L = cps[name].fatrop.L if cps[name].fatrop is not None else None
                rows.append({"problem": ex, "n": n, "solver": name, "iters": its[name],
                             "ms_per_iter": 1e3 * statistics.median(times[name]),
                             "nx_nu": f"{max(L.nx)}+{max(L.nu)}" if L is not None else "-"})
                print(H.table([rows[-1]], COLS).splitlines()[-1], flush=True)
    print(H.table(rows, COLS))
    fits = []
    for ex in args.only:
        for name in ("ipopt", "fatrop"):
            r = [x for x in rows if x["problem"] == ex and x["solver"] == name]
            if len(r) >= 2:
                k = H.fit([x["n"] for x in r], [x["ms_per_iter"] for x in r])
                fits.append({"problem": ex, "solver": name, "exponent": k})
    print(H.table(fits, [("problem", "problem", ""), ("solver", "solver", ""), ("exponent", "exponent: ms/iteration", ".2f")]))
    print("wrote", H.write("fatrop_scaling_" + "_".join(args.only), rows + fits, {"iters": args.iters, "repeats": args.repeats}))


COLS = [("problem", "problem", ""), ("n", "samples", ""), ("solver", "solver", ""), ("iters", "iters", ".0f"),
        ("ms_per_iter", "ms/iteration", ".2f"), ("nx_nu", "max nx+nu", "")]

if __name__ == "__main__":
    main()
