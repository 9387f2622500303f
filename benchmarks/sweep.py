"""Sweeps: serial against a process pool, cold starts against warm starts from the neighbouring variant.

The cart-pole swing-up (examples/cartpole.toml) with its upright goal moved along the rail: N variants of
x_end in [0.5, 1.5] m, solved (a) one after the other, each from the scene's own strategy (cold), (b) one after
the other, each from its neighbour's optimum (warm, the default), (c) on a process pool of all cores, warm
within each chain, with and without the seam repair (the default: each chain's head again from the chain
before it, on while that lands lower). Reports total wall time, median iterations and the costs' agreement; ratios to (a).

    python benchmarks/sweep.py [--variants 24] [--samples 101] [--workers 2]
    python benchmarks/sweep.py --scene examples/acrobot.toml --vary time.duration=3.5:4.5:16
"""

from __future__ import annotations

import argparse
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
    args = ap.parse_args()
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

if __name__ == "__main__":
    main()
