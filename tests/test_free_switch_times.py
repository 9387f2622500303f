"""Free contact times: a contact phase's ends as ranges (``during = [0.0, {min = .., max = ..}]``), chosen by the
optimizer on the nominal grid warped at the switches (docs/decisions/029-transcription-free-switch-times.md)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import spacetime as st
from spacetime.errors import SceneError
from spacetime.io.scene import load_scene
from spacetime.motion import Motion
from spacetime.transcription import transcribe
from spacetime.transcription.derivcheck import check_derivatives
from spacetime.validation import judge

# A jet-driven ball (slides x and z, a motor on each) with a light mast that gives it a length: it stands on
# the floor, flies 1 m and lands. Stance costs nothing (the floor carries it), flight costs effort: the flight
# time is a trade between pushing sideways (shorter is dearer) and hovering (longer is dearer).
BALL = """<mujoco model="ball"><option gravity="0 0 -9.81"/><worldbody><body name="ball">
<joint name="x" type="slide" axis="1 0 0"/><joint name="z" type="slide" axis="0 0 1"/>
<geom type="sphere" size="0.05" mass="1" contype="0" conaffinity="0"/>
<body name="mast" pos="0 0 0.5"><geom type="sphere" size="0.02" mass="0.1" contype="0" conaffinity="0"/></body>
</body></worldbody><actuator><motor name="jx" joint="x"/><motor name="jz" joint="z"/></actuator></mujoco>"""

TAKE_OFF = "{min = 0.3, max = 0.8}"
LANDING = "{min = 1.2, max = 1.7}"


def _scene(tmp_path: Path, take_off: str = TAKE_OFF, landing: str = LANDING, samples: int = 81,
           extra: str = "") -> Path:
    (tmp_path / "ball.xml").write_text(BALL)
    path = tmp_path / "hop.toml"
    path.write_text(f"""[character]
