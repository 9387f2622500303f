"""One-interval replays (validation.intervals), the verdict (validation.judge) and error control.

Physical motions come from MuJoCo's own forward simulation (mj_step, RK4, tiny step), with a known external
force on the lamp's base written as the motion's contact force: sampled on any grid their local errors are
small and shrink like h^3. A sample-to-sample neck zigzag -- what a coarse solve does where its steps cannot
resolve the motion -- must be flagged, in a contact phase as in flight.
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest

from spacetime.errors import SceneError
from spacetime.motion import Motion
from spacetime.problem import Refine
from spacetime.validation import judge
from spacetime.validation.intervals import DEFAULT_TOLERANCE, interval_replays
from pendulum import swing_up
from synth import simulated_motion

EX = Path(__file__).resolve().parents[1] / "examples"
POINT = np.array([-0.03, 0.0, 0.0])        # on the base, where the luxo scenes put a floor contact


def _push(s):
    """A smooth world force on the base's back edge: it carries most of the lamp's weight, as a floor would."""
    return np.array([1.0 * np.sin(4 * s), 0.0, 8.0 + 2.0 * np.cos(5 * s)])


def _torques(s):
    return np.array([0.1 + 0.05 * np.sin(6 * s), -0.1 - 0.05 * np.cos(5 * s), 0.01 * np.sin(9 * s)])


def _lamp_pushed(n: int, duration: float = 0.3, dt: float = 1e-4) -> Motion:
    """The planar lamp, contacts off, motors and the push on its base (J^T F at the body-fixed point),
    simulated by MuJoCo and sampled on n points."""
    path = EX / "luxo.xml"
    m = mujoco.MjModel.from_xml_path(str(path))
    m.opt.timestep, m.opt.integrator = dt, int(mujoco.mjtIntegrator.mjINT_RK4)
    m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT) | int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT)
    d = mujoco.MjData(m)
    d.qpos[:] = [0.0, 0.05, 0.0, 0.3, -1.0, 0.9]
    base = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "base")
    t = np.linspace(0.0, duration, n)
    every = int(round((t[1] - t[0]) / dt))
    jac = np.zeros((3, m.nv))

    def point():
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        return d.xpos[base] + d.xmat[base].reshape(3, 3) @ POINT

    Q, P = [d.qpos.copy()], [point()]
    for _ in range(n - 1):
        for _ in range(every):
            s = d.time + 0.5 * dt
            d.ctrl[:] = _torques(s)
            mujoco.mj_jac(m, d, jac, None, point(), base)
            d.qfrc_applied[:] = jac.T @ _push(s)
            mujoco.mj_step(m, d)
        Q.append(d.qpos.copy())
        P.append(point())
    U = np.array([_torques(s) for s in t])
    F = np.array([_push(s) for s in t])
    U[0] = U[-1] = F[0] = F[-1] = np.nan                 # the end samples carry no force (Motion convention)
    G = np.zeros((n, m.nv))
    G[:, 3:] = U
    return simulated_motion(path, t, Q, G, dofs=["root_x", "root_z", "root_pitch", "hip", "elbow", "neck"],
                            forces={k: U[:, [j]] for j, k in enumerate(("hip", "elbow", "neck"))},
                            contacts={"push": {"body": "base", "point": np.array(P), "force": F}})


def test_simulated_contact_phase_replays_with_its_forces_and_converges_at_h3():
    errs = []
    for n in (31, 61):
        mo = _lamp_pushed(n)
        r = interval_replays(mo)
        assert r.contact[1:-1].all()                       # the push counts as a contact on every interval
        errs.append(r.normalized[2:-2].max())              # interior intervals: velocities from central differences
        assert r.ok(DEFAULT_TOLERANCE), r.total                # measured sums 0.0112, 0.0029
    # measured 1.39e-3, 1.81e-4 rad (2.3e-5 at 121): O(h^3), a ratio of 8 per halving
    assert errs[0] / errs[1] > 6, errs


def test_contact_force_is_what_the_replay_applies():
    """Without the push (the plan's contact force dropped) MuJoCo falls away from the plan in every interval
    (measured at 61 samples: sums 0.0029 with it, 0.061 without)."""
    mo = _lamp_pushed(61)
    with_push = interval_replays(mo).total
    mo.articulated.contacts = {}
    without = interval_replays(mo).total
    assert without > 10 * with_push, (with_push, without)


def test_neck_zigzag_in_stance_is_flagged():
    mo = _lamp_pushed(61)
    ok = interval_replays(mo)
    assert ok.ok(DEFAULT_TOLERANCE), ok.total
    zig = mo.q.copy()
    zig[20:40, 5] += 0.05 * (-1) ** np.arange(20)       # 0.05 rad neck zigzag in the pushed phase
    mo.q = zig
    bad = interval_replays(mo)
    assert not bad.ok(DEFAULT_TOLERANCE) and bad.total > 10 * DEFAULT_TOLERANCE, bad.total
    flagged = bad.exceeding(DEFAULT_TOLERANCE)
    assert flagged.min() >= 19 and flagged.max() <= 40, flagged           # measured 19..40: the zigzag's own
    assert bad.worst_dof(int(np.argmax(bad.normalized))) == "neck"


def test_judge_returns_the_exit_code_and_its_findings():
    """A sampled simulation is not a solve: central differences of its samples miss MuJoCo's accelerations by
    O(h^2) (relative 2.5e-3 at 61 samples), so the inverse check is read with tol = 1e-2 here."""
    mo = _lamp_pushed(61)
    assert judge(mo).exit_code == 3                       # the default tol: a mismatch at the samples
    v = judge(mo, tol=1e-2)
    # the pushed lamp is simulated with MuJoCo's contacts off, so it sinks into the floor and folds into its
    # base: the collision check fails it (exit 4), and every other check passes
    assert [f.check for f in v.errors] == ["collisions"] and v.exit_code == 4, v.lines()
    assert not v.collisions.ok and {"world", "head"} <= set(v.collisions.worst_bodies)
    assert v.intervals.ok(v.tolerance) and v.energy is not None and v.lines()[-1] == "FAILED: collisions (above)"
    zig = mo.q.copy()
    zig[20:40, 5] += 0.05 * (-1) ** np.arange(20)
    mo.q = zig
    v = judge(mo, tol=1.0)                                # the samples' mismatch aside: the intervals object
    assert v.exit_code == 4, v.lines()
    assert any(f.check == "intervals" and f.severity == "error" for f in v.findings), v.lines()
    assert judge(mo, tol=1.0, tolerance=10.0).intervals.ok(10.0)


def test_refine_where_splits_the_base_intervals_that_err():
    from spacetime.io.scene import load_scene
    from spacetime.solver.error_control import base_factors, refine_where
    from spacetime.validation.intervals import IntervalReport

    p = load_scene(EX / "cartpole.toml").problem.with_samples(11)
    t = p.times
    E = np.zeros((10, 2))
    E[4, 1] = 10.0 * DEFAULT_TOLERANCE * (t[5] - t[4]) / 2.0   # ratio 10: split ceil(sqrt(10)) = 4 times
    E[7, 1] = 1.5 * DEFAULT_TOLERANCE * (t[8] - t[7]) / 2.0    # ratio 1.5: split 2 times
    r = IntervalReport(t, E, E, np.ones(2), np.zeros(10, bool), ["slider", "hinge"], 1.0, 1e-4)
    q = refine_where(p, r, DEFAULT_TOLERANCE)
    f = base_factors(q)
    assert f[4] == 4 and f[7] == 2 and f[0] == 1, f
    assert f[3] == 2 and f[5] == 2                                # graded: neighbours at most 2x apart
    assert q.samples == p.samples and q.n > p.n and isinstance(q.refine[0], Refine)
    # a second pass on the refined grid doubles the same base interval again
    t2 = q.times
    E2 = np.zeros((len(t2) - 1, 2))
    i = int(np.searchsorted(t2, 0.5 * (t[4] + t[5]))) - 1
    E2[i, 1] = 2.0 * DEFAULT_TOLERANCE * (t2[i + 1] - t2[i]) / 2.0
    r2 = IntervalReport(t2, E2, E2, np.ones(2), np.zeros(len(t2) - 1, bool), ["slider", "hinge"], 1.0, 1e-4)
    assert base_factors(refine_where(q, r2, DEFAULT_TOLERANCE))[4] == 8


def test_error_control_meets_the_tolerance_on_the_cartpole(tmp_path):
    """Measured: 101 samples sum 0.0099 -> 170 samples sum 0.0027 (tolerance 0.005), cost 58.69 -> 58.82
    (Kelly's 58.8; the grid-converged 58.80 of test_cartpole_cost_converges_and_replays), about 2 s."""
    from typer.testing import CliRunner

    from spacetime.cli import app

    scene = (EX / "cartpole.toml").read_text().replace("samples = 101", "samples = 101\ntolerance = 0.005")
    (tmp_path / "cartpole.xml").write_text((EX / "cartpole.xml").read_text())
    (tmp_path / "s.toml").write_text(scene)
    r = CliRunner().invoke(app, ["solve", str(tmp_path / "s.toml"), "--out", str(tmp_path / "out"), "-q"])
    assert r.exit_code == 0, r.output
    m = Motion.load(tmp_path / "out")
    ec = m.error_control
    assert ec.met and ec.rounds[-1]["error_sum"] <= 0.005, ec
    assert len(m.times) == ec.grid["n"] > 101 and ec.grid["refine"], ec.grid
    assert abs(m.objective / 58.8 - 1) < 0.005, m.objective                # Kelly's published optimum
    text = (tmp_path / "out" / "report.txt").read_text()
    assert "error control  tolerance 0.005" in text and "final grid" in text and "worst interval" in text, text
    v = CliRunner().invoke(app, ["validate", str(tmp_path / "out")])
    assert v.exit_code == 0, v.output
    assert "sum" in v.output and "tolerance 0.005" in " ".join(v.output.split()), v.output


@pytest.mark.parametrize("value", [0, -1, "a", True])
def test_bad_tolerance_names_the_key(tmp_path, value):
    from spacetime.io.scene import scene_from_dict

    import tomllib

    raw = tomllib.loads((EX / "cartpole.toml").read_text())
    raw["time"]["tolerance"] = value
    with pytest.raises(SceneError) as e:
        scene_from_dict(raw, EX)
    assert "time.tolerance" in str(e.value)


def test_tolerance_needs_an_articulated_figure():
    from spacetime.io.scene import scene_from_dict

    import tomllib

    raw = tomllib.loads((EX / "particle.toml").read_text())
    raw["time"]["tolerance"] = 0.05
    with pytest.raises(SceneError) as e:
        scene_from_dict(raw, EX)
    assert "time.tolerance" in str(e.value) and "articulated" in str(e.value)


def test_torque_limited_swing_up_validates(tmp_path):
    """A pendulum swing-up over 6 s with several pumping swings (its optimum peaks at 1.08 N m, against
    m g l / 2 = 4.9 N m to hold it level; the 2 N m limit does not bind -- tighter ones that bind most of the
    time are tests/test_family.py's): its open-loop replay ends
    0.116 rad off (measured), above the former fixed 0.05 rad threshold, although the motion is physical:
    its one-interval replays' local errors sum to 0.0215, and amplified by MuJoCo's |Phi(T, 0)| = 89 they
    explain the end. validate passes it."""
    from typer.testing import CliRunner

    from spacetime.cli import app

    swing_up(tmp_path, 2, 6.0, 201)  # the 2 N m limit does not bind
    r = CliRunner().invoke(app, ["solve", str(tmp_path / "s.toml"), "--out", str(tmp_path / "out"), "-q"])
    assert r.exit_code == 0, r.output
    m = Motion.load(tmp_path / "out")
    swings = int(np.sum(np.diff(np.sign(np.diff(m.q[:, 0]))) != 0))
    assert swings >= 4, swings                            # pumps (measured 5 reversals) before it rises
    v = judge(m)
    assert v.exit_code == 0, v.lines()
    assert v.closed_loop.amplification <= 100 and v.replays[-1].final_error > 0.05   # the open loop is judged
    assert v.intervals.total <= v.tolerance


def test_error_control_says_when_it_stops_at_a_cap():
    """A tolerance the cap on samples cannot reach: the last solved motion comes back, and the record and
    the report say that the tolerance was not met and why."""
    from spacetime.io.report import report_text
    from spacetime.io.scene import load_scene
    from spacetime.solver import solve
    from spacetime.solver.error_control import solve_error_controlled

    p = load_scene(EX / "cartpole.toml").problem
    m = solve_error_controlled(p, lambda q: solve(q), lambda q, prev: solve(q, init=prev, multistart=False,
                                                                            continuation=False),
                               1e-6, max_samples=150)
    ec = m.error_control
    assert m.ok and not ec.met and ec.ended.startswith("sample limit"), ec
    assert len(m.times) == 101 and len(ec.rounds) == 1
    assert "NOT met -- sample limit" in report_text(m)
    m = solve_error_controlled(p, lambda q: solve(q), lambda q, prev: solve(q, init=prev, multistart=False,
                                                                            continuation=False),
                               1e-6, max_rounds=1)
    ec = m.error_control
    assert not ec.met and ec.ended.startswith("round limit") and len(ec.rounds) == 2, ec
    assert ec.rounds[1]["error_sum"] < ec.rounds[0]["error_sum"]


def test_a_point_mass_is_as_long_as_its_geometry():
    """Translation errors are read in units of the figure's length: a point mass (every body's centre of
    mass at one point) takes its geometry's size, not the 1 mm floor that made its errors look 50x larger."""
    import mujoco

    from spacetime.validation.intervals import figure_length

    ball = mujoco.MjModel.from_xml_string(
        '<mujoco><worldbody><body name="ball"><joint type="slide" axis="1 0 0"/><joint type="slide" '
        'axis="0 0 1"/><geom type="sphere" size="0.05" mass="1"/></body></worldbody></mujoco>')
    assert figure_length(ball, np.zeros((3, 2))) == pytest.approx(0.05)
    pendulum = mujoco.MjModel.from_xml_string(
        '<mujoco><worldbody><body name="rod"><joint type="hinge" axis="0 1 0"/><geom type="capsule" '
        'fromto="0 0 0 0 0 -1" size="0.01" mass="1"/></body></worldbody></mujoco>')
    assert figure_length(pendulum, np.zeros((1, 1))) == pytest.approx(0.5)  # its lever, not its geometry
