"""Repeated hops (spacetime.hops), phases timings, and contacts in reduced force bases."""

from pathlib import Path

import numpy as np
import pytest

import spacetime as st
from spacetime.basis import Basis
from spacetime.errors import SceneError
from spacetime.hops import main as hops_main, repeat_hops
from spacetime.io.scene import load_scene, scene_from_dict
from spacetime.terms.articulated import Contact, Pose
from spacetime.terms.timing import During, Phases, samples_in
from spacetime.transcription import transcribe

ROOT = Path(__file__).resolve().parents[1]
JUMP = ROOT / "examples" / "luxo-jump.toml"


def test_phases_timing_selects_the_union_and_checks_its_intervals():
    t = np.linspace(0, 1, 11)
    assert samples_in(Phases(((0.0, 0.2), (0.55, 0.7))), t) == [0, 1, 2, 6, 7]
    assert samples_in(Phases(((0.0, 0.2), (0.55, 0.7))), t, 1, 9) == [1, 2, 6, 7]
    with pytest.raises(SceneError):
        Phases(((0.5, 0.7), (0.1, 0.2))).check(1.0, "k")
    with pytest.raises(SceneError):
        Phases(((0.0, 1.5),)).check(1.0, "k")


def test_scene_file_reads_several_phases():
    raw = {"character": {"type": "particle", "dim": 2}, "time": {"duration": 1.0, "samples": 11},
           "objective": [{"type": "effort", "force": "jet", "during": [[0.0, 0.3], [0.6, 1.0]]}]}
    p = scene_from_dict(raw).problem
    assert p.costs[0].when == Phases(((0.0, 0.3), (0.6, 1.0)))
    with pytest.raises(SceneError):
        scene_from_dict(raw | {"objective": [{"type": "effort", "force": "jet", "during": [[0.0, 0.3, 1.0]]}]})


def test_repeat_hops_chains_the_scene():
    p0 = load_scene(JUMP).problem.with_samples(41)
    K = 3
    p = repeat_hops(p0, K)
    assert p.duration == pytest.approx(K * p0.duration) and p.samples == K * (p0.samples - 1) + 1
    poses = sorted((g for g in p.goals if isinstance(g, Pose)), key=lambda g: g.when.time(p.duration))
    start = [g for g in p0.goals if isinstance(g, Pose) and g.when.t == "start"][0]
    end = [g for g in p0.goals if isinstance(g, Pose) and g.when.t == "end"][0]
    step = np.asarray(end.value) - np.asarray(start.value)  # the Luxo jump's poses differ by root x only
    assert len(poses) == K + 1
    for k, g in enumerate(poses):
        assert g.when.time(p.duration) == pytest.approx(k * p0.duration)
        assert np.allclose(g.value, start.value if k == 0 else np.asarray(end.value) + (k - 1) * step)
    # One contact per body point, over all its phases; the force unknowns per sample do not grow with K.
    contacts = [g for g in p.goals if isinstance(g, Contact)]
    points = {(g.body, g.point) for g in p0.goals if isinstance(g, Contact)}
    assert len(contacts) == len(points)
    for g in contacts:
        assert isinstance(g.when, Phases) and len(g.when.intervals) >= K
    assert transcribe(p).nu == transcribe(repeat_hops(p0, 1)).nu


