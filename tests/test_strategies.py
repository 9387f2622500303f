"""Getting there from a poor start: initial guesses, continuation, adaptive refinement, free final time,
and failure diagnosis. Checked against analytic optima and against the plain solve, never golden logs."""

import json
from pathlib import Path

import numpy as np
import pytest

import spacetime as st
from spacetime.basis import Basis
from spacetime.errors import SceneError
from spacetime.io.scene import load_scene, scene_from_dict
from spacetime.solver.continuation import ladder, use_continuation
from spacetime.transcription import transcribe
from spacetime.transcription.guess import from_motion, make_guess, static

ROOT = Path(__file__).resolve().parents[1]
G = 9.81


def _ms(m) -> dict:
    """The multi-start's records of ``m.solve_log`` as one table: {name, chosen, solves: [{candidate, samples,
    status, objective, iterations, build_s[, check]}], grids, iterations}."""
    recs = [s for s in m.solve_log if s.strategy == "multistart"]
    chosen = [s.label for s in recs if s.chosen]
    solves = [dict({"candidate": s.label, "samples": s.samples, "status": s.status, "objective": s.cost,
                    "iterations": s.iterations, "build_s": s.build_s}, **({"check": s.note} if s.note else {}))
              for s in recs]
    return {"name": "multistart" if recs else None, "chosen": chosen[-1] if chosen else None, "solves": solves,
            "grids": sorted({x["samples"] for x in solves}), "iterations": sum(x["iterations"] for x in solves)}


def flight(n=101, T=1.0, **kw):
    p = st.Problem(st.Particle(dim=2, gravity=(0, -G)), T, n, **kw)
    p.add(st.Position((0, 0)).at_start(), st.Position((1, 0)).at_end(),
          st.Velocity((0, 0)).at_start(), st.Velocity((0, 0)).at_end())
    p.minimize(st.Effort("jet"))
    return p


# -- initial guesses -----------------------------------------------------------------------------------
def test_static_guess_is_hover_thrust_for_the_particle():
    tr = transcribe(flight())
    Q, U = tr.values(static(tr))
    assert np.allclose(U, [0.0, G])  # holds the particle still against gravity: m g upwards
    assert np.allclose(Q[0], 0) and np.allclose(Q[-1], [1, 0])


def test_guess_from_a_motion_resamples_to_the_new_grid():
    m = st.solve(flight(51), continuation=False)
    tr = transcribe(flight(201))
    Q, U = tr.values(from_motion(tr, m))
    assert np.allclose(Q, m.sample(tr.times), atol=1e-12)
    fine = st.CompiledProblem(tr).solve(x0=from_motion(tr, m))
    assert fine.ok and fine.solver.iterations <= 2


def test_user_arrays_and_bad_shapes():
    tr = transcribe(flight(11))
    x = make_guess(tr, {"q": np.zeros((5, 2))})
    assert x.shape == (tr.nw,)
    with pytest.raises(ValueError, match=r"\[samples, 2\]"):
        make_guess(tr, {"q": np.zeros((5, 3))})


def test_every_guess_reaches_the_same_optimum():
    ref = st.solve(flight(), continuation=False)
    for init in ("linear", "static", {"q": np.random.default_rng(0).normal(size=(30, 2))}):
        m = st.solve(flight(), init=init, continuation=False)
        assert m.ok and m.objective == pytest.approx(ref.objective, rel=1e-8)


# -- continuation ------------------------------------------------------------------------------------------
def test_continuation_agrees_with_the_plain_solve():
    """The waypoints' rock makes the problem nonconvex (the straight path runs through it), so coarse-to-fine
    and the plain solve from the line may go round it different ways: continuation's motion is checked to be
    an optimum of the plain problem itself (the plain solve started there stays there)."""
    p = load_scene(ROOT / "examples/particle-waypoints.toml").problem
    on = st.solve(p, continuation=True)
    off = st.solve(p, init=on, continuation=False)
    assert off.ok and on.ok
    assert on.objective == pytest.approx(off.objective, rel=1e-6)
    stages = [s for s in on.solve_log if s.strategy == "continuation"]
    assert [s.samples for s in stages] == sorted(s.samples for s in stages) and stages[-1].samples == 201
    assert stages[-1].chosen and stages[-1].cost == on.objective and on.formulation["strategy"]["name"] == "continuation"


