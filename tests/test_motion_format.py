"""motion.json (``spacetime.motion/2``): motion/1 files written by an earlier Spacetime still load into the
typed sections, and every key a solve writes is documented in docs/motion-format.md."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

import spacetime as st
from spacetime.io.report import report_text
import tomllib

from spacetime.io.scene import attach_scene, load_scene, scene_from_dict
from spacetime.motion import FORMAT, Motion
from spacetime.sections import Articulated, Contact, Diagnosis, Provenance

ROOT = Path(__file__).resolve().parents[1]
DATA = Path(__file__).resolve().parent / "data"
EXAMPLES = ROOT / "examples"
DOC = ROOT / "docs" / "motion-format.md"

# Tables whose keys are names (of force channels, bodies, terms, contacts, options, variables), written
# ``<name>`` in the documentation; and the subtrees documented elsewhere: the scene (docs/scenes.md) and the
# strategies' own records (the hints' numbers by kind, a solve's basis and details).
NAMED = {"forces", "bodies", "objective_terms", "articulated.contacts", "active_bounds", "diagnosis.violated",
         "diagnosis.active", "formulation.solver_options", "provenance.threads.env"}
ELSEWHERE = {"scene", "hints", "basis.q", "basis.forces", "solve_log[].basis", "solve_log[].details",
             "formulation.basis.q", "formulation.basis.forces"}


def key_paths(v, path: str = "") -> set[str]:
    """Every key of a JSON table, nested, as dotted paths (``a.b``, list elements ``a[].b``, a table of
    names ``a.<name>.b``)."""
    out = set()
    if isinstance(v, dict):
        for k, x in v.items():
            if path in NAMED:
                k = "<name>"
            p = f"{path}.{k}" if path else k
            out.add(p)
            if p not in ELSEWHERE:
                out |= key_paths(x, p)
    elif isinstance(v, list):
        for x in v:
            if isinstance(x, (dict, list)):
                out |= key_paths(x, path + "[]")
    return out


def documented() -> set[str]:
    """The keys the first column of docs/motion-format.md's tables names (each in backquotes)."""
    keys = set()
    for line in DOC.read_text().splitlines():
        if line.startswith("|") and not line.startswith("|---"):
            keys |= set(re.findall(r"`([^`]+)`", line.split("|")[1]))
    return keys


def _v1(name: str) -> Motion:
    return Motion.load(DATA / f"motion1-{name}.json")


def test_motion1_files_load_into_the_typed_sections():
    m = _v1("cartpole")
    raw = json.loads((DATA / "motion1-cartpole.json").read_text())
    assert raw["format"] == "spacetime.motion/1" and m.ok
    a = m.articulated
    assert isinstance(a, Articulated) and a.model == raw["model"] == "cartpole.xml"
    assert a.velocity_dofs == raw["velocity_dofs"] and a.contacts == {}
    assert np.array_equal(a.com, np.asarray(raw["com"], float))
    G = np.asarray([[np.nan if x is None else x for x in r] for r in raw["generalized_forces"]], float)
    assert np.array_equal(a.generalized_forces, G, equal_nan=True)
    assert isinstance(m.provenance, Provenance) and m.provenance.casadi == raw["provenance"]["casadi"]
    assert m.provenance.threads == raw["provenance"]["threads"]
    assert m.formulation == raw["formulation"] and m.scene_file == raw["scene_file"]
    # the multistart's own table of a motion/1 file is read into the solve log, one record per solve
    assert "strategy" not in m.extra
    assert [(r.label, r.samples) for r in m.solve_log] == [(x["candidate"], x["samples"])
                                                           for x in raw["strategy"]["solves"]]
    assert [r.label for r in m.solve_log if r.chosen] == [raw["strategy"]["chosen"]]
    # the model is found next to the scene file, or in a given folder
    assert m.model_path(EXAMPLES) == EXAMPLES / "cartpole.xml"
    assert m.model_path() == (Path(raw["scene_file"]).parent / "cartpole.xml").resolve()


