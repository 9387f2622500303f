"""Solving through a reduced basis (solver/through.py): the route's two stages, the better motion kept."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import pytest
from typer.testing import CliRunner

import spacetime as st
from spacetime.cli import app
from spacetime.errors import SceneError
from spacetime.hops import repeat_hops
from spacetime.io.report import report_text
from spacetime.io.scene import load_scene
from spacetime.solver.through import keep_better, solve_through, through_basis

ROOT = Path(__file__).resolve().parents[1]
JUMP = ROOT / "examples" / "luxo-jump.toml"


def test_the_route_through_the_wavelet_reaches_a_samples_optimum_from_its_motion():
    # One hop of the generated hops scene on 41 samples: the phase-knot wavelet's weak-Newton optimum is
    # 2.375687; warm from its motion the samples basis reaches 2.191179, the default strategy's optimum of the
    # jump, where a single samples solve from the line ends on 2.390919 (docs/benchmarks.md).
    p = repeat_hops(load_scene(JUMP).problem.with_samples(41), 1)
    m = solve_through(p, st.SolverOptions(), "wavelet")
    first, second = m.extra["through"]["stages"]
    assert first["basis"] == {"type": "wavelet", "phase_knots": True, "coarse": 2}
    assert first["status"] == "optimal" and first["objective"] == pytest.approx(2.375687, rel=1e-4)
    assert second["basis"] == {"type": "samples"} and second["status"] == "optimal"
    assert m.ok and m.objective == pytest.approx(2.191179, rel=1e-5)
    assert second["iterations"] < first["iterations"]  # warm: it starts next to an optimum
    assert "pointwise_newton_residual" not in m.extra.get("basis", {})  # the answer is on the samples
    single = st.solve(p, continuation=False, multistart=False)
    assert m.objective < single.objective - 0.1


def test_solve_through_keeps_the_better_of_the_route_and_the_plain_solve():
    # The shipped jump on 41 samples: the route ends on 7.407566 there, the default strategy on 2.191179,
    # and solve(through=...) returns the default's motion, saying so.
    p = load_scene(JUMP).problem.with_samples(41)
    m = st.solve(p, through="wavelet")
    th = m.extra["through"]
    assert th["chosen"] == "default" and m.extra["strategy"]["name"] == "multistart"
    assert m.objective == pytest.approx(2.191179, rel=1e-5) and th["default"]["objective"] == m.objective
    assert th["stages"][1]["objective"] > m.objective + 1.0
    line = [x for x in report_text(m).splitlines() if x.startswith("through")]
    assert line and "wavelet 2.5" in line[0] and "kept the solve without it" in line[0]


def test_keep_better_prefers_optimal_then_lower_cost_and_keeps_ties_plain():
    p = load_scene(ROOT / "examples" / "particle.toml").problem
    base = st.solve(p)
    route = replace(base, extra={"through": {"basis": {"type": "wavelet"}, "stages": []}})
    lower = replace(route, objective=base.objective - 1.0, extra=dict(route.extra))
    assert keep_better(lower, base) is lower and lower.extra["through"]["chosen"] == "through"
    tie = replace(route, extra=dict(route.extra))
    assert keep_better(tie, base) is base and base.extra["through"]["chosen"] == "default"
    failed = replace(route, status="iteration_limit", objective=base.objective - 10.0, extra=dict(route.extra))
    assert keep_better(failed, replace(base, extra={})).extra["through"]["chosen"] == "default"


def test_the_route_through_the_bspline_takes_the_wavelets_space():
    # luxo-jump.toml on 41 samples: the bspline with the wavelet's functions (and phase knots) reaches 2.399936,
    # and warm from it the samples basis the default strategy's 2.191179 (a single solve from the line: 2.287453)
    p = load_scene(JUMP).problem.with_samples(41)
    assert through_basis("bspline", p) == st.Basis("bspline", control_points=st.Basis("wavelet").size(41),
                                                   phase_knots=True)
    m = solve_through(p, st.SolverOptions(), "bspline")
    first, second = m.extra["through"]["stages"]
    assert first["basis"]["control_points"] == st.Basis("wavelet").size(41) and first["status"] == "optimal"
    assert m.ok and m.objective == pytest.approx(2.191179, rel=1e-5) and second["iterations"] < 150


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
