"""Sweeps: variants of a scene solved on a pool, checked against the particle's analytic optimum."""

import csv
import json
import re
import tomllib
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from spacetime import SceneError, sweep
from spacetime.cli import app

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
G = 9.81


def _cartpole_as_posed(tmp_path: Path) -> Path:
    """examples/cartpole.toml with ``[time] tolerance = false`` (its grid as posed, no error control: these
    sweeps are about their chains and failures on deliberately coarse grids), beside its model."""
    tmp_path.mkdir(parents=True, exist_ok=True)
    scene = tmp_path / "cartpole.toml"
    text = (EXAMPLES / "cartpole.toml").read_text()
    assert "\n[time]\n" in text
    scene.write_text(text.replace("\n[time]\n", "\n[time]\ntolerance = false\n", 1))
    (tmp_path / "cartpole.xml").write_text((EXAMPLES / "cartpole.xml").read_text())
    return scene


def analytic_fuel(d: float, T: float) -> float:
    """Rest-to-rest flight of a unit-mass jet particle over distance d in time T under gravity: the least
    integral of |f|^2 is 12 d^2 / T^3 + g^2 T (the thrust also carries the weight; the cross term vanishes)."""
    return 12 * d**2 / T**3 + G**2 * T


def test_parse_vary_forms():
    assert sweep.parse_vary("time.duration=0.5:1.5:3") == ("time.duration", [0.5, 1.0, 1.5])
    assert sweep.parse_vary("solver.name=ipopt,sqp") == ("solver.name", ["ipopt", "sqp"])
    assert sweep.parse_vary("time.samples=51,101") == ("time.samples", [51, 101])
    assert sweep.parse_vary("constraint[b].value=[[1, 0], [2, 0.5]]") == ("constraint[b].value", [[1, 0], [2, 0.5]])
    for bad in ("time.duration", "time.duration=", "time.duration=1:2:x", "time.duration=[1,", "time..x=1"):
        with pytest.raises(SceneError):
            sweep.parse_vary(bad)


def test_set_value_by_name_index_and_new_table():
    raw = tomllib.loads((EXAMPLES / "particle.toml").read_text())
    sweep.set_value(raw, "constraint[b].value[0]", 2.5)
    sweep.set_value(raw, "constraint[3].value", [0.1, 0.0])
    sweep.set_value(raw, "solver.max_iter", 7)
    assert raw["constraint"][1]["value"] == [2.5, 0.0]
    assert raw["constraint"][3]["value"] == [0.1, 0.0]
    assert raw["solver"] == {"max_iter": 7}
    with pytest.raises(SceneError, match=r"the entries are \['a', 'b'"):
        sweep.set_value(raw, "constraint[c].value", [0, 0])
    with pytest.raises(SceneError, match="an index below 4"):
        sweep.set_value(raw, "constraint[9].value", [0, 0])


def test_a_bad_variant_is_named_before_anything_is_solved(tmp_path):
    out = tmp_path / "sweep"
    with pytest.raises(SceneError) as e:
        sweep.run(EXAMPLES / "particle.toml", {"time.duration": [1.0, 0.5, -1.0]}, out, backend="serial")
    msg = str(e.value)
    assert "particle.toml" in msg and "variant 2 (time.duration=-1.0)" in msg and "positive duration" in msg
    assert not out.exists()
    # errors only the character can reveal (a pose of the wrong length) are found before solving too
    with pytest.raises(SceneError, match=r"variant 1 .*expected 2 numbers"):
        sweep.run(EXAMPLES / "cartpole.toml", {"constraint[upright].value": [[1.0, 3.14], [2.0]]}, out,
                  backend="serial")
    assert not out.exists()


