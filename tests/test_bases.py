"""Bases: the particle optimum agrees across samples, B-splines and wavelets, and with the analytic
continuous optimum E = m^2 (12 |b - a|^2 / T^3 + |g|^2 T) within the discretization's own error."""

from pathlib import Path

import numpy as np
import pytest

import spacetime as st
from spacetime.basis import Basis
from spacetime.errors import SceneError
from spacetime.transcription.basis import group_operator

G = 9.81


def flight(n=201, T=1.0, m=1.0, basis=Basis(), forces=Basis()):
    p = st.Problem(st.Particle(mass=m, dim=2, gravity=(0, -G)), T, n, basis=basis, force_basis=forces)
    p.add(st.Position((0, 0)).at_start(), st.Position((1, 0)).at_end(),
          st.Velocity((0, 0)).at_start(), st.Velocity((0, 0)).at_end())
    p.minimize(st.Effort("jet"))
    return p


def analytic(T=1.0, m=1.0):
    return m**2 * (12 * 1.0 / T**3 + G**2 * T)


BASES = [
    (Basis(), Basis()),
    (Basis("bspline", control_points=12), Basis()),
    (Basis("wavelet"), Basis()),
    (Basis("wavelet", coarse=1, levels=3), Basis()),
    (Basis("bspline", control_points=12), Basis("derived")),
    (Basis("wavelet", levels=3), Basis("derived")),
    (Basis("bspline", control_points=10), Basis("bspline", control_points=10)),
]


@pytest.mark.parametrize("bq,bu", BASES, ids=lambda b: b.type)
def test_particle_optimum_agrees_across_bases(bq, bu):
    ref = st.solve(flight(), continuation=False)
    m = st.solve(flight(basis=bq, forces=bu), continuation=False)
    assert m.ok, m.solver.return_status
    # The fine-grid discretization error of the samples basis is ~0.6% at 201 samples:
    # every basis must land within it of the analytic optimum, and on the same discrete optimum.
    assert abs(ref.objective - analytic()) / analytic() < 0.01
    assert m.objective == pytest.approx(ref.objective, rel=1e-6)
    assert np.allclose(m.q, ref.q, atol=1e-6)


def test_discretization_error_shrinks_with_samples():
    errs = [abs(st.solve(flight(n), continuation=False).objective - analytic()) for n in (51, 201, 801)]
    assert errs[0] > errs[1] > errs[2]
    assert errs[2] / analytic() < 2e-3


def test_reduced_bases_use_fewer_unknowns():
    from spacetime.transcription import transcribe
    full = transcribe(flight(1001))
    bs = transcribe(flight(1001, basis=Basis("bspline", control_points=20), forces=Basis("derived")))
    assert bs.nw == 2 * 20 and full.nw == 2 * 1001 + 2 * 999


def test_wavelet_spans_the_bspline_space_of_its_finest_level():
    for n in (33, 101):
        w = group_operator(Basis("wavelet", coarse=2, levels=3), n, interior=False).matrix.toarray()
        b = group_operator(Basis("bspline", control_points=2 * 8 + 3), n, interior=False).matrix.toarray()
        assert np.linalg.matrix_rank(w) == w.shape[1] == b.shape[1]
        fit = w @ np.linalg.lstsq(w, b, rcond=None)[0]
        assert np.abs(fit - b).max() < 1e-10


def test_wavelet_is_coarse_levels_first():
    op = group_operator(Basis("wavelet", coarse=2, levels=3), 101, interior=False)
    assert list(op.levels) == sorted(op.levels)
    assert (op.levels == 0).sum() == 5 and op.size == 2 * 8 + 3


def test_clamped_bspline_ends_are_the_boundary_values():
    op = group_operator(Basis("bspline", control_points=7), 50, interior=False)
    B = op.matrix.toarray()
    assert B[0, 0] == pytest.approx(1.0) and B[-1, -1] == pytest.approx(1.0)
    assert np.allclose(B.sum(axis=1), 1.0)  # partition of unity


def test_force_bounds_hold_on_samples_in_reduced_bases():
    p = flight(101, basis=Basis("bspline", control_points=12), forces=Basis("derived"))
    p.add(st.ForceBound("jet", max=13.0))
    m = st.solve(p, continuation=False)
    assert m.ok
    assert np.nanmax(np.linalg.norm(m.forces["jet"], axis=1)) <= 13.0 + 1e-6


def test_bad_basis_is_a_scene_error():
    with pytest.raises(SceneError, match="basis.type"):
        Basis("fourier")
    with pytest.raises(SceneError, match="control_points"):
        Basis("bspline", control_points=2)


@pytest.mark.slow
def test_weak_newton_in_too_poor_a_force_basis_is_flagged():
    # Same wavelet basis for positions and forces at 801 samples, the Galerkin rows tested against the
    # hierarchy's own functions (coarse ones span the whole motion): IPOPT stops where the h^2-scaled rows
    # are within its tolerance, on a motion whose pointwise Newtonian residual is huge and whose "cost" is
    # below the true optimum; the report must flag it.
    from spacetime.formulation import Formulation

    p = flight(801, basis=Basis("wavelet"), forces=Basis("wavelet"))
    tested = {flag: p.replaced(formulation=Formulation(weak_newton_finest=flag)) for flag in (False, True)}
    ok = st.solve(flight(801, basis=Basis("wavelet"), forces=Basis("derived")), continuation=False)
    assert ok.hint is None
    m = st.solve(tested[False], continuation=False, direct=False)
    assert m.solver.name == "ipopt"
    assert m.basis["pointwise_newton_residual"] > 1.0
    assert "only on average" in m.hint and ok.objective > m.objective
    # Tested against the B-splines of the finest level (opt-in; the same span, local functions) the
    # same IPOPT stop is next to the optimum, Newton pointwise within a fraction of a newton.
    fine = st.solve(tested[True], continuation=False, direct=False)
    assert fine.solver.name == "ipopt" and fine.ok
    assert fine.basis["pointwise_newton_residual"] < 0.5
    assert fine.objective == pytest.approx(ok.objective, rel=1e-4)
    # The same QP solved exactly (one KKT factorization, the default for it) has no such defect either way:
    # it lands on the derived-force optimum with Newton holding pointwise.
    for flag in (False, True):
        exact = st.solve(tested[flag], continuation=False)
        assert exact.solver.name == "kkt" and exact.hint is None
        assert exact.objective == pytest.approx(ok.objective, rel=1e-9)
        assert exact.basis["pointwise_newton_residual"] < 1e-4


def test_articulated_limits_hold_on_samples_in_reduced_bases():
    """Joint limits and torque bounds are bounds on unknowns in the samples basis; in a reduced basis a
    sample is a combination of coefficients, so they become rows on the sample values (and still hold)."""
    from dataclasses import replace

    from spacetime.io.scene import load_scene
    from spacetime.terms.articulated import JointLimits, TorqueBound

    p = load_scene(Path(__file__).resolve().parents[1] / "examples" / "cartpole.toml").problem.with_samples(61)
    goals = [replace(g, max=12.0) if isinstance(g, TorqueBound) else g for g in p.goals]  # active: 16.5 N free
    p = p.replaced(goals=goals).with_basis(Basis("bspline", control_points=30), Basis("bspline", control_points=30))
    m = st.solve(p, multistart=False)
    assert m.ok, m.status
    u = m.forces["push"][1:-1]
    assert np.abs(u).max() <= 12.0 + 1e-6 and np.abs(u).max() > 11.9  # the bound is reached and holds
    assert any(isinstance(g, JointLimits) for g in p.goals) and np.abs(m.q[:, 0]).max() <= 2.0 + 1e-6
