"""Reduced bases (bspline, wavelet) on refined (non-uniform) grids: the functions live in time, weak rows are
time integrals, the stage derivatives take the steps per stage, and the particle's optimum is the samples
basis's on the same grid."""

from __future__ import annotations

from pathlib import Path

import casadi as ca
import numpy as np
import pytest
from scipy.interpolate import BSpline

import spacetime as st
from spacetime.io.scene import load_scene
from spacetime.problem import Refine
from spacetime.transcription import transcribe
from spacetime.transcription.basis import DEGREE, clamped_knots, finest_space, weak_test

EX = Path(__file__).resolve().parents[1] / "examples"
M, T, G = 1.0, 1.0, np.array([0.0, -9.81])
A, B = np.array([0.0, 0.0]), np.array([1.0, 0.0])
E_STAR = M**2 * (12 * np.sum((B - A) ** 2) / T**3 + np.sum(G**2) * T)  # 108.2361, the continuous optimum
REFINES = [(Refine(0.3, 0.6, 4),), (Refine(0.0, 0.1, 8), Refine(0.9, 1.0, 8))]


def rest_to_rest(n: int, refine=(), bq=st.Basis(), bu=st.Basis()) -> st.Problem:
    p = st.Problem(st.Particle(mass=M, dim=2, gravity=G), duration=T, samples=n, refine=refine)
    p.add(st.Position(A).at_start(), st.Position(B).at_end(), st.Velocity((0, 0)).at_start(), st.Velocity((0, 0)).at_end())
    p.minimize(st.Effort("jet"))
    return p.with_basis(bq, bu)


@pytest.mark.parametrize("refine", REFINES)
@pytest.mark.parametrize("bq,bu", [(st.Basis("bspline"), st.Basis()), (st.Basis("wavelet"), st.Basis()),
                                   (st.Basis("bspline"), st.Basis("derived")), (st.Basis("wavelet"), st.Basis("derived")),
                                   (st.Basis("bspline"), st.Basis("bspline")), (st.Basis("wavelet"), st.Basis("wavelet"))])
def test_reduced_bases_reach_the_samples_optimum_on_a_refined_grid(refine, bq, bu):
    """The jet particle on 41 base samples refined: in a reduced basis (a subspace of the samples basis'
    motions) the optimum is the samples basis's up to far less than the grid's own error against the
    continuous optimum E* (measured: at most 9.2e-5 above it, where the grid is 0.20 and 1.45 below E*;
    positions within 1.5e-5). 1 % of the discretization error leaves room for the basis' own error and
    still fails a basis sampled on the wrong times (derived forces with the uniform rows were 12 to 20 off)."""
    samples = st.solve(rest_to_rest(41, refine), continuation=False, multistart=False)
    m = st.solve(rest_to_rest(41, refine, bq, bu), continuation=False, multistart=False)
    assert samples.ok and m.ok, (samples.status, m.status)
    assert np.allclose(m.times, samples.times) and len(m.times) > 41
    err = abs(samples.objective - E_STAR)
    assert m.objective >= samples.objective - 1e-7 * err  # a subspace: never below (up to the tolerance)
    assert m.objective - samples.objective < 0.01 * err, (m.objective, samples.objective, E_STAR)
    assert abs(m.objective - E_STAR) < 1.01 * err
    # and it moves like the samples basis's optimum, sample by sample
    assert np.abs(m.q - samples.q).max() < 1e-4


def test_a_refined_grid_and_its_base_grid_have_one_basis():
    """Knots uniform in time: the refinement adds samples, not coefficients (the default sizes are the base
    grid's), so a base-grid solution is exactly a point of the refined grid's basis."""
    for b in (st.Basis("bspline"), st.Basis("wavelet"), st.Basis("bspline", control_points=9)):
        base, ref = transcribe(rest_to_rest(41, (), b)), transcribe(rest_to_rest(41, REFINES[0], b))
        assert base.basis_q.size == ref.basis_q.size and ref.n > base.n
        on_base = np.isin(np.round(ref.times, 12), np.round(base.times, 12))
        assert on_base.sum() == base.n
        # the same functions: the refined grid's rows at the base samples are the base grid's operator
        assert np.abs(ref.basis_q.matrix[on_base].toarray() - base.basis_q.matrix.toarray()).max() < 1e-12


def _exact_means(knots: np.ndarray, f) -> tuple[np.ndarray, np.ndarray]:
    """int B_k f / int B_k over [0, 1] for each B-spline of ``knots`` (a dense trapezoid: exact to 1e-10)."""
    s = np.linspace(0.0, 1.0, 400001)
    D = BSpline.design_matrix(s, knots, DEGREE).toarray()
    w = np.full(len(s), s[1]); w[[0, -1]] *= 0.5
    return (D * (w * f(s))[:, None]).sum(0) / (D * w[:, None]).sum(0), D