def test_continuation_ladders_per_basis():
    assert [p.samples for p in ladder(flight(401))] == [26, 101, 401]
    w = ladder(flight(401, basis=Basis("wavelet")))
    assert len({p.samples for p in w}) == 1 and [p.basis.resolved(401).levels for p in w] == [2, 4, 6]
    assert not use_continuation(flight(401), "auto")  # convex particle: measured not to help


def test_continuation_is_on_by_default_where_it_helps():
    p = load_scene(ROOT / "examples/particle-waypoints.toml").problem.with_samples(801)
    assert use_continuation(p, "auto")
    m = st.solve(p, max_iter=200)  # the plain solve needs > 1000 iterations from the straight line here
    assert m.ok and any(s.strategy == "continuation" for s in m.solve_log)


# -- adaptive wavelets ----------------------------------------------------------------------------------------
def test_adaptive_wavelet_uses_few_coefficients_for_the_same_cost():
    ref = st.solve(flight(401), continuation=False)
    m = st.solve(flight(401, basis=Basis("wavelet"), force_basis=Basis("derived")), adaptive=True)
    assert m.ok
    assert m.objective == pytest.approx(ref.objective, rel=1e-6)
    used = m.basis["unknowns_used"]
    assert used <= 20 and used * 20 < transcribe(flight(401)).nw
    assert m.basis["coefficients_used"]["q"] + m.basis["coefficients_used"]["forces"] == used
    rounds = [s for s in m.solve_log if s.strategy == "adaptive"]
    assert rounds and rounds[-1].chosen and rounds[-1].details["coefficients"] >= 1


def test_adaptive_refines_where_the_motion_needs_it():
    p = st.Problem(st.Particle(dim=2, gravity=(0, -G)), 4.0, 401, basis=Basis("wavelet", coarse=1),
                   force_basis=Basis("derived"))
    p.add(st.Position((0, 0)).at_start(), st.Velocity((0, 0)).at_start(), st.Velocity((0, 0)).at_end(),
          st.Position((4, 0)).at_end(), st.KeepOut((3.0, 0.0), 0.5).during(2.5, 3.5))
    p.minimize(st.Effort("jet"))
    m = st.solve(p, adaptive=True)
    assert m.ok and len([s for s in m.solve_log if s.strategy == "adaptive"]) > 1
    # the keep-out makes it nonconvex (the straight line runs through its centre): the samples basis is solved
    # from the adaptive motion, an optimum of the full problem next to it, which the adaptive basis (a subspace
    # of its motions) cannot beat and comes within 0.2 % of
    ref = st.solve(p.with_basis(Basis(), Basis()), init=m, continuation=False)
    assert ref.ok
    assert ref.objective * (1 - 1e-6) <= m.objective <= ref.objective * (1 + 2e-3)


# -- free final time -------------------------------------------------------------------------------------------
@pytest.mark.parametrize("w", [0.0, 50.0])
def test_free_time_finds_the_analytic_optimal_duration(w):
    # E(T) = 12/T^3 + g^2 T (+ w T)  =>  T* = (36 / (g^2 + w))^(1/4)
    p = flight(201, duration_bounds=(0.2, 5.0))
    if w:
        p.minimize(st.Duration(), weight=w)
    m = st.solve(p, continuation=False)
    T = (36 / (G**2 + w)) ** 0.25
    assert m.ok
    assert m.free_duration == pytest.approx(T, rel=0.01) and m.times[-1] == m.free_duration
    assert m.objective == pytest.approx(12 / T**3 + (G**2 + w) * T, rel=0.01)


def test_free_time_in_the_wavelet_basis_agrees():
    a = st.solve(flight(201, duration_bounds=(0.2, 5.0)), continuation=False)
    b = st.solve(flight(201, duration_bounds=(0.2, 5.0), basis=Basis("wavelet"), force_basis=Basis("derived")),
                 continuation=False)
    assert b.ok and b.free_duration == pytest.approx(a.free_duration, rel=1e-6)


