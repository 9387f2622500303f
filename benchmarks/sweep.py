"""Sweeps: serial against a process pool, cold starts against warm starts from the neighbouring variant.

The cart-pole swing-up (examples/cartpole.toml) with its upright goal moved along the rail: N variants of
x_end in [0.5, 1.5] m, solved (a) one after the other, each from the scene's own strategy (cold), (b) one after
the other, each from its neighbour's optimum (warm, the default), (c) on a process pool of all cores, warm
within each chain, with and without the seam repair (the default: each chain's head again from the chain
before it, on while that lands lower). Reports total wall time, median iterations and the costs' agreement; ratios to (a).

``--readme``: the README's sweep (``spacetime sweep examples/cartpole.toml --vary
'constraint[upright].value[0]=0.5:1.5:16' --vary time.duration=2.0,2.5``, 32 variants, all defaults: warm
chains, seam repair, audit) with its warm solves on a shared build per structure (``share=True``, the
default: ``sweep.shared``) against a build per variant (``share=False``, the path before it), on the process
pool (``--workers``) and serially, interleaved ``--repeats`` times (old, new, old, new, ...). Reports per
variant the sweep's wall and CPU time (this process and its workers: ``getrusage`` of self and children)
and the median time a warm variant takes on its worker (its row's ``wall_s`` and ``cpu_s``), their ratios old / new,
iterations, builds, and the largest difference between the two paths' costs.

    python benchmarks/sweep.py [--variants 24] [--samples 101] [--workers 2]
    python benchmarks/sweep.py --scene examples/acrobot.toml --vary time.duration=3.5:4.5:16
    python benchmarks/sweep.py --readme [--repeats 3] [--workers 2]
"""

from __future__ import annotations

import argparse
import json
import resource
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _harness as H  # noqa: E402

from spacetime import sweep  # noqa: E402

SCENE = Path(__file__).resolve().parents[1] / "examples" / "cartpole.toml"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--variants", type=int, default=24)
    ap.add_argument("--samples", type=int, default=101)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--scene", type=Path, default=SCENE)
    ap.add_argument("--vary", default=None, help="KEY=VALUES (spacetime sweep's syntax) instead of the cart-pole's goal")
    ap.add_argument("--readme", action="store_true", help="the README's sweep, shared builds against a build per variant")
    ap.add_argument("--repeats", type=int, default=3, help="with --readme: interleaved repeats of each")
    args = ap.parse_args()
    if args.readme:
        return readme(args.workers, args.repeats)
    key, values = sweep.parse_vary(args.vary or f"constraint[upright].value[0]=0.5:1.5:{args.variants}")
    vary = {"time.samples": [args.samples], key: values}
    configs = {"serial, cold": dict(backend="serial", warm=False),
               "serial, warm": dict(backend="serial", warm=True),
               f"process x{args.workers}, warm, no repair": dict(backend="process", warm=True, workers=args.workers,
                                                                  repair=False),
               f"process x{args.workers}, warm": dict(backend="process", warm=True, workers=args.workers)}
    rows, base = [], None
    for name, kw in configs.items():
        with tempfile.TemporaryDirectory() as tmp:
            t = time.perf_counter()
            res = sweep.run(args.scene, vary, tmp, **kw)
            wall = time.perf_counter() - t
        costs = [r["cost"] for r in res.rows]
        base = base or (wall, costs)
        rows.append({"config": name, "variants": len(res.rows), "optimal": sum(bool(r["ok"]) for r in res.rows),
                     "wall_s": wall, "per_variant_ms": 1e3 * wall / len(res.rows),
                     "median_it": statistics.median(r["iterations"] for r in res.rows),
                     "max_cost_rel_diff": max(abs(a - b) / abs(b) for a, b in zip(costs, base[1])),
                     "lower": sum(a < b * (1 - 1e-6) for a, b in zip(costs, base[1])),
                     "higher": sum(a > b * (1 + 1e-6) for a, b in zip(costs, base[1])),
                     "mean_cost": statistics.fmean(costs),
                     "over_serial_cold": wall / base[0]})
        print(H.table([rows[-1]], COLS).splitlines()[-1], flush=True)
    print(H.table(rows, COLS))
    print("wrote", H.write("sweep", rows, {"scene": str(args.scene), "vary": {key: values}, "samples": args.samples,
                                           "workers": args.workers}))


COLS = [("config", "config", ""), ("variants", "variants", ""), ("optimal", "optimal", ""), ("wall_s", "wall s", ".2f"),
        ("per_variant_ms", "ms / variant", ".0f"), ("median_it", "median it", ".0f"),
        ("max_cost_rel_diff", "max rel cost diff to cold", ".1e"), ("lower", "lower than cold", ""),
        ("higher", "higher than cold", ""), ("mean_cost", "mean cost", ".4f"), ("over_serial_cold", "time / serial cold", ".2f")]

README_VARY = ["constraint[upright].value[0]=0.5:1.5:16", "time.duration=2.0,2.5"]


def _cpu() -> float:
    me, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return me.ru_utime + me.ru_stime + kids.ru_utime + kids.ru_stime


