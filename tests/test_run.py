"""run_scene: a scene solved with overrides, as the CLI, the viewer and the sweep solve it; the public API."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

import spacetime as st
from spacetime.errors import SceneError
from spacetime.run import Overrides, plan, run_scene

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def test_run_scene_applies_the_overrides_and_records_the_scene():
    m = run_scene(EXAMPLES / "particle.toml", Overrides(samples=21))
    assert len(m.times) == 21 and m.scene["time"]["samples"] == 21
    assert m.scene_file == str((EXAMPLES / "particle.toml").resolve())
    default = run_scene(st.load_scene(EXAMPLES / "particle.toml"))
    assert len(default.times) == default.scene["time"]["samples"] == 101
    assert default.objective < m.objective * 1.1 and default.ok and m.ok  # the same optimum, finer


def test_run_scene_matches_solving_the_scene_by_hand():
    sc = st.load_scene(EXAMPLES / "cartpole.toml")
    by_hand = st.solve(sc.problem.with_samples(21), sc.solver, keep_best=True, **sc.strategy)
    m = run_scene(sc, Overrides(samples=21))
    assert m.objective == by_hand.objective and (m.q == by_hand.q).all()
    assert m.articulated.model == "cartpole.xml"  # relative to the scene file's folder
    assert m.model_path() == (EXAMPLES / "cartpole.xml").resolve()


@pytest.mark.parametrize("over, key", [(Overrides(samples=2), "--samples"), (Overrides(solver="nope"), "--solver"),
                                       (Overrides(continuation="maybe"), "--continuation"),
                                       (Overrides(adaptive=True), "--adaptive"), (Overrides(through="x"), "--through"),
                                       (Overrides(init="/nonexistent/motion.json"), "--init")])
def test_a_bad_override_is_named_by_its_flag(over, key):
    with pytest.raises(SceneError) as e:
        plan(st.load_scene(EXAMPLES / "particle.toml"), over)
    assert e.value.key == key


def test_a_warm_start_is_its_own_route():
    sc = st.load_scene(EXAMPLES / "cartpole.toml")
    p = plan(sc, Overrides(warm=st.Motion.load(Path(__file__).parent / "data" / "motion1-cartpole.json")))
    assert p.strategy["continuation"] is False and isinstance(p.strategy["init"], st.Motion)
    assert "multistart" not in p.strategy and "through" not in p.strategy


def test_the_public_api_names_what_articulated_figures_and_scene_files_need():
    for name in ("Multibody", "Pose", "Contact", "TorqueBound", "JointLimits", "Rest", "load_scene", "Scene",
                 "run_scene", "Overrides", "Motion", "Editor", "judge", "Verdict"):
        assert name in st.__all__ and getattr(st, name) is not None, name
    assert st.Contact.__module__ == "spacetime.terms.articulated"


def test_judge_refuses_a_particle_with_exit_code_2():
    m = run_scene(EXAMPLES / "particle.toml", Overrides(samples=11))
    v = st.judge(m)
    assert v.exit_code == 2 and not v.ok and "not an articulated" in v.refusal and v.inverse is None
    json.loads(m.to_json())