def test_free_time_rejects_terms_at_seconds():
    with pytest.raises(SceneError, match="'start', 'end' or always"):
        flight(duration_bounds=(0.5, 2.0)).add(st.Position((0.5, 0.5)).at(0.5))


# -- scenes ----------------------------------------------------------------------------------------------------
def _raw(**extra):
    raw = {"character": {"type": "particle"}, "time": {"duration": 1.0, "samples": 41},
           "constraint": [{"type": "position", "at": "start", "value": [0, 0]},
                          {"type": "position", "at": "end", "value": [1, 0]}],
           "objective": [{"type": "effort"}]}
    raw.update(extra)
    return raw


def test_scene_basis_and_free_duration():
    sc = scene_from_dict(_raw(basis={"type": "bspline", "control_points": 9, "forces": "derived"},
                              time={"duration": {"min": 0.5, "max": 2.0}, "samples": 41},
                              solver={"continuation": False, "init": "static"}))
    p = sc.problem
    assert p.basis == Basis("bspline", control_points=9) and p.force_basis.is_derived
    assert p.duration_bounds == (0.5, 2.0) and p.duration == 1.25
    assert sc.strategy == {"continuation": False, "init": "static"}
    m = st.solve(p, **sc.strategy)
    assert m.ok and 0.5 <= m.free_duration <= 2.0


def test_forces_named_like_the_positions_basis_take_that_basis():
    """forces = "wavelet" under a wavelet q is q's basis, keys and all (the weak-Newton pairing); a table
    gives the forces their own keys, and another name its defaults."""
    q = {"type": "wavelet", "coarse": 3, "levels": 2, "phase_knots": True}
    p = scene_from_dict(_raw(basis={**q, "forces": "wavelet"})).problem
    assert p.force_basis == p.basis == Basis("wavelet", coarse=3, levels=2, phase_knots=True)
    p = scene_from_dict(_raw(basis={**q, "forces": {"type": "wavelet"}})).problem
    assert p.force_basis == Basis("wavelet")
    p = scene_from_dict(_raw(basis={**q, "forces": "bspline"})).problem
    assert p.force_basis == Basis("bspline")


@pytest.mark.parametrize("basis,key", [({"type": "fourier"}, "basis.type"),
                                       ({"type": "bspline", "control_points": 2}, "basis.control_points"),
                                       ({"type": "wavelet", "lvls": 2}, "basis.lvls"),
                                       ({"forces": {"type": "bspline", "control_points": 1.5}}, "basis.forces.control_points")])
def test_scene_basis_errors_name_the_key(basis, key):
    with pytest.raises(SceneError) as e:
        scene_from_dict(_raw(basis=basis))
    assert e.value.key == key


def test_derived_forces_need_a_fully_actuated_character():
    from spacetime.character.base import ForceChannel
    from spacetime.transcription.models import ParticleModel, register_model

    class HalfJet(st.Particle):
        @property
        def force_channels(self):
            return [ForceChannel("jet", 1, ("x",))]

    class HalfModel(ParticleModel):
        def residual_horizon(self, h, Qm, Q, Qp, U):
            import casadi as ca
            return self.character.mass * (Qp - 2 * Q + Qm) / h**2 - ca.vertcat(U, ca.MX.zeros(1, U.shape[1]))

    register_model(HalfJet, HalfModel)
    p = st.Problem(HalfJet(dim=2), 1.0, 11, force_basis=Basis("derived"))
    with pytest.raises(SceneError, match="fully actuated"):
        transcribe(p)


# -- failures say why --------------------------------------------------------------------------------------------
def test_a_failed_solve_says_why_in_the_scenes_terms(tmp_path):
    p = flight(51)
    p.add(st.ForceBound("jet", max=5.0).named("thrust limit"))  # cannot even hover (m g = 9.81 N)
    m = st.solve(p, continuation=False, max_iter=200)
    assert not m.ok
    assert "thrust limit" in m.diagnosis.active
    assert "thrust limit" in m.hint and "still against gravity" in m.hint
    from spacetime.io.report import write_outputs

    paths = write_outputs(m, tmp_path)
    assert "next thing to try" in paths["report"].read_text()
    assert json.loads(paths["motion"].read_text())["hint"] == m.hint


