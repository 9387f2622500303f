"""Honest sweeps: is every variant of a sweep at least as good as solving that variant alone?

Runs two sweeps with the defaults of ``spacetime sweep`` (warm chains, seam repair, the audit), the same
sweeps without the audit (``--no-audit``), and for the same variants each one's own solve from the scene's
default strategy (what ``spacetime solve`` does; here a ``--cold --no-repair --no-audit`` sweep, which
solves each variant exactly so, on the same pool):

- the README's sweep: examples/cartpole.toml, the upright goal at 16 positions along the rail (0.5-1.5 m)
  times the durations 2.0 and 2.5 s (32 variants);
- the acrobot's duration around its own 4 s: examples/acrobot.toml, time.duration=3.5:4.5:11.

Prints per variant the sweep's cost, the cold cost, their ratio, where the sweep's start came from, why
the audit looked at it, the cost without the audit, and the total times. Pass: every variant's sweep cost
is at most 1.005 x its cold cost (a variant that fails cold but is optimal in the sweep passes; the reverse
fails).

    python benchmarks/sweep_honesty.py [--workers 2] [--only cartpole|acrobot]
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _harness as H  # noqa: E402

from spacetime import sweep  # noqa: E402

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
CASES = {
    "cartpole": (EXAMPLES / "cartpole.toml", ["constraint[upright].value[0]=0.5:1.5:16", "time.duration=2.0,2.5"]),
    "acrobot": (EXAMPLES / "acrobot.toml", ["time.duration=3.5:4.5:11"]),
}
TOL = 0.005


def compare(name: str, workers: int) -> dict:
    scene, specs = CASES[name]
    vary = dict(sweep.parse_vary(s) for s in specs)
    with tempfile.TemporaryDirectory() as tmp:
        t = time.perf_counter()
        res = sweep.run(scene, vary, Path(tmp) / "sweep", workers=workers)
        t_sweep = time.perf_counter() - t
        audit = json.loads((Path(tmp) / "sweep" / "sweep.json").read_text()).get("audit", {})
        t = time.perf_counter()
        plain = sweep.run(scene, vary, Path(tmp) / "plain", workers=workers, audit=False)
        t_plain = time.perf_counter() - t
        t = time.perf_counter()
        cold = sweep.run(scene, vary, Path(tmp) / "cold", workers=workers, warm=False, repair=False, audit=False)
        t_cold = time.perf_counter() - t
    rows, passed = [], 0
    for r, c in zip(res.rows, cold.rows):
        ok_r, ok_c = bool(r.get("ok")), bool(c.get("ok"))
        ratio = r["cost"] / c["cost"] if ok_r and ok_c and c["cost"] else None
        good = ok_r and (not ok_c or r["cost"] <= c["cost"] * (1 + TOL) + 1e-12)
        passed += good
        rows.append({"index": r["index"], "values": ", ".join(f"{v:.4g}" if isinstance(v, float) else str(v)
                                                            for v in r["values"].values()),
                     "sweep": r.get("cost") if ok_r else None, "cold": c.get("cost") if ok_c else None,
                     "ratio": ratio, "start": r.get("start", "warm" if r.get("warm") else "cold"),
                     "audit": r.get("audit"), "plain": plain.rows[r["index"]].get("cost"),
                     "pass": "yes" if good else "NO"})
    print(f"\n## {name}: {scene.name} --vary {' --vary '.join(specs)} (workers {workers})")
    print(H.table(rows, COLS))
    plain_pass = sum(bool(p.get("ok")) and (not c.get("ok") or p["cost"] <= c["cost"] * (1 + TOL) + 1e-12)
                     for p, c in zip(plain.rows, cold.rows))
    print(f"{passed} of {len(rows)} variants within {TOL:.1%} of (or below) their cold solve "
          f"({plain_pass} without the audit); sweep {t_sweep:.1f} s (its audit {audit.get('wall_s', 0):.1f} s, "
          f"{audit.get('solves', 0)} solves, {audit.get('replaced', 0)} kept), the same sweep without the audit "
          f"{t_plain:.1f} s, every variant cold {t_cold:.1f} s", flush=True)
    return {"case": name, "variants": len(rows), "passed": passed, "passed_without_audit": plain_pass,
            "sweep_s": t_sweep, "audit": audit, "without_audit_s": t_plain, "cold_s": t_cold, "rows": rows}


COLS = [("index", "i", ""), ("values", "values", ""), ("sweep", "sweep cost", ".4f"), ("cold", "cold cost", ".4f"),
        ("ratio", "sweep / cold", ".4f"), ("start", "start", ""), ("audit", "audit", ""),
        ("plain", "without audit", ".4f"), ("pass", "pass", "")]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--only", choices=sorted(CASES), default=None)
    args = ap.parse_args()
    out = [compare(name, args.workers) for name in CASES if args.only in (None, name)]
    print("\nPASS" if all(o["passed"] == o["variants"] for o in out) else "\nFAIL")
    print("wrote", H.write("sweep_honesty", out, {"workers": args.workers, "tol": TOL}))


if __name__ == "__main__":
    main()
