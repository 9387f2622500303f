"""The between-samples check (validate.flight_check) against motions whose physics we know.

Physical flights come from MuJoCo's own forward simulation (mj_step, RK4, tiny step), not from Spacetime:
sampled on any grid they must pass, with a residual that shrinks as samples are added. The same flights
with a sample-to-sample neck zigzag -- what a coarse solve does to hide forces -- must be flagged.
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
from typer.testing import CliRunner

from spacetime.motion import Contact, Motion
from spacetime.validate import FLIGHT_WARN, flight_check
from synth import simulated_motion

EX = Path(__file__).resolve().parents[1] / "examples"

# A free-floating body (quaternion root) with an arm on a hinge and a head on a ball joint: exercises the
# spline on the manifold. The hinge carries a motor; the root and the ball are unactuated.
TUMBLER = """
<mujoco model="tumbler">
  <option gravity="0 0 -9.81" timestep="0.001"/>
  <worldbody>
    <body name="torso">
      <freejoint name="root"/>
      <inertial pos="0 0 0" mass="2.0" diaginertia="0.02 0.03 0.04"/>
      <body name="arm" pos="0.1 0 0">
        <joint name="shoulder" type="hinge" axis="0 1 0"/>
        <inertial pos="0.15 0 0" mass="0.5" diaginertia="0.001 0.004 0.004"/>
        <body name="head" pos="0.3 0 0">
          <joint name="neck" type="ball"/>
          <inertial pos="0.05 0.02 0" mass="0.3" diaginertia="0.001 0.002 0.0015"/>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator><motor name="shoulder" joint="shoulder"/></actuator>
