"""Muscles: springs towards a target trajectory the optimizer chooses, replayed in MuJoCo's position servo."""

from __future__ import annotations

import numpy as np

from spacetime.character.multibody import MUSCLE_CHANNEL, Multibody
from spacetime.problem import Problem
from spacetime.solver import solve
from spacetime.terms.articulated import Pose, Rest
from spacetime.terms.library import Effort
from spacetime.validate import inverse_check, replay

PENDULUM = """<mujoco><option gravity="0 0 -9.81"/><worldbody><body name="arm">
  <joint name="shoulder" type="hinge" axis="0 1 0"/>
  <inertial pos="0 0 -0.5" mass="1" diaginertia="0.02 0.02 0.02"/></body></worldbody>
  <actuator><position name="biceps" joint="shoulder" kp="40" kv="2"/></actuator></mujoco>"""


def test_muscle_swing_replays_in_mujoco(tmp_path):
    path = tmp_path / "pendulum.xml"
    path.write_text(PENDULUM)
    c = Multibody(path)
    assert [ch.name for ch in c.force_channels] == [MUSCLE_CHANNEL]
    p = Problem(c, 1.5, 151)
    p.add(Pose((0.0,)).at_start(), Pose((1.0,)).at_end(), Rest().at_start(), Rest().at_end())
    p.minimize(Effort(force=MUSCLE_CHANNEL))
    m = solve(p)
    assert m.ok, m.status
    targets = np.asarray(m.articulated.muscle_targets.values, float)[1:-1, 0]
    assert np.all(np.isfinite(targets))
    assert inverse_check(m).max_rel < 1e-8
    r = replay(m)                 # MuJoCo's own servo, driven by our targets, lands near 1 rad at rest
    assert r.final_error < 0.02, r
    assert r.final_velocity < 0.1, r
