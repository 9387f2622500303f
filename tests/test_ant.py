"""gymnasium's Ant (examples/ant.xml) and its trot (examples/ant-trot.toml): the model is gymnasium's and stands
in its keyframe; one periodic trot cycle, solved on a coarse grid, keeps its schedule, cones and limits."""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

import mujoco
import numpy as np
import pytest

from spacetime.io.scene import scene_from_dict
from spacetime.solver import CompiledProblem

EX = Path(__file__).resolve().parents[1] / "examples"
RAW = tomllib.loads((EX / "ant-trot.toml").read_text())
FEET = {"foot_1": (0.4, 0.4), "foot_2": (-0.4, 0.4), "foot_3": (-0.4, -0.4), "foot_4": (0.4, -0.4)}
PAIRS = (("foot 1", "foot 3"), ("foot 2", "foot 4"))  # the diagonal pairs, in stance in this order
SHIFT, SPEED, MU = 0.15, 0.3, 1.0


def _capsule_mass(length: float, radius: float = 0.08, density: float = 5.0) -> float:
    return density * (np.pi * radius ** 2 * length + 4.0 / 3.0 * np.pi * radius ** 3)


def _gymnasium(text: str) -> str:
    """gymnasium's file from ours: the two additions (foot names, the keyframe) taken out again."""
    text = re.sub(r'<body name="foot_\d" pos=', "<body pos=", text)
    return re.sub(r"\s*<keyframe>.*?</keyframe>", "", text, flags=re.S)


def test_the_model_is_gymnasiums_ant():
    """The additions change no mass, inertia, joint, actuator or option: MuJoCo compiles our file and gymnasium's
    (ours without them) to the same numbers; the bodies are capsules of density 5, the motors 150 N m."""
    ours = mujoco.MjModel.from_xml_path(str(EX / "ant.xml"))
    theirs = mujoco.MjModel.from_xml_string(_gymnasium((EX / "ant.xml").read_text()))
    assert theirs.nkey == 0 and ours.nkey == 1
    for f in ("body_mass", "body_inertia", "body_ipos", "body_iquat", "body_pos", "body_quat", "jnt_type",
              "jnt_axis", "jnt_range", "dof_armature", "dof_damping", "actuator_gear", "actuator_ctrlrange",
              "geom_size", "geom_friction", "geom_margin", "qpos0"):
        np.testing.assert_array_equal(getattr(ours, f), getattr(theirs, f), err_msg=f)
    assert ours.opt.timestep == theirs.opt.timestep == 0.01
    name = lambda b: mujoco.mj_id2name(ours, mujoco.mjtObj.mjOBJ_BODY, b)  # noqa: E731
    mass = {name(b): ours.body_mass[b] for b in range(1, ours.nbody)}
    assert mass["torso"] == pytest.approx(5.0 * 4.0 / 3.0 * np.pi * 0.25 ** 3, rel=1e-12)
    for k in FEET:
        assert mass[k] == pytest.approx(_capsule_mass(0.4 * np.sqrt(2)), rel=1e-12)
    assert sum(mass.values()) == pytest.approx(0.91088, abs=1e-5)
    np.testing.assert_allclose(ours.actuator_gear[:, 0] * ours.actuator_ctrlrange[:, 1], 150.0)


