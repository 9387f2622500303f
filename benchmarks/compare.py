"""Spacetime against the peers on the particle, the cart-pole, the acrobot and the Luxo jump, in one run.

Every row solves the same NLP on the same samples (see benchmarks/peers.py and benchmarks/particle.py);
ours and the peers run interleaved (A B C A B C ...) in one process, and the table shows medians over
the repeats. "max viol" is recomputed independently of both codes (MuJoCo + numpy) from the returned
trajectory; "ours/peer" is the ratio of total times (build + solve + reading the result).
"spacetime" is one CompiledProblem(problem).solve() from the straight-line guess (the same NLP and start as
the peers); "drake-dircol" (when ``drake`` is installed, contact-free figures) is Drake's DirectCollocation
+ SNOPT on the same MJCF model, duration, knots and bounds, its own Hermite-Simpson discretization (run once
per row, not repeated); "spacetime+solve()" is spacetime.solve(problem) with its default strategy (for articulated
figures: multi-start and a resolution check, several solves; its ratio is to Opti). "spacetime+fatrop"
(``--fatrop``) is the single solve with ``SolverOptions(name="fatrop")``: CasADi's Fatrop on the stage-ordered
lifting (spacetime/solver/fatrop.py), its ratio to Opti too.
Where Opti and our single solve both succeed on different costs, Opti is started again at our optimum
(untimed; "cross_check" in the JSON): on the same NLP it stays there, so the two costs are two local optima
of one NLP, not two NLPs.

    python benchmarks/compare.py [--repeats 5] [--only cartpole acrobot luxo-jump particle] [--fatrop]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _harness as H  # noqa: E402
import particle as P  # noqa: E402
import drake_peer  # noqa: E402
import peers  # noqa: E402

from spacetime.solver import CompiledProblem, SolverOptions  # noqa: E402

SIZES = {"particle": [101, 1001, 10001], "cartpole": [26, 51, 101, 401], "acrobot": [26, 51, 101, 401],
         "luxo-jump": [50, 100, 200]}  # 200: single solves stop at the iteration limit (minutes; docs/journal/benchmarks-2026.md)
PARTICLE_SLSQP_MAX_SAMPLES = 101  # at 1001 samples one SLSQP solve takes about a minute (docs/journal/benchmarks-2026.md)
COMPILED_MAX_SAMPLES = 101  # the first compile (not timed) takes 1 to 20 s per NLP at <= 101 samples
# samples = intervals + 1 for the cart-pole and the acrobot (the issue counts intervals there)


def ours_run(s: peers.Spec, options: SolverOptions | None = None) -> dict:
    t0 = time.perf_counter()
    cp = CompiledProblem(s.problem, options or SolverOptions())
    m = cp.solve()
    chans = cp.tr.model.channels
    U = np.column_stack([m.forces[ch.name][1:-1] for ch in chans])
    t1 = time.perf_counter()
    return {"cost": m.objective, "violation": peers.check(s, m.q, U), "iterations": m.solver.iterations,
            "build_s": m.solver.build_s, "solve_s": m.solver.wall_s, "total_s": t1 - t0, "ok": m.ok,
            "status": m.status, "solver": m.solver.name + ("+C" if cp.cache_hit else "")}


def opti_from_ours(s: peers.Spec) -> str:
    """Identical NLPs, different local optima? Start Opti from our single solve's optimum (untimed): on the
    same NLP it must stay there (same cost to 1e-6, a handful of iterations)."""
    cp = CompiledProblem(s.problem, SolverOptions())
    m = cp.solve()
    U = np.column_stack([m.forces[ch.name][1:-1] for ch in cp.tr.model.channels])
    r = peers.opti_run(s, init=(m.q, U))
    return (f"Opti started at our optimum: {r['cost']:.10g} (rel diff {abs(r['cost'] - m.objective) / abs(m.objective):.1e}) "
            f"after {r['iterations']} iterations, {r['status']}")


def channel_order(s: peers.Spec) -> list[str]:
    """The column order of U in ``peers.check`` (a transcription: not part of any timing)."""
    return [ch.name for ch in peers.transcribe(s.problem).model.channels]


def ours_default_run(s: peers.Spec, chans: list[str] | None = None) -> dict:
    """Ours through ``spacetime.solve(problem)`` with its default strategy (for articulated figures:
    multi-start and the resolution check, spacetime/solver/multistart.py): what a user of the library gets.
    ``chans``: ``channel_order(s)``, computed here when not given (outside the timed span either way)."""
    import spacetime as st

    chans = chans or channel_order(s)
    t0 = time.perf_counter()
    m = st.solve(s.problem)
    U = np.column_stack([m.forces[ch][1:-1] for ch in chans])
    t1 = time.perf_counter()
    log = m.solve_log
    return {"cost": m.objective, "violation": peers.check(s, m.q, U), "iterations": sum(x.iterations for x in log) or m.solver.iterations,
            "build_s": sum(x.build_s for x in log) or m.solver.build_s,
            "solve_s": sum(x.seconds for x in log) or m.solver.wall_s,
            "total_s": t1 - t0, "ok": m.ok, "status": m.status, "solver": m.solver.name}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--only", nargs="*", default=list(SIZES))
    ap.add_argument("--samples", type=int, nargs="*", default=None)
    ap.add_argument("--compiled", action="store_true",
                    help="also time SolverOptions(compile=True) with a warm cache (cart-pole, acrobot, <= 101 samples)")
    ap.add_argument("--fatrop", action="store_true",
                    help="also time SolverOptions(name='fatrop') (row 'spacetime+fatrop'), articulated figures")
    ap.add_argument("--name", default=None,
                    help="results file: benchmarks/results/NAME.json (default: compare for the whole run, "
                         "compare_partial with --only or --samples, so a partial run never replaces the full one)")
    ap.add_argument("--no-slsqp", action="store_true", help="skip scipy's SLSQP")
    ap.add_argument("--no-default", action="store_true",
                    help="skip the row 'spacetime+solve()' (spacetime.solve(problem), its default strategy)")
    ap.add_argument("--max-repeats-s", type=float, default=60.0,
                    help="fewer repeats for a row whose first run takes longer than this (at least 1)")
    args = ap.parse_args()
    if args.name is None:
        partial = args.samples is not None or sorted(args.only) != sorted(SIZES)
        args.name = "compare_partial" if partial else "compare"
    rows = []
    for ex in args.only:
        for n in (args.samples or SIZES[ex]):
            if ex == "particle":
                runners = {"spacetime": lambda: P.ours(n), "opti": lambda: P.opti(n)}
                if n <= PARTICLE_SLSQP_MAX_SAMPLES:
                    runners["slsqp"] = lambda: P.slsqp(n)
                if drake_peer.available() and n <= drake_peer.DRAKE_MAX_SAMPLES:
                    runners["drake-snopt"] = lambda: drake_peer.particle(n, "snopt")
                    if n <= 101:  # Drake's own pick (EqConstrainedQP, dense) takes 410 s at 1001 samples
                        runners["drake-auto"] = lambda: drake_peer.particle(n, "auto")
            else:
                s = peers.spec_of(ex, n)
                runners = {"spacetime": lambda: ours_run(s), "opti": lambda: peers.opti_run(s),
                           "slsqp": lambda: peers.slsqp_run(s)}
                if args.no_slsqp:
                    del runners["slsqp"]
                if not args.no_default:
                    runners["spacetime+solve()"] = lambda: ours_default_run(s)
                if args.fatrop:
                    runners["spacetime+fatrop"] = lambda: ours_run(s, SolverOptions(name="fatrop"))
                if drake_peer.available() and not s.contacts and n <= drake_peer.DIRCOL_MAX_SAMPLES:
                    runners["drake-dircol"] = lambda: drake_peer.dircol(s)
                if args.compiled and n <= COMPILED_MAX_SAMPLES:
                    runners["spacetime+C"] = lambda: ours_run(s, SolverOptions(compile=True))
                    runners["spacetime+C"]()  # fills the cache (the compile is not timed: see docs/journal/benchmarks-2026.md)
            t = time.perf_counter()
            runners["spacetime"](), runners["opti"]()  # warm-up: imports, plugin loading
            reps = args.repeats if time.perf_counter() - t < args.max_repeats_s else 1
            res = H.interleaved(runners, reps, skip={"slsqp", "drake-auto", "drake-dircol"})
            base = res["spacetime"]
            for peer, r in res.items():
                row = {"problem": ex, "n": n, "peer": peer}
                if "cost" not in r:
                    rows.append({**row, "note": "skipped: above the stated size limit"})
                    continue
                row.update(r)
                if peer.startswith("spacetime+"):  # a variant of ours: its ratio to the hand-written Opti
                    row["ours_over_peer"] = r["total_s"] / res["opti"]["total_s"]
                    row["cost_rel_diff"] = abs(r["cost"] - base["cost"]) / max(abs(base["cost"]), 1e-300)
                elif peer != "spacetime":
                    row["ours_over_peer"] = base["total_s"] / r["total_s"]
                    row["cost_rel_diff"] = abs(r["cost"] - base["cost"]) / max(abs(base["cost"]), 1e-300)
                if peer == "drake-dircol":
                    row["note"] = "its own discretization (Hermite-Simpson): cost not comparable at 1e-6"
                elif r.get("ok") and r["violation"] > 1e-4:
                    row["note"] = "claims success but violates the constraints"
                elif r.get("ok") and peer != "spacetime" and row["cost_rel_diff"] > 1e-6 and base.get("ok"):
                    row["note"] = ("feasible, another local optimum (higher cost)" if r["cost"] > base["cost"]
                                   else "feasible, lower cost than ours")
                for k in ("build_s", "solve_s", "total_s"):
                    row[k.replace("_s", "_ms")] = row[k] * 1e3
                if peer == "opti" and r.get("ok") and base.get("ok") and row["cost_rel_diff"] > 1e-6:
                    row["cross_check"] = opti_from_ours(s)
                rows.append(row)
                print(H.table([row], COLS).splitlines()[-1], flush=True)
    print(H.table(rows, COLS))
    for row in rows:
        if "cross_check" in row:
            print(f"{row['problem']} {row['n']}: {row['cross_check']}")
    print("wrote", H.write(args.name, rows, {"repeats": args.repeats}))


COLS = [("problem", "problem", ""), ("n", "samples", ""), ("peer", "peer", ""), ("cost", "cost", ".8g"),
        ("cost_rel_diff", "rel cost diff", ".1e"), ("violation", "max viol", ".1e"), ("iterations", "iters", ".0f"), ("status", "status", ""),
        ("build_ms", "build ms", ".1f"), ("solve_ms", "solve ms", ".1f"), ("total_ms", "total ms", ".1f"),
        ("ours_over_peer", "ours/peer", ".3f"), ("solver", "solver", ""), ("note", "note", "")]

if __name__ == "__main__":
    main()
