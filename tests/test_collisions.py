"""The figure's whole geometry: MuJoCo's collision check along a motion, and the rows that keep it clean."""

from __future__ import annotations

from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from spacetime.character.geometry import figure_geometry
from spacetime.character.multibody import Multibody, compile_mjcf
from spacetime.motion import Motion, SolverInfo
from spacetime.validation.collisions import collision_check

EX = Path(__file__).resolve().parents[1] / "examples"
STAND = (0.0, 0.0, 0.0, 0.3, -1.0, 0.9)
FOLDED = (0.0, 0.0, 0.0, 0.0, -2.6, -1.5)   # elbow folded, head bent down: into the floor and the base


def _motion(qs, times=None) -> Motion:
    qs = np.asarray(qs, float)
    times = np.linspace(0.0, 1.0, len(qs)) if times is None else np.asarray(times, float)
    return Motion("optimal", times, ["root_x", "root_z", "root_pitch", "hip", "elbow", "neck"], qs, {}, {}, 0.0,
                  {}, 0.0, [], SolverInfo("test", 0, 0.0, 0.0))


def _mujoco_depths(m, q) -> dict[tuple[str, str], float]:
    import mujoco

    d = mujoco.MjData(m)
    d.qpos[:] = q
    mujoco.mj_fwdPosition(m, d)
    out: dict[tuple[str, str], float] = {}
    for c in d.contact[: d.ncon]:
        b = tuple(sorted(mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, int(m.geom_bodyid[g])) or "world"
                         for g in (c.geom1, c.geom2)))
        out[b] = max(out.get(b, 0.0), -float(c.dist))
    return out


def test_check_finds_a_known_penetration_and_names_it():
    m = compile_mjcf(EX / "luxo.xml")
    want = _mujoco_depths(m, FOLDED)
    assert want[("head", "world")] > 0.015 and want[("base", "head")] > 0.015
    r = collision_check(_motion([STAND, FOLDED, STAND]), model=m)
    assert not r.ok
    assert r.worst == pytest.approx(max(want.values()), rel=1e-9)
    assert r.worst_time == pytest.approx(0.5)
    assert {frozenset((p.body1, p.body2)) for p in r.penetrations} == {frozenset(("world", "head")),
                                                                         frozenset(("head", "base"))}
    assert "FAILED" in r.summary() and "t = 0.5 s" in r.summary()
    # between samples: the lamp upside down, turning by 1 rad between two clean samples: its head dips
    # 28 mm into the floor half-way (the pitch interpolated linearly)
    qa, qb = (0.0, 0.40, np.pi + 0.15 - 0.5, 0.3, -1.0, 0.9), (0.0, 0.40, np.pi + 0.15 + 0.5, 0.3, -1.0, 0.9)
    assert collision_check(_motion([qa, qa]), model=m).ok and collision_check(_motion([qb, qb]), model=m).ok
    r = collision_check(_motion([qa, qb]), model=m, per_interval=4)
    assert not r.ok and r.worst_time == pytest.approx(0.5) and set(r.worst_bodies) == {"world", "head"}
    assert r.worst > 0.02
    assert collision_check(_motion([STAND, STAND]), model=m).ok


def test_rows_of_the_luxo_model():
    c = Multibody(EX / "luxo.xml")
    geo = figure_geometry(c.mj_model, c.is_planar)
    assert [s.type for s in geo.shapes] == ["box", "capsule", "capsule", "cylinder"]
    assert [geo.shapes[s].body for s in geo.floor] == ["base", "lower_arm", "upper_arm", "head"]
    # MuJoCo's filter drops parent-child pairs: these three are the rest
    assert sorted(geo.pair_names()) == ["base/head", "base/upper_arm", "lower_arm/head"]
    # the planar figure's sections: a rectangle for the box and the cylinder, a segment for a capsule
    assert [len(s.vertices) for s in geo.shapes] == [4, 2, 2, 4]


def _functions(c, geo):
    from spacetime.transcription.collisions import floor_rows, pair_rows
    from spacetime.transcription.multibody import MultibodyModel

    model = MultibodyModel(c)
    qs = ca.SX.sym("q", c.nq)
    floor = {s: ca.Function("f", [qs], [floor_rows(model, geo, s, qs, 0.0)]) for s in geo.floor}
    pairs = {(a, b): ca.Function("p", [qs], [pair_rows(model, geo, a, b, qs, 0.0)]) for a, b in geo.pairs}
    return floor, pairs


def test_rows_agree_with_mujoco_on_random_poses():
    """Floor rows are the planar geoms' exact heights; a pair's rows go negative where MuJoCo finds the pair
    interpenetrating by more than a millimetre, and never where MuJoCo finds no contact."""
    c = Multibody(EX / "luxo.xml")
    m = c.mj_model
    geo = figure_geometry(m, c.is_planar)
    floor, pairs = _functions(c, geo)
    rng = np.random.default_rng(3)
    lo = np.array([0, -0.05, -0.6, -1.5, -2.6, -1.5])
    hi = np.array([0, 0.05, 0.6, 1.5, 0.5, 2.5])
    seen = {"floor": 0, "pair": 0}
    for k in range(600):
        q = lo + (hi - lo) * rng.random(6)
        if k % 2:  # folded: the head near the base
            q[1], q[4] = 0.1, -2.6 + 0.8 * rng.random()
        depth = _mujoco_depths(m, q)
        for s, f in floor.items():
            r = np.asarray(f(q)).ravel()
            d = depth.get(tuple(sorted((geo.shapes[s].body, "world"))), 0.0)
            assert -min(r.min(), 0.0) == pytest.approx(d, abs=1e-9)
            seen["floor"] += d > 0
        for (a, b), f in pairs.items():
            r = np.asarray(f(q)).ravel()
            d = depth.get(tuple(sorted((geo.shapes[a].body, geo.shapes[b].body))), 0.0)
            if d > 1e-3:
                assert r.min() < 0, (q, geo.pair_names())
                seen["pair"] += 1
            assert not (r.min() < -1e-3 and d == 0.0), (q, geo.pair_names())
    assert seen["floor"] > 10 and seen["pair"] > 10


