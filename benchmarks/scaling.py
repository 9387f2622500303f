"""Scaling: time and unknowns as the motion gets longer, for each basis.

The particle hops over 1x, 4x and 16x durations (one 1-s hop per waypoint, 2 m up and down, with
samples growing in proportion: 100 per second). For each basis: unknowns the NLP has (and, adaptive,
how many it used), build + solve time, and accuracy against the samples basis on the same grid (relative
cost difference and the largest position difference, metres). Targets (issue 4): time grows at most
linearly with duration; the wavelet basis uses >= 3x fewer unknowns than samples on the longest motion
for the same accuracy.

    .venv/bin/python benchmarks/scaling.py [--per-second 100] [--hops 1 4 16]

Other characters plug in through ``PROBLEMS`` (a function hops -> Problem); forces are "derived"
(inverse dynamics) for fully actuated characters and samples otherwise.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import spacetime as st
from spacetime.basis import Basis
from spacetime.transcription import transcribe

G = 9.81


def particle_hops(hops: int, per_second: int) -> st.Problem:
    p = st.Problem(st.Particle(dim=2, gravity=(0, -G)), float(hops), per_second * hops + 1)
    p.add(st.Position((0.0, 0.0)).at_start(), st.Velocity((0.0, 0.0)).at_start(),
          st.Velocity((0.0, 0.0)).at_end())
    for j in range(1, hops + 1):
        goal = st.Position((float(j), 2.0 if j % 2 else 0.0))
        p.add(goal.at_end() if j == hops else goal.at(float(j)))
    p.minimize(st.Effort("jet"))
    return p


PROBLEMS = {"particle": particle_hops}


def configs(fully_actuated: bool):
    fb = Basis("derived") if fully_actuated else Basis()
    return [("samples", Basis(), Basis(), False), ("bspline", Basis("bspline"), fb, False),
            ("wavelet", Basis("wavelet"), fb, False), ("wavelet adaptive", Basis("wavelet"), fb, True)]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--per-second", type=int, default=100)
    ap.add_argument("--hops", type=int, nargs="*", default=[1, 4, 16])
    ap.add_argument("--problem", default="particle", choices=sorted(PROBLEMS))
    a = ap.parse_args()
    make = PROBLEMS[a.problem]
    print(f"scaling: {a.problem}, {a.per_second} samples per second")
    print(f"{'hops':>4s} {'samples':>7s}  {'basis':<17s} {'unknowns':>8s} {'used':>6s} {'ratio':>6s} "
          f"{'build s':>8s} {'solve s':>8s} {'total s':>8s} {'cost':>14s} {'rel err':>9s} {'max |dq|':>9s}  status")
    for k in a.hops:
        base = make(k, a.per_second)
        fa = transcribe(base).nu == transcribe(base).nq
        ref = None
        for label, bq, bu, adaptive in configs(fa):
            p = base.with_basis(bq, bu)
            t0 = time.perf_counter()
            m = st.solve(p, continuation=False, adaptive=adaptive)
            total = time.perf_counter() - t0
            b = (m.basis or {})
            nw = b.get("unknowns", transcribe(p).nw if ref is None else None) or transcribe(p).nw
            used = b.get("unknowns_used", nw)
            if ref is None:
                ref, ref_used = m, used
            err = abs(m.objective - ref.objective) / abs(ref.objective)
            dq = float(np.abs(m.q - ref.q).max())
            print(f"{k:4d} {base.samples:7d}  {label:<17s} {nw:8d} {used:6d} {ref_used / used:6.1f} "
                  f"{m.solver.build_s:8.3f} {m.solver.wall_s:8.3f} {total:8.3f} {m.objective:14.6f} "
                  f"{err:9.2e} {dq:9.2e}  {m.status}", flush=True)


if __name__ == "__main__":
    main()