def _value_row_errors(n: int, weighted: bool = True):
    """Weak value rows of r(t) = t on n base samples (0.2-0.4 s refined 4x, 0.6-0.7 s 8x) against the exact
    means int B t / int B over each test B-spline (7 cubic B-splines), and the transcription."""
    p = rest_to_rest(n, (Refine(0.2, 0.4, 4), Refine(0.6, 0.7, 8)), st.Basis("bspline", control_points=7))
    tr = transcribe(p)
    S = finest_space(tr.basis_q, tr.n, times=tr.times)
    samples = np.arange(tr.n)
    wt = weak_test(S, samples, weights=tr.weights(samples) if weighted else None)
    assert wt.matrix.shape[1] == 7
    exact, _ = _exact_means(clamped_knots(7 - DEGREE), lambda s: s * T)
    return np.abs(tr.times @ wt.matrix - exact).max(), wt, tr, S


def test_weak_rows_are_time_integrals_on_a_refined_grid():
    """A weak kinematic row on a refined grid: a constant residual's row is that constant (the tests sum to
    1), and the residual r(t) = t gives the mean of t over the test B-spline, int B t / int B, to the
    quadrature's second order (measured 5.5e-3 on 21 base samples, 1.4e-3 on 41: 3.9x for half the step);
    as means over samples (the uniform grid's rows) the refined stretches pull the rows their way and the
    error does not shrink (measured 6.2e-2 and 5.6e-2)."""
    e21, _, _, _ = _value_row_errors(21)
    e41, wt, tr, S = _value_row_errors(41)
    assert np.allclose(np.ones(tr.n) @ wt.matrix, 1.0, atol=1e-14)
    assert e41 < 3e-3 and e21 / e41 > 3, (e21, e41)
    assert _value_row_errors(41, weighted=False)[0] > 10 * e41
    # differences (a rate on each interval [i - 1, i]): a constant rate v0 gives h v0, exactly
    v0, d = 0.7, np.arange(1, tr.n)
    wd = weak_test(S, d, differences=True, weights=tr.h / tr.steps[d - 1])
    assert np.allclose((v0 * tr.steps[d - 1]) @ wd.matrix, tr.h * v0, rtol=1e-12)


def test_weak_newtonian_rows_are_time_integrals_on_a_refined_grid():
    """Forces in a bspline basis on a refined grid: with the force u(t) = -t (exactly a cubic spline:
    coefficients -T x the Greville abscissae) and the particle at rest in zero gravity, every weak
    Newtonian row is h^2 times the mean of t over its force B-spline (time integrals), to quadrature accuracy."""
    b = st.Basis("bspline", control_points=8)
    p = st.Problem(st.Particle(mass=M, dim=2, gravity=[0.0, 0.0]), duration=T, samples=21,
                   refine=(Refine(0.25, 0.45, 5),))
    p.add(st.Position([0.0, 0.0]).at_start())
    p = p.with_basis(st.Basis(), b)
    tr = transcribe(p)
    nlp = tr.nlp()
    rows = np.flatnonzero(nlp["g_term"] == "dynamics")
    assert len(rows) == 16  # 8 tests x 2 components
    x = np.zeros(tr.nw)
    x[tr.u_idx[:, 0]] = -tr.basis_u.centers * T
    _, U = tr.values(x)
    assert np.allclose(U[:, 0], -tr.times[1:-1], atol=1e-12)
    g = np.asarray(ca.Function("g", [tr.w], [nlp["g"]])(x)).ravel()[rows].reshape(-1, 2)
    assert np.abs(g[:, 1]).max() < 1e-15  # no force, no motion, no gravity in y
    g = g[:, 0]
    exact, _ = _exact_means(clamped_knots(8 - DEGREE), lambda s: s * T)
    # the forces live on the interior samples only: the B-splines next to the ends lose part of their
    # support there, so the tests away from the ends (measured error 4.3e-4 at most; as means over samples,
    # without the quadrature weights, 6.7e-2)
    inner = slice(2, -2)
    err = np.abs(g[inner] / tr.h**2 - exact[inner]).max()
    Bu = tr.basis_u.matrix.toarray()
    per_sample = (tr.times[1:-1] @ Bu) / Bu.sum(0)
    assert err < 1e-3 and np.abs(per_sample[inner] - exact[inner]).max() > 10 * err, (err, per_sample - exact)


def _luxo(bq, bu) -> st.Problem:
    p = load_scene(EX / "luxo-jump.toml").problem
    return p.replaced(samples=41, refine=(Refine(0.35, 0.65, 3),)).with_basis(bq, bu)


