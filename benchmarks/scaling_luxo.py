"""Scaling with the duration: the Luxo jump repeated 1x, 4x, 16x (issue 4), for each basis.

The motion is ``spacetime.hops.repeat_hops`` of examples/luxo-jump.toml (read at run time, so a redesign
of that scene is picked up): K hops end to end, the landing pose of hop k required at the end of hop k
(shifted K - 1 hop lengths: the scene's own displacement), rest at both ends, each contact point one
contact over all its phases, samples growing in proportion (the scene's samples per hop). One solve per
row, from the default guess (``st.solve(p, continuation=False, multistart=False)``: the single solve,
not the multi-start pipeline), each in a fresh process (peak memory is that row's own).

Configurations:
  samples            the default NLP (one coefficient per sample; the planar contact rows that are linearly
                     dependent on the others kept up to 400 samples, left out beyond:
                     ``Formulation.redundant_sticking = "auto"``; docs/journal/benchmarks-2026.md)
  kept               the same with those rows always kept (``redundant_sticking = True``, the
                     default before)
  rank-full          the same with those rows always left out (``redundant_sticking = False``)
  bspline / wavelet  positions *and* forces in that basis (weak Newtonian rows, contact forces pushing by
                     bounds on their coefficients (bspline) or rows on the samples (wavelet), weak kinematic
                     rows: docs/bases.md). bspline has as many control
                     points as the default wavelet basis has functions (the same space: the B-splines of its
                     finest level); the bspline default, one per 4 samples, is too coarse to let the base go
                     between its contact phases (a SceneError). With the forces in samples a reduced position
                     basis is overconstrained (the unactuated root's Newtonian rows on every sample outnumber
                     the coefficients); derived forces need a fully actuated figure.
  default            the samples basis through the default strategy (``st.solve(p)``: multi-start over the
                     ladder of coarse grids), the reference on the scene's refined grid (``--grid scene``),
                     where a single solve from the line ends on another optimum (docs/articulated.md)
  continuation       the samples basis, coarse-to-fine (``continuation=True``: the base grid, a quarter of its
                     intervals, ..., each stage warm from the one below)
  samples from X     the samples basis, one solve warm from the motion of row X of the same K (X listed
                     before it): the samples basis's optimum next to X's, which tells a reduced basis's
                     other local optimum from its error
  bspline-phase      positions and forces in the default bspline basis with ``phase_knots`` (a triple knot
  wavelet-phase      at every lift-off and touch-down of a contact; the wavelet hierarchy with them in every
                     level): the reduced bases that solve the jump.

Columns: unknowns, iterations, build and solve s, ms per iteration, cost, max violation, status, and
against the reference row of the same K (``--reference``, samples by default): relative cost difference and
max |q - q_reference| (m or rad); the pointwise Newtonian residual (N, N m: the weak rows' error); fitted
exponents of solve time and time per iteration against the grid's size. The default strategy's iterations
and solve time are those of all its solves (coarse grids and every candidate).

Grids: ``--grid 41`` (the default) puts 41 equally spaced samples in each hop (h = 25 ms, the grid the
first tables were measured on: under-resolved, its optimum an artefact of the stencil); ``--grid scene``
keeps the scene's own grid in each hop, refined stretches included (607 samples a hop for the shipped
jump, the grid on which it passes MuJoCo's checks).

    python benchmarks/scaling_luxo.py [--hops 1 4 16] [--configs samples kept rank-full bspline wavelet]
        [--grid 41|scene] [--reference samples] [--max-iter 3000] [--max-iter-reduced 100] [--ipopt '{"ipopt.mumps_permuting_scaling": 0}']
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _harness as H  # noqa: E402

CHILD = r"""
import json, resource, sys, time
from pathlib import Path
import numpy as np
base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
import spacetime as st
from dataclasses import replace
from spacetime.basis import Basis
from spacetime.hops import repeat_hops
from spacetime.io.scene import load_scene
K, config, max_iter, extra, qfile, scene, grid = int(sys.argv[1]), sys.argv[2], int(sys.argv[3]), json.loads(sys.argv[4]), sys.argv[5], sys.argv[6], sys.argv[7]
one = load_scene(scene).problem
one = one.replaced(formulation=replace(one.formulation,
                                       redundant_sticking={"rank-full": False, "kept": True}.get(config, "auto")))
