"""Error control against hand refinement: samples, error sums, cost, wall time and validate's exit code.

    PYTHONPATH=src python benchmarks/error_control.py [cartpole acrobot luxo-jump luxo-variant ...]

Each case is a scene variant written next to the examples' models (a temporary folder), solved with
``spacetime solve`` (its whole wall time) and checked with ``spacetime validate``. ``*-tol`` cases replace
the scene's ``refine`` line by ``[time] tolerance = 0.05``. The variant is the jump 0.3 m in 0.9 s (the
contact phases scaled with the duration), once with its flight refined by hand, once with error control.
Prints one row per case (docs/articulated.md, "Error control", has the measured table).
"""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
EX = ROOT / "examples"


def _tolerance(text: str, tol: float = 0.05) -> str:
    text = "\n".join(line for line in text.splitlines() if not line.startswith("refine"))
    return re.sub(r"(\nsamples = \d+)", rf"\1\ntolerance = {tol}", text, count=1)


def _variant(text: str) -> str:
    text = text.replace("value = [0.5, 0.0, 0.0, 0.3, -1.0, 0.9]", "value = [0.3, 0.0, 0.0, 0.3, -1.0, 0.9]")
    text = text.replace("duration = 1.0", "duration = 0.9").replace("samples = 161", "samples = 145")
    text = text.replace("during = [0.0, 0.35]", "during = [0.0, 0.315]")
    text = text.replace("during = [0.65, 1.0]", "during = [0.585, 0.9]")
    return text.replace("during = [0.35, 0.65], factor = 10", "during = [0.315, 0.585], factor = 10")


CASES = {
    "cartpole": ("cartpole", lambda s: s), "cartpole-tol": ("cartpole", _tolerance),
    "acrobot": ("acrobot", lambda s: s), "acrobot-tol": ("acrobot", _tolerance),
    "luxo-jump": ("luxo-jump", lambda s: s), "luxo-jump-tol": ("luxo-jump", _tolerance),
    "luxo-variant": ("luxo-jump", _variant), "luxo-variant-tol": ("luxo-jump", lambda s: _tolerance(_variant(s))),
}


def run(case: str, work: Path) -> dict:
    base, edit = CASES[case]
    scene = work / f"{case}.toml"
    scene.write_text(edit((EX / f"{base}.toml").read_text()))
    out = work / case
    env = {"PYTHONPATH": str(ROOT / "src")}
    t0 = time.perf_counter()
    s = subprocess.run([sys.executable, "-m", "spacetime.cli", "solve", str(scene), "--out", str(out), "-q"],
                       env=env, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    v = subprocess.run([sys.executable, "-m", "spacetime.cli", "validate", str(out)], env=env,
                       capture_output=True, text=True)
    d = json.loads((out / "motion.json").read_text())
    ec = d.get("error_control")
    sums = re.search(r"local errors sum to ([0-9.e+-]+)", " ".join(v.stdout.split()))
    return {"case": case, "solve_exit": s.returncode, "samples": len(d["times"]), "objective": d["objective"],
            "error_sum": float(sums.group(1)) if sums else None, "validate_exit": v.returncode, "wall_s": wall,
            "rounds": [(r["samples"], r.get("error_sum"), r["objective"]) for r in ec["rounds"]] if ec else None}


def main(cases: list[str]) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        for xml in EX.glob("*.xml"):
            shutil.copy(xml, work / xml.name)
        for case in cases or list(CASES):
            r = run(case, work)
            print(json.dumps(r), flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])
