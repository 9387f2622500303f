"""Kinematic rows in a reduced position basis (bspline, wavelet) are weak: tested against the local
B-splines active where the term holds, as many rows as the basis has coefficients there (one fewer for
differences), so that a reduced basis can satisfy them (IPOPT refused to start on the Luxo jump: "too few
degrees of freedom"). The samples basis keeps its rows on every sample."""

from pathlib import Path

import numpy as np
import pytest

import spacetime as st
from spacetime.basis import Basis
from spacetime.errors import SceneError
from spacetime.hops import repeat_hops
from spacetime.io.scene import load_scene
from spacetime.terms.articulated import Contact
from spacetime.terms.timing import samples_in
from spacetime.transcription import transcribe
from spacetime.transcription.basis import group_operator, finest_space, weak_test

JUMP = Path(__file__).resolve().parents[1] / "examples" / "luxo-jump.toml"


@pytest.mark.parametrize("basis", [Basis("bspline", control_points=12), Basis("wavelet", coarse=2, levels=3)])
def test_weak_values_and_differences_pin_a_spline_on_its_run(basis):
    n = 61
    op = group_operator(basis, n, interior=False)
    S = finest_space(op, n)
    run = np.arange(10, 31)
    B = op.matrix.toarray()
    active = np.flatnonzero(np.abs(S[run].toarray()).max(axis=0) > 1e-12)
    values, diffs = weak_test(S, run), weak_test(S, run, differences=True)
    assert values.matrix.shape == (len(run), len(active)) and diffs.matrix.shape == (len(run), len(active) - 1)
    assert np.allclose(values.matrix.sum(axis=0), 1.0) and not values.shared
    # A function of the basis whose weak values vanish is zero on the run; one whose weak differences
    # vanish is constant there: the rows are independent and exactly as many as the freedom they remove.
    V = values.matrix.T @ B[run]
    D = diffs.matrix.T @ (B[run] - B[run - 1])
    for M, want in ((V, len(active)), (D, len(active) - 1)):
        assert np.linalg.matrix_rank(M) == want == M.shape[0]
    kernel = np.linalg.svd(V)[2][V.shape[0]:].T          # coefficients with weak values 0
    assert np.abs(B[run] @ kernel).max() < 1e-9
    kernel = np.linalg.svd(D)[2][D.shape[0]:].T          # weak differences 0
    vals = B[run] @ kernel
    assert np.abs(vals - vals[:1]).max() < 1e-9
    rng = np.random.default_rng(0)
    c = rng.normal(size=B.shape[1])                      # a generic motion violates both
    assert np.abs(values.matrix.T @ (B[run] @ c)).max() > 1e-3 and np.abs(D @ c).max() > 1e-3


def test_two_runs_sharing_a_function_are_reported():
    S = finest_space(group_operator(Basis("bspline", control_points=8), 41, interior=False), 41)
    assert weak_test(S, np.r_[0:10, 14:20]).shared        # 4-sample gap, knots 8 samples apart
    assert not weak_test(S, np.r_[0:6, 36:41]).shared       # no B-spline (32 samples wide) reaches both


def _equalities(p):
    tr = transcribe(p)
    nlp = tr.nlp()
    eq = nlp["lbg"] == nlp["ubg"]
    counts = {}
    for t in nlp["g_term"][eq]:
        counts[t] = counts.get(t, 0) + 1
    return tr, counts, int(eq.sum()), int((tr.lbx < tr.ubx).sum())