def test_serial_sweep_matches_the_analytic_optimum_and_warm_starts(tmp_path):
    vary = {"time.samples": [201], "constraint[b].value[0]": [0.5, 1.0, 1.5], "time.duration": [0.8, 1.2]}
    res = sweep.run(EXAMPLES / "particle.toml", vary, tmp_path, backend="serial", plots=True)
    assert res.ok and len(res.rows) == 6
    for r in res.rows:
        d, T = r["values"]["constraint[b].value[0]"], r["values"]["time.duration"]
        # the transcription's error is O(h) (its rest rows): 0.55 % at 101 samples, 0.055 % at 1001 on the
        # shipped scene; neighbouring variants differ by 10 % and more, so a mixed-up variant cannot pass
        assert r["cost"] == pytest.approx(analytic_fuel(d, T), rel=1e-2)
        folder = tmp_path / r["dir"]
        assert {p.name for p in folder.iterdir()} == {"motion.json", "report.txt", "plot.svg"}
        assert json.loads((folder / "motion.json").read_text())["objective"] == pytest.approx(r["cost"])
    assert [r["warm"] for r in res.rows] == [False] + [True] * 5  # one chain in serial: each from the last
    summary = json.loads((tmp_path / "sweep.json").read_text())
    assert summary["total"] == summary["solved"] == summary["optimal"] == 6
    rows = list(csv.DictReader((tmp_path / "sweep.csv").open()))
    assert [float(r["time.duration"]) for r in rows] == [0.8, 1.2] * 3


def test_process_pool_gives_the_serial_optima(tmp_path):
    vary = {"constraint[b].value[0]": [0.5, 1.0, 1.5, 2.0]}
    serial = sweep.run(EXAMPLES / "particle.toml", vary, tmp_path / "serial", backend="serial")
    pool = sweep.run(EXAMPLES / "particle.toml", vary, tmp_path / "pool", backend="process", workers=2)
    assert pool.ok
    assert [r["cost"] for r in pool.rows] == pytest.approx([r["cost"] for r in serial.rows], rel=1e-9)
    assert [r["warm"] for r in pool.rows] == [False, True, False, True]  # two chains: [0, 1] and [2, 3]


def test_a_failed_variant_keeps_its_best_iterate_and_the_sweep_goes_on(tmp_path):
    runner = CliRunner()
    scene = _cartpole_as_posed(tmp_path / "scene")
    res = runner.invoke(app, ["sweep", str(scene), "--vary", "solver.max_iter=2,500",
                              "--vary", "time.samples=26", "--out", str(tmp_path), "--backend", "serial",
                              "--no-audit"])
    assert res.exit_code == 3, res.output
    rows = json.loads((tmp_path / "sweep.json").read_text())["variants"]
    assert [r["ok"] for r in rows] == [False, True]
    assert rows[0]["status"] != "optimal" and rows[0]["iterations"] == 2
    assert (tmp_path / "0000" / "motion.json").exists()
    assert rows[0]["status"] in (tmp_path / "0000" / "report.txt").read_text()
    assert rows[1]["warm"] is False  # after a failure the next variant starts from the scene's own strategy


@pytest.mark.slow
def test_ray_backend_gives_the_serial_optima(tmp_path):
    pytest.importorskip("ray")
    vary = {"constraint[b].value[0]": [0.5, 1.5], "time.duration": [1.0]}
    serial = sweep.run(EXAMPLES / "particle.toml", vary, tmp_path / "serial", backend="serial")
    on_ray = sweep.run(EXAMPLES / "particle.toml", vary, tmp_path / "ray", backend="ray", workers=2)
    assert on_ray.ok
    assert [r["cost"] for r in on_ray.rows] == pytest.approx([r["cost"] for r in serial.rows], rel=1e-9)
    assert (tmp_path / "ray" / "0001" / "motion.json").exists()


def test_resume_keeps_what_an_interrupted_sweep_solved(tmp_path):
    vary = {"constraint[b].value[0]": [0.5, 1.0, 1.5]}
    first = sweep.run(EXAMPLES / "particle.toml", vary, tmp_path, backend="serial")
    # an interruption after two variants: the summary lists two, the third's folder is not there
    summary = json.loads((tmp_path / "sweep.json").read_text())
    summary["variants"] = summary["variants"][:2]
    (tmp_path / "sweep.json").write_text(json.dumps(summary))
    for f in (tmp_path / "0002").iterdir():
        f.unlink()
    (tmp_path / "0002").rmdir()
    kept = (tmp_path / "0000" / "motion.json").stat().st_mtime_ns
    again = sweep.run(EXAMPLES / "particle.toml", vary, tmp_path, backend="serial", resume=True)
    assert [r.get("resumed", False) for r in again.rows] == [True, True, False]
    assert again.rows[2]["warm"]  # warm from the kept variant 1
    assert [r["cost"] for r in again.rows] == pytest.approx([r["cost"] for r in first.rows], rel=1e-9)
    assert (tmp_path / "0000" / "motion.json").stat().st_mtime_ns == kept
    assert json.loads((tmp_path / "sweep.json").read_text())["optimal"] == 3
    # a variant is kept only where its index holds the same values: 0.6 is another problem, 1.0 and 1.5 not
    other = sweep.run(EXAMPLES / "particle.toml", {"constraint[b].value[0]": [0.6, 1.0, 1.5]}, tmp_path,
                      backend="serial", resume=True)
    assert [r.get("resumed", False) for r in other.rows] == [False, True, True]
    assert other.rows[0]["cost"] != pytest.approx(first.rows[0]["cost"], rel=1e-3)


