"""Refined time grids ([time] refine): the grid itself, the non-uniform Newtonian rows against an
independent KKT solve and the analytic optimum, exact stage derivatives, and clear errors."""

from __future__ import annotations

from pathlib import Path

import casadi as ca
import numpy as np
import pytest
import scipy.sparse as sp
import scipy.sparse.linalg as spla

import spacetime as st
from spacetime.errors import SceneError
from spacetime.io.scene import load_scene
from spacetime.problem import Refine
from spacetime.transcription import transcribe

EX = Path(__file__).resolve().parents[1] / "examples"
M, T, G = 1.0, 1.0, np.array([0.0, -9.81])
A, B = np.array([0.0, 0.0]), np.array([1.0, 0.0])
E_STAR = M**2 * (12 * np.sum((B - A) ** 2) / T**3 + np.sum(G**2) * T)  # 108.2361


def rest_to_rest(n: int, refine=()) -> st.Problem:
    p = st.Problem(st.Particle(mass=M, dim=2, gravity=G), duration=T, samples=n, refine=refine)
    p.add(st.Position(A).at_start(), st.Position(B).at_end(), st.Velocity((0, 0)).at_start(), st.Velocity((0, 0)).at_end())
    p.minimize(st.Effort("jet"))
    return p


def kkt_optimum(t: np.ndarray) -> tuple[float, np.ndarray]:
    """The particle's discrete problem on the grid t, solved as one sparse KKT system written here: rows
    m (2 ((x+ - x) / h+ - (x - x-) / h-) / (h- + h+)) - f = m g, cost sum (h- + h+) / 2 |f|^2, rest as
    (x_1 - x_0) / h_0 = 0 and (x_n-1 - x_n-2) / h_last = 0."""
    n = len(t)
    dt = np.diff(t)
    nx, nf = 2 * n, 2 * (n - 2)
    rows, cols, vals, rhs = [], [], [], []
    r = 0
    for i in range(1, n - 1):
        hm, hp = dt[i - 1], dt[i]
        for d in range(2):
            for j, c in ((i - 1, 2 / (hm * (hm + hp))), (i, -2 / (hm * hp)), (i + 1, 2 / (hp * (hm + hp)))):
                rows.append(r); cols.append(2 * j + d); vals.append(M * c)
            rows.append(r); cols.append(nx + 2 * (i - 1) + d); vals.append(-1.0)
            rhs.append(M * G[d]); r += 1
    for d in range(2):
        rows += [r]; cols += [d]; vals += [1.0]; rhs.append(A[d]); r += 1
        rows += [r]; cols += [2 * (n - 1) + d]; vals += [1.0]; rhs.append(B[d]); r += 1
        rows += [r, r]; cols += [2 + d, d]; vals += [1 / dt[0], -1 / dt[0]]; rhs.append(0.0); r += 1
        rows += [r, r]; cols += [2 * (n - 1) + d, 2 * (n - 2) + d]; vals += [1 / dt[-1], -1 / dt[-1]]; rhs.append(0.0); r += 1
    Aeq = sp.csr_matrix((vals, (rows, cols)), shape=(r, nx + nf))
    w = 0.5 * (dt[:-1] + dt[1:])
    H = sp.diags(np.r_[np.zeros(nx), 2 * np.repeat(w, 2)])
    K = sp.bmat([[H, Aeq.T], [Aeq, None]], format="csc")
    z = spla.spsolve(K, np.r_[np.zeros(nx + nf), rhs])
    f = z[nx: nx + nf].reshape(n - 2, 2)
    return float(np.sum(w * np.sum(f * f, axis=1))), z[:nx].reshape(n, 2)


def test_a_stretch_is_split_by_its_factor_and_graded_at_its_ends():
    p = rest_to_rest(11, (Refine(0.3, 0.6, 4),))
    t, dt = p.times, np.diff(p.times)
    # 0.1 s steps; [0.3, 0.6] in 0.025 s; the base intervals either side in two (graded ends)
    assert np.allclose(dt, [0.1, 0.1, 0.05, 0.05] + [0.025] * 12 + [0.05, 0.05, 0.1, 0.1, 0.1])
    assert p.n == len(t) == 22 and p.samples == 11 and not p.uniform and t[-1] == T
    assert (dt[1:] / dt[:-1]).max() <= 2 + 1e-12 and (dt[:-1] / dt[1:]).max() <= 2 + 1e-12
    assert np.isclose(p.h, 0.1)
    # every base sample is on the refined grid (the base grid is its coarse grid)
    assert all(np.isclose(t, tb).any() for tb in np.linspace(0, T, 11))
    # factor 1 is the uniform grid; with_samples is a grid of its own (equally spaced)
    assert np.array_equal(rest_to_rest(11, (Refine(0.3, 0.6, 1),)).times, np.linspace(0, T, 11))
    assert p.with_samples(21).uniform and p.replaced(samples=21).n == 21 + 6 * 3 + 2 * 1


