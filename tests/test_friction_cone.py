"""The friction cone's rows, chosen by the grid's step (``Formulation.linear_cone``): a planar
figure's cone as two linear rows or one quadratic row (the same set), a 3D figure's as the inscribed pyramid
or the quadratic row, and the fine Luxo grid that only the linear rows solve."""

from __future__ import annotations

from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from spacetime.errors import SceneError
from spacetime.formulation import Formulation
from spacetime.io.scene import load_scene
from spacetime.solver import solve
from spacetime.transcription import transcribe

JUMP = Path(__file__).resolve().parents[1] / "examples" / "luxo-jump.toml"


def _cone_rows(problem, mode, contact="take-off back", t1=0.35):
    """The inequality rows of a contact's phase (held-point equalities aside), as a function of w."""
    tr = transcribe(problem, formulation=Formulation(linear_cone=mode))
    nlp = tr.nlp()
    sel = (nlp["g_term"] == contact) & np.isinf(nlp["ubg"])
    sel &= np.array([t <= t1 + 1e-9 for t in nlp["g_time"]])         # the phase's samples, not "above the floor"
    return tr, ca.Function("cone", [tr.w], [nlp["g"][np.flatnonzero(sel).tolist()]]), int(sel.sum())


def test_auto_takes_the_linear_rows_on_fine_steps_only():
    p = load_scene(JUMP).problem.with_samples(41)
    for n, rows_per_sample in ((41, 1), (161, 2)):          # h = 25 ms: quadratic; 6.25 ms: linear
        q = p.with_samples(n)
        _, _, count = _cone_rows(q, "auto")
        force_samples = len([t for t in q.times[1:-1] if t <= 0.35 + 1e-9])
        assert count == rows_per_sample * force_samples, (n, count, force_samples)
    with pytest.raises(SceneError, match="formulation.linear_cone"):
        _cone_rows(p, "sometimes")


def test_both_rows_describe_the_same_set():
    """On random forces with F_z >= 0 and F_y = 0 (bounds of a planar figure), both linear rows are >= 0
    exactly when the quadratic one is."""
    p = load_scene(JUMP).problem.with_samples(21)
    tr_l, lin, nl = _cone_rows(p, True)
    tr_q, quad, nq = _cone_rows(p, False)
    assert nl == 2 * nq and tr_l.nw == tr_q.nw
    rng = np.random.default_rng(3)
    ix = tr_l.u_idx[:, tr_l._channel_cols["contact:take-off back"]]
    for _ in range(200):
        w = rng.normal(size=tr_l.nw)
        w[ix[:, 2]] = np.abs(w[ix[:, 2]])
        w[ix[:, 1]] = 0.0                                      # a planar figure's F_y is bounded to 0
        gl = np.asarray(lin(w)).ravel().reshape(-1, 2)
        gq = np.asarray(quad(w)).ravel()
        assert np.array_equal(gl.min(axis=1) >= 0, gq >= 0)


def test_3d_pyramid_is_inside_the_cone_and_nearly_fills_it():
    """luxo-3d-turn on a fine step: CONE_FACETS rows per force sample; a force on the cone's surface
    (|F_t| = mu F_z) passes the quadratic row and at most fails the pyramid by 1 - cos(pi / 8) of mu F_z,
    a force at 0.92 mu F_z in any direction passes both."""
    scene = Path(__file__).resolve().parents[1] / "examples" / "luxo-3d-turn.toml"
    p = load_scene(scene).problem.with_samples(161)
    c = next(g for g in p.goals if g.kind == "contact")
    t1 = c.when.t1
    tr, pyr, n8 = _cone_rows(p, True, c.name, t1)
    _, quad, n1 = _cone_rows(p, False, c.name, t1)
    assert n8 == Formulation().cone_facets * n1
    ix = tr.u_idx[:, tr._channel_cols["contact:" + c.name]]
    rng = np.random.default_rng(5)
    for scale in (1.0, np.cos(np.pi / Formulation().cone_facets) - 1e-9):
        w = np.zeros(tr.nw)
        fz = rng.uniform(1, 10, len(ix))
        phi = rng.uniform(0, 2 * np.pi, len(ix))
        w[ix[:, 2]], w[ix[:, 0]], w[ix[:, 1]] = fz, scale * c.mu * fz * np.cos(phi), scale * c.mu * fz * np.sin(phi)
        gq, gp = np.asarray(quad(w)).ravel(), np.asarray(pyr(w)).ravel()
        assert gq.min() >= -1e-9 * fz.max() ** 2
        if scale < 1:
            assert gp.min() >= 0
        else:
            assert gp.min() >= -(1 - np.cos(np.pi / Formulation().cone_facets)) * c.mu * fz.max() - 1e-12


@pytest.mark.slow
def test_fine_luxo_grid_converges_from_the_line_with_linear_rows_only():
    """luxo-jump at 161 samples from the straight line: optimal with the linear rows (measured 9.19 in 476
    iterations), never worse than 10. (The quadratic row, measured locally infeasible after 516, is why
    "auto" takes the linear rows there; that IPOPT fails is a measurement of one machine, not checked.)"""
    p = load_scene(JUMP).problem.with_samples(161)
    m = solve(p, multistart=False, continuation=False, tolerance=False)
    assert m.ok and m.objective < 10.0, (m.status, m.objective)


@pytest.mark.slow
def test_fine_3d_luxo_grid_converges_from_the_line_with_the_pyramid():
    """luxo-3d-turn at 161 samples from the straight line: optimal with the pyramid (measured 6.002 in 493
    iterations on one machine, 9.164 on another: two local optima of the same NLP, so the cost is not
    asserted; the quadratic row: iteration limit at 10.03)."""
    scene = Path(__file__).resolve().parents[1] / "examples" / "luxo-3d-turn.toml"
    m = solve(load_scene(scene).problem.with_samples(161), multistart=False, continuation=False, tolerance=False)
    assert m.ok and m.max_violation < 1e-6, (m.status, m.objective, m.max_violation)
