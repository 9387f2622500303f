"""Terrain (``[terrain]``, spacetime.character.terrain): a slope and steps under the planar walker. Contacts
stand on the terrain and push inside its friction cone, every geom stays above it, MuJoCo's collision
detection sees it, and a malformed table is a SceneError naming its key."""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

import casadi as ca
import mujoco
import numpy as np
import pytest

from spacetime.character.terrain import Terrain, compile_with_terrain, terrain_from_table
from spacetime.errors import SceneError
from spacetime.io.scene import attach_scene, load_scene, scene_from_dict
from spacetime.solver import CompiledProblem
from spacetime.transcription.collisions import SOFTMIN
from spacetime.transcription.nlp import transcribe
from spacetime.validation.collisions import collision_check

EX = Path(__file__).resolve().parents[1] / "examples"
WALK = tomllib.loads((EX / "walker-walk.toml").read_text())
SLOPE = tomllib.loads((EX / "walker-slope.toml").read_text())
HEEL = 0.06   # the heel sphere's radius: the contact point's clearance
GRADE = 0.1


def _raw(base: dict, samples: int = 11, **sections) -> dict:
    raw = {k: (dict(v) if isinstance(v, dict) else v) for k, v in base.items()}
    raw["time"] = {**base["time"], "samples": samples}
    raw.update(sections)
    return raw


@pytest.fixture(scope="module")
def uphill():
    """walker-slope.toml on 11 samples from the default guess: (scene, motion with its scene attached)."""
    raw = _raw(SLOPE)
    sc = scene_from_dict(raw, EX)
    mo = CompiledProblem(sc.problem, sc.solver).solve()
    attach_scene(mo, raw, EX / "walker-slope.toml")
    return sc, mo


def _pushing(sc, mo):
    """(contact goal, its point's positions, its forces, the samples where it pushes up) for every contact
    goal of the scene, each pushing somewhere."""
    for g in sc.problem.goals:
        if g.kind != "contact":
            continue
        F = np.asarray(mo.contacts[g.name].force, float)
        on = np.nonzero(np.nan_to_num(F[:, 2]) > 1e-6)[0]
        assert len(on)
        yield g, _points(mo, g.body), F, on


def _points(mo, body: str) -> np.ndarray:
    """World position of a body's origin (the heel sphere's centre for the feet) on every sample."""
    m = mujoco.MjModel.from_xml_path(str(EX / "walker2d.xml"))
    d = mujoco.MjData(m)
    b = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, body)
    out = []
    for q in mo.q:
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        out.append(d.xpos[b].copy())
    return np.array(out)


def test_the_slope_walk_is_optimal_and_climbs_the_slope(uphill):
    """Optimal; the end is the start 0.5 m ahead and 0.05 m up (the slope's rise over the step)."""
    _, mo = uphill
    assert mo.status == "optimal", mo.status
    assert mo.q[-1, 0] - mo.q[0, 0] == pytest.approx(0.5, abs=1e-6)
    assert mo.q[-1, 1] - mo.q[0, 1] == pytest.approx(0.5 * GRADE, abs=1e-6)


def test_on_the_slope_each_heel_rests_on_it_and_pushes_inside_its_cone(uphill):
    """Where a contact pushes, its heel's sphere touches the slope (the centre 6 cm from it along the normal,
    so its height is the slope's there plus 6 cm / cos), and the force has a positive component along the
    slope's normal and a tangential one within mu of it; the cone about world z is not what holds it."""
    sc, mo = uphill
    n = np.array([-GRADE, 0.0, 1.0]) / math.hypot(1.0, GRADE)
    t = np.array([1.0, 0.0, GRADE]) / math.hypot(1.0, GRADE)
    pushed = 0
    for g, P, F, on in _pushing(sc, mo):
        for i in on:
            assert P[i, 2] == pytest.approx(GRADE * P[i, 0] + HEEL * math.hypot(1.0, GRADE), abs=1e-6)
            fn, ft = F[i] @ n, F[i] @ t
            assert fn > 0
            assert abs(ft) <= g.mu * fn * (1 + 1e-6) + 1e-6
            pushed += 1
    assert pushed > 5