def test_one_hop_is_the_scene_up_to_its_contact_channels():
    """Same rows, same unknowns (but for the one-phase contact channels merged): the constraints agree at
    the same motion."""
    p0 = load_scene(JUMP).problem.with_samples(41)
    p1 = repeat_hops(p0, 1)
    a, b = transcribe(p0), transcribe(p1)
    Q, U = a.values(a.initial_guess())
    Fa = a.forces_of(U)
    Ub = np.zeros((a.n - 2, b.nu))
    for ch, cols in b._channel_cols.items():
        names = ch.split(":", 1)[-1].split(" + ")
        Ub[:, cols] = sum(Fa["contact:" + nm][1:-1] for nm in names) if ch.startswith("contact:") else Fa[ch][1:-1]
    xa, xb = a.pack(Q, U), b.pack(Q, Ub)
    import casadi as ca

    ga = np.asarray(ca.Function("g", [a.w], [a.nlp()["g"]])(xa)).ravel()
    gb = np.asarray(ca.Function("g", [b.w], [b.nlp()["g"]])(xb)).ravel()
    dyn_a, dyn_b = ga[a.nlp()["g_term"] == "dynamics"], gb[b.nlp()["g_term"] == "dynamics"]
    assert np.allclose(dyn_a, dyn_b)
    fa = float(ca.Function("f", [a.w], [a.nlp()["f"]])(xa))
    fb = float(ca.Function("f", [b.w], [b.nlp()["f"]])(xb))
    assert fa == pytest.approx(fb)


def test_shipped_luxo_hops_scene_is_up_to_date(tmp_path):
    out = tmp_path / "luxo-hops.toml"
    hops_main([str(JUMP), "4", "--samples", "41", "-o", str(out)])
    shipped = load_scene(ROOT / "examples" / "luxo-hops.toml").problem
    made = load_scene(out).problem  # (model path relative to tmp_path: compare the terms)
    assert shipped.goals == made.goals and shipped.costs == made.costs, (
        "examples/luxo-hops.toml is out of date with examples/luxo-jump.toml: regenerate it with "
        "`python -m spacetime.hops examples/luxo-jump.toml 4 --samples 41 -o examples/luxo-hops.toml`")
    assert shipped.samples == made.samples and shipped.duration == made.duration


def test_repeat_hops_needs_start_and_landing_poses():
    p0 = load_scene(JUMP).problem.with_samples(41)
    with pytest.raises(SceneError):
        repeat_hops(p0.replaced(goals=[g for g in p0.goals if not isinstance(g, Pose)]), 2)
    with pytest.raises(SceneError):
        repeat_hops(p0, 0)


def test_contact_forces_in_a_reduced_basis_are_bounds_on_coefficients():
    # (41 control points on 2 s: the default, one per 4 samples, is too coarse to release the contacts in the
    # 0.25-s flights: tests/test_weak_kinematics.py)
    b = Basis("bspline", control_points=41)
    p = repeat_hops(load_scene(JUMP).problem.with_samples(41), 2).with_basis(b, b)
    tr = transcribe(p)
    B = tr.basis_u.matrix.toarray()
    for g in (g for g in p.goals if isinstance(g, Contact)):
        on = np.array([i in set(samples_in(g.when, tr.times)) for i in range(1, tr.n - 1)])
        ix = tr.u_idx[:, tr._channel_cols["contact:" + g.name]]
        free = tr.lbx[ix[:, 2]] < tr.ubx[ix[:, 2]]
        assert free.any()
        # a coefficient that may push lives inside the phase only, and pushes up
        assert np.all(B[~on][:, free] == 0) and np.all(tr.lbx[ix[free, 2]] == 0)
        assert np.all(tr.ubx[ix[:, 1]] == 0) and np.all(tr.lbx[ix[:, 1]] == 0)  # planar: no F_y


def test_planar_sticking_rows_left_out_were_linearly_dependent():
    """Without the second contact point's sticking rows (``Formulation(redundant_sticking=False)``) the equality
    Jacobian of the Luxo jump has fewer rows and the same rank: those rows added nothing but degeneracy."""
    import casadi as ca

    from spacetime.formulation import Formulation

    def rank_and_rows(flag):
        tr = transcribe(load_scene(JUMP).problem.with_samples(41), formulation=Formulation(redundant_sticking=flag))
        nlp = tr.nlp()
        x = tr.initial_guess()
        J = np.asarray(ca.Function("J", [tr.w], [ca.jacobian(nlp["g"], tr.w)])(x))
        Je = J[nlp["lbg"] == nlp["ubg"]][:, tr.lbx < tr.ubx]
        return np.linalg.matrix_rank(Je, tol=1e-9 * np.linalg.norm(Je, 2)), Je.shape[0]

    (r1, m1), (r0, m0) = rank_and_rows(True), rank_and_rows(False)
    assert m0 < m1 and r0 == r1


