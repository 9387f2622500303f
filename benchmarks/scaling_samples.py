"""How build time, time per iteration and memory grow with the number of samples (fitted exponents).

The horizon grows with the samples at a fixed step h (the particle: h = 1 ms, rest to rest from a to b;
``luxo-hops``, the default Luxo: examples/luxo-jump.toml repeated (samples - 1) / 40 times end to end,
``spacetime.hops``, so the motion gets longer as a motion does; ``luxo-jump``: one jump, h = 25 ms, every
instant and phase of the scene stretched with the duration, a 250-s jump at 10,000 samples). Each size runs
in a fresh process, so the peak resident memory is that size's own; the solver stops after a fixed number
of iterations (time per iteration does not need the optimum). The Luxo jump is built
with its default derivatives (stage by stage, transcription/stagewise.py); ``--mode mx`` builds it
without ``expand`` and with CasADi's derivatives (what was measured before), ``--mode bspline|wavelet``
puts its positions in a reduced basis.

    python benchmarks/scaling_samples.py [--sizes 101 316 1001 3162 10001] [--iters 5]
    python benchmarks/scaling_samples.py --only luxo-hops --sizes 41 161 641 2561 10241 --luxo-max 10241
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path


sys.path.insert(0, str(Path(__file__).resolve().parent))
import _harness as H  # noqa: E402

CHILD = r"""
import json, resource, sys, time
import numpy as np
import spacetime as st
from spacetime.solver import CompiledProblem, SolverOptions
problem, n, iters, mode, extra = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), sys.argv[4], json.loads(sys.argv[5])
base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
if problem == "particle":
    h = 1e-3
    T = (n - 1) * h
    p = st.Problem(st.Particle(mass=1.0, dim=2, gravity=(0, -9.81)), duration=T, samples=n)
    p.add(st.Position((0, 0)).at_start(), st.Position((1, 0)).at_end(),
          st.Velocity((0, 0)).at_start(), st.Velocity((0, 0)).at_end())
    p.minimize(st.Effort("jet"))
    opts = SolverOptions(max_iter=iters)
else:
    from spacetime.io.scene import load_scene
    from dataclasses import replace
    sticking = False if extra.pop("rank_full", False) else extra.pop("redundant_sticking", "auto")
    sc = load_scene("examples/luxo-jump.toml")
    p0 = sc.problem.with_samples(41)
    p0 = p0.replaced(formulation=replace(p0.formulation, redundant_sticking=sticking))  # the 25 ms grid this benchmark was written on (the scene refines its flight)
    if problem == "luxo-hops":  # n = K (samples per hop - 1) + 1: K hops end to end (spacetime.hops)
        from spacetime.hops import repeat_hops
        p = repeat_hops(p0, max(1, round((n - 1) / (p0.samples - 1))))
        n = p.samples
    else:  # one jump stretched to n samples at the scene's step
        p = p0.stretched((n - 1) * p0.h, n)
    opts = SolverOptions(max_iter=iters, options=({"expand": False} if mode == "mx" else {}) | extra)
    if mode != "default":
        from spacetime.basis import Basis
        if mode in ("bspline", "wavelet"):
            p = p.with_basis(Basis(mode))
t0 = time.perf_counter()
cp = CompiledProblem(p, opts)
build = time.perf_counter() - t0
c0 = time.process_time()
m = cp.solve()
cpu = time.process_time() - c0  # CPU seconds: on a shared machine the wall clock counts the others too
peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
print(json.dumps({"problem": problem, "mode": mode, "stagewise": cp.stagewise, "n": n, "unknowns": cp.tr.nw, "build_s": build, "solve_s": m.solver.wall_s,
                  "free": int((cp.tr.lbx < cp.tr.ubx).sum()),
                  "iterations": m.solver.iterations, "per_iter_ms": 1e3 * m.solver.wall_s / max(m.solver.iterations, 1),
                  "cpu_per_iter_ms": 1e3 * cpu / max(m.solver.iterations, 1),
                  "peak_mb": peak / 1024, "above_import_mb": (peak - base) / 1024}))
