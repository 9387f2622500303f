"""Actuators as MuJoCo defines them (gear, ctrlrange, forcerange, damping, armature, joint range) and the
scene's motor limits (joint speed, the torque-speed line, power) and floor-force limit."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from spacetime.character.multibody import Multibody
from spacetime.errors import SceneError
from spacetime.problem import Problem
from spacetime.solver import solve
from spacetime.terms.articulated import FloorForce, JointLimits, Motor, Pose, Rest, TorqueBound
from spacetime.terms.library import Effort
from spacetime.transcription.multibody import MultibodyModel

# A planar three-link arm on a slide, with every passive and actuator property MuJoCo gives a joint.
ARM = """<mujoco><compiler angle="radian" autolimits="true"/><option gravity="0 0 -9.81"/><worldbody>
  <body name="cart"><joint name="slide" type="slide" axis="1 0 0" damping="0.7" armature="0.3"/>
    <inertial pos="0 0 0" mass="1.5" diaginertia="0.01 0.01 0.01"/>
    <body name="a"><joint name="j1" type="hinge" axis="0 1 0" damping="0.4" armature="0.05" range="-2 2"
        stiffness="1.5" springref="0.2"/>
      <inertial pos="0 0 0.15" mass="0.4" diaginertia="0.003 0.003 0.001"/>
      <body name="b" pos="0 0 0.3"><joint name="j2" type="hinge" axis="0 1 0" damping="0.2" armature="0.02"/>
        <inertial pos="0.02 0 0.1" mass="0.3" diaginertia="0.002 0.002 0.001"/>
        <body name="c" pos="0 0 0.2"><joint name="j3" type="hinge" axis="0 1 0" damping="0.1" armature="0.01"
            range="-1 2.5"/>
          <inertial pos="0.04 0 0" mass="0.2" diaginertia="0.0005 0.0005 0.0005"/>
        </body></body></body></body></worldbody>
  <actuator>
    <motor name="push" joint="slide" gear="2.5" ctrlrange="-4 4" forcerange="-3 6"/>
    <motor name="m1" joint="j1" gear="-3" ctrlrange="-2 1"/>
    <motor name="m2" joint="j2" gear="1.5" ctrllimited="false" ctrlrange="-1 1" forcerange="-2 2"/>
    <position name="s3" joint="j3" gear="2" kp="8" kv="0.6" ctrlrange="-0.5 0.8" forcerange="-1.5 1.2"/>
  </actuator></mujoco>"""


def _arm(tmp_path, text: str = ARM) -> Multibody:
    path = tmp_path / "arm.xml"
    path.write_text(text)
    return Multibody(path)


def _forward(m, q, v, ctrl):
    """MuJoCo's forward dynamics with constraints off: qacc, and the actuator forces it applied."""
    m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT) | int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
    d = mujoco.MjData(m)
    d.qpos[:], d.qvel[:], d.ctrl[:] = q, v, ctrl
    mujoco.mj_forward(m, d)
    return d.qacc.copy(), d.actuator_force.copy(), d.qfrc_actuator.copy()


def _unknowns(c: Multibody, ctrl) -> np.ndarray:
    """Our force unknowns for MuJoCo's ctrl: a motor's generalized force gear x ctrl, a muscle's target."""
    by = {a.name: k for k, a in enumerate(c.actuators)}
    return np.array([a.gear * ctrl[by[a.name]] for a in c.motors] + [ctrl[by[a.name]] for a in c.muscles])