def test_the_workers_check_every_variant_before_anything_is_solved(tmp_path):
    """More variants than sweep.CHECK_LOCALLY: the pool checks them in batches, and the lowest-index bad
    variant is the error, with nothing written."""
    durations = [1.0 + 0.05 * k for k in range(20)]
    durations[13] = -1.0
    durations[17] = 0.0
    out = tmp_path / "sweep"
    with pytest.raises(SceneError) as e:
        sweep.run(EXAMPLES / "particle.toml", {"time.duration": durations}, out, backend="process", workers=2)
    assert "variant 13 (time.duration=-1.0)" in str(e.value) and "particle.toml" in str(e.value)
    assert not out.exists()


def test_the_seam_repair_resolves_a_failed_chain_head_from_the_chain_before(tmp_path, monkeypatch):
    """Chains [0] and [1, 2], the cold solves of 1 and 2 cut to one iteration (so they fail): the repair
    solves 1 from 0's optimum, then 2 from the repaired 1, and the files and summaries say so."""
    monkeypatch.setattr(sweep, "_chains", lambda n, k: [[0], [1, 2]])
    solve_variant = sweep.solve_variant

    def cold_fails(job):
        if job["index"] > 0 and job["init_json"] is None:
            job = dict(job, raw=dict(job["raw"], solver={"max_iter": 1}))
        return solve_variant(job)

    monkeypatch.setattr(sweep, "solve_variant", cold_fails)
    vary = {"constraint[upright].value[0]": [1.0, 1.05, 1.1]}
    out = tmp_path / "sweep"
    seen = []
    res = sweep.run(EXAMPLES / "cartpole.toml", vary, out, backend="serial",
                    progress=lambda row, done, total: seen.append((row["index"], bool(row.get("repaired")))))
    rows = res.rows
    assert [r["ok"] for r in rows] == [True, True, True], [r.get("status") for r in rows]
    assert not rows[0].get("repaired") and rows[1]["repaired"] and rows[2]["repaired"]
    assert rows[1]["warm"] and rows[1]["cost_before"] is not None
    assert sorted(seen[:3]) == [(0, False), (1, False), (2, False)] and seen[3:] == [(1, True), (2, True)]
    for r in rows:  # the files are the repaired motions, and the summaries say so
        m = json.loads((out / r["dir"] / "motion.json").read_text())
        assert m["status"] == "optimal" and abs(m["objective"] - r["cost"]) < 1e-9
        assert not (out / r["dir"] / "error.txt").exists()
    summary = json.loads((out / "sweep.json").read_text())
    assert summary["optimal"] == 3 and [v.get("repaired", False) for v in summary["variants"]] == [False, True, True]
    with open(out / "sweep.csv") as f:
        assert [row["repaired"] for row in csv.DictReader(f)] == ["", "True", "True"]
    # the same optimum as a warm chain over all three
    ref = sweep.run(EXAMPLES / "cartpole.toml", vary, tmp_path / "ref", backend="serial", repair=False,
                    audit=False)
    monkeypatch.setattr(sweep, "_chains", lambda n, k: [[0, 1, 2]])
    assert [r["ok"] for r in ref.rows] == [True, False, False]  # (still two chains here: no repair)
    one = sweep.run(EXAMPLES / "cartpole.toml", vary, tmp_path / "one", backend="serial")
    assert all(abs(a["cost"] - b["cost"]) < 1e-6 * b["cost"] for a, b in zip(rows, one.rows))