def test_no_geom_goes_below_the_slope_and_mujoco_sees_the_slope(uphill):
    """MuJoCo's collision detection, with the slope added to the MJCF, finds no penetration over 1 mm at the
    samples (where the rows hold; 11 samples are too few for the poses between them); the same motion on
    the model's own flat floor is found below it (the trailing heel stands on the slope at x < 0, below z = 0)."""
    _, mo = uphill
    rep = collision_check(mo, per_interval=1)
    assert rep.ok, rep.summary()
    flat = collision_check(mo, model=mujoco.MjModel.from_xml_path(str(EX / "walker2d.xml")), per_interval=1)
    assert not flat.ok and flat.worst > 0.003


def test_validate_catches_a_walk_that_sinks_into_a_step(uphill):
    """The slope walk judged on a 10 cm step behind it (the figure inside the step's box): MuJoCo's collision
    check names the terrain's box; the transcription's collision rows for that pose are negative."""
    _, mo = uphill
    mo.scene = {**mo.scene, "terrain": {"type": "step", "x": -1.0, "height": 0.1}}
    rep = collision_check(mo)
    assert not rep.ok
    assert any(p.geom1.startswith("terrain_step") or p.geom2.startswith("terrain_step") for p in rep.penetrations)
    assert rep.worst > 0.03


@pytest.fixture(scope="module")
def upstairs():
    """walker-step.toml on 11 samples from the flat walk (walker-walk.toml, 11 samples) raised by one riser,
    as docs/legged.md starts it: (scene, motion with its scene attached)."""
    flat = scene_from_dict(_raw(WALK), EX)
    start = CompiledProblem(flat.problem, flat.solver).solve()
    assert start.status == "optimal", start.status
    start.q[:, 1] += 0.05  # the right heel's tread
    raw = _raw(tomllib.loads((EX / "walker-step.toml").read_text()))
    sc = scene_from_dict(raw, EX)
    mo = CompiledProblem(sc.problem, sc.solver).solve(init=start)
    attach_scene(mo, raw, EX / "walker-step.toml")
    return sc, mo


def test_up_the_stairs_each_stance_heel_stands_on_a_tread(upstairs):
    """Optimal; the step repeats one riser up (rootz + 0.05 m) and 0.5 m on; wherever a heel pushes, its
    sphere's centre is 6 cm above one of the treads (0, 5, 10 cm: not on a rounded edge), the right heel on
    the middle one, the left one on the lower; MuJoCo, with the steps in the MJCF, finds no geom in them at
    the samples."""
    sc, mo = upstairs
    assert mo.status == "optimal", mo.status
    assert mo.q[-1, 0] - mo.q[0, 0] == pytest.approx(0.5, abs=1e-6)
    assert mo.q[-1, 1] - mo.q[0, 1] == pytest.approx(0.05, abs=1e-6)
    treads = {}
    for g, P, F, on in _pushing(sc, mo):
        level = P[on, 2] - HEEL
        np.testing.assert_allclose(level, np.round(level / 0.05) * 0.05, atol=1e-5)
        treads[g.body] = set(np.round(level / 0.05).astype(int).tolist())
    assert treads == {"foot": {1}, "foot_left": {0}}
    rep = collision_check(mo, per_interval=1)
    assert rep.ok, rep.summary()


def _collision_rows(terrain: dict, q: np.ndarray) -> np.ndarray:
    from spacetime.terms.articulated import Collisions

    sc = scene_from_dict(_raw(WALK, terrain=terrain), EX)
    tr = transcribe(sc.problem)
    nlp = tr.nlp()
    rows = [k for k, nm in enumerate(nlp["g_term"]) if str(nm).startswith("collisions: floor/")]
    assert any(isinstance(g, Collisions) for g in sc.problem.goals)
    f = ca.Function("g", [nlp["x"]], [nlp["g"]])
    Q, U = tr.values(tr.initial_guess())
    Q[:] = q
    g = np.array(f(tr.pack(Q, U))).ravel()
    return g[rows]


