"""The articulated examples solve, converge, and survive checks we did not write (MuJoCo)."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest

from spacetime.io.scene import load_scene
from spacetime.solver import solve
from spacetime.validate import OPEN_LOOP_ILL_CONDITIONED, closed_loop, inverse_check, model_of, replay

EX = Path(__file__).resolve().parents[1] / "examples"


def _solve(name: str, samples: int | None = None, **kw):
    p = load_scene(EX / f"{name}.toml").problem
    return solve(p if samples is None else p.with_samples(samples), **kw)


def test_cartpole_cost_converges_and_replays():
    # one local optimum followed through the grids (the swing-up has several: solved independently, each grid
    # could land on another one, and their costs would say nothing about the order of convergence)
    costs, errs, errs0 = [], [], []
    for m in _refined("cartpole", [101, 201, 401]):
        assert m.ok, m.status
        costs.append(m.objective)
        errs.append(replay(m).final_error)
        errs0.append(replay(m, from_sample=0).final_error)
        # MuJoCo's inverse dynamics of the motion equals what our actuation applies.
        assert inverse_check(m).max_rel < 1e-9
    d1, d2 = abs(costs[1] - costs[0]), abs(costs[2] - costs[1])
    assert d2 < 0.35 * d1, costs          # the cost converges at O(h^2) (measured 58.69, 58.78, 58.80)
    assert d2 / costs[2] < 0.001, costs
    # MuJoCo's forward replay of our forces lands on the plan, closer at O(h^2) as the grid is refined
    # (an open-loop replay of an unstable upright pole), from the first Newtonian sample and from t = 0
    # (measured 0.22, 0.058, 0.015 and 0.31, 0.080, 0.020 rad).
    for e in (errs, errs0):
        assert e[1] < e[0] / 3 and e[2] < e[1] / 3, e
        assert e[2] < 0.1, e


#: Kelly (2017), "An Introduction to Trajectory Optimization", the cart-pole swing-up's optimal cost (N^2 s).
KELLY_CARTPOLE_COST = 58.8


def test_cartpole_model_has_kellys_sign():
    """Kelly's pole mass sits at (x + l sin theta, -l cos theta): MuJoCo's positive hinge angle must move it
    to +x (a +y hinge axis would mirror the problem and change its optimum)."""
    m = mujoco.MjModel.from_xml_path(str(EX / "cartpole.xml"))
    d = mujoco.MjData(m)
    pole = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "pole")
    for x, th in [(0.2, 0.5), (-0.3, 2.0), (0.0, -1.0)]:
        d.qpos[:] = [x, th]
        mujoco.mj_forward(m, d)
        assert np.allclose(d.xipos[pole], [x + 0.5 * np.sin(th), 0.0, -0.5 * np.cos(th)], atol=1e-12)


def test_cartpole_reaches_kellys_optimum():
    """The shipped scene is Kelly's problem: its default solve at the shipped 101 samples and at 401 reaches
    his published cost within 1 % (the swing-up is nonconvex: within, not equal), and validate passes it."""
    from spacetime.validation import judge

    shipped = load_scene(EX / "cartpole.toml").problem
    for p in (shipped, shipped.with_samples(401)):
        m = solve(p)
        assert m.ok, m.status
        assert abs(m.objective - KELLY_CARTPOLE_COST) < 0.01 * KELLY_CARTPOLE_COST, (p.samples, m.objective)
        q = np.asarray(m.q)
        assert np.allclose(q[-1], [1.0, np.pi], atol=1e-6) and np.allclose(q[0], 0.0, atol=1e-9)
        if p is shipped:
            verdict = judge(m)
            assert verdict.ok, [f.text for f in verdict.findings if f.severity == "error"]


def _refined(name: str, grid: list[int]):
    """Solve on a coarse grid, then on finer ones from the coarse motion (the same local optimum)."""
    from spacetime.solver import CompiledProblem

    p = load_scene(EX / f"{name}.toml").problem
    prev, out = None, []
    for n in grid:
        cp = CompiledProblem(p.with_samples(n))
        tr = cp.tr
        x0 = None
        if prev is not None:
            Q = np.column_stack([np.interp(tr.times, prev.times, prev.q[:, j]) for j in range(prev.q.shape[1])])
            x0 = tr.pack(Q, tr.force_guess(Q))
        prev = cp.solve(x0=x0)
        out.append(prev)
    return out


def test_acrobot_cost_converges_under_refinement():
    ms = _refined("acrobot", [201, 401, 801])
    assert all(m.ok for m in ms), [m.status for m in ms]
    c = [m.objective for m in ms]
    assert abs(c[2] - c[1]) < 0.5 * abs(c[1] - c[0]) + 1e-9, c   # measured 52.66, 53.00, 53.13
    assert abs(c[2] - c[1]) / c[2] < 0.01, c
    # The open-loop replay of the swing-up is ill-posed: MuJoCo's linearization along the plan amplifies a
    # state error by ~2e4 over the 4 s (measured 1.8e4 .. 2.0e4), so the O(h^2) discretization error alone
    # puts the open-loop end ~1 rad off. Under time-varying LQR feedback the motion is reproduced with a
    # correction that shrinks at O(h^2) (measured 0.0096, 0.0023, 0.00058 x the feedforward RMS).
    cl = [closed_loop(m) for m in ms]
    assert all(r.amplification > 10 * OPEN_LOOP_ILL_CONDITIONED for r in cl), cl
    assert all(r.ok for r in cl), cl
    k = [r.correction_ratio for r in cl]
    assert k[0] < 0.03 and k[1] < k[0] / 3 and k[2] < k[1] / 3, k
    assert cl[2].final_error < 1e-3, cl[2]


def test_acrobot_solves_from_default_guess():
    # on the shipped grid as posed (no error control, which refines it: sum 0.22 > 0.05): this is the
    # multistart's choice among its optima on one grid
    m = _solve("acrobot", tolerance=False)
    assert m.ok, m.status
    assert 0 < m.objective < 160, m.objective    # never worse than the peers' worst (61-152; measured 51.37)
    # the default strategy's resolution check (101 -> 201 -> 101 samples) leaves the coarse grid's local
    # optimum: measured 51.37 against 63.95 for the plain solve from the same straight line
    # (chosen: "linear refined, back"). Which local optima the solves land on is the machine's floating point;
    # that the strategy returns the best optimum it found on the grid, never worse than the plain solve's, is
    # its contract.
    solves = [s for s in m.solve_log if s.strategy == "multistart"]
    here = [x for x in solves if x.samples == len(m.times) and x.status == "optimal"]
    assert m.objective <= min(x.cost for x in here) * (1 + 1e-8), (m.objective, here)
    plain = [x for x in here if x.label == "linear"]  # the plain solve from the straight line, if it solved
    assert not plain or m.objective <= plain[0].cost * (1 + 1e-9), (m.objective, plain)
    assert inverse_check(m).max_rel < 1e-9
    # the shoulder is unactuated: MuJoCo sees no force from nowhere there
    assert inverse_check(m).max_unactuated < 1e-6
    # MuJoCo flies it under feedback with a small correction (measured 0.056 x feedforward, final 8.7e-3 rad)
    # although the open loop amplifies state errors ~700-fold (this grid's optimum)
    cl = closed_loop(m)
    assert cl.ok and cl.correction_ratio < 0.1 and cl.amplification > OPEN_LOOP_ILL_CONDITIONED, cl


def _com_height(m) -> np.ndarray:
    mm = model_of(m)
    d = mujoco.MjData(mm)
    z = []
    for q in m.q:
        d.qpos[:] = q
        mujoco.mj_kinematics(mm, d)
        mujoco.mj_comPos(mm, d)
        z.append(d.subtree_com[0][2])
    return np.array(z)


@pytest.mark.parametrize("name", ["luxo-jump", "luxo-heavy-base", "luxo-muscles"])
def test_luxo_jumps_with_a_crouch(name):
    """On 41 equally spaced samples with the figure's whole geometry as constraints (the shipped scenes
    refine their flight and take 15-35 s: the slow tests below fly those)."""
    from spacetime.terms.articulated import Collisions

    p = load_scene(EX / f"{name}.toml").problem.with_samples(41)
    p.add(Collisions().named("collisions"))
    m = solve(p, tolerance=False)  # the coarse grid as posed: error control would refine it to 600+ samples
    assert m.ok, m.status
    assert abs(m.q[-1, 0] - 0.5) < 1e-6          # lands where asked
    z = _com_height(m)
    t = m.times
    takeoff = np.searchsorted(t, 0.35)
    # anticipation: the centre of mass dips before take-off (nobody asked for it) ...
    assert z[:takeoff].min() < z[0] - 0.02, z
    # ... and the lamp really flies: the base leaves the floor between the contact phases
    fly = (t > 0.4) & (t < 0.6)
    assert m.q[fly, 1].max() > 0.01
    # MuJoCo's inverse dynamics agrees with actuation + contact forces; no force from nowhere on the root
    r = inverse_check(m)
    # the Newtonian rows are posed times h^2 and solved to constr_viol_tol 1e-8: in newtons that is 1e-8 / h^2
    # (1.6e-5 N at 41 samples; measured 1.1e-5 N on the 2.19 jump the default strategy finds)
    h = t[1] - t[0]
    assert r.max_unactuated < 1e-8 / h**2, r
    for ct in m.contacts.values():
        F = np.asarray(ct.force, float)[1:-1]
        assert (F[:, 2] >= -1e-8).all()        # the floor pushes, never pulls
    # with the collision rows, MuJoCo finds no geom inside the floor or another body
    from spacetime.validation.collisions import collision_check

    assert collision_check(m).ok, collision_check(m).summary()


@pytest.mark.slow
def test_luxo_3d_turn_lands_turned_and_validates(tmp_path):
    """The 3D lamp on its refined grid, as `spacetime solve` runs it (about 5 minutes: measured 5 min 2 s,
    optimal at 7.0236): MuJoCo's inverse dynamics agrees and it flies the flight (drift 0.0073, 0.14 J, COM
    0.475 m/s^2; one between-samples warning, 0.102 x weight after take-off), but the one-interval replays
    flag the unrefined stance steps before take-off (measured: local errors sum to 0.16 > 0.05, 0.015 rad on
    the neck at t = 0.319 s), so `spacetime validate` exits 4."""
    from typer.testing import CliRunner

    from spacetime.cli import app
    from spacetime.motion import Motion

    r = CliRunner().invoke(app, ["solve", str(EX / "luxo-3d-turn.toml"), "--out", str(tmp_path), "-q"])
    assert r.exit_code == 0, r.output
    m = Motion.load(tmp_path)
    assert m.status in ("optimal",) and len(m.times) == 607, m.status
    v = CliRunner().invoke(app, ["validate", str(tmp_path)])
    assert v.exit_code == 4 and "MISMATCH" not in v.output, v.output
    assert "FAILED: intervals" in " ".join(v.output.split()), v.output
    qw, qz = m.q[-1, 3], m.q[-1, 6]
    assert abs(abs(2 * np.arctan2(qz, qw)) - np.pi / 2) < 1e-4    # turned 90 degrees about vertical
    assert np.allclose(np.linalg.norm(m.q[:, 3:7], axis=1), 1.0, atol=1e-6)  # on the unit sphere
    assert inverse_check(m).max_rel < 1e-6                        # MuJoCo agrees (free root, quaternions)


def test_cli_solve_and_validate(tmp_path):
    import json

    from typer.testing import CliRunner

    from spacetime.cli import app

    # the coarse grid as posed (--tolerance off): this checks the output contract and validate's verdict on it
    r = CliRunner().invoke(app, ["solve", str(EX / "luxo-jump.toml"), "--samples", "41", "--tolerance", "off",
                                 "--out", str(tmp_path), "-q"])
    assert r.exit_code == 0, r.output
    d = json.loads((tmp_path / "motion.json").read_text())
    assert len(d["times"]) == 41 and "refine" not in d["scene"]["time"]  # what was solved
    # the output contract the viewer/exporter reads
    assert d["format"] == "spacetime.motion/2" and d["articulated"]["model"] == "luxo.xml"
    assert d["dofs"] == ["root_x", "root_z", "root_pitch", "hip", "elbow", "neck"]
    assert set(d["bodies"]) == {"base", "lower_arm", "upper_arm", "head"}
    assert len(d["bodies"]["head"]["orientation"][0]) == 4 and len(d["bodies"]["head"]["position"][0]) == 3
    art = d["articulated"]
    assert len(art["generalized_forces"][1]) == 6 and art["generalized_forces"][0] == [None] * 6
    ct = art["contacts"]["take-off back"]
    assert ct["body"] == "base" and len(ct["point"][0]) == 3 and len(ct["force"][1]) == 3
    v = CliRunner().invoke(app, ["validate", str(tmp_path)])
    # MuJoCo's inverse dynamics agrees at the samples (no MISMATCH); the 41-sample optima measured are not
    # flights MuJoCo can fly (docs/articulated.md, "Known limitations"): exit 4, saying so. Another local
    # optimum could fly: exit 0.
    assert v.exit_code in (0, 4) and "MISMATCH" not in v.output, v.output
    assert (v.exit_code == 4) == ("MuJoCo cannot fly this flight" in v.output), v.output


@pytest.mark.slow
@pytest.mark.parametrize("name", ["luxo-jump"])
def test_luxo_jump_flies_between_the_samples(tmp_path, name):
    """The shipped jump as `spacetime solve` runs it: its 161 samples (6.25 ms steps) refined by error
    control where MuJoCo's one-interval replays err, and physical by MuJoCo: a physical flight keeps the
    whole figure's COM on a parabola (second difference = g at the flight samples), balances work and
    energy, and MuJoCo flies it; every dynamics check of `validate` passes, the one-interval replays within
    their budget (measured: 161 -> 341 -> 649 samples, error sums 0.659 -> 0.361 -> 0.0334, cost 8.199, COM
    1.17 m/s^2, worst interval 0.017 J, drift 0.0037). MuJoCo's collision check still finds the head inside
    the base (the scene does not turn on the geometry rows: [character] collisions = true), so `validate`
    exits 4 on that alone. On 41 equally spaced samples the optimum whips the head in one step and does
    none of these (measured there: COM 23 m/s^2, 7.1 J in one interval, drift 2.15 rad)."""
    from typer.testing import CliRunner

    from spacetime.cli import app
    from spacetime.motion import Motion
    from spacetime.validate import energy_balance, flight_check, flight_replays
    from spacetime.validation import judge

    r = CliRunner().invoke(app, ["solve", str(EX / f"{name}.toml"), "--out", str(tmp_path), "-q"])
    assert r.exit_code == 0, r.output
    m = Motion.load(tmp_path)
    ec = m.error_control
    assert m.ok and ec.met and ec.rounds[-1]["error_sum"] <= 0.05 and len(m.times) > 161, ec
    assert m.objective < 8.1748 * 1.03, m.objective                      # measured 8.199: never much worse
    z = _com_height(m)
    assert z[m.times < 0.35].min() < z[0] - 0.04, z.min()                 # the crouch
    assert abs(m.q[-1, 0] - 0.5) < 1e-6
    fl = flight_check(m)
    assert fl.com_samples > 5
    assert fl.com_error < 0.15 * fl.gravity, fl.com_error                # measured 1.17 m/s^2
    assert energy_balance(m).worst_step < 0.5, energy_balance(m)         # measured 0.017 J
    assert all(fr.verdict == "ok" for fr in flight_replays(m))           # measured drift 0.0037
    v = judge(m)
    assert {f.check for f in v.errors} <= {"collisions", "verdict"}, v.lines()
    assert any(line.startswith("one-interval replays: ok") for line in v.lines()), v.lines()
    assert not any("MISMATCH" in line for line in v.lines()), v.lines()


@pytest.mark.slow
def test_luxo_muscles_reach_the_motors_optimum_from_its_motion(tmp_path):
    """The muscles (servos whose targets are the unknowns) can drive the motors' jump: their effort is that of
    the forces they apply, so luxo-muscles solved from luxo-jump's optimum on the same grid (the 161 samples
    as posed) stays on it. From the default guess the jump has several local
    optima, and which one the default strategy reaches depends on the machine's floating point, so that is
    not asserted here."""
    from typer.testing import CliRunner

    from spacetime.cli import app
    from spacetime.motion import Motion

    jump, muscles = tmp_path / "jump", tmp_path / "muscles"
    r = CliRunner().invoke(app, ["solve", str(EX / "luxo-jump.toml"), "--tolerance", "off", "--out", str(jump), "-q"])
    assert r.exit_code == 0, r.output
    r = CliRunner().invoke(app, ["solve", str(EX / "luxo-muscles.toml"), "--out", str(muscles), "-q",
                                 "--tolerance", "off", "--init", str(jump / "motion.json")])
    assert r.exit_code == 0, r.output
    a, b = Motion.load(jump), Motion.load(muscles)
    assert b.ok and len(b.times) == len(a.times)
    assert b.objective == pytest.approx(a.objective, rel=1e-4), (b.objective, a.objective)
    z = _com_height(b)
    assert z[b.times < 0.35].min() < z[0] - 0.04, z.min()                 # the motors' crouch, kept


@pytest.mark.slow
def test_the_hand_placed_flight_refinement_fails_the_interval_check(tmp_path):
    """luxo-jump on the flight refinement it shipped with before error control was the default (`refine =
    [{during = [0.35, 0.65], factor = 10}]`, 607 samples), solved as posed: MuJoCo's inverse dynamics
    agrees and it flies the flight, but MuJoCo cannot reproduce the unrefined 6.25 ms stance steps before
    take-off from their forces (measured: local errors sum to 0.143 > 0.05, 0.021 rad on the neck at
    t = 0.325 s), which is why the shipped scene leaves the refinement to error control."""
    import shutil

    from typer.testing import CliRunner

    from spacetime.cli import app
    from spacetime.motion import Motion

    shutil.copy(EX / "luxo.xml", tmp_path / "luxo.xml")
    scene = (EX / "luxo-jump.toml").read_text()
    assert "refine =" not in scene.split("[[constraint]]")[0]
    (tmp_path / "s.toml").write_text(scene.replace(
        "samples = 161", "samples = 161\nrefine = [{during = [0.35, 0.65], factor = 10}]\ntolerance = false"))
    r = CliRunner().invoke(app, ["solve", str(tmp_path / "s.toml"), "--out", str(tmp_path / "out"), "-q"])
    assert r.exit_code == 0, r.output
    m = Motion.load(tmp_path / "out")
    assert m.ok and len(m.times) == 607 and m.error_control is None
    from spacetime.validation import judge

    v = judge(m)
    assert "intervals" in {f.check for f in v.errors} and v.intervals.total > v.tolerance, v.lines()
    assert not any("MISMATCH" in line for line in v.lines()), v.lines()


@pytest.mark.slow
def test_luxo_heavy_base_under_error_control_validates(tmp_path):
    """The heavy base as `spacetime solve` runs it (161 samples refined by error control): MuJoCo flies it,
    work and energy balance, and every dynamics check of `validate` passes, the one-interval replays within
    their budget (measured: 161 -> 366 -> 656 samples, error sums 2.11 -> 0.179 -> 0.0396, cost 27.336,
    drift 0.0089, worst interval 0.072 J). Error control reads the replays, not the COM: its flight COM is
    off g by 1.86 m/s^2 and validate warns of 0.267 x weight between samples at landing (the hand-placed
    grid it replaces, 20x finer for 12.5 ms around each switch, 741 samples, had 0.78 m/s^2 and no warning,
    but its unrefined stance steps failed the replays: 0.101 > 0.05). MuJoCo's collision check fails it
    (the scene does not turn on the geometry rows)."""
    from typer.testing import CliRunner

    from spacetime.cli import app
    from spacetime.motion import Motion
    from spacetime.validate import energy_balance, flight_replays
    from spacetime.validation import judge

    r = CliRunner().invoke(app, ["solve", str(EX / "luxo-heavy-base.toml"), "--out", str(tmp_path), "-q"])
    assert r.exit_code == 0, r.output
    m = Motion.load(tmp_path)
    assert m.ok and m.error_control.met and abs(m.q[-1, 0] - 0.5) < 1e-6, (m.status, m.error_control)
    z = _com_height(m)
    assert z[m.times < 0.35].min() < z[0] - 0.02, z.min()
    assert energy_balance(m).worst_step < 0.5
    assert all(fr.verdict == "ok" for fr in flight_replays(m))
    v = judge(m)
    assert {f.check for f in v.errors} <= {"collisions", "verdict"}, v.lines()
    assert any(line.startswith("one-interval replays: ok") for line in v.lines()), v.lines()


@pytest.mark.slow
def test_luxo_jump_on_a_2_5_ms_grid_converges_and_validates(tmp_path):
    """The resolved luxo-jump (docs/articulated.md, "Friction cone rows"): at 401 samples as posed the default
    strategy converges from the straight line to the grid-converged optimum (8.369; 8.294 at 601), with a
    crouch, and MuJoCo passes it: inverse dynamics at the samples, and the flight replay, energy balance and
    between-samples checks at most warn (measured drift 0.21, 0.72 J, 4.5 x weight at the switches). Its
    one-interval replays do not pass: uniform 2.5 ms steps leave local errors summing to 0.155 > 0.05
    (measured), so `validate` exits 4 on them alone."""
    from typer.testing import CliRunner

    from spacetime.cli import app
    from spacetime.motion import Motion
    from spacetime.validate import energy_balance, flight_replays

    r = CliRunner().invoke(app, ["solve", str(EX / "luxo-jump.toml"), "--samples", "401", "--tolerance", "off",
                                 "--out", str(tmp_path), "-q"])
    assert r.exit_code == 0, r.output
    m = Motion.load(tmp_path)
    assert m.ok and m.objective < 8.3689 * 1.02, (m.status, m.objective)  # measured 8.3689: never much worse
    z = _com_height(m)
    assert z[m.times < 0.35].min() < z[0] - 0.04, z.min()                 # the crouch (0.130 -> 0.07 m)
    assert abs(m.q[-1, 0] - 0.5) < 1e-6
    assert all(fr.verdict != "unphysical" for fr in flight_replays(m))
    assert energy_balance(m).worst_step < 1.0
    v = CliRunner().invoke(app, ["validate", str(tmp_path)])
    assert v.exit_code == 4 and "MISMATCH" not in v.output, v.output
    assert "FAILED: intervals" in " ".join(v.output.split()), v.output


def test_validate_says_when_the_forces_basis_held_newton_only_on_average(tmp_path):
    """A motion solved with its forces in a reduced basis (weak Newtonian rows) does not satisfy MuJoCo's
    inverse dynamics at every sample; validate says why and what to change, rather than "more samples"."""
    import shutil

    from typer.testing import CliRunner

    from spacetime.cli import app

    shutil.copy(EX / "cartpole.xml", tmp_path / "cartpole.xml")
    # 51 samples: at the shipped 101 the wavelet pair's 35 force coefficients end infeasible (measured)
    scene = (EX / "cartpole.toml").read_text().replace("samples = 101", "samples = 51")
    scene += '\n[basis]\ntype = "wavelet"\nforces = "wavelet"\n'
    (tmp_path / "s.toml").write_text(scene)
    r = CliRunner().invoke(app, ["solve", str(tmp_path / "s.toml"), "--out", str(tmp_path / "out"), "-q"])
    assert r.exit_code == 0, r.output
    # the solve's own hint: the cart-pole's pole has no force, so neither forces on the samples alone
    # (over-determined) nor derived forces (fully actuated figures only) are a way out
    from spacetime.motion import Motion

    hint = Motion.load(tmp_path / "out").hint
    assert "only on average" in hint and "samples basis for the DOFs and the forces" in hint, hint
    assert 'or "derived"' not in hint
    v = CliRunner().invoke(app, ["validate", str(tmp_path / "out")])
    text = " ".join(v.output.split())
    assert "the forces are in the wavelet basis" in text and "its forces on the samples" in text, v.output
    assert v.exit_code == 3 and "MISMATCH" in text  # Newton on average is not Newton at the samples