def test_cli_init_from_a_previous_motion(tmp_path):
    from typer.testing import CliRunner

    from spacetime.cli import app

    r = CliRunner().invoke(app, ["solve", str(ROOT / "examples/particle.toml"), "-o", str(tmp_path / "a"), "-q",
                                 "--samples", "51"])
    assert r.exit_code == 0, r.output
    r = CliRunner().invoke(app, ["solve", str(ROOT / "examples/particle.toml"), "-o", str(tmp_path / "b"), "-q",
                                 "--init", str(tmp_path / "a" / "motion.json"), "--continuation", "off"])
    assert r.exit_code == 0, r.output
    r = CliRunner().invoke(app, ["solve", str(ROOT / "examples/particle.toml"), "-o", str(tmp_path / "c"), "-q",
                                 "--init", str(tmp_path / "nowhere.json")])
    assert r.exit_code == 2 and "--init" in r.output


def test_an_active_limit_suggests_more_time():
    p = flight(51)
    p.add(st.ForceBound("jet", max=10.0).named("thrust limit"))  # can hover, cannot fly 1 m in 1 s
    m = st.solve(p, continuation=False, max_iter=300)
    assert not m.ok
    assert "'thrust limit' is active" in m.hint and "duration" in m.hint


def test_free_time_through_continuation_and_adaptive_refinement():
    T = (36 / G**2) ** 0.25
    a = st.solve(flight(401, duration_bounds=(0.2, 5.0)), continuation=True)
    b = st.solve(flight(401, duration_bounds=(0.2, 5.0), basis=Basis("wavelet"), force_basis=Basis("derived")),
                 adaptive=True)
    assert a.ok and b.ok and len([s for s in a.solve_log if s.strategy == "continuation"]) == 3
    assert a.free_duration == pytest.approx(T, rel=0.01)
    assert b.free_duration == pytest.approx(a.free_duration, rel=1e-6)


# -- multi-start with the resolution check (articulated figures) -----------------------------------------
# (Their solves are posed as the tests pose them, ``tolerance=False``: these are the strategy's records on
# deliberately coarse grids, which error control would refine after the strategy has chosen.)
def test_multistart_applies_to_articulated_figures_started_from_a_guess():
    from spacetime.solver.multistart import applies

    cart = load_scene(ROOT / "examples" / "cartpole.toml").problem
    assert applies(cart) and applies(cart, "static")
    assert not applies(flight())                                   # the particle: convex or continuation
    assert not applies(cart.with_basis(Basis("bspline")))          # reduced bases keep their own strategies
    m = st.solve(cart.with_samples(31), multistart=False, tolerance=False)
    assert not applies(cart, m)                                    # a previous motion is already close
    with pytest.raises(ValueError, match="multistart"):
        st.solve(cart, multistart="sometimes")