def test_luxo_contact_rows_in_a_bspline_basis_are_as_many_as_its_coefficients():
    p = repeat_hops(load_scene(JUMP).problem.with_samples(41), 1)
    _, samples, _, _ = _equalities(p)
    held = {g.name: len(samples_in(g.when, p.times)) for g in p.goals if isinstance(g, Contact)}
    # samples basis unchanged: heights on every held sample (the phase and one either side), sticking on
    # every consecutive pair, for both edges
    assert all(samples[k] == 2 * (held[k] + 2) - 2 for k in held)
    b = Basis("bspline", control_points=21)
    tr, weak, neq, free = _equalities(p.with_basis(b, b))
    S = tr._test_space.toarray()
    for g in (g for g in p.goals if isinstance(g, Contact)):
        on = samples_in(g.when, tr.times)
        h = sorted(set(on) | {i - 1 for i in on if i > 0} | {i + 1 for i in on if i < tr.n - 1})
        runs = np.split(np.array(h), np.flatnonzero(np.diff(h) != 1) + 1)
        act = [int((np.abs(S[r]).max(axis=0) > 1e-12).sum()) for r in runs]
        first = g is next(c for c in p.goals if isinstance(c, Contact))
        # heights: one per active function; sticking (first edge only: the second one's is dependent) one fewer
        assert weak[g.name] == sum(act) + (sum(a - 1 for a in act) if first else 0)
    assert neq < free  # IPOPT can start (it refused with the rows on every sample)


def test_too_coarse_a_basis_for_the_contact_phases_says_how_fine_it_must_be():
    p = repeat_hops(load_scene(JUMP).problem.with_samples(41), 1)  # each base edge one contact over both its phases
    with pytest.raises(SceneError, match="at least 19 control points"):
        transcribe(p.with_basis(Basis("bspline"), Basis("bspline")))
    with pytest.raises(SceneError, match="levels >= 3"):
        transcribe(p.with_basis(Basis("wavelet", levels=2), Basis("wavelet", levels=2)))
    transcribe(p.with_basis(Basis("bspline", control_points=19), Basis("bspline", control_points=19)))
    # the scene as written: a take-off and a landing contact of each edge, checked together
    with pytest.raises(SceneError, match="at least 19 control points"):
        transcribe(load_scene(JUMP).problem.with_samples(41).with_basis(Basis("bspline"), Basis("bspline")))


def test_a_held_position_in_a_bspline_basis_holds_on_every_sample():
    """The particle held at a point during [0.4, 0.6] s: 2 x (active functions) weak rows instead of 2 x 21
    sample rows, and a constant is in the spline space, so the optimum holds it on every sample."""
    jet = st.Particle(mass=1.0, dim=2, gravity=(0, -9.81))
    p = st.Problem(jet, duration=1.0, samples=101, basis=st.Basis("bspline", control_points=30),
                   force_basis=st.Basis("derived"))
    p.add(st.Position((0, 0)).at_start(), st.Position((1, 0)).at_end(), st.Velocity((0, 0)).at_start(),
          st.Velocity((0, 0)).at_end(), st.Position((0.5, 0.3), name="hold").during(0.4, 0.6))
    p.minimize(st.Effort("jet"))
    tr = transcribe(p)
    rows = int((tr.nlp()["g_term"] == "hold").sum())
    assert 0 < rows < 2 * 21
    m = st.solve(p, continuation=False)
    assert m.ok
    i = (m.times >= 0.4 - 1e-9) & (m.times <= 0.6 + 1e-9)
    assert np.abs(m.q[i] - [0.5, 0.3]).max() < 1e-6
    assert np.abs(m.q[~i] - [0.5, 0.3]).max() > 1e-2


def test_finest_level_newton_tests_have_exact_stagewise_derivatives():
    """``Formulation.weak_newton_finest``: wavelet forces' Galerkin rows against the finest-level B-splines, as many
    rows as before; the stage-wise Jacobian and Hessian still equal CasADi's."""
    from spacetime.formulation import Formulation
    from test_stagewise import EXAMPLES, _max_errors

    p = load_scene(EXAMPLES / "acrobot.toml").problem.with_samples(21).with_basis(force_basis=Basis("wavelet"))
    rows = {}
    for flag in (False, True):
        tr = transcribe(p, formulation=Formulation(weak_newton_finest=flag))
        rows[flag] = tr._W.toarray()
        ej, eh, _ = _max_errors(tr, tr.stagewise_derivatives(), seed=1)
        assert ej <= 1e-10 and eh <= 1e-10, (flag, ej, eh)
    assert rows[True].shape == rows[False].shape
    # the same span: each set of test functions is a combination of the other's
    A, B = rows[True], rows[False]
    assert np.linalg.matrix_rank(np.hstack([A, B])) == np.linalg.matrix_rank(A) == np.linalg.matrix_rank(B)
    assert (np.abs(A) > 0).sum() < (np.abs(B) > 0).sum()  # and local