def test_out_of_line_finds_the_rise_against_the_neighbours_trend():
    smooth = [40.0 + 0.3 * k + 0.02 * k * k for k in range(8)]
    assert sweep.out_of_line((8,), dict(enumerate(smooth))) == set()
    stepped = smooth[:5] + [c + 28.0 for c in smooth[5:]]  # a chain that jumped to another branch at 5
    assert sweep.out_of_line((8,), dict(enumerate(stepped))) == {5}
    dropped = [c + 28.0 for c in smooth[:3]] + smooth[3:]  # ... or that found the lower one only at 3
    assert sweep.out_of_line((8,), dict(enumerate(dropped))) == {2}
    # a 2 x 4 grid (the last key fastest): along the first key only two values, no trend to break there;
    # a failed variant (None) with an optimal neighbour is out of line
    grid = {0: 70.0, 1: 40.0, 2: 71.0, 3: 41.0, 4: 72.0, 5: None, 6: 73.0, 7: 43.0}
    assert sweep.out_of_line((4, 2), grid) == {5}
    assert sweep.grid_neighbours((4, 2), 5) == [3, 7, 4]


def test_every_variant_is_at_least_as_good_as_its_own_cold_solve(tmp_path):
    """The cart-pole's goal at 4 places times 2 durations (8 variants, 41 samples): the warm chain steps
    between the durations, and on the 2.5 s line it can follow a 2.0 s motion onto a worse branch. Whatever
    the chains find, each variant's sweep cost is at most 1.005 x what solving it alone gives, and each
    row says where its start came from."""
    vary = {"time.samples": [41], "constraint[upright].value[0]": [0.7, 0.8667, 1.0333, 1.2],
            "time.duration": [2.0, 2.5]}
    scene = _cartpole_as_posed(tmp_path)
    res = sweep.run(scene, vary, tmp_path / "sweep", backend="serial")
    cold = sweep.run(scene, vary, tmp_path / "cold", backend="serial", warm=False)
    assert res.ok and len(res.rows) == 8
    for r, c in zip(res.rows, cold.rows):
        if c["ok"]:
            assert r["cost"] <= c["cost"] * 1.005, (r["index"], r["cost"], c["cost"])
        if r.get("cold_cost") is not None:  # the audit's own cold solves: never kept worse
            assert r["cost"] <= r["cold_cost"] * 1.005
        assert re.fullmatch(r"cold|(warm|repaired)( \(shared solver\))? from \d", r["start"]), r["start"]
        if r["start"].startswith("warm"):  # one chain in serial: each from the one before
            assert r["start_from"] == r["index"] - 1
        elif r["start"].startswith("repaired"):  # the audit re-solves from neighbours on the grid
            assert r["start_from"] in sweep.grid_neighbours((1, 4, 2), r["index"])
    assert json.loads((tmp_path / "sweep" / "sweep.json").read_text())["audit"]["solves"] >= 1
    with open(tmp_path / "sweep" / "sweep.csv") as f:
        assert [row["start"] for row in csv.DictReader(f)] == [r["start"] for r in res.rows]


def test_the_cold_checks_go_where_no_cold_solve_is():
    assert sweep.spread((11,), {0, 6}, 1) == [10]
    assert sweep.spread((16, 2), {0, 16}, 2) == [31, 1]  # the other duration, its far end first
    assert sweep.spread((3,), set(), 5) == [0, 2, 1]


def test_a_bad_cold_check_fraction_is_a_clear_error(tmp_path):
    res = CliRunner().invoke(app, ["sweep", str(EXAMPLES / "particle.toml"), "--vary", "time.duration=1.0,1.2",
                                   "--out", str(tmp_path / "sweep"), "--cold-check", "2"])
    assert res.exit_code == 2 and "--cold-check" in res.output and "from 0 to 1" in res.output
    assert not (tmp_path / "sweep").exists()


def test_a_convex_trend_is_not_out_of_line():
    """The particle's fuel, 12 d^2 / T^3 + g^2 T, along d: steeply convex, and no variant out of line."""
    costs = {k: analytic_fuel(0.5 + k / 3, 1.0) for k in range(4)}
    assert sweep.out_of_line((4,), costs) == set()
    costs[3] *= 1.1
    assert sweep.out_of_line((4,), costs) == {3}