def test_collision_rows_keep_every_geom_out_of_a_step():
    """The walker standing at the origin (q = 0: its capsules on z = 0): on a step 10 cm high from x = -1
    some floor row is clearly negative (the capsules are 5 cm inside the box), on a step from x = 2 every row
    is >= 0 (to the soft minimum's bound, ``collision_aggregate``)."""
    q = np.zeros(9)
    inside = _collision_rows({"type": "step", "x": -1.0, "height": 0.1}, q)
    assert inside.min() < -0.03
    outside = _collision_rows({"type": "step", "x": 2.0, "height": 0.1}, q)
    assert outside.min() >= -SOFTMIN * math.log(2)  # (a soft minimum of two rows: at most that below)


def test_flat_terrain_poses_the_same_rows_as_the_models_floor():
    """[terrain] type = "flat" at the floor's height: the same NLP, row by row at the guess, as none."""
    a = transcribe(scene_from_dict(_raw(WALK), EX).problem)
    b = transcribe(scene_from_dict(_raw(WALK, terrain={"type": "flat"}), EX).problem)
    na, nb = a.nlp(), b.nlp()
    assert na["g"].shape == nb["g"].shape and list(na["g_term"]) == list(nb["g_term"])
    x0 = a.initial_guess()
    np.testing.assert_array_equal(b.initial_guess(), x0)
    ga = np.array(ca.Function("a", [na["x"]], [na["g"]])(x0)).ravel()
    gb = np.array(ca.Function("b", [nb["x"]], [nb["g"]])(x0)).ravel()
    np.testing.assert_array_equal(ga, gb)


def test_the_mjcf_gets_the_terrain_instead_of_its_floor():
    """compile_with_terrain: the model's floor is gone; a slope is one plane along its normal, a step is the
    lowest level's plane and one box per higher tread, colliding as the floor did (contype, conaffinity)."""
    path = EX / "walker2d.xml"
    m0 = mujoco.MjModel.from_xml_path(str(path))
    floor = mujoco.mj_name2id(m0, mujoco.mjtObj.mjOBJ_GEOM, "floor")
    m = compile_with_terrain(path, (), terrain_from_table({"type": "slope", "grade": GRADE}))
    world = [g for g in range(m.ngeom) if m.geom_bodyid[g] == 0]
    assert len(world) == 1 and mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "floor") == -1
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    np.testing.assert_allclose(d.geom_xmat[world[0]].reshape(3, 3)[:, 2],
                               np.array([-GRADE, 0, 1]) / math.hypot(1, GRADE), atol=1e-12)
    assert (m.geom_contype[world[0]], m.geom_conaffinity[world[0]]) == (m0.geom_contype[floor],
                                                                         m0.geom_conaffinity[floor])
    m = compile_with_terrain(path, (), terrain_from_table({"type": "step", "x": [0.2, 0.7], "height": [0.05, 0.05]}))
    world = [g for g in range(m.ngeom) if m.geom_bodyid[g] == 0]
    boxes = [g for g in world if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_BOX]
    assert len(world) == 3 and len(boxes) == 2
    tops = sorted(float(m.geom_pos[g][2] + m.geom_size[g][2]) for g in boxes)
    assert tops == pytest.approx([0.05, 0.1])
    lefts = sorted(float(m.geom_pos[g][0] - m.geom_size[g][0]) for g in boxes)
    assert lefts == pytest.approx([0.2, 0.7])


def test_the_step_profile_is_the_levels_away_from_its_edges():
    """A step's smooth profile (the contact rows') is within r e^-6 of its level 3 edge widths from an edge,
    rises monotonically through the edge, and a slope's clearance is the distance to its plane."""
    t = Terrain("step", edges=(0.2,), rises=(0.05,), edge=0.005)
    assert t.height(0.2 - 0.015) == pytest.approx(0.0, abs=0.05 * math.exp(-6))
    assert t.height(0.2 + 0.015) == pytest.approx(0.05, abs=0.05 * math.exp(-6))
    xs = np.linspace(0.15, 0.25, 101)
    assert np.all(np.diff(t.height(xs)) >= 0)
    s = terrain_from_table({"type": "slope", "angle": 30.0, "through": [1.0, 0.5]})
    assert s.height(1.0) == pytest.approx(0.5)
    assert s.clearance(1.0, 0.5 + 2.0) == pytest.approx(2.0 * math.cos(math.radians(30)))