def test_a_motion1_contact_figure_and_a_failed_solve_load_too():
    luxo = _v1("luxo-jump-41")
    raw = json.loads((DATA / "motion1-luxo-jump-41.json").read_text())
    assert set(luxo.contacts) == set(raw["contacts"]) and len(luxo.contacts) == 4
    for name, c in luxo.contacts.items():
        assert isinstance(c, Contact) and c.body == raw["contacts"][name]["body"]
        assert c.point.shape == c.force.shape == (len(luxo.times), 3)
        assert np.isnan(c.force[0]).all() and np.isnan(c.force[-1]).all()  # the ends carry no force
    failed = _v1("cartpole-iteration-limit")
    raw = json.loads((DATA / "motion1-cartpole-iteration-limit.json").read_text())
    assert failed.status == "iteration_limit" and isinstance(failed.diagnosis, Diagnosis)
    assert failed.hint == raw["hint"] == raw["diagnosis"]["hint"] and failed.active_bounds == raw["active_bounds"]
    assert failed.diagnosis.violated == raw["diagnosis"]["violated"]
    assert failed.diagnosis.return_status == raw["diagnosis"]["return_status"] == "Maximum_Iterations_Exceeded"


@pytest.mark.parametrize("name", ["cartpole", "luxo-jump-41", "cartpole-iteration-limit"])
def test_a_motion1_file_is_rewritten_as_motion2_with_the_same_content(name, tmp_path):
    m = _v1(name)
    m.save(tmp_path / "motion.json")
    d = json.loads((tmp_path / "motion.json").read_text())
    raw = json.loads((DATA / f"motion1-{name}.json").read_text())
    assert d["format"] == FORMAT == "spacetime.motion/2"
    for key in ("times", "q", "forces", "bodies", "objective", "violations", "solver", "scene", "scene_file",
                "provenance", "formulation", "hint", "active_bounds"):
        assert d.get(key) == raw.get(key), key
    assert "strategy" not in d
    assert len(d.get("solve_log", [])) == len(raw.get("strategy", {}).get("solves", []))
    for key in ("model", "velocity_dofs", "generalized_forces", "com", "contacts"):
        assert d["articulated"][key] == raw[key], key
        assert key not in d
    if "diagnosis" in raw:
        assert {**d["diagnosis"], "status": d["status"], "hint": d["hint"]} == raw["diagnosis"]
    again = Motion.load(tmp_path / "motion.json")
    assert again.to_dict() == d


@pytest.mark.parametrize("name", ["cartpole", "luxo-jump-41"])
def test_the_report_of_a_motion1_file_reads_as_the_report_written_with_it(name):
    """The report of a motion/1 file (with its model found) is the report.txt written with it, but for the
    measured build and solve times."""
    m = _v1(name)
    m.scene_file = str(EXAMPLES / Path(m.scene_file).name)
    old = (DATA / f"motion1-{name}-report.txt").read_text().splitlines()
    new = report_text(m, f"examples/{Path(m.scene_file).name}").splitlines()
    assert [ln for ln in new if not ln.startswith("time ")] == [ln for ln in old if not ln.startswith("time ")]


def _particle_free_bspline() -> Motion:
    text = (EXAMPLES / "particle.toml").read_text().replace("duration = 1.0", "duration = {min = 0.8, max = 1.5}")
    text = text.replace("samples = 101", "samples = 41\n\n[basis]\ntype = \"bspline\"\ncontrol_points = 12")
    sc = scene_from_dict(tomllib.loads(text), EXAMPLES)
    return st.solve(sc.problem, sc.solver, **sc.strategy)


def _written(tmp_path) -> dict[str, dict]:
    from dataclasses import replace

    out = {}
    sc = load_scene(EXAMPLES / "particle.toml")
    out["particle"] = st.solve(sc.problem, sc.solver, **sc.strategy)
    attach_scene(out["particle"], sc.raw, sc.path)
    sc = load_scene(EXAMPLES / "cartpole.toml")
    out["cartpole"] = st.solve(sc.problem.with_samples(21), sc.solver)
    attach_scene(out["cartpole"], sc.raw, sc.path)
    out["cartpole, stopped"] = st.solve(sc.problem.with_samples(21), replace(sc.solver, max_iter=3),
                                        keep_best=True, multistart=False)
    out["particle, free time, bspline"] = _particle_free_bspline()
    out["luxo-jump (contacts)"] = _v1("luxo-jump-41")
    from test_free_switch_times import _scene

    out["ball hop (free contact times)"] = st.solve(load_scene(_scene(tmp_path, samples=41)).problem)
    files = {}
    for name, m in out.items():
        path = m.save(tmp_path / f"{len(files)}.json")
        files[name] = json.loads(Path(path).read_text())
    return files