def test_phase_knots_are_the_contacts_lift_off_and_touch_down():
    p = load_scene(JUMP).problem.with_samples(41)
    tr = transcribe(p.with_basis(Basis("bspline", phase_knots=True), Basis("bspline", phase_knots=True)))
    assert np.allclose(tr.phase_knots(), [15 / 40, 25 / 40])  # the held samples end at 0.375 s, begin at 0.625 s
    assert tr.basis_q.size == tr.basis_u.size == 13 + 2 * 3  # a triple knot each
    B = tr.basis_q.matrix.toarray()
    assert np.allclose(B.sum(axis=1), 1.0)
    # C^0 there: a motion at rest until lift-off that then moves linearly is in the space exactly
    t = np.linspace(0, 1, 41)
    x = np.maximum(t - 0.375, 0.0)
    c = np.linalg.lstsq(B, x, rcond=None)[0]
    assert np.abs(B @ c - x).max() < 1e-12
    B0 = transcribe(p.with_basis(Basis("bspline", control_points=19), Basis("bspline", control_points=19))).basis_q.matrix.toarray()
    assert np.abs(B0 @ np.linalg.lstsq(B0, x, rcond=None)[0] - x).max() > 1e-3  # uniform knots cannot
    with pytest.raises(SceneError, match="phase_knots"):
        Basis("samples", phase_knots=True)
    # a phase knot on a uniform knot (3/8 with 8 intervals) stays triple: the basis stays continuous
    from spacetime.transcription.basis import clamped_knots, operator

    t = clamped_knots(8, [0.375])
    assert (np.abs(t - 0.375) < 1e-12).sum() == 3
    s = np.linspace(0, 1, 401)
    op = operator(Basis("bspline", control_points=11, phase_knots=True), s, knots=[0.375])
    assert op.size == 11 + 2 and np.abs(np.diff(op.matrix.toarray(), axis=0)).max() < 0.1  # no jump (4-fold: 1)


@pytest.fixture(scope="module")
def hop_and_its_samples_optimum():
    p = repeat_hops(load_scene(JUMP).problem.with_samples(41), 1)
    ref = st.solve(p, continuation=False, multistart=False, tolerance=False)  # on the reduced bases' own grid
    assert ref.ok, ref.status
    return p, ref


@pytest.mark.parametrize("kind,unknowns", [("bspline", 285), ("wavelet", 345)])
def test_luxo_hop_solves_in_a_reduced_basis_with_phase_knots(hop_and_its_samples_optimum, kind, unknowns):
    """With triple knots at lift-off and touch-down the reduced basis solves the jump (uniform knots: it
    does not, docs/bases.md), with 219 free unknowns against 475 and, started from the samples basis's
    optimum, an optimum of its own never more than 5 % above it (measured 2.3952 or 2.4709, and 2.3757,
    against 2.3909). From the straight line the jump's local optima are the solver's to choose (with IPOPT's
    MUMPS pivot tolerance changed, the B-spline landed on 3.537, 48 % above, and the wavelet at the iteration
    limit), so the start is the samples optimum, and there is no lower bound. The wavelet did so 18.5 % above
    it (2.832) until its forces pushed on the samples rather than by c_z >= 0, and its Newtonian rows were
    tested against the B-splines of its finest level."""
    p, ref = hop_and_its_samples_optimum
    b = Basis(kind, phase_knots=True)
    m = st.solve(p.with_basis(b, b), init=ref, continuation=False, multistart=False)
    assert m.ok, m.status
    assert m.basis["unknowns"] == unknowns < transcribe(p).nw / 1.5  # against 597
    assert m.objective < 1.05 * ref.objective, (m.objective, ref.objective)
    for c in (g for g in p.goals if isinstance(g, Contact)):  # the base stays on the floor on every phase sample
        on = samples_in(c.when, p.times)
        assert np.abs(m.q[on, 1]).max() < 1e-4 and np.abs(m.q[on, 2]).max() < 1e-4  # root z and pitch
    for name, ct in m.contacts.items():  # the floor pushes, never pulls, on every sample
        assert np.nanmin(np.asarray(ct.force, float)[:, 2]) > -1e-6, name


