"""Build time of an articulated NLP against its number of samples, and the cost of one derivative call.

For each sample count: the time of ``CompiledProblem(problem)`` (transcription + nlpsol), and the time of
one evaluation of the constraint Jacobian and of the Lagrangian Hessian at the initial guess (the
functions IPOPT calls once per iteration), with the stage-by-stage derivatives (the default for
articulated figures, ``transcription/stagewise.py``) and, interleaved, CasADi's derivatives of the
expanded graph (``--casadi``; up to ``--casadi-max`` samples: they take seconds to build).

    python benchmarks/build_samples.py [--example luxo-jump] [--samples 50 100 200 400] [--repeats 3] [--casadi]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from dataclasses import replace
from pathlib import Path

import casadi as ca
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _harness as H  # noqa: E402

from spacetime.io.scene import load_scene  # noqa: E402
from spacetime.solver import CompiledProblem, SolverOptions  # noqa: E402

ROOT = Path(__file__).resolve().parents[1] / "examples"


def one(problem, stagewise: bool, calls: int = 20) -> dict:
    problem = problem.replaced(formulation=replace(problem.formulation, stagewise=stagewise))
    t0 = time.perf_counter()
    cp = CompiledProblem(problem, SolverOptions())
    build = time.perf_counter() - t0
    solver = cp.solver_variant(False)
    x = cp.tr.initial_guess()
    ng = len(cp.nlp["lbg"])
    lam = np.random.default_rng(0).standard_normal(ng)
    out = {"build_s": build, "stagewise": cp.stagewise, "nw": cp.tr.nw, "ng": ng}
    for name, args in (("nlp_jac_g", (x, ca.DM(0, 1))), ("nlp_hess_l", (x, ca.DM(0, 1), 1.0, lam))):
        f = solver.get_function(name)
        f(*args)
        t = time.perf_counter()
        for _ in range(calls):
            f(*args)
        out[name + "_ms"] = (time.perf_counter() - t) / calls * 1e3
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--example", default="luxo-jump")
    ap.add_argument("--samples", type=int, nargs="*", default=[50, 100, 200, 400])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--casadi", action="store_true", help="also CasADi's derivatives of the expanded graph")
    ap.add_argument("--casadi-max", type=int, default=200)
    args = ap.parse_args()
    sc = load_scene(ROOT / f"{args.example}.toml")
    rows = []
    for n in args.samples:
        p = sc.problem.with_samples(n)
        one(p, True, calls=1)  # warm-up
        modes = {"stagewise": True}
        if args.casadi and n <= args.casadi_max:
            modes["casadi-expand"] = False
        runs: dict[str, list[dict]] = {m: [] for m in modes}
        for _ in range(args.repeats):
            for m, sw in modes.items():
                runs[m].append(one(p, sw))
        for m, rs in runs.items():
            row = {"example": args.example, "n": n, "derivatives": m, "nw": rs[0]["nw"], "ng": rs[0]["ng"]}
            for k in ("build_s", "nlp_jac_g_ms", "nlp_hess_l_ms"):
                row[k] = statistics.median(r[k] for r in rs)
            row["build_ms"] = row["build_s"] * 1e3
            rows.append(row)
            print(H.table([row], COLS).splitlines()[-1], flush=True)
    print(H.table(rows, COLS))
    print("wrote", H.write("build_samples", rows, {"repeats": args.repeats, "example": args.example}))


COLS = [("example", "example", ""), ("n", "samples", ""), ("nw", "unknowns", ""), ("ng", "rows", ""),
        ("derivatives", "derivatives", ""), ("build_ms", "build ms", ".1f"), ("nlp_jac_g_ms", "jac_g ms", ".2f"),
        ("nlp_hess_l_ms", "hess_l ms", ".2f")]

if __name__ == "__main__":
    main()
