"""The command line: what `spacetime solve` writes (the contract other tools read) and its exit codes."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np

import spacetime as st

EXE = str(Path(sys.executable).with_name("spacetime"))

INFEASIBLE = """
[character]
type = "particle"
[time]
duration = 1.0
samples = 51
[[constraint]]
name = "start"
type = "position"
at = "start"
value = [0.0, 0.0]
[[constraint]]
name = "rest"
type = "velocity"
at = "start"
value = [0.0, 0.0]
[[constraint]]
name = "finish"
type = "position"
at = "end"
value = [1.0, 0.0]
[[constraint]]
name = "weak jet"
type = "force_bound"
max = 5.0
[[objective]]
type = "effort"
"""


def run(*args):
    return subprocess.run([EXE, *args], capture_output=True, text=True, timeout=300)


def test_help_explains_solve_and_check():
    r = run("--help")
    assert r.returncode == 0 and "solve" in r.stdout and "check" in r.stdout


def test_solve_writes_the_contract(tmp_path, examples):
    out = tmp_path / "out"
    r = run("solve", str(examples / "particle.toml"), "--out", str(out))
    assert r.returncode == 0, r.stderr
    d = json.loads((out / "motion.json").read_text())
    for key in ("format", "status", "times", "dofs", "q", "forces", "bodies", "objective", "objective_terms",
                "max_violation", "violations", "solver", "scene"):
        assert key in d, key
    assert d["status"] == "optimal" and d["dofs"] == ["x", "y"]
    assert len(d["times"]) == 101 and np.shape(d["q"]) == (101, 2) and np.shape(d["forces"]["jet"]) == (101, 2)
    assert np.shape(d["bodies"]["particle"]["position"]) == (101, 3)
    assert np.shape(d["bodies"]["particle"]["orientation"]) == (101, 4)
    assert d["scene"]["character"]["type"] == "particle"  # the scene as parsed: enough to re-solve
    assert abs(d["objective"] - 107.64232) < 1e-4
    assert "optimal" in (out / "report.txt").read_text()
    assert (out / "plot.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not list(out.glob(".*.tmp"))  # nothing left half-written


def test_waypoint_example_meets_every_goal(tmp_path, examples):
    out = tmp_path / "w"
    r = run("solve", str(examples / "particle-waypoints.toml"), "--out", str(out), "-q")
    assert r.returncode == 0, r.stdout + r.stderr
    m = st.Motion.load(out)
    assert m.sample(0.6) == __import__("pytest").approx([1.0, 0.5, 1.0], abs=1e-6)
    assert m.sample(1.3) == __import__("pytest").approx([2.0, -0.5, 0.8], abs=1e-6)
    assert np.linalg.norm(m.q - [1.5, 0.0, 1.0], axis=1).min() >= 0.4 - 1e-6
    assert np.nanmax(np.linalg.norm(m.forces["jet"], axis=1)) <= 25.0 + 1e-5


def test_infeasible_solve_still_writes_its_best_iterate_and_names_the_terms(tmp_path):
    scene = tmp_path / "weak.toml"
    scene.write_text(INFEASIBLE)
    out = tmp_path / "out"
    r = run("solve", str(scene), "--out", str(out), "-q")
    assert r.returncode == 3
    d = json.loads((out / "motion.json").read_text())
    assert d["status"] == "infeasible"
    assert d["max_violation"] > 1e-3
    terms = {v["term"] for v in d["violations"]}
    assert "weak jet" in terms or "dynamics" in terms
    assert all(set(v) == {"term", "time", "value"} for v in d["violations"])
    values = [v["value"] for v in d["violations"]]
    assert values == sorted(values, reverse=True)
    report = (out / "report.txt").read_text()
    assert "infeasible" in report and "weak jet" in report


def test_samples_and_solver_overrides(tmp_path, examples):
    out = tmp_path / "o"
    r = run("solve", str(examples / "particle.toml"), "--out", str(out), "--samples", "31", "--solver", "sqp", "-q")
    assert r.returncode == 0, r.stdout + r.stderr
    d = json.loads((out / "motion.json").read_text())
    assert len(d["times"]) == 31 and d["solver"]["name"] == "sqp"


def test_check_validates_without_solving(examples, tmp_path):
    r = run("check", str(examples / "particle-waypoints.toml"))
    assert r.returncode == 0 and "ok" in r.stdout and "unknowns" in r.stdout