def test_row_is_mujoco_forward_with_gear_damping_armature_and_springs(tmp_path):
    """For random states and controls (inside the ranges, so MuJoCo clamps nothing), the transcription's
    Newtonian row at central differences of MuJoCo's own acceleration vanishes."""
    c = _arm(tmp_path)
    m = c.mj_model
    model = MultibodyModel(c)
    h = 1e-3
    row = model.residual(h)
    rng = np.random.default_rng(7)
    checked = 0
    while checked < 6:
        q = rng.uniform(-0.8, 0.8, c.nq)
        v = rng.uniform(-3, 3, c.nv)
        ctrl = np.array([rng.uniform(-1, 1), rng.uniform(-1.5, 0.5), rng.uniform(-1, 1), rng.uniform(-0.4, 0.7)])
        a, force, _ = _forward(m, q, v, ctrl)
        if not -1.5 < force[3] < 1.2:                      # the servo's force clamped: not this test's case
            continue
        checked += 1
        qm, qp = q - h * v + 0.5 * h * h * a, q + h * v + 0.5 * h * h * a   # hinge/slide: central differences exact
        r = np.asarray(row(qm, q, qp, _unknowns(c, ctrl))).ravel()
        scale = np.max(np.abs(m.dof_damping * v)) + np.max(np.abs(m.dof_armature * a))
        # damping and armature forces are far above the tolerance: ignoring either fails this test
        assert np.max(np.abs(m.dof_damping * v)) > 1e-3 and np.max(np.abs(m.dof_armature * a)) > 1e-3
        assert np.max(np.abs(r)) <= 1e-6 * max(1.0, scale), r


def test_actuator_ranges_are_what_mujoco_clamps_to(tmp_path):
    """gear x (ctrlrange if ctrllimited, clipped to forcerange if forcelimited): the generalized forces MuJoCo
    can apply, read off its qfrc_actuator at huge controls of both signs."""
    c = _arm(tmp_path)
    m = c.mj_model
    q, v = np.zeros(c.nq), np.zeros(c.nv)
    ext = []
    for s in (1e3, -1e3):
        _, _, qfrc = _forward(m, q, v, np.full(m.nu, s))
        ext.append(qfrc)
    for a in c.actuators:
        dof = c.joints[a.joint].dadr
        want = sorted((ext[0][dof], ext[1][dof]))
        assert np.allclose(a.generalized_range(), want), (a.name, a.generalized_range(), want)
    m2 = next(a for a in c.actuators if a.name == "m2")
    assert m2.ctrlrange is None                             # ctrllimited="false": the range is not a limit
    s3 = next(a for a in c.actuators if a.name == "s3")
    assert s3.ctrlrange == (-0.5, 0.8) and s3.forcerange == (-1.5, 1.2)
    # joint ranges: the limited joints' MJCF range, none on the others
    assert [j.range for j in c.joints] == [None, (-2.0, 2.0), None, (-1.0, 2.5)]


PENDULUM = """<mujoco><option gravity="0 0 -9.81"/><worldbody><body name="arm">
  <joint name="shoulder" type="hinge" axis="0 1 0" damping="0.05"/>
  <inertial pos="0 0 -0.5" mass="1" diaginertia="0.02 0.02 0.02"/></body></worldbody>
  <actuator><motor name="tau" joint="shoulder" ctrlrange="-12 12"/></actuator></mujoco>"""


def _swing(tmp_path, *extra, samples: int = 41):
    path = tmp_path / "pendulum.xml"
    path.write_text(PENDULUM)
    c = Multibody(path)
    p = Problem(c, 1.0, samples)
    p.add(Pose((0.0,)).at_start(), Pose((1.5,)).at_end(), Rest().at_start(), Rest().at_end(), TorqueBound(), *extra)
    p.minimize(Effort())
    m = solve(p, multistart=False, continuation=False)
    assert m.ok, m.status
    t = np.asarray(m.times)
    q = np.asarray(m.q)[:, 0]
    chord = np.diff(q) / np.diff(t)
    v = (q[2:] - q[:-2]) / (t[2:] - t[:-2])                   # uniform grid: central differences
    tau = np.asarray(m.forces["tau"], float)[1:-1, 0]
    return m, chord, v, tau


def test_speed_limit_holds_at_every_sample_and_binds(tmp_path):
    free, chord0, _, _ = _swing(tmp_path)
    w = 0.85 * np.max(np.abs(chord0))
    assert w > 1.5                                            # still feasible: 1.5 rad in 1 s
    m, chord, v, _ = _swing(tmp_path, Motor(max_speed=w))
    assert np.max(np.abs(chord)) <= w * (1 + 1e-6)
    assert np.max(np.abs(v)) <= w * (1 + 1e-6)
    assert np.max(np.abs(chord)) >= w * (1 - 1e-4)            # it binds
    assert m.objective > free.objective * (1 + 1e-3)


