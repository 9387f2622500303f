"""Articulated characters: unsupported MJCF is named, terms do what they say, quaternions stay on the sphere."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest

from spacetime.character.multibody import Multibody
from spacetime.errors import SceneError
from spacetime.io.scene import scene_from_dict
from spacetime.problem import Problem
from spacetime.solver import solve
from spacetime.terms.articulated import JointValue, Periodic, Pose, Rest, TorqueBound
from spacetime.terms.library import Effort
from spacetime.transcription.multibody import MultibodyModel
from spacetime.validate import inverse_check, replay

EX = Path(__file__).resolve().parents[1] / "examples"

BODY = '<body name="b"><joint name="j" type="hinge" axis="0 1 0" {extra}/><geom size="0.1" mass="1"/></body>'


def _write(tmp_path, xml: str) -> Path:
    p = tmp_path / "m.xml"
    p.write_text(xml)
    return p


@pytest.mark.parametrize("xml, match", [
    ('<mujoco><worldbody>' + BODY.format(extra='frictionloss="0.1"') + '</worldbody></mujoco>',
     r"joint 'j'\.frictionloss"),
    (f'<mujoco><option density="1.2"/><worldbody>{BODY.format(extra="")}</worldbody></mujoco>',
     r"option\.density"),
    (f'<mujoco><worldbody>{BODY.format(extra="")}</worldbody>'
     '<actuator><velocity name="v" joint="j" kv="1"/></actuator></mujoco>', r"actuator 'v'"),
    (f'<mujoco><worldbody>{BODY.format(extra="")}<body name="c"><joint name="k" type="hinge"/>'
     '<geom size="0.1" mass="1"/></body></worldbody>'
     '<equality><joint name="tie" joint1="j" joint2="k"/></equality></mujoco>', r"equality 'tie'"),
    ('<mujoco><worldbody><body name="a"><joint type="hinge"/><geom size="0.1" mass="1"/>'
     '<body name="f"><freejoint name="loose"/><geom size="0.1" mass="1"/></body></body></worldbody></mujoco>',
     r"free joint can only be used on top level Element name 'f'"),
])
def test_unsupported_mjcf_is_an_error_naming_the_element(tmp_path, xml, match):
    with pytest.raises(SceneError, match=match):
        Multibody(_write(tmp_path, xml))


def test_scene_errors():
    with pytest.raises(SceneError, match="character.model"):
        scene_from_dict({"character": {"type": "mjcf"}, "time": {"duration": 1.0}})
    raw = {"character": {"type": "mjcf", "model": "cartpole.xml"}, "time": {"duration": 1.0, "samples": 11},
           "constraint": [{"type": "pose", "at": "start", "dofs": ["nope"], "value": [0.0]}]}
    with pytest.raises(SceneError, match=r"constraint\[0\]\.dofs: expected one of the character's dofs: slider, hinge"):
        scene_from_dict(raw, EX)  # named when the scene is read, before anything is built


def test_urdf_loads_through_the_same_path(tmp_path):
    urdf = """<robot name="arm"><link name="base"/>
      <link name="arm"><inertial><origin xyz="0 0 -0.5"/><mass value="2"/>
        <inertia ixx="0.1" iyy="0.1" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
      <joint name="shoulder" type="revolute"><parent link="base"/><child link="arm"/>
        <axis xyz="0 1 0"/><limit lower="-2" upper="2" effort="10" velocity="5"/></joint></robot>"""
    p = tmp_path / "arm.urdf"
    p.write_text(urdf)
    c = Multibody(p)
    assert c.dof_names == ["shoulder"]
    f = MultibodyModel(c).inverse_function()
    m = c.mj_model
    d = mujoco.MjData(m)
    d.qpos[:], d.qvel[:], d.qacc[:] = [0.3], [0.7], [-1.1]
    m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT)
    mujoco.mj_inverse(m, d)
    assert np.allclose(np.asarray(f([0.3], [0.7], [-1.1])).ravel(), d.qfrc_inverse, rtol=1e-10, atol=1e-12)


def _cartpole() -> Multibody:
    return Multibody(EX / "cartpole.xml")


def test_periodic_joint_value_and_no_penetration():
    c = _cartpole()
    p = Problem(c, 2.0, 81)
    p.add(Pose((0.0, 0.0)).at_start(), JointValue(joint="hinge", value=1.0).at(1.0),
          Periodic(), TorqueBound())
    p.minimize(Effort())
    m = solve(p)
    assert m.ok, m.status
    assert abs(np.interp(1.0, m.times, m.q[:, 1]) - 1.0) < 1e-8
    assert np.allclose(m.q[-1], m.q[0], atol=1e-8)
    assert np.allclose(m.q[-1] - m.q[-2], m.q[1] - m.q[0], atol=1e-8)
    assert np.all(np.abs(m.forces["push"][1:-1]) <= 20 + 1e-7)


def test_soft_pose_is_approached_not_forced():
    c = _cartpole()
    p = Problem(c, 1.0, 41)
    p.add(Pose((0.0, 0.0)).at_start(), Rest().at_start(), Pose((0.5, 0.0)).at_end().soft(10.0))
    p.minimize(Effort())
    m = solve(p)
    assert m.ok
    assert 0.0 < m.q[-1, 0] < 0.5                  # a compromise between effort and the soft goal
    assert "pose" in m.objective_terms or any("pose" in k for k in m.objective_terms)


def test_free_body_flies_ballistically_on_the_quaternion_manifold(tmp_path):
    """A tumbling box with no actuators: the optimizer must find a ballistic, torque-free tumble between
    two poses; MuJoCo's replay of that free flight lands on the plan, and the quaternions stay unit."""
    xml = """<mujoco><option gravity="0 0 -9.81"/><worldbody><body name="box"><freejoint name="root"/>
      <inertial pos="0 0 0" mass="1.5" diaginertia="0.01 0.02 0.03"/></body></worldbody></mujoco>"""
    c = Multibody(_write(tmp_path, xml))
    assert c.nq == 7 and c.nv == 6 and c.force_channels == []
    th = 1.2
    qa = [0, 0, 0, 1, 0, 0, 0]
    qb = [1.0, 0.5, 0.0, np.cos(th / 2), np.sin(th / 2) / np.sqrt(2), 0, np.sin(th / 2) / np.sqrt(2)]
    p = Problem(c, 1.0, 101)
    p.add(Pose(qa).at_start(), Pose(qb).at_end())
    m = solve(p)
    assert m.ok, m.status
    assert np.allclose(np.linalg.norm(m.q[:, 3:7], axis=1), 1.0, atol=1e-9)
    assert inverse_check(m).max_abs < 1e-8          # torque- and force-free according to MuJoCo
    r = replay(m)
    assert r.max_drift < 5e-3, r