def _passes(s: dict, n: int, rescue: bool = True) -> tuple[list, list, list]:
    """The default strategy's log on an n-sample problem split into its passes, checked against its rules
    (spacetime.solver.multistart): the starts; the static guess, solved exactly when no start ended optimal on
    the n samples; the finer grid's rescue, exactly when the static guess did not either, ending with the
    way back ("finer, back") exactly when the finer grid solved; then the limit continuation ("limits ..."),
    only when nothing before it ended optimal on the n samples. Which pass a solve ends in is the solver's
    (local optima, infeasible starts: the machine's floating point); that the rules hold is the strategy's."""
    solves = s["solves"]
    lim = next((i for i, x in enumerate(solves) if x["candidate"].startswith("limits")), len(solves))
    solves, limits = solves[:lim], solves[lim:]
    k = next((i for i, x in enumerate(solves) if x["candidate"].startswith(("static", "finer"))), len(solves))
    r = next((i for i, x in enumerate(solves) if x["candidate"].startswith("finer")), len(solves))
    starts, static, finer = solves[:k], solves[k:r], solves[r:]

    def solved(xs, grid=n):
        return any(x["samples"] == grid and x["status"] == "optimal" for x in xs)

    assert starts and not starts[0]["candidate"].startswith("static")
    assert bool(static) == (not solved(starts)), [(x["candidate"], x["samples"], x["status"]) for x in solves]
    if static:
        assert static[0]["candidate"] == "static" and all(x["candidate"].startswith("static") for x in static)
    assert bool(finer) == (rescue and not solved(starts) and not solved(static))
    if finer:
        up = [x for x in finer if x["candidate"] != "finer, back"]
        assert all(x["candidate"].startswith("finer: ") for x in up)
        assert (finer[-1]["candidate"] == "finer, back") == solved(up, 2 * n - 1)
    chosen = s["chosen"]
    if limits:
        assert not any(x["samples"] == n and x["status"] == "optimal" for x in solves)
        assert all(x["candidate"].startswith("limits") for x in limits)
        if limits[-1]["candidate"] == "limits x1" and limits[-1]["status"] == "optimal":
            assert chosen == "limits x1"
    if solved(starts):
        assert not chosen.startswith(("static", "finer"))
    elif solved(static):
        assert chosen.startswith("static")
    return starts, static, finer


def test_multistart_reports_its_solves_and_is_never_worse_than_the_plain_solve():
    from spacetime.solver.ranking import SAME_COST
    from spacetime.solver.settings import MultistartSettings

    COARSE_MAX_ITER, TRUSTED_MAX_ITER = MultistartSettings().coarse_max_iter, MultistartSettings().trusted_max_iter

    cart = load_scene(ROOT / "examples" / "cartpole.toml").problem.with_samples(51)
    rng = np.random.default_rng(3)
    tr = transcribe(cart)
    Q, _ = tr.values(tr.initial_guess())
    start = {"q": Q + rng.normal(0, 0.3, Q.shape)}
    plain = st.solve(cart, init=start, multistart=False, tolerance=False)
    m = st.solve(cart, init=start, tolerance=False)
    s = _ms(m)
    assert s["name"] == "multistart" and m.ok
    labels = [x["candidate"] for x in s["solves"]]
    assert labels[:2] == ["given", "linear"]  # the start asked for, then the default guess, both on 26 first
    # 51 samples: the candidates on 26 (about a quarter of the intervals), capped at COARSE_MAX_ITER; one that
    # solved there is checked by refining onto 51 itself (contact-free: the check runs), one that did not is
    # solved on 51 too, and checked on 101 and back unless it was optimal within TRUSTED_MAX_ITER (measured
    # here: "linear" optimal on 26, "given" at the coarse limit, so solved on 51 and checked on 101)
    _passes(s, 51)
    grid = {(x["candidate"], x["samples"]): x for x in s["solves"]}
    for label in ("given", "linear"):
        coarse = grid[label, 26]
        assert coarse["iterations"] <= COARSE_MAX_ITER
        if coarse["status"] == "optimal":
            assert (label + " refined", 51) in grid
        else:
            own = grid[label, 51]
            quick = own["status"] == "optimal" and own["iterations"] <= TRUSTED_MAX_ITER
            assert (own["status"] == "optimal" and not quick) == ((label + " refined", 101) in grid)
    assert set(s["grids"]) <= {26, 51, 101} and {26, 51} <= set(s["grids"])
    # the best optimum on 51 is returned (a later solve must be really lower to replace an earlier one)
    on51 = [x for x in s["solves"] if x["samples"] == 51 and x["status"] == "optimal"]
    assert any(x["candidate"] == s["chosen"] and x["objective"] == m.objective for x in on51)
    assert m.objective <= min(x["objective"] for x in on51) + SAME_COST * max(1.0, abs(m.objective))
    assert s["iterations"] == sum(x["iterations"] for x in s["solves"])
    # a direct attempt from the given start on 51 is the single solve from it: never worse than that
    if ("given", 51) in grid:
        assert m.objective <= plain.objective + 1e-9 * abs(plain.objective) or not plain.ok


