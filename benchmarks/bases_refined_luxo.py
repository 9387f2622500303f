"""Reduced bases on the shipped luxo-jump's refined grid (161 base samples, the flight 10x finer: 607).

The samples basis is solved first with the default strategy (``st.solve(p)``) and saved; then, for each
basis (positions and forces in it, phase knots on), one single solve from the default guess and one warm
from the samples-basis optimum (``st.solve(q, opts, continuation=False, multistart=False, init=...)``),
each limited to ``--wall`` seconds of IPOPT. Each motion whose violation is small is checked as
``spacetime validate`` checks a jump (COM error in flight, worst work-energy step, flight replay verdicts).
Results: docs/bases.md, "Bases on refined grids".

    PYTHONPATH=src python benchmarks/bases_refined_luxo.py --control-points 41 81 161 --wavelet --out /tmp/br
    PYTHONPATH=src python benchmarks/bases_refined_luxo.py --control-points 161 --forces samples
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

import spacetime as st
from spacetime.io.scene import load_scene
from spacetime.motion import Motion
from spacetime.solver import SolverOptions
from spacetime.transcription import transcribe
from spacetime.validate import energy_balance, flight_check, flight_replays

SCENE = Path(__file__).resolve().parents[1] / "examples" / "luxo-jump.toml"


def checks(m: Motion) -> str:
    try:
        fl, eb, fr = flight_check(m), energy_balance(m), flight_replays(m)
        return (f"COM {fl.com_error:.3g} WE {eb.worst_step:.3g} "
                f"replays {[(round(r.report.max_drift, 4), r.verdict) for r in fr]}")
    except Exception as e:  # a motion too far from physical for a check
        return f"validate error {str(e)[:100]}"


def unknowns(tr) -> str:
    return f"nw {tr.nw} free {tr.nw - int(np.sum(tr.lbx == tr.ubx))}"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--control-points", type=int, nargs="*", default=[41, 81, 161])
    ap.add_argument("--wavelet", action="store_true", help="also the default wavelet basis with phase knots")
    ap.add_argument("--forces", choices=("same", "samples"), default="same")
    ap.add_argument("--wall", type=float, default=170.0)
    ap.add_argument("--out", type=Path, default=Path("/tmp/bases_refined_luxo"))
    a = ap.parse_args()
    a.out.mkdir(parents=True, exist_ok=True)
    p = load_scene(SCENE).problem
    saved = a.out / "samples.json"
    if not saved.exists():
        t = time.perf_counter()
        m0 = st.solve(p)
        m0.save(saved)
        print(f"samples (default strategy) {m0.status} cost {m0.objective:.6f} its {m0.solver.iterations} "
              f"wall {time.perf_counter() - t:.1f}s {unknowns(transcribe(p))} {checks(m0)}", flush=True)
    m0 = Motion.load(saved)
    bases = [(f"bspline{cp}+pk", st.Basis("bspline", control_points=cp, phase_knots=True)) for cp in a.control_points]
    if a.wavelet:
        bases.append(("wavelet+pk", st.Basis("wavelet", phase_knots=True)))
    opts = SolverOptions(max_iter=3000, options={"ipopt.max_wall_time": a.wall})
    for name, b in bases:
        q = p.with_basis(b, b if a.forces == "same" else st.Basis())
        tr = transcribe(q)
        for start, init in (("default", None), ("warm", m0)):
            t = time.perf_counter()
            m = st.solve(q, opts, continuation=False, multistart=False, init=init)
            dt = time.perf_counter() - t
            m.save(a.out / f"{name}-{a.forces}-{start}.json")
            pw = (m.basis or {}).get("pointwise_newton_residual", float("nan"))
            v = checks(m) if m.max_violation < 1e-3 else "(not validated)"
            print(f"{name:14s} forces {a.forces:7s} {start:8s} {m.status:18s} cost {m.objective:.6f} "
                  f"its {m.solver.iterations} wall {dt:.1f}s viol {m.max_violation:.2e} {unknowns(tr)} "
                  f"pointwise {pw:.3g} {v}", flush=True)


if __name__ == "__main__":
    main()
