"""spacetime.Editor: goals moved and re-solved warm on one built NLP (docs/editing.md)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

import spacetime as st
from spacetime.cli import app
from spacetime.io.scene import load_scene

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


@pytest.fixture(scope="module")
def cartpole():
    return st.Editor(EXAMPLES / "cartpole.toml")


def test_set_holds_the_moved_goal_without_a_rebuild():
    ed = st.Editor(EXAMPLES / "particle.toml")
    m = ed.set("b", value=[1.2, 0.1])
    assert m.status == "optimal" and ed.motion is m
    np.testing.assert_allclose(m.q[-1], [1.2, 0.1], atol=1e-8)
    np.testing.assert_allclose(m.q[0], [0.0, 0.0], atol=1e-8)  # the other goals still hold
    assert ed.stats["rebuilds"] == 0 and ed.stats["builds"] == 1 and ed.stats["parameter_updates"] == 1
    # The edited problem's own optimum (a convex QP: one optimum), solved cold from scratch
    cold = st.solve(ed.problem)
    np.testing.assert_allclose(m.q, cold.q, atol=1e-7)
    assert m.objective == pytest.approx(cold.objective, rel=1e-9)


def test_an_objective_weight_is_a_parameter_too():
    ed = st.Editor(EXAMPLES / "particle.toml")
    before = ed.motion
    m = ed.set("fuel", weight=2.0)  # scaling the only cost moves no optimum and doubles the objective
    assert m.status == "optimal" and ed.stats["rebuilds"] == 0
    np.testing.assert_allclose(m.q, before.q, atol=1e-8)
    assert m.objective == pytest.approx(2 * before.objective, rel=1e-8)


def test_warm_re_solve_takes_far_fewer_iterations_than_cold(cartpole):
    ed = cartpole
    m = ed.set("upright", value=[1.01, np.pi])
    assert m.status == "optimal" and ed.stats["rebuilds"] == 0
    np.testing.assert_allclose(m.q[-1], [1.01, np.pi], atol=1e-8)
    cold = st.solve(ed.problem, multistart=False, continuation=False)  # one solve from the default guess
    assert cold.status == "optimal"
    assert 5 * m.solver.iterations <= cold.solver.iterations


def test_a_window_holds_the_motion_outside_it_bit_for_bit():
    ed = st.Editor(EXAMPLES / "particle.toml")
    before = ed.motion
    ed.window(0.5, 1.0)
    m = ed.set("b", value=[1.1, 0.05])
    assert m.status == "optimal"
    out = before.times < 0.5 - 1e-9
    assert out.sum() > 10
    assert np.array_equal(m.q[out], before.q[out])
    assert np.array_equal(m.forces["jet"][out][1:], before.forces["jet"][out][1:])  # (sample 0 has none)
    np.testing.assert_allclose(m.q[-1], [1.1, 0.05], atol=1e-8)
    assert not np.allclose(m.q[~out], before.q[~out])
    # lifted: the whole motion moves again (to the edited problem's optimum, which the window cost)
    ed.window(None)
    free = ed.set("b", value=[1.1, 0.05])
    assert free.status == "optimal" and free.objective < m.objective
    assert not np.array_equal(free.q[out], before.q[out])
    with pytest.raises(st.SceneError, match="window"):
        ed.window(0.8, 0.2)


def test_moving_a_goal_in_time_rebuilds_and_holds_it():
    ed = st.Editor(EXAMPLES / "particle.toml")
    m = ed.set("b", at=0.9)
    assert m.status == "optimal" and ed.stats["rebuilds"] == 1
    i = int(np.argmin(np.abs(m.times - 0.9)))
    np.testing.assert_allclose(m.q[i], [1.0, 0.0], atol=1e-8)
    assert ed.scene["constraint"][1]["at"] == 0.9


def test_save_writes_a_scene_that_checks_and_solves_to_the_same_motion(tmp_path):
    ed = st.Editor(EXAMPLES / "particle.toml")
    m = ed.set("b", value=[0.8, 0.2])
    path = ed.save(tmp_path / "edited.toml")
    assert CliRunner().invoke(app, ["check", str(path)]).exit_code == 0
    again = st.solve(load_scene(path).problem)
    np.testing.assert_allclose(again.q, m.q, atol=1e-7)  # a convex QP: the same optimum


def test_save_of_an_articulated_scene_repoints_its_model(cartpole, tmp_path):
    ed = cartpole
    m = ed.set("upright", value=[0.99, np.pi])
    (tmp_path / "sub").mkdir()
    path = ed.save(tmp_path / "sub" / "cartpole.toml")  # elsewhere than examples/: the model path moves
    assert CliRunner().invoke(app, ["check", str(path)]).exit_code == 0
    sc = load_scene(path)
    assert sc.raw["constraint"][1]["value"] == [0.99, np.pi]
    # nonconvex: solved warm from the editor's motion, the saved scene's optimum is the editor's
    again = st.solve(sc.problem, init=m)
    assert again.status == "optimal"
    assert again.objective == pytest.approx(m.objective, rel=1e-6)
    np.testing.assert_allclose(again.q, m.q, atol=1e-5)


def test_unknown_goals_and_bad_fields_are_scene_errors():
    ed = st.Editor(EXAMPLES / "particle.toml")
    with pytest.raises(st.SceneError, match="goal 'nope'"):
        ed.set("nope", value=[1, 0])
    with pytest.raises(st.SceneError, match=r"goal 'b'\.colour"):
        ed.set("b", colour=1)
    with pytest.raises(st.SceneError, match=r"goal 'b'\.value"):
        ed.set("b", value=[1, 2, 3])
    with pytest.raises(st.SceneError, match=r"goal 'b'\.at"):
        ed.set("b", at="later")
    with pytest.raises(st.SceneError, match=r"goal 'b'\.weight"):
        ed.set("b", weight=-1.0)
    with pytest.raises(st.SceneError, match=r"goal 'fuel'\.value"):
        ed.set("fuel", value=1.0)
    np.testing.assert_allclose(ed.motion.q[-1], [1.0, 0.0], atol=1e-8)  # nothing changed
    assert ed.scene["constraint"][1]["value"] == [1.0, 0.0]


def test_a_preview_grid_solves_the_edit_coarse_then_settles_it_on_the_full_grid():
    ed = st.Editor(EXAMPLES / "particle.toml", preview_samples=21)
    assert ed.preview_motion.status == "optimal" and len(ed.preview_motion.times) == 21 and not ed.stale
    before = ed.motion
    p = ed.set("b", value=[1.2, 0.1], preview=True)
    assert p is ed.preview_motion and p.status == "optimal" and len(p.times) == 21
    np.testing.assert_allclose(p.q[-1], [1.2, 0.1], atol=1e-8)
    assert ed.stale and ed.motion is before  # the full grid has not seen the edit yet
    np.testing.assert_allclose(ed.motion.q[-1], [1.0, 0.0], atol=1e-8)
    m = ed.settle()
    assert not ed.stale and m is ed.motion and m.status == "optimal" and len(m.times) == 101
    np.testing.assert_allclose(m.q[-1], [1.2, 0.1], atol=1e-8)
    cold = st.solve(ed.problem)  # a convex QP: the full grid's one optimum
    np.testing.assert_allclose(m.q, cold.q, atol=1e-7)
    assert ed.settle() is m  # nothing stale: no solve
    # a plain set solves both grids; a window reaches the preview too
    m2 = ed.set("b", value=[1.1, 0.1])
    assert not ed.stale and len(m2.times) == 101 and len(ed.preview_motion.times) == 21
    np.testing.assert_allclose(ed.preview_motion.q[-1], [1.1, 0.1], atol=1e-8)
    ed.window(0.5, 1.0)
    assert ed._preview._window == (0.5, 1.0)
    ed.window(None)
    assert ed._preview._window is None


def test_the_preview_grid_is_formulated_as_the_full_grid():
    fine = load_scene(EXAMPLES / "particle.toml").problem.replaced(samples=1001)  # 1 ms steps, over 400 samples
    ed = st.Editor(fine, preview_samples=21)
    own = fine.formulation.resolve(fine.with_samples(21))  # what 21 samples would choose on their own
    assert own != ed._cp.tr.formulation  # (the grid-dependent choices: friction rows, dependent sticking rows)
    assert ed._preview._cp.tr.formulation == ed._cp.tr.formulation
    assert ed.preview_motion.status == "optimal"


def test_the_settle_starts_from_the_last_optimum_moved_by_the_preview_s_change():
    ed = st.Editor(EXAMPLES / "particle.toml", preview_samples=21)
    x_old = ed._x.copy()
    ed.set("b", value=[1.3, 0.2], preview=True)
    start = ed._start()
    ed.settle()
    x_new = ed._x
    # the particle's optimum moves linearly with its goal: the preview's change, resampled, is most of it
    assert np.linalg.norm(start - x_new) < 0.25 * np.linalg.norm(x_old - x_new)


def test_the_preview_grid_is_checked():
    with pytest.raises(st.SceneError, match="preview_samples"):
        st.Editor(EXAMPLES / "particle.toml", preview_samples=2)
    ed = st.Editor(EXAMPLES / "particle.toml")
    with pytest.raises(st.SceneError, match="preview"):
        ed.set("b", value=[1.1, 0.0], preview=True)


def test_a_preview_of_a_nonconvex_scene_settles_to_an_optimum_holding_the_goal():
    ed = st.Editor(EXAMPLES / "cartpole.toml", preview_samples=41)
    assert ed.preview_motion.status == "optimal"
    for x in (1.01, 1.02, 1.03):
        p = ed.set("upright", value=[x, np.pi], preview=True)
        assert p.status == "optimal"
        np.testing.assert_allclose(p.q[-1], [x, np.pi], atol=1e-8)
    m = ed.settle()
    assert m.status == "optimal" and len(m.times) == 101
    np.testing.assert_allclose(m.q[-1], [1.03, np.pi], atol=1e-8)


def test_the_settle_starts_ipopt_with_the_settle_options_and_a_small_move_with_the_warm_ones(monkeypatch):
    from spacetime.editor import SETTLE_OPTIONS, WARM_OPTIONS

    ed = st.Editor(EXAMPLES / "cartpole.toml", preview_samples=41)
    seen = []
    solve = ed._cp.solve

    def spy(*a, **k):
        seen.append(k.get("warm_options"))
        return solve(*a, **k)

    monkeypatch.setattr(ed._cp, "solve", spy)
    ed.set("upright", value=[1.01, np.pi], preview=True)
    assert seen == []  # the preview only
    m = ed.settle()  # from the last optimum moved by the preview's change
    assert m.status == "optimal" and seen[-1]["ipopt.mu_init"] == SETTLE_OPTIONS["ipopt.mu_init"]
    plain = st.Editor(EXAMPLES / "cartpole.toml")  # no preview grid: a small move from the last optimum itself
    solve2 = plain._cp.solve
    monkeypatch.setattr(plain._cp, "solve", lambda *a, **k: seen.append(k.get("warm_options")) or solve2(*a, **k))
    m = plain.set("upright", value=[1.01, np.pi])
    assert m.status == "optimal" and seen[-1]["ipopt.mu_init"] == WARM_OPTIONS["ipopt.mu_init"]


def test_a_window_of_a_convex_scene_is_one_kkt_solve_over_the_window_s_unknowns():
    long = load_scene(EXAMPLES / "particle.toml").problem.replaced(duration=10.0, samples=1001)
    ed = st.Editor(long)
    before = ed.motion
    ed.window(9.0, 10.0)
    m = ed.set("b", value=[1.05, 0.02])
    assert m.status == "optimal" and m.solver.name == "kkt"
    np.testing.assert_allclose(m.q[-1], [1.05, 0.02], atol=1e-8)
    out = before.times < 9.0 - 1e-9
    assert np.array_equal(m.q[out], before.q[out])
    fixed, _, _, free, rows, _ = ed._cp.direct._reduced
    tr = ed._cp.tr
    inside = tr.times[tr.x_stage] >= 9.0 - 1e-9
    assert np.array_equal(free, np.flatnonzero(inside)) and np.array_equal(fixed, ~inside)
    assert 0.09 * tr.nw < len(free) < 0.11 * tr.nw  # about a tenth of the unknowns: the window's
    assert len(rows) < 0.15 * len(tr.nlp()["lbg"])
    ed.window(None)
    whole = ed.set("b", value=[1.05, 0.02])  # the whole motion free: no worse than the window's restriction
    assert whole.status == "optimal" and whole.objective <= m.objective + 1e-9
    # the window again, over a motion outside it that the whole-motion solve changed: still one KKT solve,
    # holding the new motion outside it, the moved goal met
    ed.window(9.0, 10.0)
    again = ed.set("b", value=[1.0, 0.0])
    assert again.status == "optimal" and again.solver.name == "kkt"
    assert np.array_equal(again.q[out], whole.q[out])
    np.testing.assert_allclose(again.q[-1], [1.0, 0.0], atol=1e-8)


def test_the_parametric_functions_evaluate_numpy_vectors_as_casadi_does():
    ed = st.Editor(EXAMPLES / "cartpole.toml", solve_first=False)
    nlp, x = ed._cp.nlp, ed._x
    fast = ed._cp.constraints(x)  # (numpy in, numpy out, through the function's buffer)
    slow = np.asarray(ed._cp._g.fun(x, ed._cp.tr.p_values)).ravel()
    assert np.array_equal(fast, slow)
    assert np.array_equal(np.asarray(nlp["costs"](x)).ravel(),
                          np.asarray(nlp["costs"].fun(x, ed._cp.tr.p_values)).ravel())
    import casadi as ca

    assert isinstance(nlp["costs"](ca.DM(x)), ca.DM)  # anything else: an ordinary call