def test_scene_key_turns_it_off_and_sets_the_margin(tmp_path):
    from spacetime.errors import SceneError
    from spacetime.io.scene import load_scene
    from spacetime.terms.articulated import Collisions

    text = (EX / "luxo-jump.toml").read_text().replace('model = "luxo.xml"', f'model = "{EX / "luxo.xml"}"')
    (tmp_path / "a.toml").write_text(text.replace('type = "mjcf"', 'type = "mjcf"\ncollisions = true'))
    goals = load_scene(tmp_path / "a.toml").problem.goals
    assert [g.name for g in goals if isinstance(g, Collisions)] == ["collisions"]
    (tmp_path / "b.toml").write_text(text.replace('type = "mjcf"', 'type = "mjcf"\ncollisions = false'))
    assert not any(isinstance(g, Collisions) for g in load_scene(tmp_path / "b.toml").problem.goals)
    (tmp_path / "e.toml").write_text(text)  # off by default
    assert not any(isinstance(g, Collisions) for g in load_scene(tmp_path / "e.toml").problem.goals)
    (tmp_path / "c.toml").write_text(text.replace('type = "mjcf"', 'type = "mjcf"\ncollisions = {margin = 0.002}'))
    g = [g for g in load_scene(tmp_path / "c.toml").problem.goals if isinstance(g, Collisions)][0]
    assert g.margin == 0.002
    (tmp_path / "d.toml").write_text(text.replace('type = "mjcf"', 'type = "mjcf"\ncollisions = {margin = -1}'))
    with pytest.raises(SceneError, match="character.collisions.margin"):
        load_scene(tmp_path / "d.toml")


def test_row_counts_on_the_luxo_jump(tmp_path):
    """Vertex rows per sample and midpoint: 4 + 2 + 2 + 4 floor rows, 6 + 8 + 6 pair rows; the base's two
    bottom corners have no floor row where a contact holds them. Aggregated (the default): one soft-min row
    per floor geom / pair and pose."""
    import spacetime.transcription.collisions as col
    from spacetime.formulation import Formulation
    from spacetime.io.scene import load_scene
    from spacetime.terms.articulated import Collisions
    from spacetime.transcription import transcribe

    text = (EX / "luxo-jump.toml").read_text().replace('model = "luxo.xml"', f'model = "{EX / "luxo.xml"}"')
    text = text.replace("samples = 161", "samples = 41").replace("refine = [{during = [0.35, 0.65], factor = 10}]", "")
    (tmp_path / "s.toml").write_text(text.replace('type = "mjcf"', 'type = "mjcf"\ncollisions = true'))
    p = load_scene(tmp_path / "s.toml").problem
    tr = transcribe(p)
    goal = [g for g in p.goals if isinstance(g, Collisions)][0]
    poses = 41 + 40
    agg = {k.split(" (")[0]: v for k, v in col.row_counts(tr, goal).items()}
    assert set(agg.values()) == {poses} and len(agg) == 7
    by = {k.split(" (")[0]: v for k, v in col.row_counts(transcribe(p, formulation=Formulation(collision_aggregate=False)),
                                                         goal).items()}
    assert by["collisions: floor/lower_arm"] == 2 * poses
    assert by["collisions: floor/head"] == 4 * poses
    assert by["collisions: base/upper_arm"] == 6 * poses
    assert by["collisions: base/head"] == 8 * poses
    assert by["collisions: lower_arm/head"] == 6 * poses
    assert 2 * poses <= by["collisions: floor/base"] < 4 * poses


def test_softmin_is_a_close_lower_bound():
    from spacetime.transcription.collisions import SOFTMIN, softmin

    x = ca.SX.sym("x", 5)
    f = ca.Function("f", [x], [softmin(x)])
    rng = np.random.default_rng(0)
    for _ in range(50):
        r = rng.normal(0, 0.01, 5)
        v = float(f(r))
        assert r.min() - SOFTMIN * np.log(5) - 1e-12 <= v <= r.min()


def test_a_quick_luxo_jump_comes_out_collision_free(tmp_path):
    """luxo-jump at 41 samples (not resolved, but cheap): MuJoCo finds no penetration deeper than 1 mm."""
    from spacetime.io.scene import load_scene
    from spacetime.solver import solve

    text = (EX / "luxo-jump.toml").read_text().replace('model = "luxo.xml"', f'model = "{EX / "luxo.xml"}"')
    text = text.replace("samples = 161", "samples = 41").replace("refine = [{during = [0.35, 0.65], factor = 10}]", "")
    (tmp_path / "s.toml").write_text(text.replace('type = "mjcf"', 'type = "mjcf"\ncollisions = true'))
    sc = load_scene(tmp_path / "s.toml")
    motion = solve(sc.problem, sc.solver, multistart=False, tolerance=False)  # the coarse grid as posed
    assert motion.ok
    r = collision_check(motion, model=compile_mjcf(EX / "luxo.xml"))
    assert r.ok, r.summary()