p = repeat_hops(one if grid == "scene" else one.with_samples(41), K)  # 41 samples a hop, as measured (docs/bases.md)
if config == "wavelet":
    p = p.with_basis(Basis("wavelet"), Basis("wavelet"))
elif config in ("bspline-phase", "wavelet-phase"):  # plus triple knots at lift-off and touch-down
    b = Basis(config.split("-")[0], phase_knots=True)
    p = p.with_basis(b, b)
elif config == "bspline":  # the wavelet's space (its finest level): the default, one per 4 samples, cannot release the contacts
    b = Basis("bspline", control_points=Basis("wavelet").size(p.samples))
    p = p.with_basis(b, b)
t0, c0 = time.perf_counter(), time.process_time()
init = None
if config.startswith("samples from "):  # the samples basis warm from another row's motion: the optimum nearby
    init = st.Motion.load(Path(qfile).with_name(f"q_{K}_{config.split()[-1]}.npy.json"))
limited = st.SolverOptions(max_iter=max_iter, options=extra)
if config == "default":  # the strategy a user gets, with its iteration limit: the limit decides which candidates run
    m = st.solve(p, st.SolverOptions(options=extra))
elif config == "continuation":  # coarse-to-fine over the samples basis's ladder of grids, no multi-start
    m = st.solve(p, limited, continuation=True)
else:
    m = st.solve(p, limited, continuation=False, multistart=False, init=init)
m.save(qfile + ".json")
total, cpu = time.perf_counter() - t0, time.process_time() - c0  # CPU: the wall clock counts other jobs too
peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
np.save(qfile, m.q)
b = (m.basis or {})
from spacetime import solve_log
from spacetime.transcription import transcribe
tr = transcribe(p)
iters, wall = int(m.solver.iterations), m.solver.wall_s
if config == "default":  # the strategy's every solve, coarse grids and candidates included
    iters, wall = solve_log.iterations(m.solve_log), solve_log.seconds(m.solve_log)
elif config == "continuation" and solve_log.of(m.solve_log, "continuation"):  # (one grid: a single solve)
    iters, wall = solve_log.iterations(m.solve_log), solve_log.seconds(m.solve_log)
elif "Degrees_Of_Freedom" in m.solver.return_status or not 0 <= iters <= max_iter:
    iters = 0  # IPOPT refused to start (fewer unknowns than equality rows): its iteration count is garbage
it = max(iters, 1)
nlp = tr.nlp()
print(json.dumps({"hops": K, "config": config, "samples": p.samples, "n": p.n, "unknowns": tr.nw, "free": int((tr.lbx < tr.ubx).sum()),
                  "equalities": int((nlp["lbg"] == nlp["ubg"]).sum()),
                  "iterations": iters, "build_s": m.solver.build_s, "solve_s": wall, "total_s": total, "cpu_s": cpu,
                  "ms_per_iteration": 1e3 * wall / it if iters else None,
                  "cpu_ms_per_iteration": 1e3 * cpu / it if iters else None, "cost": m.objective, "max_violation": m.max_violation,
                  "status": m.status if "Degrees_Of_Freedom" not in m.solver.return_status else "too few dof", "pointwise": b.get("pointwise_newton_residual"), "mb": (peak - base) / 1024}))