def test_multistart_ladder_and_its_cheap_failure_path():
    from spacetime.solver.multistart import coarse_samples
    from spacetime.solver.settings import MultistartSettings

    COARSE_MAX_ITER = MultistartSettings().coarse_max_iter

    cart = load_scene(ROOT / "examples" / "cartpole.toml").problem
    ladder = {n: coarse_samples(cart.with_samples(n)) for n in (26, 50, 51, 101, 151, 201, 401, 801)}
    assert ladder == {26: None, 50: None, 51: 26, 101: 26, 151: 38, 201: 101, 401: 101, 801: 201}
    # the acrobot from the line is infeasible on 26 samples: that attempt stops at the coarse limit and the
    # candidates run on the problem's own grid, with its solver built once
    # (measured: infeasible there, then on 51 too -- as for every solver tried from the line -- so the
    # static guess is tried through the same grids, and then the problem on 101 samples and back; which of
    # these paths a machine takes is its floating point's, that each follows the rules is checked)
    acro = load_scene(ROOT / "examples" / "acrobot.toml").problem.with_samples(51)
    s = _ms(st.solve(acro, tolerance=False))
    line = [x for x in s["solves"] if x["candidate"] == "linear"]
    first, *rest = line
    assert first["samples"] == 26 and first["iterations"] <= COARSE_MAX_ITER
    if first["status"] != "optimal":  # left to the problem's own grid, whose solver is built for it
        assert [x["samples"] for x in rest] == [51] and rest[0]["build_s"] > 0
    else:
        assert rest == [] and s["solves"][1]["candidate"] == "linear refined"
    _passes(s, 51)


def test_multistart_on_the_coarsest_grid_starts_with_the_single_solve_and_trusts_quick_optima():
    from spacetime.solver import CompiledProblem

    # no coarser grid: the first attempt is the single solve's NLP, bit for bit (the stage derivatives shared
    # with the check's grid, h an input, round differently: from the line the acrobot then ended infeasible)
    acro = load_scene(ROOT / "examples" / "acrobot.toml").problem.with_samples(26)
    single = CompiledProblem(acro).solve()
    m = st.solve(acro, tolerance=False)
    first = _ms(m)["solves"][0]
    assert (first["objective"], first["iterations"], first["status"]) == (single.objective, single.solver.iterations,
                                                                          single.status)
    assert not m.ok < single.ok and (not single.ok or m.objective <= single.objective)
    # a long solve is checked on 2n - 1 samples and back; a quick one is trusted (one solve, one grid)
    # (measured: the acrobot 281 iterations, then checked; the cart-pole 37, trusted)
    _trusted_or_checked(_ms(m), 26)
    cart = load_scene(ROOT / "examples" / "cartpole.toml").problem.with_samples(26)
    _trusted_or_checked(_ms(st.solve(cart, tolerance=False)), 26)


def _trusted_or_checked(s: dict, n: int) -> None:
    """The rule for a start solved on the problem's own (coarsest) grid: optimal within TRUSTED_MAX_ITER
    iterations, it is trusted (one solve on one grid); optimal after more, it is refined onto 2n - 1 samples."""
    from spacetime.solver.settings import MultistartSettings

    TRUSTED_MAX_ITER = MultistartSettings().trusted_max_iter

    _passes(s, n)
    first, *rest = s["solves"]
    assert first["candidate"] == "linear" and first["samples"] == n
    if first["status"] == "optimal" and first["iterations"] <= TRUSTED_MAX_ITER:
        assert first["check"].startswith("resolution check skipped") and not rest and s["grids"] == [n]
    else:
        assert "check" not in first
        if first["status"] == "optimal":
            assert rest[0]["samples"] == 2 * n - 1 and rest[0]["candidate"] == "linear refined"


def test_compiled_problem_solve_with_another_iteration_limit():
    from spacetime.solver import CompiledProblem

    cart = load_scene(ROOT / "examples" / "cartpole.toml").problem.with_samples(26)
    cp = CompiledProblem(cart, lazy=True, keep_best=True)
    short = cp.solve(max_iter=3)
    assert short.status == "iteration_limit" and short.solver.iterations == 3 and short.solver.build_s > cp.build_s
    full = cp.solve()
    assert full.ok and full.solver.iterations > 3
    assert cp.solve(max_iter=3).solver.iterations == 3  # the variant is kept