@pytest.mark.parametrize("refine", [(Refine(0.3, 0.6, 4),), (Refine(0.0, 0.2, 3), Refine(0.7, 1.0, 5))])
def test_refined_particle_optimum_matches_an_independent_kkt_solve(refine):
    p = rest_to_rest(21, refine)
    m = st.solve(p)
    cost, X = kkt_optimum(p.times)
    assert m.status == "optimal" and np.allclose(m.times, p.times)
    assert m.objective == pytest.approx(cost, rel=1e-8)
    assert np.abs(m.q - X).max() < 1e-7


def test_refining_moves_the_particle_optimum_towards_the_analytic_one():
    base = st.solve(rest_to_rest(11)).objective
    refined = st.solve(rest_to_rest(11, (Refine(0.0, 1.0, 4),))).objective  # = 41 uniform samples
    assert refined == pytest.approx(st.solve(rest_to_rest(41)).objective, rel=1e-9)
    ends = st.solve(rest_to_rest(11, (Refine(0.0, 0.1, 8), Refine(0.9, 1.0, 8)))).objective
    # the error is mostly the first-order rest rows at the ends: refining only there removes most of it
    assert abs(ends - E_STAR) < 0.3 * abs(base - E_STAR), (base, ends, E_STAR)


def _luxo(samples: int, factor: int) -> st.Problem:
    p = load_scene(EX / "luxo-jump.toml").problem
    return p.replaced(samples=samples, refine=(Refine(0.35, 0.65, factor),))


def test_stage_derivatives_on_a_refined_grid_are_casadis():
    """The Newtonian rows' stage-by-stage Jacobian and Hessian (the steps as per-stage parameters) equal
    CasADi's derivatives of the whole NLP."""
    from spacetime.transcription.nlp import Transcription

    tr = Transcription(_luxo(21, 3))
    assert not tr.uniform and tr._stage_block is not None
    nlp = tr.nlp()
    sw = tr.stagewise_derivatives()
    rng = np.random.default_rng(0)
    x = rng.normal(size=tr.nw) * 0.1
    lam = rng.normal(size=nlp["g"].shape[0])
    J_ref = ca.Function("j", [tr.w], [ca.jacobian(nlp["g"], tr.w)])(x)
    L = nlp["f"] + ca.dot(ca.MX(ca.DM(lam)), nlp["g"])
    H_ref = ca.Function("h", [tr.w], [ca.triu(ca.hessian(L, tr.w)[0])])(x)
    J = sw["jac_g"](x, [])
    J = J[1] if isinstance(J, (list, tuple)) else J
    H = sw["hess_lag"](x, [], 1.0, lam)
    assert float(ca.mmax(ca.fabs(ca.DM(J) - J_ref))) < 1e-12 * max(1.0, float(ca.mmax(ca.fabs(J_ref))))
    assert float(ca.mmax(ca.fabs(ca.DM(H) - H_ref))) < 1e-12 * max(1.0, float(ca.mmax(ca.fabs(H_ref))))


def test_refined_newtonian_rows_are_mujocos_inverse_dynamics():
    """A cart-pole swing-up with its middle second refined: MuJoCo's inverse dynamics of the non-uniform
    differences (validate's own, written independently of the transcription) equals what the actuation
    applies, and MuJoCo's replay of it lands closer than the base grid's (measured 1.13 against 1.88 rad;
    93 equally spaced samples: 0.74). Refined everywhere by 2 it is the 101-sample problem. (The swing-up has
    several local optima: the refined grids are solved warm from the optimum they are compared with, so the
    comparisons are of grids, not of which optimum each solve lands on.)"""
    from spacetime.validate import inverse_check, replay

    base = load_scene(EX / "cartpole.toml").problem.with_samples(51)
    coarse = st.solve(base)
    m = st.solve(base.replaced(refine=(Refine(0.6, 1.4, 3),)), init=coarse)
    assert m.ok and len(m.times) == 93, (m.status, len(m.times))
    assert inverse_check(m).max_rel < 1e-9
    assert replay(m).final_error < 0.8 * replay(coarse).final_error
    p2 = base.replaced(refine=(Refine(0.0, 2.0, 2),))
    assert np.allclose(p2.times, base.with_samples(101).times, rtol=0, atol=1e-12)
    uniform = st.solve(base.with_samples(101))
    everywhere = st.solve(p2, init=uniform)
    assert everywhere.objective == pytest.approx(uniform.objective, rel=1e-7)  # measured: equal to 3e-15


def test_refine_errors_name_the_key():
    with pytest.raises(SceneError, match=r"time\.refine\[0\]\.factor"):
        rest_to_rest(11, (Refine(0.3, 0.6, 0),))
    with pytest.raises(SceneError, match=r"time\.refine\[0\]\.during"):
        rest_to_rest(11, (Refine(0.3, 1.5, 2),))
    with pytest.raises(SceneError, match=r"time\.refine"):
        st.Problem(st.Particle(mass=M, dim=2, gravity=G), duration=T, samples=11, duration_bounds=(0.5, 2.0),
                   refine=(Refine(0.3, 0.6, 2),))