@pytest.mark.parametrize("shape", [(1,), (5,), (16, 2), (2, 16), (3, 4, 5), (5, 1, 3)])
def test_the_chains_walk_the_grid_one_step_along_one_key_at_a_time(shape):
    """``walk``: every variant once, each one step from the one before along exactly one key, the key with
    the most values varying fastest (so a coarse key changes only at the end of a line)."""
    order = sweep.walk(shape)
    assert sorted(order) == list(range(int(np.prod(shape))))
    coords = [np.unravel_index(i, shape) for i in order]
    for a, b in zip(coords, coords[1:]):
        assert sum(abs(int(x) - int(y)) for x, y in zip(a, b)) == 1
    longest = max(range(len(shape)), key=lambda k: (shape[k], k))
    changes = sum(1 for a, b in zip(coords, coords[1:]) if a[longest] == b[longest])
    assert changes == int(np.prod(shape)) // shape[longest] - 1  # the other keys change once per line


def test_variants_of_one_structure_are_solved_on_one_build(tmp_path):
    """The particle's end goal at 4 places, then also at 2 durations: the goal's value is a parameter of the
    built NLP, so one chain of one structure builds once (``solves.builds``), every warm row says it ran on
    the shared build, and the optima are the analytic ones and those of a build per variant. A duration
    changes the grid: each duration is a structure of its own, with its own build."""
    vary = {"constraint[b].value[0]": [0.5, 1.0, 1.5, 2.0]}
    res = sweep.run(EXAMPLES / "particle.toml", vary, tmp_path / "shared", backend="serial")
    own = sweep.run(EXAMPLES / "particle.toml", vary, tmp_path / "own", backend="serial", share=False)
    assert res.ok and own.ok
    assert [r["start"] for r in res.rows] == ["cold"] + [f"warm (shared solver) from {i}" for i in range(3)]
    assert [r["start"] for r in own.rows] == ["cold"] + [f"warm from {i}" for i in range(3)]
    assert [r.get("built") for r in res.rows] == [None, True, False, False]
    summary = json.loads((tmp_path / "shared" / "sweep.json").read_text())
    assert summary["solves"]["builds"] == 1 and summary["solves"]["solves"]["shared"] == 3
    for r, o in zip(res.rows, own.rows):
        assert r["cost"] == pytest.approx(o["cost"], rel=1e-9)
        assert r["cost"] == pytest.approx(analytic_fuel(r["values"]["constraint[b].value[0]"], 1.0), rel=1e-2)
    with open(tmp_path / "shared" / "sweep.csv") as f:
        assert [row["shared"] for row in csv.DictReader(f)] == ["", "True", "True", "True"]

    two = sweep.run(EXAMPLES / "particle.toml", {"constraint[b].value[0]": [0.5, 1.0, 1.5], "time.duration": [0.8, 1.2]},
                    tmp_path / "two", backend="serial", audit=False)
    assert two.ok and json.loads((tmp_path / "two" / "sweep.json").read_text())["solves"]["builds"] == 2
    for r in two.rows:
        d, T = r["values"]["constraint[b].value[0]"], r["values"]["time.duration"]
        assert r["cost"] == pytest.approx(analytic_fuel(d, T), rel=1e-2)


def test_a_shared_solve_writes_what_a_solve_of_its_own_build_writes(tmp_path):
    """The cart-pole on its 101 samples (where its motions meet error control's budget at once), its upright
    goal at 3 places: each warm variant solved on the shared build ends where the same warm start on a build
    of its own ends (within 0.5 %; the same optimum to the solver's tolerance here), and its motion.json has
    the same keys, formulation (error control's record included) and solve-log strategy."""
    vary = {"constraint[upright].value[0]": [1.0, 1.05, 1.1]}
    kw = dict(backend="serial", repair=False, audit=False)
    res = sweep.run(EXAMPLES / "cartpole.toml", vary, tmp_path / "shared", **kw)
    own = sweep.run(EXAMPLES / "cartpole.toml", vary, tmp_path / "own", share=False, **kw)
    assert res.ok and own.ok
    assert [r.get("shared", False) for r in res.rows] == [False, True, True]
    assert json.loads((tmp_path / "shared" / "sweep.json").read_text())["solves"]["builds"] == 1
    for r, o in zip(res.rows, own.rows):
        assert abs(r["cost"] - o["cost"]) <= 5e-3 * o["cost"]
        a = json.loads((tmp_path / "shared" / r["dir"] / "motion.json").read_text())
        b = json.loads((tmp_path / "own" / o["dir"] / "motion.json").read_text())
        assert a.keys() == b.keys() and a["scene"] == b["scene"] and a["scene_file"] == b["scene_file"]
        assert a["formulation"] == b["formulation"]
        assert [s["strategy"] for s in a["solve_log"]] == [s["strategy"] for s in b["solve_log"]]
        assert a["objective"] == pytest.approx(r["cost"], rel=1e-12)
    # the third variant started from the second's primal-dual point: fewer iterations than from its motion
    assert res.rows[2]["iterations"] < own.rows[2]["iterations"]