def test_the_keyframe_stands_the_ant_on_its_four_feet():
    """In the keyframe the four feet's capsules touch the floor (MuJoCo's contacts, within 1 micrometre) and
    nothing else does; each foot point of the scene is 8 cm (the radius) above the floor, right under its
    sphere; the default guess starts there."""
    sc = scene_from_dict(RAW, EX)
    c = sc.problem.character
    m = c.mj_model
    d = mujoco.MjData(m)
    d.qpos[:] = c.rest_pose
    mujoco.mj_forward(m, d)
    touching = {mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, m.geom_bodyid[g])
                for i in range(d.ncon) for g in (d.contact[i].geom1, d.contact[i].geom2) if g != 0}
    assert touching == set(FEET)
    assert max(abs(d.contact[i].dist) for i in range(d.ncon)) < 1e-6
    for body, (x, y) in FEET.items():
        b = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, body)
        p = d.xpos[b] + d.xmat[b].reshape(3, 3) @ np.array([x, y, 0.0])
        assert p[2] == pytest.approx(0.08, abs=1e-6)
    from spacetime.transcription import transcribe

    Q, _ = transcribe(sc.problem).model.guess(sc.problem, np.linspace(0.0, sc.problem.duration, 5))
    np.testing.assert_allclose(Q[:, 1:], np.tile(c.rest_pose[1:], (5, 1)), atol=1e-12)
    np.testing.assert_allclose(Q[:, 0], np.linspace(0.0, SHIFT, 5), atol=1e-12)


@pytest.fixture(scope="module")
def trot():
    """The shipped scene on 11 samples (its clearance windows end on samples), from the default guess: (scene, motion)."""
    raw = {k: (dict(v) if isinstance(v, dict) else v) for k, v in RAW.items()}
    raw["time"] = {**RAW["time"], "samples": 11}
    sc = scene_from_dict(raw, EX)
    return sc, CompiledProblem(sc.problem, sc.solver).solve()


def _qmul(a, b):
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return np.array([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2, w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                     w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2, w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2])


def test_the_trot_is_optimal_periodic_and_at_the_speed_asked(trot):
    """Optimal; the end is the start 0.15 m ahead to 1e-6 (the root's rotation as a rotation: q_end = +-q_start),
    the velocities (MuJoCo's, from the end samples' differences) repeat to 1e-6; the average speed of the
    root and of the centre of mass is 0.3 m/s within 2 %."""
    sc, mo = trot
    assert mo.status == "optimal", mo.status
    c = sc.problem.character
    m = c.mj_model
    q0, qT = mo.q[0], mo.q[-1]
    np.testing.assert_allclose(qT[:3], q0[:3] + [SHIFT, 0.0, 0.0], atol=1e-6)
    np.testing.assert_allclose(qT[7:], q0[7:], atol=1e-6)
    rel = _qmul(q0[3:7] * [1, -1, -1, -1], qT[3:7])
    np.testing.assert_allclose(rel[1:], 0.0, atol=1e-6)
    t = mo.times
    v0, vT = np.zeros(m.nv), np.zeros(m.nv)
    mujoco.mj_differentiatePos(m, v0, t[1] - t[0], mo.q[0], mo.q[1])
    mujoco.mj_differentiatePos(m, vT, t[-1] - t[-2], mo.q[-2], mo.q[-1])
    np.testing.assert_allclose(vT, v0, atol=1e-6)
    T = t[-1] - t[0]
    assert (qT[0] - q0[0]) / T == pytest.approx(SPEED, rel=0.02)
    d = mujoco.MjData(m)
    com = []
    for q in (q0, qT):
        d.qpos[:] = q
        mujoco.mj_forward(m, d)
        com.append(d.subtree_com[0].copy())
    assert (com[1][0] - com[0][0]) / T == pytest.approx(SPEED, rel=0.02)