type = "mjcf"
model = "ball.xml"
[time]
duration = 2.0
samples = {samples}
[[constraint]]
name = "start"
type = "pose"
at = "start"
value = [0.0, 0.0]
[[constraint]]
name = "end"
type = "pose"
at = "end"
value = [1.0, 0.0]
[[constraint]]
name = "take-off"
type = "contact"
body = "ball"
during = [0.0, {take_off}]
[[constraint]]
name = "landing"
type = "contact"
body = "ball"
during = [{landing}, 2.0]
{extra}
[[objective]]
name = "effort"
type = "effort"
""")
    return path


def test_free_switch_times_are_never_worse_than_fixed_ones_on_the_same_samples(tmp_path):
    """The optimum over the switch times is at most the optimum with them pinned anywhere inside their ranges
    (the same transcription, the switch unknowns' bounds closed): its switches lie in their ranges, the
    motion's times are the warped samples (a switch time is a sample time), and MuJoCo validates it."""
    p = load_scene(_scene(tmp_path)).problem
    m = st.solve(p)
    assert m.ok, m.status
    found = [s["time"] for s in m.switch_times]
    assert 0.3 <= found[0] <= 0.8 and 1.2 <= found[1] <= 1.7, found
    assert [s["contacts"] for s in m.switch_times] == [["take-off"], ["landing"]]
    for s in found:
        assert np.min(np.abs(m.times - s)) < 1e-12
    assert np.all(np.diff(m.times) > 0) and m.times[0] == 0.0 and abs(m.times[-1] - 2.0) < 1e-12
    assert abs(found[1] - found[0] - 0.8) > 0.0  # (the flight is a trade, see BALL)
    for pinned in ((0.4, 1.3), (0.6, 1.4), (0.75, 1.65), (0.3, 1.7)):
        tr = transcribe(p)
        tr.lbx[tr.S_idx] = tr.ubx[tr.S_idx] = pinned
        mf = st.solve(tr)
        assert mf.ok, (pinned, mf.status)
        assert np.allclose([s["time"] for s in mf.switch_times], pinned)
        assert m.objective <= mf.objective * (1 + 1e-7), (pinned, m.objective, mf.objective)
    verdict = judge(m)
    assert verdict.exit_code == 0, "\n".join(verdict.lines())
    back = Motion.from_dict(m.to_dict())
    assert back.switch_times == m.switch_times
    # the report, the plot and the viewer draw the phases where they were found, also from the scene file's
    # own table (what `spacetime solve` writes)
    from spacetime.io.phases import contact_phases
    from spacetime.io.report import report_text
    from spacetime.io.scene import attach_scene
    from spacetime.viewer.data import view_data

    assert {(a, b) for _, a, b in contact_phases(m)} == {(0.0, found[0]), (found[1], 2.0)}
    sc = load_scene(tmp_path / "hop.toml")
    attach_scene(m, sc.raw, sc.path)
    assert {(a, b) for _, a, b in contact_phases(m)} == {(0.0, found[0]), (found[1], 2.0)}
    assert {(p["t0"], p["t1"]) for p in view_data(m)["phases"]} == {(0.0, found[0]), (found[1], 2.0)}
    assert f"switch time    {found[0]:.6g} s in [0.3, 0.8] (take-off)" in report_text(m)


def test_a_warm_start_keeps_the_switch_times_it_starts_from(tmp_path):
    """Started from a motion with free switch times, the unknowns start at its switch times and its samples
    are read at the grid warped to them (so the phases and the motion agree from the first iterate)."""
    p = load_scene(_scene(tmp_path)).problem
    m = st.solve(p)
    finer = p.with_samples(101)
    tr = transcribe(finer)
    from spacetime.transcription.guess import make_guess

    x = make_guess(tr, m)
    assert np.allclose(tr.switches_of(x), [s["time"] for s in m.switch_times])
    again = st.solve(finer, init=m)
    assert again.ok and again.solve_log[-1].iterations <= 30, again.solve_log[-1].iterations


def test_free_switch_times_derivatives_match_finite_differences(tmp_path):
    """The stage-by-stage derivatives the solver uses (the switch unknowns among each stage's inputs) and
    CasADi's own, against central differences; on the ball and on the Luxo lamp (switches perturbed inside
    their ranges: far outside them a segment nearly collapses and differences lose their digits)."""
    tr = transcribe(load_scene(_scene(tmp_path, samples=21)).problem)
    assert tr.stagewise_derivatives() is not None
    for stagewise in (True, False):
        chk = check_derivatives(tr, seed=3, stagewise=stagewise)
        assert chk.ok(1e-5), chk
    from conftest import EXAMPLES

    text = (EXAMPLES / "luxo-jump.toml").read_text().replace("during = [0.0, 0.35]", f"during = [0.0, {{min = 0.25, max = 0.45}}]")
    text = text.replace("during = [0.65, 1.0]", "during = [{min = 0.55, max = 0.75}, 1.0]")
    (tmp_path / "luxo.toml").write_text(text.replace('model = "luxo.xml"', f'model = "{EXAMPLES / "luxo.xml"}"'))
    tr = transcribe(load_scene(tmp_path / "luxo.toml").problem.with_samples(21))
    rng = np.random.default_rng(1)
    x0 = tr.initial_guess()
    x = x0 + 0.1 * rng.standard_normal(tr.nw) * (1 + np.abs(x0))
    x[tr.S_idx] = x0[tr.S_idx] + 0.02 * rng.standard_normal(len(tr.S_idx))
    chk = check_derivatives(tr, x, seed=1, eps=1e-5)
    assert chk.ok(1e-6), chk


@pytest.mark.parametrize("take_off, landing, extra, key, words", [
    ("{min = 0.8, max = 0.3}", LANDING, "", "constraint[2].during", "min <= max"),
    ("{min = 0.3, max = 2.5}", LANDING, "", "constraint[2].during", "within the horizon"),
    ("{min = 0.3, max = 1.3}", LANDING, "", "constraint[3].during", "do not overlap"),
    ("{min = 0.3, max = 0.8, guess = 0.9}", LANDING, "", "constraint[2].during", "guess"),
    (TAKE_OFF, LANDING, '[[constraint]]\nname = "mid"\ntype = "pose"\nat = 0.5\nvalue = [0.5, 0.1]',
     "constraint[4].at", "contain no time a term names"),
    (TAKE_OFF, LANDING, '[[constraint]]\nname = "fixed"\ntype = "contact"\nbody = "ball"\nduring = [0.0, 0.5]',
     "constraint[4].during", "contain no time a term names"),
    ("{max = 0.8}", LANDING, "", "constraint[2].during", "{min = lo, max = hi}"),
])
def test_a_malformed_range_is_a_scene_error_naming_the_file_and_key(tmp_path, take_off, landing, extra, key, words):
    path = _scene(tmp_path, take_off, landing, extra=extra)
    with pytest.raises(SceneError) as e:
        load_scene(path)
    assert e.value.key == key and e.value.file == str(path), (e.value.key, str(e.value))
    assert words in e.value.expected, e.value.expected


def test_a_time_a_term_names_stays_where_it_is(tmp_path):
    """Between the ranges a term's instant is a fixed knot of the grid: the pose at 1.0 s holds at 1.0 s
    whatever the switches do; an instant between two samples is refused (it would move with them)."""
    path = _scene(tmp_path, extra='[[constraint]]\nname = "mid"\ntype = "pose"\nat = 1.0\nvalue = [0.3, 0.2]')
    m = st.solve(load_scene(path).problem)
    assert m.ok, m.status
    k = int(np.argmin(np.abs(m.times - 1.0)))
    assert abs(m.times[k] - 1.0) < 1e-12 and np.allclose(m.q[k], [0.3, 0.2], atol=1e-8)
    assert 0.3 <= m.switch_times[0]["time"] <= 0.8 and 1.2 <= m.switch_times[1]["time"] <= 1.7
    path = _scene(tmp_path, extra='[[constraint]]\nname = "mid"\ntype = "pose"\nat = 1.01\nvalue = [0.3, 0.2]')
    with pytest.raises(SceneError) as e:
        load_scene(path)
    assert e.value.key == "term 'mid'" and "on samples" in e.value.expected and e.value.file == str(path)


def test_overlapping_phases_of_one_contact_are_a_scene_error(tmp_path):
    path = _scene(tmp_path)
    text = path.read_text().replace('during = [0.0, {min = 0.3, max = 0.8}]',
                                    'during = [[0.0, {min = 0.3, max = 0.8}], [{min = 0.7, max = 0.9}, 1.0]]')
    path.write_text(text)
    with pytest.raises(SceneError) as e:
        load_scene(path)
    assert e.value.key == "constraint[2].during" and "cannot cross" in e.value.expected


def test_free_times_are_for_contacts_and_the_samples_basis(tmp_path):
    path = _scene(tmp_path, extra='[[constraint]]\nname = "up"\ntype = "no_penetration"\nbody = "mast"\n'
                                  'during = [0.0, {min = 0.3, max = 0.8}]')
    with pytest.raises(SceneError) as e:
        load_scene(path)
    assert e.value.key == "constraint[4].during" and "only a contact" in e.value.expected
    path = _scene(tmp_path)
    path.write_text(path.read_text().replace("[[constraint]]", '[basis]\ntype = "bspline"\n\n[[constraint]]', 1))
    with pytest.raises(SceneError) as e:
        load_scene(path)
    assert e.value.key == "basis"
    path = _scene(tmp_path)
    path.write_text(path.read_text().replace("duration = 2.0", "duration = {min = 1.8, max = 2.2}"))
    with pytest.raises(SceneError) as e:
        load_scene(path)
    assert e.value.key == "constraint[2].during" and "duration is free" in e.value.expected


def test_error_control_refines_around_the_switch_times_it_finds(tmp_path):
    """Error control runs with free contact times: each refined grid is refined where the last motion erred,
    around the switch times it found, and the final motion meets the tolerance and validates."""
    p = load_scene(_scene(tmp_path, samples=41)).problem
    m = st.solve(p, tolerance=0.002)
    ec = m.error_control
    assert m.ok and ec.met, ec.ended
    assert len(ec.rounds) >= 2 and ec.rounds[-1]["samples"] > 41
    assert 0.3 <= m.switch_times[0]["time"] <= 0.8 and 1.2 <= m.switch_times[1]["time"] <= 1.7
    for s in m.switch_times:
        assert np.min(np.abs(m.times - s["time"])) < 1e-12
    assert judge(m).exit_code == 0


def test_the_editor_re_solves_with_the_switch_times_free(tmp_path):
    """An edit re-solves warm from the last motion's switch times (full grid and preview grid), and the
    switches follow the edit: a longer hop flies longer."""
    from spacetime.editor import Editor

    e = Editor(_scene(tmp_path), preview_samples=41)
    before = [s["time"] for s in e.motion.switch_times]
    m = e.set("end", value=[1.2, 0.0])
    after = [s["time"] for s in m.switch_times]
    assert m.ok and e.preview_motion.ok
    assert after[1] - after[0] > before[1] - before[0], (before, after)
    assert 0.3 <= after[0] <= 0.8 and 1.2 <= after[1] <= 1.7


def test_the_default_strategy_is_never_worse_than_the_switches_pinned_at_their_guesses(tmp_path):
    """``solver.switching``: the pinned problem (the same grid, the switches at their guesses) is solved by the
    rest of the strategy table, the free problem warm from it and alone; the motion kept is at most the pinned
    optimum, and the log says which was kept."""
    from spacetime.solver.switching import pinned

    p = load_scene(_scene(tmp_path, samples=41)).problem
    q = pinned(p)
    assert len(q.switches) == 2 and all(s.min == s.max for s in q.switches)
    assert np.array_equal(q.times, p.times)
    m = st.solve(p)
    log = m.solve_log
    pinned_costs = [s.cost for s in log if s.label.startswith("pinned ") and s.status == "optimal"]
    warm = [s for s in log if s.strategy == "free_timing"]
    assert pinned_costs and len(warm) == 1 and warm[0].label == "from pinned"
    assert m.ok and m.objective <= min(pinned_costs) * (1 + 1e-9)
    assert m.formulation["strategy"]["free_timing"]["kept"] in ("from pinned", "default")
    fixed = st.solve(q)  # the pinned problem alone: the strategy does not apply to it
    assert not any(s.strategy == "free_timing" for s in fixed.solve_log)
    assert abs(fixed.objective - min(pinned_costs)) < 1e-6 * fixed.objective


def test_continuation_and_multistart_carry_the_switch_times_across_grids(tmp_path):
    """Coarse-to-fine continuation and multistart's finer-grid check start each grid from the last motion's
    switch times: both end optimal at the single solve's cost (the flight's length is the trade; where it
    starts within the ranges does not change the cost), switches inside their ranges."""
    p = load_scene(_scene(tmp_path, samples=161)).problem
    one = st.solve(p, multistart=False)
    for kw in ({"continuation": True}, {"multistart": True}):
        m = st.solve(p, **kw)
        assert m.ok, (kw, m.status)
        assert len({s.samples for s in m.solve_log}) > 1, kw
        assert abs(m.objective - one.objective) < 1e-5 * one.objective, (kw, m.objective, one.objective)
        assert 0.3 <= m.switch_times[0]["time"] <= 0.8 and 1.2 <= m.switch_times[1]["time"] <= 1.7
