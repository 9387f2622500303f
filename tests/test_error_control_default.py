"""Error control is the default for articulated figures: a scene without ``[time] tolerance`` comes out
refined where MuJoCo's one-interval replays err, and ``tolerance = false`` solves the grid as posed."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

import spacetime as st
from pendulum import swing_up
from spacetime.cli import app
from spacetime.errors import SceneError
from spacetime.io.report import report_text
from spacetime.io.scene import load_scene
from spacetime.run import Overrides, run_scene
from spacetime.solver.error_control import budget
from spacetime.validation import judge
from spacetime.validation.intervals import DEFAULT_TOLERANCE

EX = Path(__file__).resolve().parents[1] / "examples"


def _cartpole(tmp_path: Path, samples: int, extra: str = "") -> Path:
    """examples/cartpole.toml on ``samples`` samples (``extra`` lines added to its [time]), beside its model."""
    text = (EX / "cartpole.toml").read_text()
    assert "samples = 101\n" in text
    (tmp_path / "cartpole.xml").write_text((EX / "cartpole.xml").read_text())
    scene = tmp_path / "cartpole.toml"
    scene.write_text(text.replace("samples = 101\n", f"samples = {samples}\n{extra}", 1))
    return scene


def test_the_default_budget_is_validates_and_applies_to_articulated_figures_only():
    cart = load_scene(EX / "cartpole.toml").problem
    assert budget(cart) == DEFAULT_TOLERANCE
    assert budget(cart, False) is None and budget(cart, 0.01) == 0.01
    assert budget(cart, x0=np.zeros(3)) is None                         # a raw vector: solved as posed
    particle = load_scene(EX / "particle.toml").problem
    assert budget(particle) is None                                     # the particle keeps its FD as posed
    assert budget(cart.with_basis(st.Basis("bspline"))) is None         # a reduced basis too
    with pytest.raises(SceneError, match="articulated"):
        budget(particle, 0.05)                                          # asked for where it cannot run
    with pytest.raises(SceneError, match="tolerance"):
        budget(cart, -1.0)


def test_a_scene_without_tolerance_is_refined_until_validate_passes_its_replays(tmp_path):
    """The cart-pole on 41 samples (local errors sum 0.063 there, above 0.05): the default solve refines
    it, and validate, reading the same budget, passes the one-interval replays of the final grid."""
    scene = _cartpole(tmp_path, 41)
    m = run_scene(scene)
    ec = m.error_control
    assert m.ok and ec is not None and ec.met and ec.tolerance == DEFAULT_TOLERANCE
    assert len(ec.rounds) >= 2 and ec.rounds[0]["samples"] == 41 and ec.rounds[0]["error_sum"] > ec.tolerance
    assert len(m.times) == ec.grid["n"] > 41
    assert m.formulation["strategy"]["error_control"]["met"]
    v = judge(m)
    assert v.tolerance == DEFAULT_TOLERANCE and v.intervals.total <= v.tolerance
    assert not [f for f in v.findings if f.check == "intervals" and f.severity == "error"]
    text = report_text(m)
    assert "error control  tolerance 0.05" in text and "final grid:" in text and "worst interval" in text, text
    # the command line does the same, and its report says so
    out = tmp_path / "out"
    r = CliRunner().invoke(app, ["solve", str(scene), "--out", str(out), "-q"])
    assert r.exit_code == 0, r.output
    assert len(json.loads((out / "motion.json").read_text())["times"]) == len(m.times)
    assert "final grid:" in (out / "report.txt").read_text()


def test_tolerance_false_solves_the_grid_as_posed(tmp_path):
    scene = _cartpole(tmp_path, 41, "tolerance = false\n")
    m = run_scene(scene)
    assert m.ok and len(m.times) == 41 and m.error_control is None
    assert "error_control" not in m.formulation["strategy"]
    assert judge(m).tolerance == DEFAULT_TOLERANCE  # validate still judges by the default budget
    # the same from the API and from the command line, on the scene without the key
    (tmp_path / "plain").mkdir()
    plain = _cartpole(tmp_path / "plain", 41)
    api = st.solve(load_scene(plain).problem, tolerance=False)
    assert len(api.times) == 41 and api.error_control is None and api.objective == m.objective
    flag = run_scene(plain, Overrides(tolerance=False))
    assert len(flag.times) == 41 and flag.scene["time"]["tolerance"] is False
    out = tmp_path / "out"
    r = CliRunner().invoke(app, ["solve", str(plain), "--tolerance", "off", "--out", str(out), "-q"])
    assert r.exit_code == 0 and len(json.loads((out / "motion.json").read_text())["times"]) == 41, r.output
    assert "no error control" in CliRunner().invoke(app, ["check", str(scene)]).output
    assert "budget of 0.05" in " ".join(CliRunner().invoke(app, ["check", str(plain)]).output.split())
    r = CliRunner().invoke(app, ["solve", str(plain), "--tolerance", "lots", "--out", str(out), "-q"])
    assert r.exit_code == 2 and "--tolerance" in r.output, r.output
    r = CliRunner().invoke(app, ["solve", str(EX / "particle.toml"), "--tolerance", "0.05", "--out", str(out), "-q"])
    assert r.exit_code == 2 and "--tolerance" in r.output and "articulated" in r.output, r.output


def test_a_held_out_cart_pole_comes_out_validated_without_anyone_placing_refinement(tmp_path):
    """Kelly's cart-pole moved 0.7 m in 2.5 s (no example and no family problem poses it) on a coarse
    41-sample grid, no tolerance in the scene: the default solve comes out refined, at its goal, and validate
    passes it, one-interval replays within the default budget."""
    scene = _cartpole(tmp_path, 41)
    text = scene.read_text()
    assert "duration = 2.0\n" in text and "value = [1.0, 3.141592653589793]" in text
    scene.write_text(text.replace("duration = 2.0\n", "duration = 2.5\n").replace(
        "value = [1.0, 3.141592653589793]", "value = [0.7, 3.141592653589793]"))
    m = run_scene(scene)
    assert m.ok and m.error_control is not None and m.error_control.met, m.error_control
    assert len(m.times) > 41 and np.allclose(m.q[-1], [0.7, np.pi], atol=1e-6)
    v = judge(m)
    assert v.ok, [f.text for f in v.findings if f.severity == "error"]
    assert v.intervals.total <= DEFAULT_TOLERANCE


@pytest.mark.slow
def test_a_held_out_swing_up_comes_out_validated_without_anyone_placing_refinement(tmp_path):
    """A torque-limited pendulum swing-up no example and no family problem poses (|u| <= 0.7 N m in 7 s:
    u = 0.7 sign(w) pumps it up in 6.06 s), on a coarse 101-sample grid and no tolerance in the scene:
    the default solve is optimal at the limits and validate passes it (replays within the default budget).
    Slow (36 s): the default strategy's starts are infeasible before its limit continuation solves it."""
    scene = swing_up(tmp_path, 0.7, 7.0, 101)
    m = run_scene(scene)
    assert m.ok, (m.status, [(r.label, r.status) for r in m.solve_log])
    assert m.error_control is not None and m.error_control.met, m.error_control
    u = m.forces["torque"][1:-1, 0]
    assert np.max(np.abs(u)) <= 0.7 + 1e-6 and abs(m.q[-1, 0] - np.pi) < 1e-6
    v = judge(m)
    assert v.ok, [f.text for f in v.findings if f.severity == "error"]
    assert v.intervals.total <= DEFAULT_TOLERANCE


def test_the_editor_edits_on_the_grid_error_control_chose(tmp_path):
    """The editor's first solve is the scene's (error control included); its parametric NLP is posed on the
    grid that solve ended on, and an edit re-solves it there."""
    scene = _cartpole(tmp_path, 41)
    ed = st.Editor(scene)
    n = len(ed.motion.times)
    assert ed.motion.ok and n > 41 and ed.problem.n == n
    m = ed.set("upright", value=[1.01, np.pi])
    assert m.ok and len(m.times) == n and np.allclose(m.q[-1], [1.01, np.pi], atol=1e-8)