def test_the_diagonal_pairs_stand_alternately_inside_their_cones(trot):
    """One switch, in its range: legs 1 and 3 carry the Ant before it and 2 and 4 after it, each foot still on
    the floor while it stands, above it during its swing, which lifts it 3 cm and ends one stride ahead;
    every contact force pushes inside the friction cone (mu = 1); the torques keep their limits."""
    sc, mo = trot
    (sw,) = mo.switch_times
    assert 0.15 - 1e-9 <= sw["time"] <= 0.35 + 1e-9
    assert set(sw["contacts"]) == {n for pair in PAIRS for n in pair}
    t = mo.times
    m = sc.problem.character.mj_model
    d = mujoco.MjData(m)
    feet = {k: [] for k in FEET}
    for q in mo.q:
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        for body, (x, y) in FEET.items():
            b = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, body)
            feet[body].append(d.xpos[b] + d.xmat[b].reshape(3, 3) @ np.array([x, y, 0.0]))
    before, after = t <= sw["time"] + 1e-9, t >= sw["time"] - 1e-9
    for k, (pair, stance) in enumerate(zip(PAIRS, (before, after))):
        for name in pair:
            p = np.array(feet["foot_" + name.split()[1]])
            np.testing.assert_allclose(p[stance] - p[stance][0], 0.0, atol=1e-6)
            assert p[stance][0, 2] == pytest.approx(0.08, abs=1e-6)
            swing = p[~stance]
            assert swing[:, 2].min() >= 0.08 - 1e-6, name                 # above the floor in its swing,
            assert swing[:, 2].max() >= 0.11 - 1e-6, name                 # lifted 3 cm (the scene's clearance)
            assert p[-1, 0] - p[0, 0] == pytest.approx(SHIFT, abs=1e-6)   # one stride ahead at the end
            np.testing.assert_allclose(p[-1, 1:], p[0, 1:], atol=1e-6)
            f = np.asarray(mo.forces[f"contact:{name}"])
            f = f[~np.isnan(f).any(axis=1)]
            assert np.all(f[:, 2] >= -1e-6), name
            assert np.all(np.hypot(f[:, 0], f[:, 1]) <= MU * f[:, 2] + 1e-6), name
            assert f[:, 2].max() > 1.0, name   # the pair carries the Ant (its weight: 8.9 N)
    for name, u in mo.forces.items():
        if not name.startswith("contact:"):
            assert np.nanmax(np.abs(u)) <= 150 + 1e-6, name


def test_the_periodic_goal_takes_the_root_rotation_up_to_the_sign_of_its_quaternion():
    """The cycle's rows vanish on a motion whose end quaternion is minus its start one (the same rotation, the
    quaternion's other sign), every other dof and velocity repeating with the shift; they do not on an end
    turned by 0.1 rad about the vertical."""
    from spacetime.transcription import transcribe

    raw = {k: (dict(v) if isinstance(v, dict) else v) for k, v in RAW.items()}
    raw["time"] = {**RAW["time"], "samples": 11}
    tr = transcribe(scene_from_dict(raw, EX).problem)
    n = tr.n
    t = np.linspace(0.0, tr.problem.duration, n)
    yaw = 0.3 + 0.2 * np.sin(2 * np.pi * t / t[-1])          # a turning root, the same yaw at both ends
    Q = np.tile(tr.problem.character.rest_pose, (n, 1))
    Q[:, 0] = SHIFT * t / t[-1]
    Q[:, 3:7] = np.stack([np.cos(yaw / 2), 0 * yaw, 0 * yaw, np.sin(yaw / 2)], axis=1)
    nlp = tr.nlp()
    rows = np.flatnonzero(nlp["g_term"] == "cycle")
    g = _g_of(nlp)

    def cycle(Qm):
        return g(tr.pack(Qm, np.zeros((n - 2, tr.nu))))[rows]

    flipped = Q.copy()
    flipped[-2:, 3:7] *= -1.0        # the last two samples: the end pose and the end velocity's difference
    assert np.abs(cycle(Q)).max() < 1e-12
    assert np.abs(cycle(flipped)).max() < 1e-12
    turned = Q.copy()
    turned[-1, 3:7] = [np.cos((yaw[-1] + 0.1) / 2), 0.0, 0.0, np.sin((yaw[-1] + 0.1) / 2)]
    assert np.abs(cycle(turned)).max() > 1e-2


def _g_of(nlp):
    """The NLP's constraint rows as a function of its unknowns."""
    import casadi as ca

    f = ca.Function("g", [nlp["x"]], [nlp["g"]])
    return lambda x: np.asarray(f(x)).ravel()