def test_wavelet_forces_push_on_the_samples_and_bsplines_by_their_coefficients():
    """c >= 0 on the lazy hierarchy is a smaller cone than on the B-splines of its finest level (the same
    space): a fine B-spline centred on a coarser level's knot is not a positive sum of the hierarchy's
    functions. So a wavelet contact force pushes by rows F_z >= 0 on its phase's samples (``Formulation.reduced_push_wavelet``);
    the bspline keeps its control-polygon bounds."""
    n = 161
    w = Basis("wavelet", coarse=2, levels=3)
    op = group_operator(w, n, interior=True)
    H, S = op.matrix.toarray(), finest_space(op, n, interior=True).toarray()
    assert H.shape == S.shape
    c = np.linalg.lstsq(H, S, rcond=None)[0]  # each fine B-spline in the hierarchy's coefficients
    assert np.abs(H @ c - S).max() < 1e-10
    negative = (c < -1e-9).any(axis=0)
    assert negative.sum() >= S.shape[1] // 3  # many fine B-splines need negative coefficients
    p = load_scene(JUMP).problem.with_samples(41)  # 25 ms steps: the quadratic cone, which does not imply F_z >= 0
    goal = next(g for g in p.goals if isinstance(g, Contact))
    rows = {}
    for kind, bound in (("bspline", 0.0), ("wavelet", -np.inf)):
        b = Basis(kind, phase_knots=True)
        tr = transcribe(p.with_basis(b, b))
        ix = tr.u_idx[:, tr._channel_cols["contact:" + goal.name]]
        carrying = tr.ubx[ix[:, 2]] > 0  # functions inside the phase
        assert carrying.sum() >= 5
        assert np.all(tr.lbx[ix[carrying, 2]] == bound), kind
        nlp = tr.nlp()
        rows[kind] = int(np.sum((nlp["g_term"] == goal.name) & (nlp["lbg"] == 0) & np.isinf(nlp["ubg"])))
    inner = [i for i in samples_in(goal.when, p.times) if 0 < i < p.samples - 1]
    assert rows["wavelet"] - rows["bspline"] == len(inner)  # one F_z >= 0 row per sample of the phase


@pytest.mark.parametrize("knots", [[0.375, 0.625], [0.3, 0.375, 0.5], [0.1234]])
def test_wavelets_with_phase_knots_span_the_phase_knot_bsplines_of_their_finest_level(knots):
    from spacetime.transcription.basis import operator

    s = np.linspace(0, 1, 801)
    for lv in (2, 3):
        w = operator(Basis("wavelet", coarse=2, levels=lv, phase_knots=True), s, knots).matrix.toarray()
        b = operator(Basis("bspline", control_points=2 * 2**lv + 3, phase_knots=True), s, knots).matrix.toarray()
        assert w.shape == b.shape
        assert np.linalg.matrix_rank(w) == np.linalg.matrix_rank(np.hstack([w, b])) == b.shape[1]


def test_wavelet_newton_rows_are_tested_on_the_finest_level_for_figures_with_contacts():
    """``Formulation.weak_newton_finest = "auto"``: the finest level's B-splines for a figure with contacts (the
    Luxo solves only so, above), the hierarchy's own functions otherwise: the cart-pole in the wavelet basis on
    61 samples is optimal with them and infeasible with the finest level's (at the scene's 101 samples both end
    infeasible)."""
    w, wp = Basis("wavelet"), Basis("wavelet", phase_knots=True)
    cart = load_scene(JUMP.parent / "cartpole.toml").problem.with_samples(61)
    assert transcribe(load_scene(JUMP).problem.with_samples(41).with_basis(wp, wp)).weak_newton_finest
    assert not transcribe(cart.with_basis(w, w)).weak_newton_finest
    m = st.solve(cart.with_basis(w, w), continuation=False, multistart=False)
    assert m.ok, (m.status, m.objective)