</mujoco>
"""


def _simulate(m, q0, v0, torque, duration, n, dt=1e-4):
    """Forward-simulated flight sampled at n points; the motor torque is torque(t) (smooth)."""
    m.opt.timestep = dt
    m.opt.integrator = int(mujoco.mjtIntegrator.mjINT_RK4)
    # no floor, no joint-limit impulses: a pure flight under gravity and the motor torques
    m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT) | int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT)
    d = mujoco.MjData(m)
    d.qpos[:], d.qvel[:] = q0, v0
    t = np.linspace(0.0, duration, n)
    every = int(round((t[1] - t[0]) / dt))
    Q, G = [d.qpos.copy()], [np.zeros(m.nv)]
    for _ in range(n - 1):
        for _ in range(every):
            d.ctrl[:] = torque(d.time + 0.5 * dt)
            mujoco.mj_step(m, d)
        Q.append(d.qpos.copy())
        mujoco.mj_forward(m, d)
        G.append(d.qfrc_actuator.copy())
    return t, np.array(Q), np.array(G)


def _motion(m, path: Path, t, Q, G) -> Motion:
    return simulated_motion(path, t, Q, G, dofs=[mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, j)
                                                 for j in range(m.njnt)])


def _luxo_flight(n):
    path = EX / "luxo.xml"
    m = mujoco.MjModel.from_xml_path(str(path))
    q0 = np.array([0.0, 0.3, 0.0, 0.3, -1.0, 0.9])
    v0 = np.array([1.0, 1.5, 0.5, 0.0, 0.0, 0.0])
    t, Q, G = _simulate(m, q0, v0, lambda s: [0.3 * np.sin(8 * s), -0.2 * np.cos(6 * s), 0.05 * np.sin(10 * s)],
                        0.3, n)
    return m, path, t, Q, G


def test_simulated_planar_flight_passes_and_converges():
    rels, coms = [], []
    for n in (16, 31, 61):
        m, path, t, Q, G = _luxo_flight(n)
        r = flight_check(_motion(m, path, t, Q, G))
        assert r.intervals == n - 1 and r.com_samples == n - 2
        rels.append(r.max_rel)
        coms.append(r.com_error)
    assert rels[-1] < FLIGHT_WARN / 10, rels
    assert rels[0] / rels[-1] > 8, rels        # O(h^2): measured x3.2, x3.8 per halving (worst at an end)
    assert max(coms) < 1e-6, coms              # in true flight the COM is a parabola: its differences are exact


def test_neck_zigzag_between_samples_is_flagged():
    m, path, t, Q, G = _luxo_flight(31)
    assert flight_check(_motion(m, path, t, Q, G)).verdict == "ok"
    Z = Q.copy()
    Z[:, 5] += 0.15 * (-1.0) ** np.arange(len(t))     # the neck whips from sample to sample
    r = flight_check(_motion(m, path, t, Z, G))
    assert r.verdict != "ok" and r.max_rel > 10 * FLIGHT_WARN and r.flagged > len(t) // 2, r
    assert r.com_error > 5.0


def test_free_root_with_ball_joint_on_the_manifold(tmp_path):
    path = tmp_path / "tumbler.xml"
    path.write_text(TUMBLER)
    m = mujoco.MjModel.from_xml_path(str(path))
    q0 = np.zeros(m.nq)
    q0[3] = 1.0
    q0[8] = 1.0                                            # ball joint identity quaternion (after hinge qpos 7)
    v0 = np.array([0.5, 0.0, 2.0, 3.0, -2.0, 4.0, 1.0, 2.0, -3.0, 1.5])   # tumbles ~3 rad over the 0.6 s
    rels = []
    for n in (21, 41, 81):
        t, Q, G = _simulate(m, q0, v0, lambda s: [0.5 * np.sin(5 * s)], 0.6, n)
        r = flight_check(_motion(m, path, t, Q, G))
        rels.append(r.max_rel)
    assert rels[-1] < FLIGHT_WARN / 10 and rels[0] / rels[-1] > 8, rels


def test_cli_validate_flags_coarse_luxo_jump(tmp_path):
    from spacetime.cli import app

    # solved as posed (--tolerance off): the coarse grid is what validate is to flag
    r = CliRunner().invoke(app, ["solve", str(EX / "luxo-jump.toml"), "--samples", "41", "--tolerance", "off",
                                 "--out", str(tmp_path), "-q"])
    assert r.exit_code == 0, r.output
    v = CliRunner().invoke(app, ["validate", str(tmp_path)])
    # 41 equally spaced samples (the scene refines its flight: test_articulated_examples flies that one):
    # between the samples a warning (below FLIGHT_FAIL); MuJoCo's flight replay fails it outright (exit 4)
    assert v.exit_code == 4, v.output
    assert "under-resolved" in v.output and "COM in flight" in v.output, v.output
    assert "MuJoCo cannot fly this flight" in v.output, v.output
    r = flight_check(Motion.load(tmp_path))
    assert r.verdict == "under-resolved" and r.max_rel > 1.0 and r.com_error > 10.0, r


def _with_contact_phases(m, path, t, Q, G, pad=6):
    """The simulated flight with a contact phase before and after: there the figure moves at constant
    velocity (the flight's end velocities, so q is C1 at the switches) while a contact force acts; the
    acceleration jumps at take-off and landing, as it does when the floor lets go or catches."""
    h = t[1] - t[0]
    v0 = (-3 * Q[0] + 4 * Q[1] - Q[2]) / (2 * h)
    v1 = (3 * Q[-1] - 4 * Q[-2] + Q[-3]) / (2 * h)
    before = [Q[0] + v0 * (-k * h) for k in range(pad, 0, -1)]
    after = [Q[-1] + v1 * (k * h) for k in range(1, pad + 1)]
    QQ = np.vstack([before, Q, after])
    tt = t[0] + h * (np.arange(len(QQ)) - pad)
    GG = np.vstack([np.zeros((pad, m.nv)), G, np.zeros((pad, m.nv))])
    GG[pad] = G[1]                                   # the simulated G[0] is not the torque at t0
    F = np.zeros((len(QQ), 3))
    F[:pad, 2] = F[-pad:, 2] = 20.0
    mo = _motion(m, path, tt, QQ, GG)
    mo.articulated.contacts = {"floor": Contact("base", np.zeros((len(QQ), 3)), F)}
    for a, nm in enumerate(["hip", "elbow", "neck"]):
        mo.forces[nm] = GG[:, 3 + a:4 + a].copy()
    return mo, pad


def test_phase_edges_with_acceleration_jumps_are_not_flagged():
    from spacetime.validate import flight_replays

    m, path, t, Q, G = _luxo_flight(31)
    mo, pad = _with_contact_phases(m, path, t, Q, G)
    r = flight_check(mo)
    assert r.intervals == len(t) - 1 and r.verdict == "ok" and r.max_rel < FLIGHT_WARN / 3, r
    fr = flight_replays(mo)
    assert [(f.first, f.last) for f in fr] == [(pad, pad + len(t) - 1)], fr
    assert fr[0].verdict == "ok" and fr[0].report.max_drift < 1e-2, fr[0]
    # ... while a motion that kinks at the edge, the neck jumping 0.3 rad on the first flight sample, is caught
    # by both (the whole phase is one rigid flight: the kink needs a force the root cannot get)
    Z = mo.q.copy()
    Z[pad, 5] += 0.3
    bad = Motion(**{**mo.__dict__, "q": Z})
    rb = flight_check(bad)
    assert rb.verdict != "ok" and rb.midpoint_rel[0] > 10 * FLIGHT_WARN, rb
    assert flight_replays(bad)[0].verdict != "ok"


def test_flight_replay_flies_a_simulated_flight_and_not_a_zigzag():
    from spacetime.validate import flight_replays

    m, path, t, Q, G = _luxo_flight(31)
    mo, pad = _with_contact_phases(m, path, t, Q, G)
    good = flight_replays(mo)[0].report
    assert good.correction_ratio < 0.01 and good.final_error < 1e-2, good
    Z = mo.q.copy()
    Z[pad:pad + len(t), 5] += 0.15 * (-1.0) ** np.arange(len(t))
    f = flight_replays(Motion(**{**mo.__dict__, "q": Z}))[0]
    assert f.verdict == "unphysical" and f.report.correction_ratio > 1.0, f