@pytest.mark.parametrize("table, key, says", [
    ({"type": "hill"}, "terrain.type", '"flat" or "slope" or "step"'),
    ({"type": "slope"}, "terrain.grade", "either grade"),
    ({"type": "slope", "grade": 0.1, "angle": 5.0}, "terrain.grade", "either grade"),
    ({"type": "slope", "grade": "steep"}, "terrain.grade", "rise over run"),
    ({"type": "slope", "angle": 80.0}, "terrain.angle", "between -60 and 60"),
    ({"type": "slope", "grade": 0.1, "through": [1.0]}, "terrain.through", "[x, z]"),
    ({"type": "slope", "grade": 0.1, "x": 1.0}, "terrain.x", "(a slope terrain) one of the known keys"),
    ({"type": "step", "x": 0.3}, "terrain", "height"),
    ({"type": "step", "x": [0.3, 0.8], "height": 0.05}, "terrain.height", "one rise per edge"),
    ({"type": "step", "x": [0.8, 0.3], "height": [0.05, 0.05]}, "terrain.x", "increasing"),
    ({"type": "step", "x": 0.3, "height": 0.0}, "terrain.height", "other than 0"),
    ({"type": "step", "x": 0.3, "height": 0.05, "edge": 0.0}, "terrain.edge", "> 0"),
    ({"type": "flat", "height": True}, "terrain.height", "height z in metres"),
    ("slope", "terrain", "a [terrain] table"),
])
def test_terrain_mistakes_are_scene_errors_naming_the_key(table, key, says):
    with pytest.raises(SceneError) as e:
        scene_from_dict(_raw(WALK, terrain=table), EX)
    assert e.value.key == key and says in e.value.expected, str(e.value)


def test_terrain_errors_name_the_file_and_refuse_what_cannot_stand_on_it(tmp_path):
    """A file's terrain mistake names the file; a particle has no terrain; a heel strike needs flat ground."""
    bad = tmp_path / "bad.toml"
    bad.write_text((EX / "walker-slope.toml").read_text().replace("grade = 0.1", "grade = [0.1]").replace(
        'model = "walker2d.xml"', f'model = "{EX / "walker2d.xml"}"'))
    with pytest.raises(SceneError) as e:
        load_scene(bad)
    assert str(bad) in str(e.value) and e.value.key == "terrain.grade"
    with pytest.raises(SceneError) as e:
        scene_from_dict({"character": {"type": "particle"}, "time": {"duration": 1.0},
                         "terrain": {"type": "slope", "grade": 0.1}})
    assert e.value.key == "terrain" and "mjcf" in e.value.expected
    biped = tomllib.loads((EX / "five-link-biped.toml").read_text())
    with pytest.raises(SceneError) as e:
        scene_from_dict({**biped, "terrain": {"type": "slope", "grade": 0.1}}, EX)
    assert e.value.key == "terrain.type" and "heel_strike" in e.value.expected


def test_the_export_and_the_viewer_draw_the_terrain(upstairs):
    """The stairs motion's geometry (what the glTF export and the viewer draw): the world holds the lowest
    level's plane and the two treads' boxes, their tops at 5 and 10 cm, instead of the model's floor."""
    from spacetime.export.geometry import character_geometry

    _, mo = upstairs
    world = character_geometry(mo).bodies[0]
    assert sorted(m.kind for m in world.meshes) == ["box", "box", "plane"]
    tops = sorted(float(m.vertices[:, 2].max()) for m in world.meshes if m.kind == "box")
    assert tops == pytest.approx([0.05, 0.1])
