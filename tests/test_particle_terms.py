"""Every particle term does what it says, and its derivatives agree with finite differences."""

import numpy as np
import pytest

import spacetime as st
from spacetime.transcription import transcribe
from spacetime.transcription.derivcheck import check_derivatives


def base(n=81, dim=2, T=1.0, gravity=None):
    p = st.Problem(st.Particle(mass=1.0, dim=dim, gravity=gravity), duration=T, samples=n)
    z = (0.0,) * dim
    end = (1.0,) + (0.0,) * (dim - 1)
    p.add(st.Position(z).at_start(), st.Velocity(z).at_start(), st.Position(end).at_end(), st.Velocity(z).at_end())
    return p


def test_waypoint_between_samples_is_met_by_the_interpolated_motion():
    p = base(n=41).add(st.Position((0.5, 0.7)).at(0.3337).named("off grid"))
    m = st.solve(p.minimize(st.Effort()))
    assert m.ok
    assert m.sample(0.3337) == pytest.approx([0.5, 0.7], abs=1e-8)


def test_velocity_at_an_interior_time_is_the_backward_difference():
    p = base(n=51).add(st.Velocity((2.0, 1.0)).at(0.5))
    m = st.solve(p.minimize(st.Effort()))
    i = 25
    assert (m.q[i] - m.q[i - 1]) / (m.times[1] - m.times[0]) == pytest.approx([2.0, 1.0], abs=1e-8)


def test_keep_out_sphere_is_respected_at_every_sample():
    c, r = np.array([0.5, 0.0]), 0.2
    p = base(n=101).add(st.KeepOut(c, 0.2).during(0.0, 1.0).named("rock"))
    m = st.solve(p.minimize(st.Effort()))
    assert m.ok
    d = np.linalg.norm(m.q - c, axis=1)
    assert d.min() >= r - 1e-7
    assert d.min() == pytest.approx(r, abs=1e-4)  # the bound is active: the straight cubic would cross it


@pytest.mark.parametrize("form", ["squared", "box"])
def test_force_bound_limits_the_jet(form):
    free = st.solve(base(gravity=(0, 0)).minimize(st.Effort()))
    fmax = 0.8 * np.nanmax(np.linalg.norm(free.forces["jet"], axis=1))
    p = base(gravity=(0, 0)).add(st.ForceBound("jet", max=fmax, form=form)).minimize(st.Effort())
    m = st.solve(p)
    assert m.ok
    F = m.forces["jet"][1:-1]
    if form == "squared":
        assert np.linalg.norm(F, axis=1).max() <= fmax * (1 + 1e-6)
    else:
        assert np.abs(F).max() <= fmax * (1 + 1e-9)
    assert m.objective > free.objective


def test_force_bound_only_during_its_interval():
    p = base(n=101).add(st.ForceBound("jet", lower=(-1.0, -50), upper=(1.0, 50), form="box").during(0.0, 0.2))
    m = st.solve(p.minimize(st.Effort()))
    F = m.forces["jet"]
    early = (m.times <= 0.2) & ~np.isnan(F[:, 0])
    assert np.abs(F[early, 0]).max() <= 1 + 1e-9
    assert np.nanmax(np.abs(F[m.times > 0.3, 0])) > 1.5


def test_soft_goal_trades_accuracy_for_effort():
    def solve(w):
        p = st.Problem(st.Particle(), duration=1.0, samples=51)
        p.add(st.Position((0, 0)).at_start(), st.Velocity((0, 0)).at_start())
        p.add(st.Position((1.0, 0.0)).at_end().soft(w).named("arrive"))
        return st.solve(p.minimize(st.Effort()))
    loose, tight = solve(1.0), solve(1e6)
    miss = lambda m: np.linalg.norm(m.q[-1] - [1, 0])  # noqa: E731
    assert miss(tight) < 1e-3 < miss(loose)
    assert set(loose.objective_terms) == {"arrive", "effort"}
    assert sum(loose.objective_terms.values()) == pytest.approx(loose.objective)


def test_smoothness_cost_trades_effort_for_smooth_force():
    def solve(w):
        p = base().add(st.Position((0.5, 0.5)).at(0.5)).minimize(st.Effort())
        return st.solve(p.minimize(st.Smoothness(), w) if w else p)

    def roughness(m):  # h * sum |(f_{i+1} - f_i) / h|^2, recomputed from the forces
        F, h = m.forces["jet"][1:-1], m.times[1] - m.times[0]
        return h * np.sum((np.diff(F, axis=0) / h) ** 2)

    rough, smooth = solve(None), solve(1.0)
    assert smooth.objective_terms["smoothness"] == pytest.approx(roughness(smooth), rel=1e-9)
    assert roughness(smooth) < 0.9 * roughness(rough)
    assert smooth.objective_terms["effort"] > rough.objective_terms["effort"]


def every_term_problem(dim):
    z = (0.0,) * dim
    p = st.Problem(st.Particle(mass=1.3, dim=dim), duration=0.8, samples=13)
    p.add(st.Position(z).at_start(), st.Velocity(z).at_start())
    p.add(st.Position((0.4,) * dim).at(0.371))
    p.add(st.Velocity((0.1,) * dim).during(0.5, 0.7))
    p.add(st.KeepOut((0.2,) * dim, 0.1).during(0.1, 0.6))
    p.add(st.ForceBound("jet", max=30.0))
    p.add(st.ForceBound("jet", max=20.0).during(0.2, 0.4).soft(3.0).named("soft bound"))
    p.add(st.Position((1.0,) * dim).at_end().soft(10.0).named("soft end"))
    p.add(st.KeepOut((0.6,) * dim, 0.1).at(0.6).soft(2.0).named("soft rock"))
    p.minimize(st.Effort("jet")).minimize(st.Smoothness("jet"), 0.01)
    return p


@pytest.mark.parametrize("dim", [2, 3])
def test_derivatives_of_every_term_match_finite_differences(dim):
    chk = check_derivatives(transcribe(every_term_problem(dim)), seed=dim)
    assert chk.ok(1e-5), (str(chk), chk.worst[:3])


def test_jacobian_is_stage_banded():
    """Rows are sorted by stage and touch only unknowns of neighbouring stages (structure solvers exploit)."""
    import casadi as ca

    tr = transcribe(every_term_problem(2))
    nlp = tr.nlp()
    J = ca.Function("J", [nlp["x"]], [ca.jacobian(nlp["g"], nlp["x"])]).sparsity_out(0)
    rows, cols = J.get_triplet()
    row_stage = nlp["g_stage"][np.asarray(rows)]
    col_stage = tr.x_stage[np.asarray(cols)]
    assert np.all(np.diff(nlp["g_stage"]) >= 0)
    assert np.all(np.abs(row_stage - col_stage) <= 1)
