"""A planar walker (examples/walker2d.xml, built on gymnasium's Walker2d) walks and runs: walker-walk.toml, one
step of a periodic 1.0 m/s gait, and walker-run.toml, one stride of a 2.0 m/s run with a flight phase, each
closed by the left/right mirror, solved on a small grid."""

from __future__ import annotations

import tomllib
from pathlib import Path

import mujoco
import numpy as np
import pytest

from spacetime.errors import SceneError
from spacetime.io.scene import scene_from_dict
from spacetime.solver import CompiledProblem
from spacetime.validation import judge

EX = Path(__file__).resolve().parents[1] / "examples"
RAW = tomllib.loads((EX / "walker-walk.toml").read_text())
RUN = tomllib.loads((EX / "walker-run.toml").read_text())
SWAP = {"thigh_joint": "thigh_left_joint", "leg_joint": "leg_left_joint", "foot_joint": "foot_left_joint"}


def _capsule_mass(length: float, radius: float) -> float:
    """A capsule of density 1000: a cylinder and a sphere."""
    return 1000.0 * (np.pi * radius ** 2 * length + 4.0 / 3.0 * np.pi * radius ** 3)


def test_the_model_is_walker2d_and_stands_on_the_floor_at_q0():
    """gymnasium's links (capsules of density 1000), joints and gears; q = 0 stands on the floor; mirrored
    bodies are alike."""
    m = mujoco.MjModel.from_xml_path(str(EX / "walker2d.xml"))
    d = mujoco.MjData(m)
    mass = {mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, b): m.body_mass[b] for b in range(1, m.nbody)}
    want = {"torso": (0.4, 0.05), "thigh": (0.45, 0.05), "leg": (0.5, 0.04), "foot": (0.2, 0.06)}
    for name, (length, radius) in want.items():
        assert mass[name] == pytest.approx(_capsule_mass(length, radius), rel=1e-9)
        if name != "torso":
            assert mass[name + "_left"] == pytest.approx(mass[name], rel=1e-12)
    assert [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, j) for j in range(m.njnt)][:3] == ["rootx", "rootz", "rooty"]
    np.testing.assert_allclose(m.actuator_gear[:, 0], 100.0)
    mujoco.mj_forward(m, d)
    floor = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "floor")
    lowest = min(d.geom_xpos[g, 2] - m.geom_size[g, 0] for g in range(m.ngeom) if g != floor)
    assert lowest == pytest.approx(0.0, abs=1e-12)


def _scene(samples: int = 11, base: dict = RAW):
    raw = {k: (dict(v) if isinstance(v, dict) else v) for k, v in base.items()}
    raw["time"] = {**base["time"], "samples": samples}
    return scene_from_dict(raw, EX)


@pytest.fixture(scope="module")
def walked():
    """The shipped scene on 11 samples, from the default guess: (scene, motion)."""
    sc = _scene()
    return sc, CompiledProblem(sc.problem, sc.solver).solve()


def _velocities(mo):
    """First differences at the two ends, divided by their steps."""
    t, Q = mo.times, mo.q
    return (Q[1] - Q[0]) / (t[1] - t[0]), (Q[-1] - Q[-2]) / (t[-1] - t[-2])


def test_the_walk_is_optimal_periodic_and_at_the_speed_asked(walked):
    """Optimal; the end is the start with the legs swapped, 0.5 m ahead, to 1e-6 (rootz too, which the
    periodic goal leaves to the right heel's contact); the joints' and the pitch's velocities repeat to
    1e-6; the average forward speed of the root and of the centre of mass is 1.0 m/s within 2 %."""
    sc, mo = walked
    assert mo.status == "optimal", mo.status
    c = sc.problem.character
    names = list(c.dof_names)
    perm = [names.index(SWAP.get(n, {v: k for k, v in SWAP.items()}.get(n, n))) for n in names]
    shift = np.zeros(len(names))
    shift[names.index("rootx")] = 0.5
    np.testing.assert_allclose(mo.q[-1], mo.q[0][perm] + shift, atol=1e-6)
    v0, vT = _velocities(mo)
    rep = [i for i, n in enumerate(names) if n not in ("rootx", "rootz")]
    np.testing.assert_allclose(vT[rep], v0[perm][rep], atol=1e-6)
    T = mo.times[-1] - mo.times[0]
    assert (mo.q[-1, 0] - mo.q[0, 0]) / T == pytest.approx(1.0, rel=0.02)
    m = c.mj_model
    d = mujoco.MjData(m)
    com = []
    for q in (mo.q[0], mo.q[-1]):
        d.qpos[:] = q
        mujoco.mj_forward(m, d)
        com.append(d.subtree_com[0].copy())
    assert (com[1][0] - com[0][0]) / T == pytest.approx(1.0, rel=0.02)
    # the left leg swings: its push-off inside its range, its heel off the floor, down one step ahead
    assert mo.switch_times and 0.04 - 1e-6 <= mo.switch_times[0]["time"] <= 0.2 + 1e-6
    foot = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "foot_left")
    heel = []
    for q in mo.q:
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        heel.append(d.xpos[foot].copy())
    heel = np.array(heel)
    assert heel[:, 2].max() > 0.06 + 0.01
    assert heel[-1, 0] - heel[0, 0] == pytest.approx(1.0, abs=1e-6)  # two steps: it passes the right heel


