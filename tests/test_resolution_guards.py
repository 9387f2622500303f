"""The grid-resolution guards (``max_step``, ``com_consistency``): quiet on a resolved flight that MuJoCo
simulated, and they flag a one-step neck whip -- luxo-jump's cheat, where the central-difference Lagrange
rows let the figure's COM change velocity with no force."""

from __future__ import annotations

from pathlib import Path

import casadi as ca
import mujoco
import numpy as np
import pytest

from spacetime.errors import SceneError
from spacetime.io.scene import scene_from_dict
from spacetime.transcription import transcribe

EX = Path(__file__).resolve().parents[1] / "examples"
N, T = 13, 0.3


def _scene(extra=()):
    raw = {"character": {"type": "mjcf", "model": "luxo.xml"}, "time": {"duration": T, "samples": N},
           "constraint": [{"name": "step", "type": "max_step", "max": 0.35},
                          {"name": "com", "type": "com_consistency", "tol": 0.05},
                          {"name": "mid", "type": "midpoint_dynamics", "tol": 0.05}, *extra],
           "objective": [{"type": "effort"}]}
    return scene_from_dict(raw, EX)


def _flight() -> np.ndarray:
    """The lamp thrown upward and forward, joints swinging slowly, no torques: MuJoCo, contacts off."""
    m = mujoco.MjModel.from_xml_path(str(EX / "luxo.xml"))
    m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
    m.opt.timestep = 1e-4
    m.opt.integrator = mujoco.mjtIntegrator.mjINT_RK4
    d = mujoco.MjData(m)
    d.qpos[:] = [0, 0.2, 0, 0.3, -1.0, 0.9]
    d.qvel[:] = [1.0, 1.5, 0.5, 2.0, -3.0, 4.0]
    Q = [d.qpos.copy()]
    steps = int(round(T / (N - 1) / m.opt.timestep))
    for _ in range(N - 1):
        for _ in range(steps):
            mujoco.mj_step(m, d)
        Q.append(d.qpos.copy())
    return np.array(Q)


def _rows(sc, Q):
    tr = transcribe(sc.problem)
    nlp = tr.nlp()
    g = np.asarray(ca.Function("g", [tr.w], [nlp["g"]])(tr.pack(Q, np.zeros((N - 2, tr.nu))))).ravel()
    out = {}
    for term in ("step", "com", "mid"):
        k = nlp["g_term"] == term
        out[term] = (g[k], nlp["lbg"][k], nlp["ubg"][k])
    return out


def test_guards_are_quiet_on_a_real_flight_and_flag_a_neck_whip():
    sc = _scene()
    Q = _flight()
    rows = _rows(sc, Q)
    assert len(rows["step"][0]) == 4 * (N - 1)            # pitch, hip, elbow, neck on every interval
    assert len(rows["com"][0]) == 2 * (N - 2)             # x and z (the planar root's free slides)
    assert len(rows["mid"][0]) == 3 * (N - 3)             # root x, z, pitch on every interval with neighbours
    for g, lb, ub in rows.values():
        assert np.all(g >= lb) and np.all(g <= ub)
    assert np.max(np.abs(rows["com"][0])) < 0.01          # two discretizations of Newton agree (O(h^2))
    assert np.max(np.abs(rows["mid"][0])) < 0.01
    W = Q.copy()
    W[6, 5] -= 3.0                                        # the neck swings 3 rad and back in two steps
    rows = _rows(sc, W)
    g, lb, ub = rows["step"]
    assert np.sum((g < lb) | (g > ub)) == 2
    g, lb, ub = rows["com"]
    assert np.max(np.abs(g)) > 10 * ub[0]                  # the samples' COM no longer follows the rows
    g, lb, ub = rows["mid"]
    assert np.max(np.abs(g)) > 10 * ub[0]                  # nor do the rows hold between the samples


def test_report_says_which_guard_is_active(tmp_path):
    from spacetime.io.report import resolution_guards
    from spacetime.motion import Articulated, Motion, SolverInfo

    sc = _scene()
    Q = _flight()
    W = Q.copy()
    W[6, 5] -= 3.0
    for q, active in ((Q, False), (W, True)):
        m = Motion(status="optimal", times=sc.problem.times, dofs=["root_x", "root_z", "root_pitch", "hip",
                                                                     "elbow", "neck"], q=q, forces={}, bodies={},
                   objective=0.0, objective_terms={}, max_violation=0.0, violations=[], solver=SolverInfo("test", 0, 0.0, 0.0),
                   scene=sc.raw, articulated=Articulated.of({"model": str(EX / "luxo.xml"), "com": _com(q),
                                                              "generalized_forces": np.zeros((N, 6))}))
        lines = resolution_guards(m)
        assert len(lines) == 3
        assert all(("ACTIVE" in ln) == active for ln in lines), lines


def _com(Q):
    m = mujoco.MjModel.from_xml_path(str(EX / "luxo.xml"))
    d = mujoco.MjData(m)
    out = []
    for q in Q:
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        out.append(d.subtree_com[0].copy())
    return np.array(out)


def test_com_consistency_needs_a_free_figure():
    raw = {"character": {"type": "mjcf", "model": "cartpole.xml"}, "time": {"duration": 1.0, "samples": 11},
           "constraint": [{"type": "com_consistency"}]}
    with pytest.raises(SceneError, match="held by the world"):
        transcribe(scene_from_dict(raw, EX).problem)


def test_timescale_makes_the_budget_shrink_with_the_grid():
    bounds = []
    for n in (13, 25):
        raw = {"character": {"type": "mjcf", "model": "luxo.xml"}, "time": {"duration": T, "samples": n},
               "constraint": [{"name": "com", "type": "com_consistency", "timescale": 0.1},
                              {"name": "mid", "type": "midpoint_dynamics", "timescale": 0.1}],
               "objective": [{"type": "effort"}]}
        nlp = transcribe(scene_from_dict(raw, EX).problem).nlp()
        h = T / (n - 1)
        for term in ("com", "mid"):
            ub = nlp["ubg"][nlp["g_term"] == term]
            assert np.allclose(ub, (h / 0.1) ** 2)
        bounds.append(ub[0])
    assert np.isclose(bounds[1], bounds[0] / 4)          # O(h^2), like the disagreement of a resolved motion
