"""Everything downstream of a Motion on a non-uniform sample grid (a scene's ``[time] refine``): validate's
checks, the BVH exporter, the report.

The motions are MuJoCo's own forward simulations (mj_step, RK4, 0.1 ms) under known torques, sampled on a
refined grid -- a coarse base step with a fine one inside [a, b], as ``refine`` makes -- so what validate
should find is known: the applied torque, no drift, a parabolic centre of mass in flight.
"""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path

import mujoco
import numpy as np
import pytest

from spacetime.motion import Motion, spacings
from spacetime.validate import (FLIGHT_WARN, FlightReport, closed_loop, controls, energy_balance, flight_check,
                                inverse_check, replay)
from synth import simulated_motion

EX = Path(__file__).resolve().parents[1] / "examples"
DT = 1e-4


def refined(T: float, H: float, HF: float, a: float, b: float) -> np.ndarray:
    """The uniform grid of step H on [0, T], its intervals inside [a, b] split into equal steps <= HF."""
    base = np.linspace(0.0, T, int(round(T / H)) + 1)
    out = [base[:1]]
    for t0, t1 in zip(base[:-1], base[1:]):
        k = int(np.ceil((t1 - t0) / HF - 1e-9)) if a - 1e-12 <= t0 and t1 <= b + 1e-12 else 1
        out.append(np.linspace(t0, t1, k + 1)[1:])
    return np.concatenate(out)


def _torque(s):
    return 6.0 * np.sin(2.5 * s) * (1 - np.exp(-4 * s))


def _simulate(path: Path, t: np.ndarray, q0=None, v0=None, torque=None):
    """MuJoCo's trajectory sampled at the times t (multiples of DT), contacts off; G = qfrc_actuator."""
    m = mujoco.MjModel.from_xml_path(str(path))
    m.opt.timestep, m.opt.integrator = DT, int(mujoco.mjtIntegrator.mjINT_RK4)
    m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT) | int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT)
    d = mujoco.MjData(m)
    if q0 is not None:
        d.qpos[:], d.qvel[:] = q0, v0
    ticks = np.round(t / DT).astype(int)
    assert np.allclose(ticks * DT, t, atol=1e-12)
    Q, G = [], []
    for k in range(len(t)):
        while k and round(d.time / DT) < ticks[k]:
            if torque is not None:
                d.ctrl[:] = torque(d.time + 0.5 * DT)
            mujoco.mj_step(m, d)
        if torque is not None:
            d.ctrl[:] = torque(t[k])
        mujoco.mj_forward(m, d)
        Q.append(d.qpos.copy())
        G.append(d.qfrc_actuator.copy())
    return np.array(Q), np.array(G)


def _motion(path: Path, t, Q, G, forces=None, bodies=None, scene=None) -> Motion:
    return simulated_motion(path, t, Q, G, forces=forces, bodies=bodies, scene=scene)


def _acrobot_on(t: np.ndarray, torque=_torque) -> Motion:
    """The acrobot swung from rest by a smooth elbow torque, sampled at t."""
    path = EX / "acrobot.xml"
    Q, G = _simulate(path, t, torque=lambda s: [torque(s)])
    u = torque(t)[:, None]
    u[0] = u[-1] = np.nan                   # the end samples carry no force (Motion convention)
    G[0] = G[-1] = np.nan
    return _motion(path, t, Q, G, forces={"elbow": u})


@lru_cache(maxsize=None)
def _acrobot(H: float, HF: float) -> Motion:
    """1.5 s of it, step H, HF inside [0.5, 1.0]."""
    return _acrobot_on(refined(1.5, H, HF, 0.5, 1.0))


@lru_cache(maxsize=None)
def _uniform(h: float) -> Motion:
    return _acrobot_on(np.linspace(0.0, 1.5, int(round(1.5 / h)) + 1))


def test_refined_grid_is_non_uniform():
    t = refined(1.5, 0.05, 0.01, 0.5, 1.0)
    dt = np.diff(t)
    assert np.isclose(dt.min(), 0.01) and np.isclose(dt.max(), 0.05) and len(t) == 31 + 40
    assert not _acrobot(0.05, 0.01).uniform and _uniform(0.05).uniform


def _at(motion: Motion, per_sample: np.ndarray) -> dict[float, float]:
    return dict(zip(np.round(motion.times[1:-1], 9), per_sample))


