"""The Luxo jump on a fine grid from several starts and IPOPT settings (docs/journal/benchmarks-2026.md, "The Luxo jump on
fine grids"): iterations and result of each solve, one process, the grids sharing the figure's stage
derivatives (as the default strategy's grids reached warm do).

    python benchmarks/luxo_finegrid.py N KIND[:SETTING] ...

KIND: warm (from the 41-sample alternating optimum), warmlin (from the 41-sample line optimum), alt (the
alternating start), lin (the straight line), ladder-81-161 (warm through those grids up to N). SETTING: a key
of SETTINGS (default: IPOPT's defaults as Spacetime sets them). RMAX=81 in the environment sets
``Formulation.redundant_sticking_max_samples`` (the dependent sticking rows left out above 81 samples).
"""

import os
import sys
import time
from pathlib import Path

from spacetime.formulation import Formulation
from spacetime.io.scene import load_scene
from spacetime.solver import CompiledProblem, SolverOptions
from spacetime.solver.multistart import alternating_guess
from spacetime.transcription.shared import SharedDynamics

SETTINGS = {
    "default": {},
    "adaptive": {"ipopt.mu_strategy": "adaptive"},
    "mu4": {"ipopt.mu_init": 1e-4},
    "bp": {"ipopt.bound_push": 1e-6, "ipopt.bound_frac": 1e-6},
    "noscale": {"ipopt.nlp_scaling_method": "none"},
    "perm0": {"ipopt.mumps_permuting_scaling": 0},
    "pcd": {"ipopt.perturb_always_cd": "yes"},
    "piv8": {"ipopt.mumps_pivtol": 1e-8},
    "lbfgs": {"ipopt.hessian_approximation": "limited-memory"},
}


SHARED = SharedDynamics()  # the grids of this run share the figure's dynamics, as one solve's grids do


def run(p, settings, label, init=None, x0=None):
    t0 = time.perf_counter()
    cp = CompiledProblem(p, SolverOptions(options=dict(settings), shared=SHARED), lazy=True)
    m = cp.solve(init=init, x0=x0)
    print(f"{label:28s} n={p.samples} {m.status:15s} cost={m.objective:.6f} viol={m.max_violation:.1e} "
          f"it={m.solver.iterations} wall={m.solver.wall_s:.1f}s total={time.perf_counter() - t0:.1f}s "
          f"{cp.last['stats'].get('return_status')}", flush=True)
    return m


def main() -> None:
    base = load_scene(Path(__file__).resolve().parents[1] / "examples" / "luxo-jump.toml").problem
    if os.environ.get("RMAX"):
        base = base.replaced(formulation=Formulation(redundant_sticking_max_samples=int(os.environ["RMAX"])))
    n, variants = int(sys.argv[1]), sys.argv[2:]
    cp41 = CompiledProblem(base.with_samples(41), SolverOptions(shared=SHARED), lazy=True)
    alt41 = cp41.solve(x0=alternating_guess(cp41.tr))
    lin41 = cp41.solve()
    print(f"41 samples: alternating {alt41.objective:.6f} ({alt41.solver.iterations} it), "
          f"line {lin41.objective:.6f} ({lin41.solver.iterations} it)", flush=True)
    for v in variants:
        kind, _, name = v.partition(":")
        s = SETTINGS[name or "default"]
        p = base.with_samples(n)
        if kind == "warm":
            run(p, s, v, init=alt41)
        elif kind == "warmlin":
            run(p, s, v, init=lin41)
        elif kind == "lin":
            run(p, s, v)
        elif kind == "alt":
            tr = CompiledProblem(p, SolverOptions(shared=SHARED), lazy=True).tr
            run(p, s, v, x0=alternating_guess(tr))
        elif kind.startswith("ladder"):
            m = alt41
            for g in [int(x) for x in kind.split("-")[1:]] + [n]:
                m = run(base.with_samples(g), s, f"{v} step {g}", init=m)
        else:
            raise SystemExit(f"unknown kind {kind!r}")


if __name__ == "__main__":
    main()
