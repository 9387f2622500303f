"""The multiple-shooting experiment (luxo_shooting.py beside this file): its interval maps are MuJoCo's dynamics.

The experiment's verdict (docs/journal/articulated-experiments-2026.md) rests on its forward dynamics, built from
``inverse_function()`` (M = df/da, bias = f(q, v, 0)), and its RK4 interval map being right; these checks
compare both with MuJoCo at random states, independently of the transcription's own rows."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import mujoco
import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
HERE = Path(__file__).resolve().parent


@pytest.fixture(scope="module")
def luxo():
    spec = importlib.util.spec_from_file_location("luxo_shooting", HERE / "luxo_shooting.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    nlp, lbw, ubw, lbg, ubg, info = mod.build(ROOT / "examples" / "luxo-jump.toml", 8, samples=41, form="rk4")
    coarse = mod.build(ROOT / "examples" / "luxo-jump.toml", 4, samples=41, form="rk4")[-1]
    m = info["problem"].character.mj_model
    m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT) | int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT)
    info["phi_free_4"] = coarse["phi_free"]
    return mod, info, m


def _random_state(rng, m):
    q = np.array([0.1, 0.2, 0.3, 0.4, -1.2, 0.8]) + rng.normal(0, 0.2, m.nq)
    v = rng.normal(0, 2.0, m.nv)
    return q, v


def test_forward_dynamics_match_mujoco(luxo):
    _, info, m = luxo
    d = mujoco.MjData(m)
    rng = np.random.default_rng(3)
    for _ in range(5):
        q, v = _random_state(rng, m)
        tau = rng.uniform(-10, 10, m.nu)
        d.qpos[:], d.qvel[:], d.ctrl[:] = q, v, tau
        mujoco.mj_forward(m, d)
        a = np.asarray(info["fd_free"](q, v, tau)).ravel()
        assert np.allclose(a, d.qacc, rtol=1e-8, atol=1e-8 * np.abs(d.qacc).max()), (a, d.qacc)
        # root held at rest: the arm block of MuJoCo's mass matrix and bias
        v[info["root"]] = 0.0
        d.qvel[:] = v
        mujoco.mj_forward(m, d)
        M = np.zeros((m.nv, m.nv))
        mujoco.mj_fullM(m, d, M)
        act = info["act"]
        want = np.linalg.solve(M[np.ix_(act, act)], tau - d.qfrc_bias[act] + d.qfrc_passive[act])
        got = np.asarray(info["fd_held"](q, v, tau)).ravel()
        assert np.allclose(got, want, rtol=1e-8, atol=1e-8 * np.abs(want).max()), (got, want)


def test_interval_map_matches_mujoco_simulation(luxo):
    """One 25 ms flight interval, torques linear between its samples: the 8-substep RK4 map against MuJoCo's
    RK4 at 0.025 ms with the torque at every step's midpoint (what validate's replays feed it); and the
    map's error is fourth order (measured 5.4e-4 rad with 4 substeps, 3.9e-5 with 8, at this fast state)."""
    _, info, m = luxo
    m.opt.integrator = int(mujoco.mjtIntegrator.mjINT_RK4)
    h = info["h"]
    dt = 2.5e-5
    m.opt.timestep = dt
    d = mujoco.MjData(m)
    rng = np.random.default_rng(5)
    q, v = _random_state(rng, m)
    t0, t1 = rng.uniform(-5, 5, m.nu), rng.uniform(-5, 5, m.nu)
    x = np.asarray(info["phi_free"](np.concatenate([q, v]), t0, t1)).ravel()
    x4 = np.asarray(info["phi_free_4"](np.concatenate([q, v]), t0, t1)).ravel()
    d.qpos[:], d.qvel[:] = q, v
    steps = int(round(h / dt))
    for s in range(steps):
        d.ctrl[:] = t0 + (s + 0.5) / steps * (t1 - t0)
        mujoco.mj_step(m, d)
    moved = np.abs(d.qpos - q).max()
    assert moved > 0.01                                      # the interval does something
    e8, e4 = np.abs(x[:m.nq] - d.qpos).max(), np.abs(x4[:m.nq] - d.qpos).max()
    assert e8 < 1e-4, e8
    assert np.abs(x[m.nq:] - d.qvel).max() < 1e-2, (x[m.nq:], d.qvel)
    assert e4 > 8 * e8, (e4, e8)                             # 2^4 = 16 for a fourth-order map