def test_inverse_dynamics_on_non_uniform_samples_is_the_applied_torque():
    """mj_inverse of the non-uniform central differences against the torque MuJoCo applied. A sample whose
    two steps are equal has the stencil of the uniform grid of that step, so the same gap to rounding (the
    fine samples: the fine grid's; reading the grid as uniform, h = t1 - t0, would miss their accelerations
    by a factor of 25); where the step changes the three-point second difference is first order, so the gap
    there halves, not quarters, when the grid is halved, and stays below the coarse samples' (O(H^2))."""
    jumps, same = [], []
    for H, HF in ((0.05, 0.01), (0.025, 0.005)):
        m = _acrobot(H, HF)
        r = inverse_check(m)
        dt = spacings(m.times)
        eq = np.isclose(dt[:-1], dt[1:])
        fine, coarse = eq & np.isclose(dt[1:], HF), eq & np.isclose(dt[1:], H)
        ts = np.round(m.times[1:-1], 9)
        for mask, h in ((fine, HF), (coarse, H)):
            u = _at(_uniform(h), inverse_check(_uniform(h)).per_sample)
            np.testing.assert_allclose(r.per_sample[mask], [u[x] for x in ts[mask]], rtol=1e-6, atol=1e-9)
        assert r.per_sample[~eq].max() < r.per_sample[coarse].max()
        assert r.max_rel <= 1.01 * inverse_check(_uniform(H)).max_rel       # no worse than the base grid
        jumps.append(r.per_sample[~eq].max())
        same.append(r.per_sample[eq].max())
    assert same[0] / same[1] > 3.5, same          # second order (measured 3.56: 0.825, 0.232 N m)
    assert jumps[0] / jumps[1] > 1.8, jumps       # first order at the step changes (measured 2.06)


def test_replays_of_a_non_uniform_motion_stay_on_it():
    """MuJoCo's forward replay of the sampled torques, linear between non-uniform samples: open loop it lands
    on the samples better than on the base grid alone, at O(h^2); closed loop (each interval its own whole
    number of substeps) it needs almost no feedback, less and less as the grid is halved."""
    m, m2, base = _acrobot(0.05, 0.01), _acrobot(0.025, 0.005), _uniform(0.05)
    rp, rp2 = replay(m), replay(m2)
    assert rp.max_drift < replay(base).max_drift, (rp, replay(base))   # measured 5.8e-3 vs 1.1e-2 rad
    assert rp.max_drift / rp2.max_drift > 3, (rp, rp2)                  # measured 4.4
    assert replay(m, from_sample=0).max_drift < 0.01                     # measured 5.7e-3
    cl, cl2 = closed_loop(m), closed_loop(m2)
    assert cl.timestep <= 1e-4 * (1 + 1e-9)
    assert cl.correction_ratio < 0.05 and cl.final_error < 0.01, cl      # measured 0.017, 2.4e-3
    assert cl.correction_ratio / cl2.correction_ratio > 3, (cl, cl2)     # measured 4.3


def test_end_controls_are_extrapolated_in_time():
    # a torque linear in time, unequal steps at both ends: the extrapolated end controls are exact
    t = np.round(np.r_[0.0, 0.01, np.arange(0.05, 1.45 + 1e-9, 0.05), 1.49, 1.5], 9)
    m = _acrobot_on(t, torque=lambda s: 2.0 + 3.0 * np.asarray(s))
    C = controls(m, mujoco.MjModel.from_xml_path(str(EX / "acrobot.xml")))
    np.testing.assert_allclose(C[:, 0], 2.0 + 3.0 * t, atol=1e-12)


def test_energy_balances_on_a_non_uniform_grid():
    """The work-energy balance (trapezoid over each interval) of a MuJoCo motion: no worse than on the base
    grid, and shrinking as the grid is halved."""
    en, en2 = energy_balance(_acrobot(0.05, 0.01)), energy_balance(_acrobot(0.025, 0.005))
    assert en.worst_step <= 1.01 * energy_balance(_uniform(0.05)).worst_step, en   # measured 0.31 J of 6.8
    assert en.worst_step / en2.worst_step > 2, (en, en2)                           # measured 2.6


def _luxo_flight(t):
    path = EX / "luxo.xml"
    q0 = np.array([0.0, 0.3, 0.0, 0.3, -1.0, 0.9])
    v0 = np.array([1.0, 1.5, 0.5, 0.0, 0.0, 0.0])
    Q, G = _simulate(path, t, q0, v0,
                     torque=lambda s: [0.3 * np.sin(8 * s), -0.2 * np.cos(6 * s), 0.05 * np.sin(10 * s)])
    return _motion(path, t, Q, G)