def test_scene_refine_parses_and_bad_tables_are_clear(tmp_path):
    text = (EX / "particle.toml").read_text()
    good = tmp_path / "good.toml"
    good.write_text(text.replace("samples = 101", "samples = 11\nrefine = [{during = [0.3, 0.6], factor = 4}]"))
    p = load_scene(good).problem
    assert p.refine == (Refine(0.3, 0.6, 4),) and p.n == 22
    assert p.describe()["time"]["refine"] == [{"during": [0.3, 0.6], "factor": 4}]
    for bad, key in (("refine = {during = [0.3, 0.6], factor = 4}", r"time\.refine"),
                     ("refine = [{during = [0.3, 0.6]}]", r"time\.refine\[0\]"),
                     ("refine = [{during = [0.3], factor = 4}]", r"time\.refine\[0\]\.during"),
                     ("refine = [{during = [0.3, 0.6], factor = 2.5}]", r"time\.refine\[0\]\.factor"),
                     ("refine = [{during = [0.3, 0.6], factor = 4, step = 1}]", r"time\.refine\[0\]")):
        f = tmp_path / "bad.toml"
        f.write_text(text.replace("samples = 101", f"samples = 11\n{bad}"))
        with pytest.raises(SceneError, match=key) as e:
            load_scene(f)
        assert "bad.toml" in str(e.value)


def test_cli_solve_keeps_or_drops_the_refinement(tmp_path):
    import json

    from typer.testing import CliRunner

    from spacetime.cli import app

    scene = tmp_path / "p.toml"
    scene.write_text((EX / "particle.toml").read_text().replace(
        "samples = 101", "samples = 11\nrefine = [{during = [0.3, 0.6], factor = 4}]"))
    c = CliRunner().invoke(app, ["check", str(scene)])
    assert c.exit_code == 0 and "22 with the refined stretches" in c.output, c.output
    for args, n, refined in (([], 22, True), (["--no-refine"], 11, False), (["--samples", "31"], 31, False)):
        out = tmp_path / f"out{n}"
        r = CliRunner().invoke(app, ["solve", str(scene), "--out", str(out), "-q", *args])
        assert r.exit_code == 0, r.output
        d = json.loads((out / "motion.json").read_text())
        assert len(d["times"]) == n and ("refine" in d["scene"]["time"]) == refined
        assert ("non-uniform" in (out / "report.txt").read_text()) == refined


def test_repeated_hops_refine_every_hop():
    from spacetime.hops import repeat_hops, scene_toml

    one = _luxo(41, 4)
    two = repeat_hops(one, 2)
    assert two.refine == (Refine(0.35, 0.65, 4), Refine(1.35, 1.65, 4))
    assert "refine = [{during = [0.35, 0.65], factor = 4}, {during = [1.35, 1.65], factor = 4}]" in scene_toml(two)


@pytest.mark.parametrize("when", [0.4, 0.0, 2.0])
def test_rest_rows_on_unequal_steps_are_exact_for_a_quadratic(when):
    """Rest at an instant where the stencil's two steps differ (the cart-pole's 0.2 s base steps: at 0.4 s
    0.1 before and 0.05 after, the graded end of a stretch refined by 4; at the ends 0.2 then 0.1): the
    non-uniform stencils vanish on q = (t - t*)^2, at rest at t*, and not on q = t - t*."""
    from spacetime.terms.articulated import Rest

    p = load_scene(EX / "cartpole.toml").problem.with_samples(11)
    refine = (Refine(0.5, 1.3, 4),) if 0 < when < 2 else (Refine(0.2, 0.4, 2), Refine(1.6, 1.8, 2))
    # on named dofs: at the ends of a contact-free figure, rest on all of them is the ghost-sample row
    p = p.replaced(goals=[Rest(name="still", dofs=tuple(p.character.dof_names)).at(when)], costs=[], refine=refine)
    tr = transcribe(p)
    i = int(np.argmin(abs(tr.times - when)))
    h = np.diff(tr.times)
    pair = (h[i - 1], h[i]) if 0 < i < tr.n - 1 else ((h[0], h[1]) if i == 0 else (h[-1], h[-2]))
    assert abs(pair[0] - pair[1]) > 0.04, pair
    nlp = tr.nlp()
    rows = np.flatnonzero(nlp["g_term"] == "still")
    g = ca.Function("g", [tr.w], [nlp["g"][rows.tolist()]])
    for f, zero in ((lambda t: (t - when) ** 2, True), (lambda t: t - when, False)):
        Q = np.column_stack([f(tr.times)] * tr.nq)
        r = np.asarray(g(tr.pack(Q, np.zeros((tr.n - 2, tr.nu))))).ravel()
        assert len(r) and (np.abs(r).max() < 1e-12) == zero, (when, r)


def test_continuation_goes_through_the_base_grid():
    from spacetime.solver.continuation import ladder

    p = rest_to_rest(101, (Refine(0.3, 0.6, 4),))
    assert [q.n for q in ladder(p)] == [26, 101, p.n] and ladder(p)[1].uniform
    on, off = st.solve(p, continuation=True), st.solve(p, continuation=False)
    assert on.ok and on.objective == pytest.approx(off.objective, rel=1e-9)   # convex: one optimum
    assert [s.samples for s in on.solve_log if s.strategy == "continuation"] == [26, 101, p.n]