def test_the_walk_keeps_its_limits_and_friction_cones(walked):
    """|tau| <= 100 N m; every contact force pushes and stays inside its friction cone (mu = 0.9)."""
    sc, mo = walked
    for name, f in mo.forces.items():
        if name.startswith("contact:"):
            f = np.asarray(f)
            f = f[~np.isnan(f).any(axis=1)]   # the end samples carry no force unknowns
            assert np.all(f[:, 2] >= -1e-6), name
            assert np.all(np.abs(f[:, 0]) <= 0.9 * f[:, 2] + 1e-6), name
            assert np.nanmax(f[:, 2]) > 10.0, name   # the heel carries weight
        else:
            assert np.nanmax(np.abs(f)) <= 100 + 1e-6, name


def test_validate_reports_on_the_walk(walked):
    """validate's verdict on the coarse grid (docs/articulated.md, "Gaits: the walker"): MuJoCo's inverse
    dynamics agree with the plan at every sample and the unactuated root gets no force from nowhere; what
    fails is reported as a finding."""
    sc, mo = walked
    verdict = judge(mo)
    assert verdict.exit_code in (0, 4)
    assert verdict.inverse.max_rel < 1e-9 and verdict.inverse.max_unactuated < 1e-8, verdict.inverse
    failed = {f.check for f in verdict.findings if f.severity == "error"}
    assert "inverse" not in failed and (verdict.exit_code == 0) == (not failed), verdict.findings


def test_shift_and_exclude_velocity_are_checked():
    """A shift of a dof the goal also excludes, or of a dof the figure has not, is a SceneError."""
    for bad in ({"shift": ["rootx=0.5"], "exclude": ["rootx"]}, {"shift": ["nowhere=0.5"]},
                {"shift": ["rootx"]}, {"exclude_velocity": ["nowhere"]}):
        raw = {k: (dict(v) if isinstance(v, dict) else v) for k, v in RAW.items()}
        raw["constraint"] = [dict(c) for c in RAW["constraint"]]
        step = next(c for c in raw["constraint"] if c["type"] == "periodic")
        step.pop("exclude", None)
        step.update(bad)
        with pytest.raises(SceneError):
            scene_from_dict(raw, EX)


def test_the_default_guess_walks_the_shifted_dof_forward():
    """The default guess runs a dof that a periodic goal shifts linearly from its start value to it plus
    the shift (the figure standing in q = 0 otherwise)."""
    from spacetime.transcription import transcribe

    p = _scene().problem
    t = np.linspace(0.0, p.duration, 11)
    Q, _ = transcribe(p).model.guess(p, t)
    np.testing.assert_allclose(Q[:, 0], t / p.duration * 0.5, atol=1e-12)
    np.testing.assert_allclose(Q[:, 1:], 0.0)


def _perm(names: list[str]) -> list[int]:
    back = {v: k for k, v in SWAP.items()}
    return [names.index(SWAP.get(n, back.get(n, n))) for n in names]


def test_the_run_has_a_flight_and_is_periodic_at_the_speed_asked():
    """walker-run on 11 samples from the default guess: optimal; the whole state repeats, relabelled and 0.7 m
    ahead, to 1e-6; 2.0 m/s within 2 %; no foot touches the floor for at least 10 % of the cycle; the heel's
    force pushes inside its friction cone and the torques keep their limits."""
    sc = _scene(11, RUN)
    mo = CompiledProblem(sc.problem, sc.solver).solve()
    assert mo.status == "optimal", mo.status
    names = list(sc.problem.character.dof_names)
    perm = _perm(names)
    shift = np.zeros(len(names))
    shift[names.index("rootx")] = 0.7
    np.testing.assert_allclose(mo.q[-1], mo.q[0][perm] + shift, atol=1e-6)
    v0, vT = _velocities(mo)
    np.testing.assert_allclose(vT, v0[perm], atol=1e-6)
    T = mo.times[-1] - mo.times[0]
    assert (mo.q[-1, 0] - mo.q[0, 0]) / T == pytest.approx(2.0, rel=0.02)
    off = T - mo.switch_times[0]["time"]           # the right heel's push-off to the left heel's landing
    assert off / (2 * T) >= 0.10 - 1e-6
    f = np.asarray(mo.forces["contact:right heel"])
    f = f[~np.isnan(f).any(axis=1)]
    assert np.all(f[:, 2] >= -1e-6) and np.all(np.abs(f[:, 0]) <= 0.9 * f[:, 2] + 1e-6)
    flight = mo.times[1:-1] > mo.switch_times[0]["time"] + 1e-9
    inner = mo.times[1:-1]
    assert np.allclose(np.asarray(mo.forces["contact:right heel"])[1:-1][flight[:len(inner)]], 0.0)
    for name, u in mo.forces.items():
        if not name.startswith("contact:"):
            assert np.nanmax(np.abs(u)) <= 100 + 1e-6, name
