"""Every shipped example solved by `spacetime solve` (its default strategy): samples, cost, iterations, status, seconds.

Run it on two source trees to show that a change leaves the examples' optima where they were (the table of
a refactor's closing note):

    python benchmarks/examples_optima.py [--src TREE] [--skip luxo-3d-turn ...]

``--src`` is a checkout (default: this one; e.g. ``git archive REV | tar -x -C /tmp/rev``); each example is
solved in a fresh process with ``PYTHONPATH=TREE/src`` into a temporary folder.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CLI = "import sys; from spacetime.cli import app; sys.argv[0] = 'spacetime'; app()"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--src", type=Path, default=ROOT)
    ap.add_argument("--skip", nargs="*", default=["luxo-3d-turn"])
    args = ap.parse_args()
    env = dict(os.environ, PYTHONPATH=str(args.src.resolve() / "src"))
    print("example | samples | cost | iterations | status | seconds | exit")
    print("--- | --- | --- | --- | --- | --- | ---")
    with tempfile.TemporaryDirectory() as tmp:
        for scene in sorted((args.src / "examples").glob("*.toml")):
            if scene.stem in args.skip:
                continue
            out = Path(tmp) / scene.stem
            t = time.perf_counter()
            r = subprocess.run([sys.executable, "-c", CLI, "solve", str(scene), "--out", str(out), "--quiet"],
                               env=env, capture_output=True, text=True)
            dt = time.perf_counter() - t
            try:
                m = json.loads((out / "motion.json").read_text())
            except (OSError, ValueError):
                print(f"{scene.stem} | - | - | - | no motion.json: {r.stderr.strip()[-120:]} | {dt:.1f} | {r.returncode}")
                continue
            s = m.get("solver", {})
            print(f"{scene.stem} | {len(m['times'])} | {m['objective']!r} | {s.get('iterations')} | "
                  f"{m['status']} | {dt:.1f} | {r.returncode}", flush=True)


if __name__ == "__main__":
    main()