@pytest.mark.parametrize("bq,bu", [
    (st.Basis("bspline", control_points=21, phase_knots=True), st.Basis()),
    (st.Basis("wavelet", phase_knots=True), st.Basis()),
    (st.Basis("bspline", control_points=21, phase_knots=True), st.Basis("bspline", control_points=21, phase_knots=True)),
    (st.Basis("wavelet", phase_knots=True), st.Basis("wavelet", phase_knots=True)),
])
def test_stage_derivatives_in_reduced_bases_on_a_refined_grid_are_casadis(bq, bu):
    """The Luxo on a refined grid in reduced bases: the stage-by-stage Jacobian and Hessian (the steps as
    per-stage parameters, mapped through the basis operators; weak Newtonian rows for reduced forces) equal
    CasADi's derivatives of the whole NLP."""
    from test_stagewise import _max_errors

    tr = transcribe(_luxo(bq, bu))
    assert not tr.uniform and not tr.basis_q.is_identity
    fns = tr.stagewise_derivatives()
    assert fns is not None
    ej, eh, _ = _max_errors(tr, fns)
    assert ej < 1e-10 and eh < 1e-10, (ej, eh)


def test_continuation_and_adaptive_refinement_in_reduced_bases_on_a_refined_grid():
    """Continuation's ladder from a refined grid in a reduced basis: a quarter of the functions on the base
    grid, the basis on the base grid, the refined grid (one basis for both); coarse-to-fine reaches the
    single solve's optimum (convex). Adaptive wavelet refinement works on the refined grid too and ends on
    the full wavelet basis's optimum."""
    from spacetime.solver.adaptive import solve_adaptive
    from spacetime.solver.continuation import ladder

    for b in (st.Basis("bspline"), st.Basis("wavelet")):
        p = rest_to_rest(81, REFINES[0], b)
        lad = ladder(p)
        assert [q.n for q in lad] == [81, 81, p.n] and lad[1].uniform and not lad[2].uniform
        sizes = [transcribe(q).basis_q.size for q in lad]
        assert sizes[0] < sizes[1] == sizes[2], sizes
        off = st.solve(p, continuation=False, multistart=False)
        on = st.solve(p, continuation=True)
        assert on.ok and on.objective == pytest.approx(off.objective, rel=1e-9)
    ad = solve_adaptive(rest_to_rest(81, REFINES[0], st.Basis("wavelet")))
    assert ad.ok and ad.objective == pytest.approx(off.objective, rel=1e-8)


def test_a_capped_bspline_size_is_reported(tmp_path):
    """More control points than base samples are capped (at most one per base sample: knots uniform in time),
    and the Motion and its report say so; a size within the cap says nothing."""
    from spacetime.io.report import report_text

    p = rest_to_rest(21, REFINES[0], st.Basis("bspline", control_points=40))
    m = st.solve(p)
    assert m.ok
    capped = m.basis["capped"]
    assert capped == ["q: 40 control points asked, 21 used (at most one per sample of the 21-sample base grid)"]
    assert capped[0] in report_text(m)
    assert "capped" not in st.solve(rest_to_rest(21, REFINES[0], st.Basis("bspline", control_points=9))).basis


@pytest.mark.slow
def test_luxo_jump_on_its_refined_grid_costs_the_same_in_every_basis():
    """The shipped jump (161 base samples, the flight 10x finer: 607) with positions and forces in the
    phase-knot bspline of the wavelet's size and in the wavelet hierarchy itself (the same 73 functions
    per group) each solve, never worse than the samples optimum by more than its own discretization error
    (what that optimum moves between the 161-sample grid and the refined one). Measured: one optimum, 8.135874
    and 8.136130, below the samples' 8.1748; but the jump has many local optima, and two bases solved from
    the line need not land on the same one. Before the wavelet's forces pushed on the samples it stopped at
    the iteration limit (9.906)."""
    from spacetime.solver import SolverOptions

    # (the jump on the flight refinement it shipped with, posed by hand and solved as posed)
    p = load_scene(EX / "luxo-jump.toml").problem.replaced(refine=(Refine(0.35, 0.65, 10),))
    ref = st.solve(p, tolerance=False)
    assert ref.ok and len(ref.times) == 607
    base = [s for s in ref.solve_log if s.strategy == "multistart" and s.samples == p.samples and s.status == "optimal"]
    grid_error = min(abs(s.cost - ref.objective) for s in base)  # 8.2276 on 161 against 8.1748
    costs, unknowns = {}, {}
    for b in (st.Basis("bspline", control_points=67, phase_knots=True), st.Basis("wavelet", phase_knots=True)):
        q = p.with_basis(b, b)
        m = st.solve(q, SolverOptions(max_iter=3000), continuation=False, multistart=False)
        assert m.ok, (b.type, m.status, m.objective)
        costs[b.type], unknowns[b.type] = m.objective, m.basis["unknowns"]
    assert unknowns["bspline"] == unknowns["wavelet"] < transcribe(p).nw / 8  # 1533 against 12717
    for kind, c in costs.items():
        assert c < ref.objective + grid_error, (kind, c, ref.objective, grid_error)