def test_mirrored_periodicity_and_soft_bounds():
    c = _cartpole()
    p = Problem(c, 1.0, 41)
    p.add(Pose((0.0, 0.5)).at_start(), Periodic(negate=("hinge",), exclude=("slider",)),
          TorqueBound(max=5.0).soft(100.0))
    p.minimize(Effort())
    m = solve(p)
    assert m.ok, m.status
    assert abs(m.q[-1, 1] + 0.5) < 1e-8                                  # mirrored: the pole ends at -0.5
    assert abs((m.q[-1, 1] - m.q[-2, 1]) + (m.q[1, 1] - m.q[0, 1])) < 1e-8  # and its velocity flips
    assert "torque_bound" in m.objective_terms                           # a soft bound is a cost


def test_unknown_dof_in_periodic_is_named():
    c = _cartpole()
    p = Problem(c, 1.0, 11)
    with pytest.raises(SceneError, match="swap"):
        p.add(Periodic(swap=("slider=nope",)))


def test_point_on_a_body_at_a_position():
    """The particle engine's Position term, with body= and point=, on an articulated figure."""
    from spacetime.terms.library import Position

    c = _cartpole()
    p = Problem(c, 1.5, 61)
    p.add(Pose((0.0, 0.0)).at_start(), Rest().at_start(), TorqueBound(),
          Position((0.3, 0.0, 0.0), body="pole", point=(0.0, 0.0, -0.5)).at_end())
    p.minimize(Effort())
    m = solve(p)
    assert m.ok, m.status
    x, th = m.q[-1]
    tip = np.array([x + 0.5 * np.sin(th), 0.0, -0.5 * np.cos(th)])  # R_y(-th) (0, 0, -0.5) + cart: axis -y
    assert np.allclose(tip, [0.3, 0.0, 0.0], atol=1e-7)