def test_every_key_motion_json_writes_is_documented(tmp_path):
    files = _written(tmp_path)
    assert "diagnosis" in files["cartpole, stopped"] and "articulated" in files["cartpole"]
    assert "basis" in files["particle, free time, bspline"] and "free_duration" in files["particle, free time, bspline"]
    assert files["luxo-jump (contacts)"]["articulated"]["contacts"]
    assert files["ball hop (free contact times)"]["switch_times"]
    docs = documented()
    missing = {name: sorted(key_paths(d) - docs) for name, d in files.items()}
    assert not any(missing.values()), f"keys written but not in docs/motion-format.md: {missing}"


def test_the_documentation_names_no_key_a_motion_cannot_have():
    """Every documented key path is one the format has (no stale rows): its top-level key is a Motion's."""
    tops = {k.split(".")[0].split("[")[0] for k in documented()}
    known = set(Motion.from_dict(json.loads((DATA / "motion1-luxo-jump-41.json").read_text())).to_dict()) | {
        "diagnosis", "active_bounds", "hint", "basis", "free_duration", "error_control", "switch_times",
        "velocities", "accelerations"} | ELSEWHERE  # (the last two: a collocation motion's states)
    assert tops <= known, tops - known


def test_a_motion_prints_as_a_short_summary():
    m = _v1("cartpole")
    assert repr(m) == f"Motion(cartpole: 101 samples over 2 s, cost {m.objective:.6g}, optimal)"
    html = m._repr_html_()
    assert html.startswith("<table>") and "cartpole" in html and "optimal" in html and "101 over 2 s" in html


def test_extra_holds_third_party_keys_only():
    """``Motion.extra`` is a plain table written at the top level of motion.json and read back from the keys
    the format does not know; a key Motion writes itself, or a motion/1 name, is refused with its field."""
    m = _v1("cartpole")
    m.extra["my_tool"] = {"score": 0.5, "tags": ["a"]}
    d = m.to_dict()
    assert d["my_tool"] == {"score": 0.5, "tags": ["a"]}
    again = Motion.from_dict(json.loads(json.dumps(d)))
    assert again.extra == {"my_tool": {"score": 0.5, "tags": ["a"]}} and again.to_dict() == d
    for key, field in (("model", "articulated.model"), ("duration", "free_duration"), ("hints", "hints"),
                       ("error_control", "error_control"), ("q", "q")):
        with pytest.raises(ValueError, match=re.escape(f"Motion.{field}")):
            Motion(**{**m.__dict__, "extra": {key: 1}})
    m.extra["model"] = "elsewhere.xml"
    with pytest.raises(ValueError, match=r"articulated\.model"):
        m.to_dict()


def test_hints_and_error_control_are_typed_and_round_trip(tmp_path):
    from spacetime.hints import Hint
    from spacetime.sections import ErrorControlLog

    m = _v1("cartpole-iteration-limit")
    assert m.hints == []  # motion/1 kept the words only; the report prints them
    m.hints = [Hint("iteration_limit", {"iterations": 3}), Hint("some_future_kind", {"x": 1})]
    m.error_control = ErrorControlLog(0.01, False, "round limit: 1 refinements",
                                      [{"samples": 21, "status": "optimal", "objective": 1.0, "error_sum": 0.2,
                                        "exceeding": 2, "largest": 0.1, "seconds": 0.4,
                                        "worst": {"t0": 0.5, "t1": 0.6, "error": 0.1, "dof": "pole",
                                                  "step": 0.1, "contact": False}}],
                                      {"samples": 21, "refine": [{"during": [0.1, 0.2], "factor": 2}], "n": 23}, 0.5)
    again = Motion.load(m.save(tmp_path / "motion.json"))
    assert again.hints == m.hints and again.error_control == m.error_control and again.extra == {}
    d = json.loads((tmp_path / "motion.json").read_text())
    assert d["hints"][0] == {"kind": "iteration_limit", "iterations": 3} and d["error_control"]["met"] is False
    assert not key_paths(d) - documented(), key_paths(d) - documented()
    # a hint kind this version cannot word: the report prints the words the file carries
    assert report_text(again).rstrip().endswith(f"next thing to try: {m.hint}")
    assert "error control  tolerance 0.01" in report_text(again) and "NOT met -- round limit" in report_text(again)
    d["error_control"]["met"] = "no"
    with pytest.raises(ValueError, match=r"error_control\.met"):
        Motion.from_dict(d)
    d["error_control"]["met"] = False
    d["hints"] = [{"iterations": 3}]
    with pytest.raises(ValueError, match=r"hints\[0\]\.kind"):
        Motion.from_dict(d)
