"""The command line: what `spacetime solve` writes (the contract other tools read) and its exit codes."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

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
    assert (out / "plot.svg").read_text().startswith("<svg xmlns='http://www.w3.org/2000/svg'")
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


# --- nothing lost, and what a user sees while it works ------------------------------------------------

FEASIBLE = INFEASIBLE.replace("max = 5.0", "max = 50.0")


def cli(*args):
    """The command in this process (fast: no interpreter start, no re-import)."""
    from typer.testing import CliRunner

    from spacetime.cli import app

    return CliRunner().invoke(app, [str(a) for a in args])


def test_version_is_the_package_metadata():
    from importlib.metadata import PackageNotFoundError, version

    from spacetime.cli import DISTRIBUTIONS

    expected = []
    for name in DISTRIBUTIONS:
        try:
            expected.append(version(name))
        except PackageNotFoundError:
            pass
    r = run("--version")
    assert r.returncode == 0 and r.stdout.strip() == f"spacetime {(expected or [st.__version__])[0]}"


@pytest.mark.parametrize("module", ["spacetime", "spacetime.cli"])
def test_python_dash_m_runs_the_command(module):
    r = subprocess.run([sys.executable, "-m", module, "--version"], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0 and r.stdout == run("--version").stdout, r.stdout + r.stderr
    r = subprocess.run([sys.executable, "-m", module, "check", "missing.toml"], capture_output=True, text=True,
                       timeout=60)
    assert r.returncode == 2 and "missing.toml" in r.stderr, r.stderr


def test_help_texts_keep_their_brackets():
    import os

    r = subprocess.run([EXE, "solve", "--help"], capture_output=True, text=True, timeout=60,
                       env={**os.environ, "COLUMNS": "250"})
    assert r.returncode == 0 and "([time] refine)" in r.stdout
    import inspect

    from rich.text import Text

    from spacetime.cli import app

    for c in app.registered_commands:  # every command's help reads as its docstring, markup or not
        assert Text.from_markup(c.help).plain == inspect.getdoc(c.callback), c.callback.__name__


@pytest.mark.parametrize("flag", [
    ["--samples", "-5"], ["--samples", "0"], ["--samples", "2"], ["--solver", "foo"], ["--init", "nothing"],
    ["--init", "README.md"], ["--init", "examples/acrobot.toml"], ["--continuation", "maybe"],
    ["--through", "fourier"], ["--adaptive"]])
def test_a_bad_flag_is_named_as_the_flag(flag, tmp_path, examples):
    out = tmp_path / "out"
    r = cli("solve", examples / "particle.toml", "--out", out, "-q", *flag)
    assert r.exit_code == 2, r.output
    assert r.stderr.startswith(f"error: {flag[0]}: expected "), r.stderr
    assert "Traceback" not in r.output and not out.exists() and not list(tmp_path.iterdir())  # nothing written


def test_init_of_another_character_is_named(tmp_path, examples):
    from synth import arm_motion

    arm_motion().save(tmp_path / "arm" / "motion.json")
    r = cli("solve", examples / "particle.toml", "--out", tmp_path / "out", "-q", "--init", tmp_path / "arm")
    assert r.exit_code == 2 and r.stderr.startswith("error: --init: expected a motion of DOFs ['x', 'y']"), r.stderr


@pytest.mark.parametrize("where", ["file", "under a file", "/proc", "the working folder"])
def test_an_unwritable_out_is_refused_before_solving(where, tmp_path, examples, monkeypatch):
    import spacetime.solver

    f = tmp_path / "results.txt"
    f.write_text("mine")
    monkeypatch.chdir(tmp_path)
    out = {"file": f, "under a file": f / "out", "/proc": Path("/proc/spacetime-test-out"),
           "the working folder": Path(".")}[where]

    def no_solve(*a, **k):
        raise AssertionError("solved before refusing --out")

    monkeypatch.setattr(spacetime.solver, "solve", no_solve)
    r = cli("solve", examples / "particle.toml", "--out", out)
    assert r.exit_code == 2, r.output
    assert r.stderr.startswith("error: --out: ") and str(out.absolute().resolve()) in r.stderr, r.stderr
    assert f.read_text() == "mine" and sorted(p.name for p in tmp_path.iterdir()) == ["results.txt"]


def test_a_second_solve_replaces_the_set_and_keeps_other_files(tmp_path, examples):
    out = tmp_path / "out"
    assert cli("solve", examples / "particle.toml", "--out", out, "-q").exit_code == 0
    (out / "notes.md").write_text("my notes")
    (out / "renders").mkdir()
    (out / "renders" / "a.gif").write_bytes(b"GIF89a")
    r = cli("solve", examples / "particle.toml", "--out", out, "-q", "--samples", "31")
    assert r.exit_code == 0, r.output
    assert len(json.loads((out / "motion.json").read_text())["times"]) == 31
    assert "31 over" in (out / "report.txt").read_text() or "31" in (out / "report.txt").read_text()
    assert (out / "notes.md").read_text() == "my notes" and (out / "renders" / "a.gif").read_bytes() == b"GIF89a"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]  # no staging or old folder left beside it


def test_a_crash_while_writing_leaves_the_earlier_set_whole(tmp_path, examples, monkeypatch):
    import spacetime.io.report as report

    out = tmp_path / "out"
    assert cli("solve", examples / "particle.toml", "--out", out, "-q").exit_code == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}

    def crash(motion, path):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(report, "plot_motion", crash)  # motion.json and report.txt are written, then this
    r = cli("solve", examples / "particle.toml", "--out", out, "-q", "--samples", "31")
    assert r.exit_code == 2 and "--out" in r.stderr
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before  # the old set, not a mix
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


def test_swap_in_without_an_exchange_rename(tmp_path, monkeypatch):
    """Where the system cannot exchange two folders in one rename, the old one is renamed aside first."""
    from spacetime.io import files

    monkeypatch.setattr(files, "_exchange", lambda a, b: False)
    out = tmp_path / "out"
    for k in range(2):
        stage = files.staging_folder(out)
        (stage / "motion.json").write_text(str(k))
        files.swap_in(stage, out, previous=tmp_path / "out.previous" if k else None)
    assert (out / "motion.json").read_text() == "1" and (tmp_path / "out.previous" / "motion.json").read_text() == "0"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out", "out.previous"]


def test_a_failed_solve_keeps_the_earlier_optimal_result_aside(tmp_path):
    good, bad = tmp_path / "good.toml", tmp_path / "bad.toml"
    good.write_text(FEASIBLE)
    bad.write_text(INFEASIBLE)
    out, previous = tmp_path / "out", tmp_path / "out.previous"
    assert cli("solve", good, "--out", out, "-q").exit_code == 0
    optimal = (out / "motion.json").read_bytes()
    r = cli("solve", bad, "--out", out, "-q")
    assert r.exit_code == 3
    assert json.loads((out / "motion.json").read_text())["status"] == "infeasible"
    assert (previous / "motion.json").read_bytes() == optimal and (previous / "plot.svg").exists()
    assert f"kept the earlier optimal result in {previous}" in r.stdout
    r = cli("solve", bad, "--out", out, "-q")  # failed over failed: replaced, and the good one stays aside
    assert r.exit_code == 3 and "kept the earlier" not in r.stdout
    assert (previous / "motion.json").read_bytes() == optimal


def test_progress_appears_as_lines_when_piped(tmp_path, examples):
    """Not a terminal: a line per stage, each ending with a newline, none glued to the report."""
    p = subprocess.run([EXE, "solve", str(examples / "particle.toml"), "--out", str(tmp_path / "o")],
                       stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, timeout=300)
    assert p.returncode == 0, p.stdout
    lines = p.stdout.splitlines()
    assert lines[0].startswith(f"solving {examples / 'particle.toml'}: 101 samples (samples basis)")
    assert "KKT" not in lines[0]
    assert any(ln.startswith("  solve 1: 101 samples, samples basis") and "one KKT solve" in ln for ln in lines)
    assert "Spacetime report: " + str(examples / "particle.toml") in lines  # on a line of its own


def test_progress_names_no_kkt_path_a_problem_cannot_take(tmp_path):
    scene = tmp_path / "bounded.toml"
    scene.write_text(FEASIBLE)  # a force bound: not an equality-constrained QP
    p = subprocess.run([EXE, "solve", str(scene), "--out", str(tmp_path / "o")],
                       stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, timeout=300)
    assert p.returncode == 0, p.stdout
    stages = [ln for ln in p.stdout.splitlines() if ln.startswith("  solve ")]
    assert stages and all("KKT" not in ln and ln.endswith(")") for ln in stages), p.stdout
    assert "KKT" not in p.stdout.split("Spacetime report")[0]


def test_progress_heartbeat_and_ctrl_c_hooks():
    """Without a terminal, a line at least every heartbeat; Ctrl-C before the first iterate raises, after it
    the next iterate asks the solver to stop, and a second one raises."""
    import io
    import time

    from spacetime.cli import _Progress
    from spacetime.solver import Iterate

    stream = io.StringIO()
    with _Progress("solving x", "lines", heartbeat=0.2, stream=stream) as pr:
        time.sleep(0.9)
        with pytest.raises(KeyboardInterrupt):
            pr._sigint(2, None)
        assert pr(Iterate(0, 1.0, 1.0)) is False  # the raise may be swallowed inside CasADi: still stops
    text = stream.getvalue()
    assert text.endswith("\n") and text.count("s: setting up\n") >= 2, text
    pr = _Progress("solving x", "quiet")
    assert pr(Iterate(0, 1.0, 1.0)) is None
    pr._sigint(2, None)  # after an iterate: no raise
    assert pr.interrupted and pr(Iterate(1, 1.0, 1.0)) is False
    with pytest.raises(KeyboardInterrupt):  # a second Ctrl-C: stop now
        pr._sigint(2, None)


def test_ctrl_c_stops_cleanly_and_says_what_was_kept(tmp_path, examples):
    import signal

    out = tmp_path / "out"
    p = subprocess.Popen([EXE, "solve", str(examples / "luxo-jump.toml"), "--out", str(out)], stdout=subprocess.PIPE,
                         stderr=subprocess.STDOUT, text=True,
                         preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        seen = []
        for line in p.stdout:  # the first solve has started iterating a moment after its line
            seen.append(line)
            if line.startswith("  solve 1:"):
                break
        import time

        time.sleep(1.0)
        p.send_signal(signal.SIGINT)
        rest, _ = p.communicate(timeout=120)
    finally:
        if p.poll() is None:
            p.kill()
    text = "".join(seen) + rest
    assert p.returncode == 130, text
    assert "interrupted: wrote the best iterate so far" in text and str(out) in text
    assert st.Motion.load(out).times.size  # a whole motion.json


def test_an_interrupted_solve_keeps_the_earlier_optimal_result_aside(tmp_path, examples):
    """An interrupted solve's best iterate may be optimal on a coarse grid of the strategy only: it is
    written, but the earlier optimal set is kept aside as after a failed solve."""
    from spacetime.io.report import write_outputs

    out, previous = tmp_path / "out", tmp_path / "out.previous"
    assert cli("solve", examples / "particle.toml", "--out", out, "-q").exit_code == 0
    optimal = (out / "motion.json").read_bytes()
    coarse = st.Motion.load(out)
    paths = write_outputs(coarse, out, final=False)
    assert paths["previous"] == previous and (previous / "motion.json").read_bytes() == optimal
    paths = write_outputs(coarse, out)  # a finished optimal solve replaces it as before
    assert "previous" not in paths


def test_a_symlinked_out_is_written_through(tmp_path, examples):
    real, link = tmp_path / "real", tmp_path / "link"
    assert cli("solve", examples / "particle.toml", "--out", real, "-q").exit_code == 0
    link.symlink_to(real)
    assert cli("solve", examples / "particle.toml", "--out", link, "-q", "--samples", "31").exit_code == 0
    assert link.is_symlink() and len(st.Motion.load(real).times) == 31
    assert sorted(p.name for p in tmp_path.iterdir()) == ["link", "real"]


def test_heavy_modules_are_imported_only_where_used(tmp_path, examples):
    """--help needs neither CasADi nor SciPy nor matplotlib; a particle's solve needs no MuJoCo, no pyplot and
    no matplotlib and no B-splines (the times are measured, not asserted: see the README's Speed section)."""
    code = f"""
import sys
from typer.testing import CliRunner
from spacetime.cli import app
heavy = ("casadi", "scipy", "matplotlib", "mujoco", "spacetime.solver", "spacetime.transcription")
print(sorted(m for m in heavy if m in sys.modules))
r = CliRunner().invoke(app, ["solve", {str(examples / "particle.toml")!r}, "--out", {str(tmp_path / "o")!r}, "-q"])
assert r.exit_code == 0, r.output
print(sorted(m for m in ("mujoco", "matplotlib", "scipy.interpolate") if m in sys.modules))
"""
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert r.stdout.split("\n")[:2] == ["[]", "[]"], r.stdout


def test_ctrl_c_while_writing_is_held_until_the_set_is_written():
    import os
    import signal
    import time

    from spacetime.cli import _sigint_deferred

    with _sigint_deferred() as late:
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(0.05)  # (the handler runs between bytecodes)
        written = True
    assert written and late.requested


def test_samples_that_cannot_fit_in_memory_are_refused_as_the_flag(tmp_path, examples):
    # 10^7 samples of the particle: the estimate (sizes only, no NLP built) refuses before anything is built.
    r = cli("solve", examples / "particle.toml", "--samples", 10_000_000, "--out", tmp_path / "o", "-q")
    assert r.exit_code == 2 and "--samples" in r.output and "fits in memory" in r.output
    assert r.exception is None or isinstance(r.exception, SystemExit)
    assert not (tmp_path / "o").exists()