def test_planar_sticking_rows_auto_keeps_them_on_short_nlps_only():
    """The default ("auto") keeps the dependent sticking rows on NLPs of at most ``redundant_sticking_max_samples``
    samples and leaves them out on longer ones, where the equality Jacobian keeps the rank it has with them
    (the same feasible set: the rows left out are exactly dependent ones)."""
    import casadi as ca

    from spacetime.formulation import Formulation

    def equalities(p, flag, rank=False):
        # 1 hop (41 samples) keeps, 2 hops (81) leave out
        tr = transcribe(p, formulation=Formulation(redundant_sticking=flag, redundant_sticking_max_samples=60))
        nlp = tr.nlp()
        eq = nlp["lbg"] == nlp["ubg"]
        if not rank:
            return int(eq.sum())
        J = np.asarray(ca.Function("J", [tr.w], [ca.jacobian(nlp["g"], tr.w)])(tr.initial_guess()))
        Je = J[eq][:, tr.lbx < tr.ubx]
        return int(eq.sum()), np.linalg.matrix_rank(Je, tol=1e-9 * np.linalg.norm(Je, 2))

    assert Formulation().redundant_sticking == "auto"
    assert Formulation().resolve(repeat_hops(load_scene(JUMP).problem.with_samples(41), 2)).redundant_sticking
    short = load_scene(JUMP).problem.with_samples(41)
    assert equalities(short, "auto") == equalities(short, True) > equalities(short, False)
    (m_auto, r_auto), (m_kept, r_kept) = equalities(repeat_hops(short, 2), "auto", True), equalities(repeat_hops(short, 2), True, True)
    assert m_auto < m_kept and r_auto == r_kept
    assert m_auto == equalities(repeat_hops(short, 2), False)


def test_stretched_scales_every_instant_and_phase():
    from spacetime.terms.timing import At

    p = load_scene(JUMP).problem.with_samples(41)
    q = p.stretched(4 * p.duration)
    assert q.duration == 4 * p.duration and q.h == pytest.approx(p.h)
    for a, b in zip(p.goals, q.goals):
        if isinstance(a.when, During):
            assert (b.when.t0, b.when.t1) == pytest.approx((4 * a.when.t0, 4 * a.when.t1))
        elif isinstance(a.when, At):
            assert b.when.time(q.duration) == pytest.approx(4 * a.when.time(p.duration))
    assert q.stretched(p.duration, p.samples).describe() == p.describe()


def test_multi_phase_contacts_are_read_by_the_report_and_the_renderer():
    # a contact with several phases (during = [[t0, t1], ...]) was read as one [t0, t1] pair there
    from spacetime.export.render import _active
    from spacetime.io.phases import during_intervals

    two = {"type": "contact", "during": [[0.0, 0.35], [0.65, 1.35]]}
    five = {"type": "contact", "during": [[0.0, 0.35], [0.65, 1.35], [1.65, 2.35], [2.65, 3.35], [3.65, 4.0]]}
    assert during_intervals(two) == [(0.0, 0.35), (0.65, 1.35)]
    assert during_intervals({"during": [0.2, 0.4]}) == [(0.2, 0.4)] and during_intervals({"at": 0.1}) is None
    assert [_active(five, t, 4.0) for t in (0.2, 0.5, 1.0, 3.9)] == [True, False, True, True]


def test_hops_cli_takes_the_samples_of_one_hop(tmp_path):
    out = tmp_path / "two.toml"
    hops_main([str(JUMP), "2", "--samples", "21", "-o", str(out)])
    assert load_scene(out).problem.samples == 2 * 20 + 1
    assert "--samples 21" in out.read_text()  # the header says how to regenerate it