def test_torque_speed_line_holds_and_binds(tmp_path):
    _, chord0, _, tau0 = _swing(tmp_path)
    w = 1.2 * np.max(np.abs(chord0))
    # the unlimited optimum leaves the line |tau| <= 12 (1 - |v| / w) somewhere
    m, _, v, tau = _swing(tmp_path, Motor(max_speed=w, torque_speed=True))
    slack = 12.0 * (1 - np.abs(v) / w) - np.abs(tau)
    assert np.min(slack) >= -1e-6
    assert np.min(slack) <= 1e-4                               # it binds
    _, _, v0, tau0 = _swing(tmp_path)
    assert np.min(12.0 * (1 - np.abs(v0) / w) - np.abs(tau0)) < -1e-2


def test_power_limit_holds_and_binds(tmp_path):
    _, _, v0, tau0 = _swing(tmp_path)
    P = 0.7 * np.max(np.abs(v0 * tau0))
    m, _, v, tau = _swing(tmp_path, Motor(actuators=("tau",), max_power=P))
    assert np.max(np.abs(v * tau)) <= P * (1 + 1e-6)
    assert np.max(np.abs(v * tau)) >= P * (1 - 1e-3)


def test_motor_mistakes_are_scene_errors(tmp_path):
    path = tmp_path / "pendulum.xml"
    path.write_text(PENDULUM)
    c = Multibody(path)
    for term, match in ((Motor(), "max_speed, max_power"), (Motor(max_power=3.0, torque_speed=True), "max_speed"),
                        (Motor(actuators=("nope",), max_speed=1.0), "actuators of the character"),
                        (Motor(max_speed=-1.0), "positive"), (FloorForce(), "contacts|")):
        p = Problem(c, 1.0, 11)
        p.add(Pose((0.0,)).at_start(), term)
        p.minimize(Effort())
        if match == "contacts|":          # no contact: the floor force limit has nothing to bound
            solve(p, multistart=False, continuation=False)
            continue
        with pytest.raises(SceneError, match=match):
            solve(p, multistart=False, continuation=False)


def test_scene_vocabulary():
    from spacetime.io.scene import scene_from_dict

    raw = {"character": {"type": "particle"}, "time": {"duration": 1.0, "samples": 5}}
    from pathlib import Path

    examples = Path(__file__).resolve().parents[1] / "examples"
    raw = {"character": {"type": "mjcf", "model": "luxo.xml"}, "time": {"duration": 1.0, "samples": 11},
           "constraint": [{"type": "motor", "actuators": ["neck"], "max_speed": 30.0, "max_power": 200.0,
                           "torque_speed": True},
                          {"type": "floor_force", "max_weights": 4.0}],
           "objective": [{"type": "effort"}]}
    p = scene_from_dict(raw, examples).problem
    motor = next(g for g in p.goals if isinstance(g, Motor))
    assert motor.actuators == ("neck",) and motor.max_speed == 30.0 and motor.max_power == 200.0
    assert motor.torque_speed and motor.max_torque is None
    assert next(g for g in p.goals if isinstance(g, FloorForce)).max_weights == 4.0
    raw["constraint"][0]["max_speed"] = "fast"
    with pytest.raises(SceneError, match="max_speed"):
        scene_from_dict(raw, examples)


def test_validate_reads_speed_and_power_and_judges_the_scene_limits(tmp_path):
    from spacetime.validation import actuator_check, judge

    _, chord0, v0, tau0 = _swing(tmp_path)
    w = 0.9 * np.max(np.abs(chord0))
    m, _, v, tau = _swing(tmp_path, Motor(max_speed=w).named("motors"))
    rep = actuator_check(m)
    assert abs(rep.speed["tau"] - np.max(np.abs(v))) <= 1e-9 * w
    assert abs(rep.power["tau"] - np.max(np.abs(v * tau))) <= 1e-6 * rep.power["tau"]
    assert rep.exceeded == [] and rep.floor_weights is None
    assert not [f for f in judge(m).findings if f.check == "actuators" and f.severity == "error"]
    # the same limit on the unlimited optimum: exceeded, and validate says so
    free, *_ = _swing(tmp_path)
    free.scene = m.scene
    rep = actuator_check(free)
    assert any(e.startswith("tau: speed") for e in rep.exceeded), rep.exceeded
    assert any(f.check == "actuators" and f.severity == "error" for f in judge(free).findings)