def test_returning_false_from_on_iterate_stops_the_whole_multistart():
    p = load_scene(Path(__file__).resolve().parents[1] / "examples" / "cartpole.toml").problem
    seen = []

    def stop_at_5(it):
        seen.append(it.iteration)
        return len(seen) < 6  # False once, at the sixth iteration the strategy reports

    m = st.solve(p, on_iterate=stop_at_5, tolerance=False)
    assert len(seen) == 6  # later solves of the strategy never reach the user's callback again
    assert _ms(m)["iterations"] <= 10 and not m.ok


def test_contact_coarse_grid_resolves_the_shortest_phase():
    from spacetime.hops import repeat_hops
    from spacetime.solver.multistart import coarse_samples, contact_coarse_samples

    jump = load_scene(Path(__file__).resolve().parents[1] / "examples" / "luxo-jump.toml").problem.with_samples(41)
    assert contact_coarse_samples(jump) == 41  # 0.35 / 0.3 / 0.35 s phases: 14, 12, 14 intervals
    assert coarse_samples(jump.with_samples(201)) == 41
    hops = repeat_hops(jump, 16)  # 641 samples: a 41-sample grid would squeeze 48 phases into 40 intervals
    assert contact_coarse_samples(hops) == 641 and coarse_samples(hops) is None
    assert coarse_samples(hops.with_samples(1281)) == 641


def test_contact_fine_grids_from_four_times_the_coarse_intervals_solve_from_the_ranked_start():
    from spacetime.solver.multistart import fine_options, from_start

    jump = load_scene(Path(__file__).resolve().parents[1] / "examples" / "luxo-jump.toml").problem
    assert not from_start(jump.with_samples(81), 41) and not from_start(jump.with_samples(160), 41)
    assert from_start(jump.with_samples(161), 41) and from_start(jump.with_samples(200), 41)
    cart = load_scene(Path(__file__).resolve().parents[1] / "examples" / "cartpole.toml").problem
    assert not from_start(cart.with_samples(401), 101)  # contact-free: the ladder's warm refinements
    from spacetime.problem import Refine

    heavy = load_scene(Path(__file__).resolve().parents[1] / "examples" / "luxo-heavy-base.toml").problem
    heavy = heavy.replaced(refine=(Refine(0.35, 0.65, 10), Refine(0.3375, 0.3625, 20), Refine(0.6375, 0.6625, 20)))
    assert heavy.n - 1 >= 4 * (heavy.samples - 1) and not from_start(heavy, heavy.samples)  # refined: warm
    opts = st.SolverOptions(options={"ipopt.mumps_pivtol": 1e-6})
    assert fine_options(jump.with_samples(200), 41, opts).options == {"ipopt.mumps_pivtol": 1e-6}  # the user's wins
    assert fine_options(jump.with_samples(200), 41, st.SolverOptions()).options["ipopt.mumps_pivtol"] == 1e-8
    assert fine_options(jump.with_samples(100), 41, opts) is opts