"""


COLS = [("hops", "hops", ""), ("samples", "samples", ""), ("n", "grid", ""), ("config", "basis", ""), ("unknowns", "unknowns", ""), ("free", "free", ""), ("equalities", "eq rows", ""),
        ("iterations", "iters", ""), ("build_s", "build s", ".2f"), ("solve_s", "solve s", ".2f"),
        ("ms_per_iteration", "ms/iter", ".1f"), ("cpu_s", "CPU s", ".2f"), ("cpu_ms_per_iteration", "CPU ms/iter", ".1f"), ("mb", "MB", ".0f"), ("cost", "cost", ".6f"),
        ("max_violation", "max viol", ".1e"), ("status", "status", ""), ("rel_cost", "cost vs reference", ".1e"),
        ("max_dq", "max |dq|", ".1e"), ("pointwise", "pointwise N", ".1e")]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--hops", type=int, nargs="*", default=[1, 4, 16])
    ap.add_argument("--configs", nargs="*", default=["samples", "kept", "rank-full", "bspline", "wavelet"])
    ap.add_argument("--max-iter", type=int, default=3000)
    ap.add_argument("--max-iter-reduced", type=int, default=100,
                    help="iteration limit of the bspline/wavelet rows (they do not converge on this scene, and the "
                         "wavelet's iterations are slow: 4 hops, 623 ms each against 46 ms in samples)")
    ap.add_argument("--ipopt", default="{}", help="IPOPT options as JSON")
    ap.add_argument("--scene", default="examples/luxo-jump.toml")
    ap.add_argument("--grid", choices=("41", "scene"), default="41", help="41 samples a hop, or the scene's own grid")
    ap.add_argument("--reference", default="samples", help="the config the others are compared with")
    ap.add_argument("--out", default="scaling_luxo")
    a = ap.parse_args()
    root = Path(__file__).resolve().parents[1]
    rows = []
    print(H.table([], COLS), flush=True)
    with tempfile.TemporaryDirectory() as tmp:
        for K in a.hops:
            ref_q = ref_cost = None
            for config in a.configs:
                qfile = str(Path(tmp) / f"q_{K}_{config.replace(' ', '_')}.npy")
                mi = a.max_iter if config.startswith("samples from ") or config in ("samples", "default", "continuation", "kept", "rank-full", "bspline-phase", "wavelet-phase") else a.max_iter_reduced
                out = subprocess.run([sys.executable, "-c", CHILD, str(K), config, str(mi), a.ipopt, qfile, a.scene, a.grid],
                                     cwd=root, capture_output=True, text=True)
                if out.returncode != 0:
                    print(f"{K} {config}: failed\n{out.stderr[-2000:]}", flush=True)
                    continue
                r = json.loads(out.stdout.strip().splitlines()[-1])
                q = np.load(qfile)
                if config == a.reference:
                    ref_q, ref_cost = q, r["cost"]
                if ref_q is not None:
                    r["rel_cost"] = abs(r["cost"] - ref_cost) / abs(ref_cost)
                    r["max_dq"] = float(np.abs(q - ref_q).max())
                rows.append(r)
                print(H.table([r], COLS).splitlines()[-1], flush=True)
    print()
    print(H.table(rows, COLS))
    fits = []
    ref = [r for r in rows if r["config"] == a.reference]
    for config in a.configs:
        rs = [r for r in rows if r["config"] == config]
        ns = [r.get("n", r["samples"]) for r in rs]  # the grid's size: refined stretches count
        fits.append({"config": config, "samples": " ".join(map(str, ns)),
                     "solve": H.fit(ns, [r["solve_s"] for r in rs]), "cpu": H.fit(ns, [r["cpu_s"] for r in rs]),
                     "cpu_per_iter": H.fit(ns, [r["cpu_ms_per_iteration"] or 0 for r in rs]), "per_iter": H.fit(ns, [r["ms_per_iteration"] or 0 for r in rs]),
                     "iterations": H.fit(ns, [r["iterations"] for r in rs]), "memory": H.fit(ns, [r["mb"] for r in rs]),
                     "free_ratio_last": (ref[-1]["free"] / rs[-1]["free"]) if rs and ref else None})
    print()
    print(H.table(fits, [("config", "basis", ""), ("samples", "samples", ""), ("solve", "exponent: solve time", ".2f"), ("cpu", "exponent: CPU time", ".2f"),
                         ("cpu_per_iter", "exponent: CPU/iteration", ".2f"),
                         ("per_iter", "exponent: time/iteration", ".2f"), ("iterations", "exponent: iterations", ".2f"),
                         ("memory", "exponent: memory", ".2f"), ("free_ratio_last", "free unknowns: samples / these (longest)", ".1f")]))
    print("wrote", H.write(a.out, rows + [dict(f, fit=True) for f in fits], {"hops": a.hops, "ipopt": a.ipopt,
                                                                          "max_iter": a.max_iter, "max_iter_reduced": a.max_iter_reduced,
                                                                          "scene": a.scene, "grid": a.grid}))


if __name__ == "__main__":
    main()