LIFTER = """<mujoco><option gravity="0 0 -9.81"/><worldbody><geom name="floor" type="plane" size="1 1 0.1"/>
  <body name="foot"><joint name="z" type="slide" axis="0 0 1"/><joint name="x" type="slide" axis="1 0 0"/>
    <inertial pos="0 0 0" mass="1" diaginertia="0.01 0.01 0.01"/>
    <body name="torso" pos="0 0 0.2"><joint name="lift" type="slide" axis="0 0 1"/>
      <inertial pos="0 0 0" mass="2" diaginertia="0.01 0.01 0.01"/></body></body></worldbody>
  <actuator><motor name="lift" joint="lift" ctrlrange="-200 200"/></actuator></mujoco>"""


def test_floor_force_limit_holds_at_every_sample_and_binds(tmp_path):
    """A foot on the floor lifts a torso 0.1 m in 0.6 s, from rest to rest: the floor pushes with the weight
    plus the torso's mass times its acceleration, and the limit caps that."""
    from spacetime.terms.articulated import Contact

    path = tmp_path / "lifter.xml"
    path.write_text(LIFTER)
    c = Multibody(path)
    weight = 3.0 * 9.81

    def lift(*extra):
        p = Problem(c, 0.6, 41)
        p.add(Pose((0.0, 0.0, 0.0)).at_start(), Pose((0.1,), dofs=("lift",)).at_end(), Rest().at_start(),
              Rest().at_end(), Contact(body="foot", point=(0.0, 0.0, 0.0), mu=1.0).named("foot"), *extra)
        p.minimize(Effort())
        m = solve(p, multistart=False, continuation=False)
        assert m.ok, m.status
        F = np.asarray(m.contacts["foot"].force, float)[1:-1, 2]
        return m, F / weight

    free, f0 = lift()
    assert np.max(f0) > 1.2
    k = 1.0 + 0.5 * (np.max(f0) - 1.0)
    m, f = lift(FloorForce(max_weights=k))
    assert np.max(f) <= k * (1 + 1e-6)
    assert np.max(f) >= k * (1 - 1e-4)                      # it binds
    assert m.objective > free.objective * (1 + 1e-3)


def test_unnamed_actuators_are_read_by_the_name_the_motion_gives_them(tmp_path):
    """An MJCF motor without a name is ``actuator<i>`` in the motion's forces; validate's replays must
    apply it (they applied nothing, and a correct gait failed every forward check)."""
    import re

    from typer.testing import CliRunner

    from conftest import ROOT
    from spacetime.cli import app
    from spacetime.motion import Motion
    from spacetime.validation.common import controls, model_of

    xml = (ROOT / "examples" / "five-link-biped.xml").read_text()
    (tmp_path / "five-link-biped.xml").write_text(re.sub(r'<motor name="[^"]*" ', "<motor ", xml))
    (tmp_path / "walk.toml").write_text((ROOT / "examples" / "five-link-biped.toml").read_text())
    out = tmp_path / "out"
    r = CliRunner().invoke(app, ["solve", str(tmp_path / "walk.toml"), "--out", str(out), "-q"])
    assert r.exit_code == 0, r.output
    m = Motion.load(out)
    assert sorted(m.forces) == ["actuator0", "actuator1", "actuator2", "actuator3"]
    C = controls(m, model_of(m))
    assert np.allclose(C[1:-1], np.column_stack([m.forces[f"actuator{a}"][1:-1, 0] for a in range(4)]))
    r = CliRunner().invoke(app, ["validate", str(out)])
    assert r.exit_code == 0, r.output
