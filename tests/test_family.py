"""Problems of the held-out family (benchmarks/family.py) that the default strategy once failed."""

import numpy as np

from pendulum import swing_up
from spacetime.io.scene import load_scene
from spacetime.solver import solve
from spacetime.solver.multistart import limit_bounds
from spacetime.terms.articulated import TorqueBound
from spacetime.transcription import transcribe


def _pendulum(tmp_path, lim: float, T: float, n: int):
    return load_scene(swing_up(tmp_path, lim, T, n)).problem


def test_limit_bounds_widen_only_the_torque_bounds(tmp_path):
    p = _pendulum(tmp_path, 0.8, 6.0, 11)
    tr = transcribe(p)
    names = {g.name for g in p.goals if isinstance(g, TorqueBound)}
    lbx, ubx = limit_bounds(tr, names, 4.0)
    bound = np.array([t == "limit" for t in tr.x_term])
    assert bound.sum() == 9                                          # the interior samples' torques
    assert np.allclose(lbx[bound], -3.2) and np.allclose(ubx[bound], 3.2)
    assert np.array_equal(lbx[~bound], tr.lbx[~bound]) and np.array_equal(ubx[~bound], tr.ubx[~bound])
    assert limit_bounds(tr, {"no such goal"}, 4.0) is None


def test_torque_limited_swing_up_is_found_feasible(tmp_path):
    """A pendulum swing-up with |u| <= 0.8 N m in 6 s (m g l / 2 = 4.9 N m: it pumps; u = 0.8 sign(w) gains
    the upright's energy in 5.2 s, so the problem is feasible). Every start of the multi-start and its
    finer-grid rescue end "infeasible": the straight line needs up to 6 times the limit. The limit
    continuation (ranges x 4, tightened warm to x 1) reaches an optimum at the problem's own limits, with
    the limit binding over most of the motion."""
    p = _pendulum(tmp_path, 0.8, 6.0, 61)
    m = solve(p, tolerance=False)  # the fallback's choice on one grid (error control would refine it after)
    assert m.ok, (m.status, [(r.label, r.status) for r in m.solve_log])
    chosen = [r for r in m.solve_log if r.chosen]
    assert [r.label for r in chosen] == ["limits x1"]
    before = m.solve_log[:next(k for k, r in enumerate(m.solve_log) if r.label.startswith("limits"))]
    assert before and not any(r.status == "optimal" for r in before)      # the fallback only ran when needed
    u = m.forces["torque"][1:-1, 0]
    assert np.max(np.abs(u)) <= 0.8 + 1e-6
    assert np.mean(np.abs(u) >= 0.8 - 1e-3) >= 0.5                       # the limit binds most of the time
    swings = int(np.sum(np.diff(np.sign(np.diff(m.q[:, 0]))) != 0))
    assert swings >= 3, swings
    assert abs(m.q[-1, 0] - np.pi) < 1e-6


def test_widened_problem_holds_every_motor_within_scale_times_its_range():
    from pathlib import Path

    from spacetime.solver.multistart import widened

    ex = Path(__file__).resolve().parents[1] / "examples"
    p = load_scene(ex / "acrobot.toml").problem
    w = [g for g in widened(p, 2.0).goals if isinstance(g, TorqueBound)]
    assert [(g.actuators, g.max) for g in w] == [(("elbow",), 16.0)]                  # |u| <= 8 N m, x 2
    p = load_scene(ex / "luxo-jump.toml").problem                                     # hip, elbow 40, neck 20
    w = [g for g in widened(p, 4.0).goals if isinstance(g, TorqueBound)]
    assert {g.actuators[0]: g.max for g in w} == {"hip": 160.0, "elbow": 160.0, "neck": 80.0}
    assert {g.name for g in w} == {g.name for g in p.goals if isinstance(g, TorqueBound)}
    assert len(widened(p, 4.0).goals) == len(p.goals) + 2                             # one goal per motor
