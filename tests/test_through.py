"""Solving through a reduced basis (solver/through.py): the route's two stages, the better motion kept."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

import spacetime as st
from spacetime.cli import app
from spacetime.errors import SceneError
from spacetime.hops import repeat_hops
from spacetime.io.report import report_text
from spacetime.io.scene import load_scene
from spacetime.solver.ranking import SAME_COST
from spacetime.solver.through import keep_better, solve_through, through_basis

ROOT = Path(__file__).resolve().parents[1]
JUMP = ROOT / "examples" / "luxo-jump.toml"


def _route(m):
    """The route's records in ``m.solve_log`` as (first, second) tables {basis, samples, status, objective,
    iterations, chosen}."""
    return [{"basis": s.basis, "samples": s.samples, "status": s.status, "objective": s.cost,
             "iterations": s.iterations, "chosen": s.chosen} for s in m.solve_log if s.strategy == "through"]


def test_the_route_through_the_wavelet_reaches_a_samples_optimum_from_its_motion():
    # One hop of the generated hops scene on 41 samples: the first stage solves in the phase-knot wavelet
    # (weak Newtonian rows), the second on the samples warm from its motion, Newton on every sample.
    p = repeat_hops(load_scene(JUMP).problem.with_samples(41), 1)
    m = solve_through(p, st.SolverOptions(), "wavelet")
    first, second = _route(m)
    assert first["basis"] == {"type": "wavelet", "phase_knots": True, "coarse": 2} and first["samples"] == p.n
    assert first["status"] == "optimal"
    assert second["basis"] == {"type": "samples"} and second["status"] == "optimal"
    assert m.ok and m.objective == second["objective"] and m.max_violation <= 1e-6  # a KKT point on the samples
    assert np.array_equal(m.times, p.times) and m.formulation["basis"]["q"] == {"type": "samples"}
    assert "pointwise_newton_residual" not in (m.basis or {})  # the answer is on the samples
    assert second["chosen"] and not first["chosen"] and [s.label for s in m.solve_log] == ["route", "answer"]


def test_solve_through_keeps_the_better_of_the_route_and_the_plain_solve():
    # The shipped jump on 41 samples through the wavelet. Which optimum each candidate reaches is not the
    # point (the route and the default strategy both end on the jump's local optima, close together): the
    # kept motion is never worse than either, it is the one the record names, the candidate without the
    # route is the default strategy's solve itself, and the report line says which was kept.
    # (41 samples as posed, ``tolerance=False``: the route's choice on one grid, not error control's refinement)
    p = load_scene(JUMP).problem.with_samples(41)
    m = st.solve(p, through="wavelet", tolerance=False)
    first, route = _route(m)
    plain = [s for s in m.solve_log if s.strategy not in ("through",) and s.chosen]
    assert len(plain) == 1
    default = {"status": plain[0].status, "objective": plain[0].cost}
    th = {"chosen": "through" if route["chosen"] else "default"}
    assert th["chosen"] == m.formulation["strategy"]["through"]["kept"]
    assert m.ok and default["status"] == "optimal"
    tie = SAME_COST * max(1.0, abs(m.objective))
    assert m.objective <= default["objective"] + tie
    assert route["status"] != "optimal" or m.objective <= route["objective"] + tie
    kept = route if th["chosen"] == "through" else default
    assert m.objective == kept["objective"] and m.status == kept["status"]
    if th["chosen"] == "through":  # strictly lower: a tie keeps the solve without the route
        assert route["objective"] < default["objective"] - SAME_COST * max(1.0, abs(default["objective"]))
    else:
        assert m.formulation["strategy"]["name"] == "multistart" and m.formulation["strategy"]["through"]["kept"] == "default"
    # the candidate without the route is the default strategy's solve, bit for bit, after the route's solves
    assert st.solve(p, tolerance=False).objective == default["objective"]
    line = [x for x in report_text(m).splitlines() if x.startswith("through")]
    assert line and f"wavelet {first['objective']:.6g}" in line[0]
    assert f"without it {default['objective']:.6g}" in line[0]
    assert ("kept this route" if th["chosen"] == "through" else "kept the solve without it") in line[0]


def test_keep_better_prefers_optimal_then_lower_cost_and_keeps_ties_plain():
    p = load_scene(ROOT / "examples" / "particle.toml").problem
    base = st.solve(p)
    lower = replace(base, objective=base.objective - 1.0)
    assert keep_better(lower, base) is lower
    tie = replace(base)
    assert keep_better(tie, base) is base
    failed = replace(base, status="iteration_limit", objective=base.objective - 10.0)
    assert keep_better(failed, base) is base


def test_the_route_through_the_bspline_takes_the_wavelets_space():
    # luxo-jump.toml on 41 samples: the bspline with as many control points as the wavelet has functions (and
    # phase knots) solves, and warm from it the samples basis reaches an optimum on the samples
    p = load_scene(JUMP).problem.with_samples(41)
    assert through_basis("bspline", p) == st.Basis("bspline", control_points=st.Basis("wavelet").size(41),
                                                   phase_knots=True)
    m = solve_through(p, st.SolverOptions(), "bspline")
    first, second = _route(m)
    assert first["basis"]["control_points"] == st.Basis("wavelet").size(41) and first["status"] == "optimal"
    assert second["basis"] == {"type": "samples"} and second["status"] == "optimal"
    assert m.ok and m.objective == second["objective"] and m.max_violation <= 1e-6


def test_through_names_a_reduced_basis(tmp_path):
    p = load_scene(JUMP).problem
    assert through_basis("wavelet", p) == st.Basis("wavelet", phase_knots=True)
    with pytest.raises(ValueError, match="through must be one of wavelet, bspline"):
        through_basis("samples", p)
    with pytest.raises(ValueError, match="not the samples basis"):
        through_basis(st.Basis(), p)
    scene = tmp_path / "s.toml"
    scene.write_text(JUMP.read_text().replace('model = "luxo.xml"', f'model = "{ROOT / "examples" / "luxo.xml"}"')
                     + '\n[solver]\nthrough = "samples"\n')
    with pytest.raises(SceneError, match="solver.through") as e:
        load_scene(scene)
    assert '"wavelet" or "bspline"' in str(e.value)
    ok = tmp_path / "ok.toml"
    ok.write_text(scene.read_text().replace('through = "samples"', 'through = "wavelet"'))
    assert load_scene(ok).strategy["through"] == "wavelet"
    r = CliRunner().invoke(app, ["solve", str(JUMP), "--through", "samples", "-q", "--out", str(tmp_path / "o")])
    assert r.exit_code == 2 and "--through" in r.output and not (tmp_path / "o").exists()
