"""The planar friction cone: the same set as two linear rows or one quadratic row, chosen by the grid's
step (``transcription.articulated.LINEAR_PLANAR_CONE``), and the fine Luxo grids that only the linear rows
solve."""

from __future__ import annotations

from pathlib import Path

import casadi as ca
import numpy as np
import pytest

import spacetime.transcription.articulated as art
from spacetime.io.scene import load_scene
from spacetime.solver import solve
from spacetime.transcription import transcribe

JUMP = Path(__file__).resolve().parents[1] / "examples" / "luxo-jump.toml"


def _cone_rows(problem, mode):
    """The inequality rows of contact 'take-off back' (held-point equalities aside), as a function of w."""
    old = art.LINEAR_PLANAR_CONE
    art.LINEAR_PLANAR_CONE = mode
    try:
        tr = transcribe(problem)
        nlp = tr.nlp()
    finally:
        art.LINEAR_PLANAR_CONE = old
    sel = (nlp["g_term"] == "take-off back") & np.isinf(nlp["ubg"])
    sel &= np.array([t <= 0.35 + 1e-9 for t in nlp["g_time"]])       # the phase's samples, not "above the floor"
    return tr, ca.Function("cone", [tr.w], [nlp["g"][np.flatnonzero(sel).tolist()]]), int(sel.sum())


def test_auto_takes_the_linear_rows_on_fine_steps_only():
    p = load_scene(JUMP).problem
    for n, rows_per_sample in ((41, 1), (161, 2)):          # h = 25 ms: quadratic; 6.25 ms: linear
        q = p.with_samples(n)
        _, _, count = _cone_rows(q, "auto")
        force_samples = len([t for t in q.times[1:-1] if t <= 0.35 + 1e-9])
        assert count == rows_per_sample * force_samples, (n, count, force_samples)
    with pytest.raises(ValueError, match="LINEAR_PLANAR_CONE"):
        _cone_rows(p, "sometimes")


def test_both_rows_describe_the_same_set():
    """On random forces with F_z >= 0 and F_y = 0 (bounds of a planar figure), every linear row is >= 0 exactly when the quadratic one is."""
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


@pytest.mark.slow
def test_fine_luxo_grid_converges_from_the_line_with_linear_rows_only():
    """luxo-jump at 161 samples from the straight line: optimal with the linear rows (measured 9.19 in 476
    iterations), not with the quadratic row (measured: locally infeasible after 516)."""
    p = load_scene(JUMP).problem.with_samples(161)
    m = solve(p, multistart=False, continuation=False)
    assert m.ok and m.objective < 10.0, (m.status, m.objective)
    art.LINEAR_PLANAR_CONE = False
    try:
        m = solve(p, multistart=False, continuation=False)
    finally:
        art.LINEAR_PLANAR_CONE = "auto"
    assert not m.ok, m.status
