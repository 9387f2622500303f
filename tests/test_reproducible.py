"""Reproducible results: the same scene gives the same motion bit for bit, whatever the BLAS/OpenMP thread
count, the load of the machine and what was solved before in the process; motion.json says what produced it."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

import spacetime as st
from spacetime.io.scene import load_scene
from spacetime.motion import Motion

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"
# Small scenes that cover the paths: the acrobot (multistart with its resolution check, shared stage
# derivatives across grids), the cart-pole (a trusted single grid) and the particle (the direct KKT path).
# The grids are deliberately coarse and solved as posed (``tolerance=False``: error control would refine
# the acrobot's and the cart-pole's): what is checked is the bits of a solve, not the grid.
SCENES = [("acrobot", 26), ("cartpole", 26), ("particle", None)]

_SOLVE = """
import sys
from pathlib import Path
import spacetime as st
from spacetime.io.scene import load_scene
examples, out = Path(sys.argv[1]), Path(sys.argv[2])
for arg in sys.argv[3:]:
    name, n = arg.split(":")
    p = load_scene(examples / f"{name}.toml").problem
    st.solve(p if n == "None" else p.with_samples(int(n)), tolerance=False).save(out / f"{name}.json")
"""


def _solve_in_subprocess(out: Path, threads: str) -> dict[str, dict]:
    """The SCENES solved in a fresh process with OPENBLAS_NUM_THREADS = OMP_NUM_THREADS = ``threads``."""
    out.mkdir()
    env = dict(os.environ, OPENBLAS_NUM_THREADS=threads, OMP_NUM_THREADS=threads, PYTHONPATH=str(ROOT / "src"))
    r = subprocess.run([sys.executable, "-c", _SOLVE, str(EXAMPLES), str(out), *(f"{n}:{k}" for n, k in SCENES)],
                       env=env, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    return {n: json.loads((out / f"{n}.json").read_text()) for n, _ in SCENES}


def test_the_thread_count_and_a_busy_core_do_not_change_a_bit(tmp_path):
    # another process keeps a core busy all along (the machine's load)
    load = subprocess.Popen([sys.executable, "-c", "while True: pass"])
    try:
        runs = {t: _solve_in_subprocess(tmp_path / f"t{t}", t) for t in ("1", "2")}
    finally:
        load.kill()
        load.wait()
    one, two = runs["1"], runs["2"]
    for name, _ in SCENES:
        a, b = one[name], two[name]
        assert a["status"] == "optimal" and b["status"] == "optimal", name
        assert a["q"] == b["q"], name  # JSON floats round-trip exactly: equal lists are equal bits
        assert a["forces"] == b["forces"], name
        assert a["objective"] == b["objective"] and a["objective_terms"] == b["objective_terms"], name
        assert a["formulation"] == b["formulation"], name
        # ... and each file says under which settings it was made
        assert a["provenance"]["threads"]["env"]["OPENBLAS_NUM_THREADS"] == "1"
        assert b["provenance"]["threads"]["env"]["OMP_NUM_THREADS"] == "2"
    if sys.platform.startswith("linux") and (os.cpu_count() or 1) >= 2:  # the settings took: the BLAS ran so
        for t, run in runs.items():
            assert {b["threads"] for b in run["acrobot"]["provenance"]["threads"]["blas"]} == {int(t)}


def _solve(name: str, n: int | None) -> Motion:
    p = load_scene(EXAMPLES / f"{name}.toml").problem
    return st.solve(p if n is None else p.with_samples(n), tolerance=False)


def test_a_solve_does_not_depend_on_what_was_solved_before_in_the_process():
    first = {name: _solve(name, n) for name, n in SCENES}
    _solve("acrobot", 31)  # other solves in between: another grid of the same figure, another figure
    _solve("cartpole", 21)
    for name, n in reversed(SCENES):
        again = _solve(name, n)
        assert np.array_equal(again.q, first[name].q), name
        assert again.objective == first[name].objective, name
        assert all(np.array_equal(again.forces[k], first[name].forces[k], equal_nan=True) for k in again.forces)


def test_motion_json_records_its_provenance_and_formulation(tmp_path):
    m = _solve("acrobot", 26)
    m.save(tmp_path / "motion.json")
    d = json.loads((tmp_path / "motion.json").read_text())
    prov = d["provenance"]
    for key in ("spacetime", "casadi", "ipopt", "mujoco", "numpy", "scipy", "python", "platform", "machine"):
        assert prov[key], key
    assert prov["spacetime"] == st.__version__ and prov["ipopt"].count(".") == 2
    assert set(prov["threads"]["env"]) >= {"OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "OPENBLAS_CORETYPE"}
    blas = prov["threads"]["blas"]
    if sys.platform.startswith("linux"):  # (read from /proc/self/maps)
        assert blas and all(b["config"].startswith("OpenBLAS") and b["threads"] >= 1 for b in blas)
    f = d["formulation"]
    assert f["solver"] == "ipopt" and f["linear_solver"] == "mumps" and f["derivatives"] == "stagewise"
    assert f["dynamics"]["rows"] == "lagrange" and f["dynamics"]["derivatives"] in ("lagrange", "newton_euler")
    assert f["basis"] == {"q": {"type": "samples"}, "forces": {"type": "samples"}} and not f["weak_newton"]
    assert f["strategy"]["name"] == "multistart" and f["strategy"]["steps"]
    assert f["strategy"]["chosen"] in {s.split("@")[0] for s in f["strategy"]["steps"]}
    assert f["solver_options"]["ipopt.tol"] == 1e-8
    # the transcription's formulation, resolved for the problem: every field, no "auto" left
    from spacetime.formulation import Formulation

    assert set(f["transcription"]) == set(Formulation().describe())
    assert "auto" not in f["transcription"].values() and f["transcription"]["ghost_rest"] is True
    assert Formulation(**f["transcription"]).resolved
    # the particle's convex QP: one KKT factorization, no strategy
    p = _solve("particle", None)
    assert p.formulation["solver"] == "kkt" and p.formulation["strategy"] == {"name": "single", "steps": []}
    # a file without the sections still loads
    for key in ("provenance", "formulation"):
        del d[key]
    old = Motion.from_dict(d)
    assert old.provenance is None and old.formulation == {} and np.array_equal(old.q, m.q)
