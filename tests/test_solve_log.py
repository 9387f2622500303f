"""The solve log (spacetime.solve_log): typed records in the Motion, through motion.json and back, files
written before it mapped onto it, one renderer in the report; the one ranking rule; hints as data."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import pytest

import spacetime as st
from spacetime.hints import KINDS, Hint, paragraph, word
from spacetime.io.report import report_text, solve_log_lines
from spacetime.io.scene import load_scene
from spacetime.motion import Motion
from spacetime.solve_log import Stage, from_legacy, summary
from spacetime.solver.ranking import SAME_COST, best, better

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def cart() -> Motion:
    return st.solve(load_scene(ROOT / "examples" / "cartpole.toml").problem.with_samples(51))


def test_every_solve_of_the_strategy_is_a_record_and_one_is_chosen(cart):
    log = cart.solve_log
    assert log and all(s.strategy == "multistart" for s in log)
    chosen = [s for s in log if s.chosen]
    assert len(chosen) == 1 and chosen[0].cost == cart.objective and chosen[0].samples == len(cart.times)
    assert summary(log)["chosen"] == chosen[0].label == cart.formulation["strategy"]["chosen"]
    assert [f"{s.label}@{s.samples}" for s in log] == cart.formulation["strategy"]["steps"]
    assert all(s.build_s >= 0 and s.seconds >= 0 for s in log)


def test_the_log_goes_through_motion_json_and_back(cart, tmp_path):
    path = cart.save(tmp_path / "motion.json")
    d = json.loads(path.read_text())
    assert isinstance(d["solve_log"], list) and d["solve_log"][0]["strategy"] == "multistart"
    back = Motion.load(path)
    assert back.solve_log == cart.solve_log
    assert solve_log_lines(back) == solve_log_lines(cart)
    d["solve_log"][0] = "a line"
    (tmp_path / "bad.json").write_text(json.dumps(d))
    with pytest.raises(st.SpacetimeError, match="solve_log"):
        Motion.load(tmp_path / "bad.json")


def test_a_file_from_before_the_log_is_mapped_onto_it(cart, tmp_path):
    d = cart.to_dict()
    log = d.pop("solve_log")
    chosen = next(s["label"] for s in log if s["chosen"])
    d["strategy"] = {"name": "multistart", "chosen": chosen, "grids": [], "iterations": 0, "total_s": 0.0,
                     "solves": [{"candidate": s["label"], "samples": s["samples"], "status": s["status"],
                                 "objective": s["cost"], "iterations": s["iterations"], "wall_s": s["seconds"],
                                 "build_s": s["build_s"], **({"check": s["note"]} if s["note"] else {})}
                                for s in log]}
    (tmp_path / "old.json").write_text(json.dumps(d))
    old = Motion.load(tmp_path / "old.json")
    assert "strategy" not in old.extra
    assert [(s.label, s.samples, s.cost, s.chosen) for s in old.solve_log] == \
        [(s.label, s.samples, s.cost, s.chosen) for s in cart.solve_log]
    assert solve_log_lines(old) == solve_log_lines(cart)
    # the other three tables
    legacy = from_legacy({
        "continuation": {"stages": [{"samples": 26, "unknowns": 50, "status": "optimal", "iterations": 3,
                                     "objective": 1.0, "wall_s": 0.1, "build_s": 0.2, "retried": True,
                                     "basis": {"type": "samples"}}]},
        "adaptive": {"rounds": [{"round": 0, "coefficients": 9, "status": "optimal", "objective": 2.0,
                                 "iterations": 4, "added": 3}]},
        "through": {"basis": {"type": "wavelet"}, "chosen": "default",
                    "default": {"status": "optimal", "objective": 0.5},
                    "stages": [{"basis": {"type": "wavelet"}, "samples": 41, "status": "optimal", "objective": 0.7,
                                "iterations": 5}]}})
    assert [s.strategy for s in legacy] == ["through", "continuation", "adaptive"]
    assert legacy[1].note and legacy[1].unknowns == 50 and legacy[2].details["added"] == 3
    assert not legacy[0].chosen and summary(legacy)["through"]["kept"] == "default"
    (tmp_path / "broken.json").write_text(json.dumps(dict(cart.to_dict(), solve_log=None, strategy="garbage")))
    assert Motion.load(tmp_path / "broken.json").solve_log == []  # an unreadable old table is left out


def test_the_report_words_each_strategy_from_the_log(cart):
    line = next(x for x in report_text(cart).splitlines() if x.startswith("multistart"))
    c = next(s for s in cart.solve_log if s.chosen)
    assert f"chose '{c.label}'" in line and f"{c.label}@{c.samples}: {c.cost:.6g}" in line
    route = [Stage("through", "route", 41, "optimal", 3.0, 10, 0.1, basis={"type": "wavelet"}),
             Stage("through", "answer", 41, "optimal", 2.0, 5, 0.1, basis={"type": "samples"}, chosen=True),
             Stage("single", "linear", 41, "optimal", 2.5, 7, 0.1, chosen=True)]
    m = replace(cart, solve_log=route)
    th = next(x for x in report_text(m).splitlines() if x.startswith("through"))
    assert "wavelet 3 (10 it, optimal) -> samples 2 (5 it, optimal)" in th and "without it 2.5" in th
    assert "kept this route" in th and summary(route)["name"] == "single"


def test_one_ranking_rule(cart):
    fail = replace(cart, status="infeasible", max_violation=1e-3)
    worse_fail = replace(fail, max_violation=1e-2, objective=cart.objective - 1)
    assert better(cart, fail) and not better(fail, cart) and better(fail, None)
    assert better(fail, worse_fail) and not better(worse_fail, fail)  # between failures: the violation first
    lower = replace(cart, objective=cart.objective - 1.0)
    same = replace(cart, objective=cart.objective * (1 - SAME_COST / 10))
    assert better(lower, cart) and not better(cart, lower) and not better(same, cart)  # ties keep the incumbent
    assert best([("a", cart), ("b", same), ("c", fail)]) == ("a", cart)


def test_hints_are_data_worded_in_one_place():
    assert set(KINDS) >= {"overdetermined", "still_violated", "force_limit_active", "weak_newton"}
    h = Hint("force_limit_active", {"term": "thrust limit", "percent": 80.0, "spans": [[0.0, 0.5]]})
    assert Hint.from_dict(h.to_dict()) == h
    assert word(h).startswith("the limit 'thrust limit' is active on 80% of its samples (t = 0..0.5 s)")
    assert paragraph([h, Hint("dynamics_violated")]).startswith("The limit") and paragraph([]) == ""