def test_the_structure_key_blanks_parameters_only():
    from spacetime.sweep.shared import parameter_values, structure_key
    from spacetime.io.scene import load_scene

    sc = load_scene(EXAMPLES / "particle.toml")
    slices = {("b", "value"): slice(0, 2), ("fuel", "weight"): slice(2, 3)}
    key = structure_key(sc.raw, "d", slices)
    moved = json.loads(json.dumps(sc.raw))
    sweep.set_value(moved, "constraint[b].value[0]", 3.0)
    sweep.set_value(moved, "objective[fuel].weight", 2.0)
    assert structure_key(moved, "d", slices) == key
    for k, v in (("constraint[a].value[0]", 1.0), ("time.duration", 2.0), ("constraint[b].at", 0.5)):
        other = json.loads(json.dumps(moved))
        sweep.set_value(other, k, v)
        assert structure_key(other, "d", slices) != key, k  # not a parameter of this build
    soft = json.loads(json.dumps(sc.raw))
    sweep.set_value(soft, "constraint[a].weight", 10.0)  # a hard goal made soft: another NLP
    assert structure_key(soft, "d", {**slices, ("a", "weight"): slice(3, 4)}) != structure_key(sc.raw, "d", {
        **slices, ("a", "weight"): slice(3, 4)})
    assert structure_key(sc.raw, "elsewhere", slices) != key
    p = parameter_values(sc.problem, slices, 3)
    assert p.tolist() == [1.0, 0.0, 1.0]
    with pytest.raises(ValueError):
        parameter_values(sc.problem, {("b", "value"): slice(0, 3)}, 3)


def test_only_a_warm_single_solve_on_ipopt_shares_a_build():
    """``shared.shares``: the warm start of a cart-pole variant is a single solve on IPOPT (shared); its cold
    solve is the multi-start, another NLP solver or a compiled solver has a build of its own."""
    from spacetime.io.scene import scene_from_dict, load_scene
    from spacetime.motion import Motion
    from spacetime.run import Overrides, plan
    from spacetime.sweep.shared import shares

    sc = load_scene(EXAMPLES / "cartpole.toml")
    start = Motion.__new__(Motion)  # (only its type is asked for)
    assert shares(plan(sc, Overrides(warm=start)))
    assert not shares(plan(sc))
    for table in ({"name": "sqp"}, {"compile": True}):
        raw = json.loads(json.dumps(sc.raw))
        raw["solver"] = table
        assert not shares(plan(scene_from_dict(raw, EXAMPLES), Overrides(warm=start))), table


def test_a_shared_solve_runs_error_control_as_a_solve_of_its_own_does(tmp_path):
    """On 41 samples the cart-pole's motions do not meet error control's default budget: a variant solved
    on the shared build is refined and re-solved as its own solve would be (the same grid, cost, record)."""
    vary = {"time.samples": [41], "constraint[upright].value[0]": [1.0, 1.05]}
    kw = dict(backend="serial", repair=False, audit=False)
    res = sweep.run(EXAMPLES / "cartpole.toml", vary, tmp_path / "shared", **kw)
    own = sweep.run(EXAMPLES / "cartpole.toml", vary, tmp_path / "own", share=False, **kw)
    assert res.ok and own.ok and res.rows[1].get("shared")
    a = json.loads((tmp_path / "shared" / res.rows[1]["dir"] / "motion.json").read_text())
    b = json.loads((tmp_path / "own" / own.rows[1]["dir"] / "motion.json").read_text())
    assert a["error_control"]["met"] and len(a["times"]) > 41
    assert len(a["times"]) == len(b["times"]) and a["formulation"] == b["formulation"]
    assert a["objective"] == pytest.approx(b["objective"], rel=5e-3)