def test_flight_com_is_ballistic_on_a_non_uniform_grid():
    """A free flight's centre of mass is a parabola: the non-uniform second difference (exact on a
    quadratic) is g at every flight sample, across the step changes too; the same samples read as a uniform
    grid are metres per second squared off. The spline between samples needs little root force: no more
    than on the base grid alone."""
    t = refined(0.3, 0.025, 0.005, 0.1, 0.2)
    m = _luxo_flight(t)
    fl = flight_check(m)
    assert fl.com_samples == len(t) - 2 and fl.intervals == len(t) - 1
    assert fl.com_error < 1e-6 * fl.gravity, fl.com_error                      # measured 1.7e-11 m/s^2
    misread = flight_check(_motion(EX / "luxo.xml", np.linspace(0, 0.3, len(t)), m.q,
                                   m.articulated.generalized_forces))
    assert misread.com_error > 1.0, misread.com_error
    base = flight_check(_luxo_flight(np.linspace(0.0, 0.3, 13)))
    assert fl.max_rel < FLIGHT_WARN and fl.max_rel <= 1.01 * base.max_rel, (fl.max_rel, base.max_rel)


def test_flagged_spans_follow_adjacent_intervals_on_any_grid():
    # intervals 3, 4 (steps 0.05 and 0.005: midpoints 0.0275 apart) are one span; 7 is another
    rel = np.array([0.0, 0.0, 0.0, 1.0, 1.0, 0.0, 0.0, 1.0])
    t = np.array([0.0, 0.05, 0.1, 0.15, 0.2, 0.205, 0.21, 0.215, 0.22])
    mids = 0.5 * (t[:-1] + t[1:])
    fr = FlightReport(len(rel), 1.0, 9.81, 1.0, 0.0, 0.0, 1.0, 0.0, 0, 0.0, 0.0, rel, mids, np.arange(len(rel)))
    assert fr.flagged_spans() == [(mids[3], mids[4]), (mids[7], mids[7])]


# -- exporters and the report ---------------------------------------------------------------------------------

def _arm(t):
    from synth import arm_motion

    return arm_motion(times=t)


def test_bvh_of_a_non_uniform_motion_has_uniform_frames_at_its_smallest_step():
    from spacetime.export.bvh import bvh_text
    from spacetime.export.frames import axes_of
    from test_export_bvh import _parse

    t = refined(1.0, 0.05, 0.01, 0.3, 0.6)
    m = _arm(t)
    joints, h, table = _parse(bvh_text(m))
    frames = np.linspace(0.0, 1.0, len(table))
    assert len(table) == 101 and h == pytest.approx(0.01)
    assert joints == [["base", 6], ["upper", 3], ["lower", 3]]   # bones keep their length: no offset channels
    # the root channels: the base's position interpolated linearly at the frame times (y-up)
    p = m.bodies["base"]["position"]
    want = axes_of(m).point(np.stack([np.interp(frames, t, p[:, k]) for k in range(3)], 1))
    np.testing.assert_allclose(table[:, :3], want, atol=1e-8)
    # the elbow (a hinge about MuJoCo's y: -z in y-up) turns by the interpolated elbow angle: its BVH Z
    # rotation is -elbow + a constant (the lower arm's 45 degree mount), frame by frame
    elbow = np.degrees(np.interp(frames, t, m.q[:, 4]))
    assert np.ptp(table[:, 9] + elbow) < 1e-6, np.ptp(table[:, 9] + elbow)
    # the 10 ms frames fall on every sample (the grid's steps are multiples of it)
    assert np.isin(np.round(t, 9), np.round(frames, 9)).all()
    # a frame rate of one's own: 1/fps, shortened to end on t_end
    _, h30, table30 = _parse(bvh_text(m, fps=30))
    assert len(table30) == 31 and h30 == pytest.approx(1 / 30)


def test_bvh_resampled_at_the_motion_own_rate_is_its_samples():
    from spacetime.export.bvh import bvh_text
    from synth import arm_motion
    from test_export_bvh import _parse

    m = arm_motion()
    _, h, table = _parse(bvh_text(m))
    _, h2, table2 = _parse(bvh_text(m, fps=1 / (m.times[1] - m.times[0])))   # interpolated at the samples
    assert len(table2) == len(table) == len(m.times) and h2 == pytest.approx(h)
    np.testing.assert_allclose(table2, table, atol=1e-7)


def test_report_prints_the_step_range_of_a_non_uniform_grid():
    from spacetime.io.report import report_text

    m = _acrobot(0.05, 0.01)
    text = report_text(m)
    assert "samples        71 over 1.5 s (h = 0.01 .. 0.05 s, non-uniform)" in text, text
    u = _motion(EX / "acrobot.xml", np.linspace(0, 1.5, 31), np.zeros((31, 2)), np.zeros((31, 2)))
    assert "(h = 0.05 s)" in report_text(u)
