"""The closed-loop replay (validate.closed_loop) against motions whose physics we know.

Physical motions come from MuJoCo's own forward simulation of the acrobot (mj_step, RK4, tiny step) under a
smooth elbow torque, sampled on a grid and written as a Motion: the feedback must stay a tiny fraction of the
feedforward. The same motion with torques that do not produce it must need a large correction.
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np

from spacetime.motion import Motion
from spacetime.validate import CLOSED_LOOP_MAX_CORRECTION, OPEN_LOOP_ILL_CONDITIONED, closed_loop, replay
from synth import simulated_motion

EX = Path(__file__).resolve().parents[1] / "examples"


def _torque(s):
    return 6.0 * np.sin(2.5 * s) * (1 - np.exp(-4 * s))


def _acrobot_motion(n: int, duration: float = 3.0, dt: float = 1e-4) -> tuple[Motion, mujoco.MjModel]:
    path = EX / "acrobot.xml"
    m = mujoco.MjModel.from_xml_path(str(path))
    m.opt.timestep, m.opt.integrator = dt, int(mujoco.mjtIntegrator.mjINT_RK4)
    d = mujoco.MjData(m)
    t = np.linspace(0.0, duration, n)
    every = int(round((t[1] - t[0]) / dt))
    Q = [d.qpos.copy()]
    for _ in range(n - 1):
        for _ in range(every):
            d.ctrl[:] = _torque(d.time + 0.5 * dt)
            mujoco.mj_step(m, d)
        Q.append(d.qpos.copy())
    u = _torque(t)[:, None]
    u[0] = u[-1] = np.nan                               # the end samples carry no force (Motion convention)
    G = np.zeros((n, m.nv))
    G[:, 1] = u[:, 0]
    mo = simulated_motion(path, t, Q, G, dofs=["shoulder", "elbow"], forces={"elbow": u})
    return mo, mujoco.MjModel.from_xml_path(str(path))


def test_simulated_swing_needs_almost_no_feedback_and_converges():
    ratios = []
    for n in (61, 121):
        mo, m = _acrobot_motion(n)
        r = closed_loop(mo, m)
        assert r.ok and r.final_error < 1e-2, r
        ratios.append(r.correction_ratio)
    # measured 0.030, 0.0014 (and 1e-4 at 241): what is left is the sampling error of the plan's velocities
    assert ratios[-1] < 0.05 * CLOSED_LOOP_MAX_CORRECTION, ratios
    assert ratios[0] / ratios[-1] > 4, ratios


def test_wrong_torques_need_a_large_correction():
    mo, m = _acrobot_motion(121)
    good = closed_loop(mo, m)
    bad = Motion(**{**mo.__dict__, "forces": {"elbow": mo.forces["elbow"] * 1.3 + 0.5}})
    r = closed_loop(bad, mujoco.MjModel.from_xml_path(mo.articulated.model))
    assert not r.ok and r.correction_ratio > CLOSED_LOOP_MAX_CORRECTION, r
    assert r.correction_ratio > 30 * good.correction_ratio, (r, good)
    # the open loop drifts away too: here the hanging swing is well conditioned, so that is a verdict
    assert r.amplification < OPEN_LOOP_ILL_CONDITIONED, r
    assert replay(bad, mujoco.MjModel.from_xml_path(mo.articulated.model)).final_error > 0.1


def test_sample_spacing_not_a_multiple_of_the_replay_step():
    """h = 3 s / 160 = 18.75 ms is 187.5 replay steps of 0.1 ms: the replay must still span each interval
    exactly (it ran 188 steps, 18.8 ms, per interval: the simulated clock ran ahead of the plan's)."""
    n = 161
    h = 3.0 / (n - 1)
    mo, m = _acrobot_motion(n, dt=h / 188)
    r = closed_loop(mo, m)
    assert r.ok and r.final_error < 1e-3, r
    assert r.correction_ratio < 0.01 * CLOSED_LOOP_MAX_CORRECTION, r