def _readme_once(backend: str, workers: int, share: bool) -> dict:
    vary = dict(sweep.parse_vary(s) for s in README_VARY)
    with tempfile.TemporaryDirectory() as tmp:
        c, t = _cpu(), time.perf_counter()
        res = sweep.run(SCENE, vary, tmp, backend=backend, workers=workers, share=share)
        wall, cpu = time.perf_counter() - t, _cpu() - c  # (the pool's workers are reaped by the time run returns)
        meta = json.loads((Path(tmp) / "sweep.json").read_text())
    n = len(res.rows)
    warm = [r for r in res.rows if r.get("start", "").startswith("warm")]
    return {"variants": n, "optimal": sum(bool(r.get("ok")) for r in res.rows), "wall_s": wall, "cpu_s": cpu,
            "wall_ms_per_variant": 1e3 * wall / n, "cpu_ms_per_variant": 1e3 * cpu / n,
            "warm_variant_ms": 1e3 * statistics.median(r["wall_s"] for r in warm) if warm else None,
            "warm_variant_cpu_ms": 1e3 * statistics.median(r["cpu_s"] for r in warm) if warm else None,
            "warm_rows": len(warm),
            "iterations": sum(r.get("iterations", 0) for r in res.rows),
            "builds": meta["solves"]["builds"], "shared_solves": meta["solves"]["solves"].get("shared", 0),
            "audit_solves": meta.get("audit", {}).get("solves", 0), "costs": [r.get("cost") for r in res.rows],
            **{f"{k}_solves": meta["solves"]["solves"].get(k, 0) for k in ("cold", "built")},
            **{f"{k}_solve_s": meta["solves"]["seconds"].get(k, 0.0) for k in ("cold", "shared", "built")},
            **{k: meta["phases"].get(k, 0.0) for k in ("checks_s", "chains_s", "repair_s")},
            "audit_s": meta.get("audit", {}).get("wall_s", 0.0)}


def readme(workers: int, repeats: int) -> None:
    configs = {(f"process x{workers}", share): ("process", share) for share in (False, True)}
    configs |= {("serial", share): ("serial", share) for share in (False, True)}
    runs: dict = {k: [] for k in configs}
    for rep in range(repeats):
        for key, (backend, share) in configs.items():  # old, new, old, new: the machine's load shared alike
            r = _readme_once(backend, workers, share)
            runs[key].append(r)
            print(f"[{rep + 1}/{repeats}] {key[0]:>12} {'shared' if share else 'built':>6}: {r['wall_s']:6.2f} s wall, "
                  f"{r['cpu_s']:6.2f} s CPU, warm variant {r['warm_variant_ms']:.0f} ms ({r['warm_variant_cpu_ms']:.0f} ms CPU), "
                  f"{r['builds']} builds", flush=True)
    rows = []
    for (name, share), rs in runs.items():
        med = {k: statistics.median(r[k] for r in rs) for k in rs[0] if isinstance(rs[0][k], (int, float))}
        rows.append(dict(med, config=name, path="shared build per structure" if share else "build per variant",
                         share=share, repeats=len(rs), costs=rs[-1]["costs"]))
    out = []
    for name in dict.fromkeys(n for n, _ in configs):
        old, new = (next(r for r in rows if r["config"] == name and r["share"] is s) for s in (False, True))
        diff = max(abs(a - b) / abs(a) for a, b in zip(old["costs"], new["costs"]) if a and b)
        out.append({"config": name, "old_wall_ms": old["wall_ms_per_variant"], "new_wall_ms": new["wall_ms_per_variant"],
                    "wall_ratio": old["wall_ms_per_variant"] / new["wall_ms_per_variant"],
                    "old_cpu_ms": old["cpu_ms_per_variant"], "new_cpu_ms": new["cpu_ms_per_variant"],
                    "cpu_ratio": old["cpu_ms_per_variant"] / new["cpu_ms_per_variant"],
                    "old_warm_ms": old["warm_variant_ms"], "new_warm_ms": new["warm_variant_ms"],
                    "warm_ratio": old["warm_variant_ms"] / new["warm_variant_ms"],
                    "warm_cpu_ratio": old["warm_variant_cpu_ms"] / new["warm_variant_cpu_ms"],
                    "old_it": old["iterations"], "new_it": new["iterations"], "new_builds": new["builds"],
                    "optimal": f"{old['optimal']:.0f} / {new['optimal']:.0f}", "max_cost_rel_diff": diff})
    print(f"\nthe README's sweep ({len(rows[0]['costs'])} variants), medians of {repeats} interleaved runs; "
          "per variant = the whole sweep's time / variants; warm = the median warm row's time on its worker "
          "(wall, and its process's CPU)")
    print(H.table(rows, RUN_COLS))
    print()
    print(H.table(out, RATIO_COLS))
    for r in rows:
        r.pop("costs")
    print("wrote", H.write("sweep_readme", rows + out, {"scene": str(SCENE), "vary": README_VARY, "workers": workers,
                                                         "repeats": repeats}))


RUN_COLS = [("config", "config", ""), ("path", "path", ""), ("optimal", "optimal", ".0f"), ("wall_s", "wall s", ".2f"),
            ("cpu_s", "CPU s", ".2f"), ("wall_ms_per_variant", "wall ms / variant", ".0f"),
            ("cpu_ms_per_variant", "CPU ms / variant", ".0f"), ("warm_variant_ms", "warm variant ms", ".1f"),
            ("warm_variant_cpu_ms", "warm variant CPU ms", ".1f"),
            ("iterations", "iterations", ".0f"), ("builds", "shared builds", ".0f"),
            ("shared_solves", "shared solves", ".0f"), ("audit_solves", "audit solves", ".0f")]
RATIO_COLS = [("config", "config", ""), ("wall_ratio", "wall / variant, old / new", ".2f"),
              ("cpu_ratio", "CPU / variant, old / new", ".2f"), ("warm_ratio", "warm variant, old / new", ".2f"),
              ("warm_cpu_ratio", "warm variant CPU, old / new", ".2f"),
              ("old_it", "iterations old", ".0f"), ("new_it", "iterations new", ".0f"),
              ("max_cost_rel_diff", "max rel cost diff", ".1e")]

if __name__ == "__main__":
    main()
