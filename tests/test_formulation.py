"""The transcription's formulation as data (``spacetime.formulation``): scene table, Python argument, "auto"
resolved once per problem, and each choice reaching the NLP it shapes."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from spacetime.errors import SceneError
from spacetime.formulation import Formulation
from spacetime.io.scene import load_scene
from spacetime.transcription import transcribe

EX = Path(__file__).resolve().parents[1] / "examples"
JUMP = EX / "luxo-jump.toml"


def test_resolve_decides_every_auto_by_its_rule():
    jump = load_scene(JUMP).problem
    cart = load_scene(EX / "cartpole.toml").problem
    f = Formulation()
    assert not f.resolved
    rj = f.resolve(jump)
    assert rj.resolved and rj.weak_newton_finest is True  # contacts
    assert rj.linear_cone is True  # its finest step (6.25 ms) is below 8 ms
    assert rj.redundant_sticking is (jump.n <= f.redundant_sticking_max_samples)
    rc = f.resolve(cart)
    assert rc.weak_newton_finest is False and rc.linear_cone is (cart.h <= f.linear_cone_max_step)
    assert f.resolve(jump.with_samples(41)).linear_cone is False  # 25 ms steps: the quadratic row
    # explicit values are kept, and a resolved formulation resolves to itself
    g = Formulation(linear_cone=False, weak_newton_finest=True, redundant_sticking=True)
    assert g.resolve(jump) == g and rj.resolve(cart) is rj


def test_a_scene_table_sets_it_and_the_transcription_reads_the_resolved_value(tmp_path):
    text = JUMP.read_text().replace('model = "luxo.xml"', f'model = "{EX / "luxo.xml"}"')
    (tmp_path / "s.toml").write_text(text + '\n[formulation]\nlinear_cone = false\ncone_facets = 6\n')
    p = load_scene(tmp_path / "s.toml").problem
    assert p.formulation == Formulation(linear_cone=False, cone_facets=6)
    assert p.describe()["formulation"] == {"linear_cone": False, "cone_facets": 6}
    tr = transcribe(p.with_samples(41))
    assert tr.formulation.resolved and tr.formulation.linear_cone is False
    # a Python argument overrides the problem's own
    assert transcribe(p.with_samples(41), formulation=Formulation(linear_cone=True)).formulation.linear_cone


def test_the_linear_cone_switch_changes_the_rows_only():
    p = load_scene(JUMP).problem.with_samples(21)
    lin, quad = (transcribe(p, formulation=Formulation(linear_cone=v)).nlp() for v in (True, False))
    assert len(lin["lbg"]) > len(quad["lbg"])
    assert np.array_equal(lin["x"].shape, quad["x"].shape)


def test_bad_values_are_scene_errors_naming_the_field():
    with pytest.raises(SceneError, match="formulation.stagewise: expected true or false"):
        Formulation(stagewise="auto")
    with pytest.raises(SceneError, match="formulation.cone_facets: expected a whole number >= 3"):
        Formulation(cone_facets=2)
    with pytest.raises(SceneError, match="formulation: expected a spacetime.formulation.Formulation"):
        load_scene(JUMP).problem.replaced(formulation={"linear_cone": True})


def test_repeated_hops_and_written_scenes_keep_it(tmp_path):
    from spacetime.hops import repeat_hops, scene_toml

    p = load_scene(JUMP).problem.with_samples(41).replaced(formulation=Formulation(linear_cone=True))
    two = repeat_hops(p, 2)
    assert two.formulation == p.formulation
    (tmp_path / "s.toml").write_text(scene_toml(two, tmp_path))
    assert load_scene(tmp_path / "s.toml").problem.formulation == p.formulation