@pytest.mark.slow
def test_luxo_fine_grid_solves_directly_from_the_start_the_coarse_grid_ranked_best():
    """The rule on a small case: coarse grid 21 samples (phases of 6 intervals), the jump on 41 samples with the
    factor lowered to 2. The coarse grid ranks the starts; the fine grid is then one direct solve from the best
    start (no warm solve from the coarse optimum), and that solve is the single solve of the problem from that
    start with ``fine_options``, iteration for iteration."""
    import spacetime.solver.multistart as M
    from spacetime.solver.settings import MultistartSettings, StrategySettings

    ms = MultistartSettings(coarse_samples_contact=21, contact_intervals_per_phase=6, fine_from_start_factor=2)
    p = load_scene(Path(__file__).resolve().parents[1] / "examples" / "luxo-jump.toml").problem.with_samples(41)
    m = st.solve(p, settings=StrategySettings(multistart=ms), tolerance=False)
    solves = _ms(m)["solves"]
    coarse = [x for x in solves if x["samples"] == 21]
    fine = [x for x in solves if x["samples"] == 41]
    assert [x["candidate"] for x in coarse] == ["linear", "alternating"]
    ranked = [x for x in coarse if x["status"] == "optimal"]  # (measured: both)
    assert ranked, coarse
    best = min(ranked, key=lambda x: x["objective"])["candidate"]
    assert fine[0]["candidate"] == best
    if fine[0]["status"] == "optimal":  # (measured: so) nothing else is solved on the fine grid
        assert [x["candidate"] for x in fine] == [best] and m.ok and _ms(m)["chosen"] == best
    opts = M.fine_options(p, 21, st.SolverOptions(), ms)
    assert opts.options == ms.fine_ipopt_options
    cp = st.CompiledProblem(p, opts)
    single = cp.solve() if best == "linear" else cp.solve(x0=M.alternating_guess(cp.tr, ms))
    assert (single.solver.iterations, single.objective) == (fine[0]["iterations"], fine[0]["objective"])


def test_an_over_determined_nlp_is_named_with_its_rows_and_the_basis_fix():
    """Cart-pole positions in a B-spline basis with forces on the samples: the unactuated hinge keeps a
    Newtonian row per sample, more rows than unknowns. The hint counts them and names the pairing to use;
    with forces in the same basis the same scene solves."""
    cartpole = load_scene(Path(__file__).resolve().parents[1] / "examples" / "cartpole.toml").problem  # 101 samples
    m = st.solve(cartpole.with_basis(Basis("bspline")), multistart=False)
    assert not m.ok and m.solver.iterations == 0  # IPOPT never iterated (its own counter is then garbage)
    hint = m.hint
    assert "equality rows for" in hint and "'dynamics'" in hint and 'forces = "bspline"' in hint
    paired = st.solve(cartpole.with_basis(Basis("bspline"), Basis("bspline")), multistart=False)
    samples = st.solve(cartpole, multistart=False, tolerance=False)
    # never worse than 3 % above the samples basis's optimum (measured 58.711 against 58.694; the swing-up has
    # other local optima, so not "near it")
    assert samples.ok and paired.ok and paired.objective < samples.objective * 1.03, (paired.objective,
                                                                                       samples.objective)


def test_when_every_start_fails_the_static_guess_is_solved_too():
    """The acrobot swing-up in 4.294 s: from the straight line the default strategy ends infeasible on both
    its grids; the statically balanced pose sequence then solves (a swing-up that obeys its rows)."""
    acrobot = load_scene(Path(__file__).resolve().parents[1] / "examples" / "acrobot.toml").problem
    m = st.solve(acrobot.stretched(4.2936507936507935, 101), tolerance=False)
    starts, static, _ = _passes(_ms(m), 101)
    assert starts[0]["candidate"] == "linear"
    assert m.ok and m.max_violation < 1e-6


def test_when_the_static_guess_fails_too_a_finer_grid_solves_and_hands_back():
    """The acrobot on 51 samples: every start and the static one end infeasible there (as for Opti and
    Drake's SNOPT from the line); the same strategy on 101 samples solves, and 51 warm from it is optimal."""
    acrobot = load_scene(Path(__file__).resolve().parents[1] / "examples" / "acrobot.toml").problem
    m = st.solve(acrobot.with_samples(51), tolerance=False)
    _, _, finer = _passes(_ms(m), 51)
    assert m.ok and m.max_violation < 1e-6 and len(m.times) == 51
    if finer:  # (measured: so here) the way back is chosen, the grid's only optimum
        assert _ms(m)["chosen"] == "finer, back"
    # without the rescue the strategy goes no further than the static guess and the limit continuation, and
    # reports a failure as one
    from spacetime.solver.multistart import solve_multistart

    off = solve_multistart(acrobot.with_samples(51), finer_rescue=0)
    starts, static, finer = _passes(_ms(off), 51, rescue=False)
    limits = [x for x in _ms(off)["solves"] if x["candidate"] == "limits x1"]
    assert off.ok == any(x["samples"] == 51 and x["status"] == "optimal" for x in starts + static + limits)