"""


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="*", default=[101, 316, 1001, 3162, 10001])
    ap.add_argument("--iters", type=int, default=5)
    ap.add_argument("--only", nargs="*", default=["particle", "luxo-hops"],
                    help="particle, luxo-hops (the Luxo jump repeated: samples / 40 hops, spacetime.hops) or "
                         "luxo-jump (one jump stretched over the samples at the scene's step)")
    ap.add_argument("--mode", default="default", choices=["default", "mx", "bspline", "wavelet"],
                    help="Luxo jump: default (samples, stage-by-stage derivatives), mx (samples, the unexpanded MX "
                         "graph and CasADi's derivatives: the measurement before stage-by-stage derivatives), or "
                         "the positions in a bspline / wavelet basis")
    ap.add_argument("--luxo-max", type=int, default=1001,
                    help="largest Luxo size: beyond, IPOPT's factorizations from the stretched guess dominate "
                         "(1001 samples: 8 of 10 s in MUMPS, 2 s in our functions) and 3162 takes minutes")
    ap.add_argument("--ipopt", default="{}", help='solver options as JSON, e.g. \'{"ipopt.mumps_permuting_scaling": 0}\'; '
                    '"rank_full": true always leaves out the planar contact rows that are linearly dependent, '
                    '"redundant_sticking": true always keeps them (the Luxo; default "auto": kept up to 400 samples)')
    ap.add_argument("--out", default="scaling_samples", help="name of the JSON file under benchmarks/results/")
    args = ap.parse_args()
    root = Path(__file__).resolve().parents[1]
    rows, fits = [], []
    for prob in args.only:
        res = []
        for n in [n for n in args.sizes if not prob.startswith("luxo") or n <= args.luxo_max]:
            out = subprocess.run([sys.executable, "-c", CHILD, prob, str(n), str(args.iters), args.mode, args.ipopt], cwd=root,
                                 capture_output=True, text=True, check=True)
            r = json.loads(out.stdout.strip().splitlines()[-1])
            r["build_ms"], r["solve_ms"] = 1e3 * r["build_s"], 1e3 * r["solve_s"]
            res.append(r)
            print(H.table([r], COLS).splitlines()[-1], flush=True)
        rows += res
        ns = [r["n"] for r in res]
        big = [k for k, n in enumerate(ns) if n >= 1000] if sum(n >= 1000 for n in ns) >= 2 else list(range(len(ns)))
        sel = lambda key, ks: ([ns[k] for k in ks], [res[k][key] for k in ks])  # noqa: E731
        fits.append({"problem": prob, "time_per_iteration": H.fit(ns, [r["per_iter_ms"] for r in res]),
                     "cpu_per_iteration": H.fit(ns, [r["cpu_per_iter_ms"] for r in res]),
                     "cpu_big": H.fit(*sel("cpu_per_iter_ms", big)),
                     "memory": H.fit(ns, [r["above_import_mb"] for r in res]),
                     "build": H.fit(ns, [r["build_ms"] for r in res]),
                     "time_big": H.fit(*sel("per_iter_ms", big)), "memory_big": H.fit(*sel("above_import_mb", big)),
                     "big_from": ns[big[0]]})
    print(H.table(rows, COLS))
    print()
    print(H.table(fits, [("problem", "problem", ""), ("time_per_iteration", "exponent: time/iteration", ".2f"),
                         ("cpu_per_iteration", "exponent: CPU/iteration", ".2f"),
                         ("memory", "exponent: memory", ".2f"), ("build", "exponent: build", ".2f"),
                         ("big_from", "large n from", ""), ("time_big", "exponent, large n: time/iteration", ".2f"), ("cpu_big", "exponent, large n: CPU/iteration", ".2f"),
                         ("memory_big", "exponent, large n: memory", ".2f")]))
    print("wrote", H.write(args.out, rows + [dict(f, fit=True) for f in fits], {"iters": args.iters, "ipopt": args.ipopt}))


COLS = [("problem", "problem", ""), ("n", "samples", ""), ("unknowns", "unknowns", ""), ("build_ms", "build ms", ".1f"),
        ("iterations", "iters", ""), ("per_iter_ms", "ms/iteration", ".2f"), ("cpu_per_iter_ms", "CPU ms/iteration", ".2f"),
        ("above_import_mb", "MB above import", ".1f")]

if __name__ == "__main__":
    main()
