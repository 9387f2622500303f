"""Stage-by-stage derivatives (transcription/stagewise.py): the same Jacobian and Hessian as CasADi's."""

import casadi as ca
import numpy as np
import pytest

from spacetime.formulation import Formulation
from spacetime.io.scene import load_scene
from spacetime.solver import CompiledProblem, SolverOptions
from spacetime.transcription import transcribe
from spacetime.transcription.derivcheck import check_derivatives

from conftest import EXAMPLES  # noqa: F401  (the examples directory)


def _tr(example: str, n: int):
    return transcribe(load_scene(EXAMPLES / f"{example}.toml").problem.with_samples(n))


@pytest.mark.parametrize("example,n,basis", [("cartpole", 21, None), ("acrobot", 17, None), ("luxo-jump", 21, None),
                                             ("luxo-3d-turn", 7, None), ("cartpole", 21, "bspline"),
                                             ("cartpole", 23, "wavelet"), ("luxo-jump", 31, "bspline:18"),
                                             ("luxo-jump", 41, "wavelet"), ("cartpole", 23, "wavelet+w"),
                                             ("cartpole", 21, "forces:bspline"), ("acrobot", 21, "forces:wavelet")])
def test_stagewise_derivatives_equal_casadis(example, n, basis):
    """Samples basis, and reduced position bases (J = J_y B, H = B^T H_y B through the sparse operator)."""
    from spacetime.basis import Basis

    p = load_scene(EXAMPLES / f"{example}.toml").problem.with_samples(n)
    expert = basis is not None and basis.endswith("+w")  # a term on the coefficients w: the other rows stay in w
    basis = basis[:-2] if expert else basis
    forces = basis is not None and basis.startswith("forces:")  # weak Newtonian rows (a reduced force basis)
    if forces:
        p = p.with_basis(force_basis=Basis(basis[7:]))
    elif basis:  # "bspline:18": 18 control points (the default is too coarse for the Luxo's contact phases)
        kind, _, cp = basis.partition(":")
        p = p.with_basis(Basis(kind, control_points=int(cp)) if cp else Basis(kind))
    tr = transcribe(p)
    assert tr.basis_q.is_identity == (basis is None or forces) and tr.basis_u.is_identity == (not forces)
    if expert:
        tr.add_cost("on w", ca.sumsqr(tr.w[:5]))
    fns = tr.stagewise_derivatives()
    assert fns is not None
    ej, eh, H = _max_errors(tr, fns, seed=1)
    assert ej <= 1e-10 and eh <= 1e-10, (ej, eh)
    assert np.abs(np.tril(H, -1)).max() == 0.0  # IPOPT reads the upper triangle


@pytest.mark.parametrize("example,n", [("cartpole", 21), ("luxo-jump", 21)])
def test_parametric_stagewise_derivatives_equal_casadis_at_other_parameter_values(example, n):
    """A parametric NLP (goal targets and weights as p, the editor's): the stage derivatives with p as an
    input, exact at values of p other than the ones it was built with."""
    from spacetime.transcription.nlp import Transcription

    tr = Transcription(load_scene(EXAMPLES / f"{example}.toml").problem.with_samples(n), parametric=True)
    fns = tr.stagewise_derivatives()
    assert fns is not None
    nlp = tr.nlp()
    w, pp, f, g = nlp["x"], nlp["p"], nlp["f"], nlp["g"]
    rng = np.random.default_rng(3)
    x = tr.initial_guess() + 0.05 * rng.standard_normal(tr.nw)
    p = tr.p_values + 0.1 + 0.05 * rng.standard_normal(len(tr.p_values))
    lam = rng.standard_normal(g.shape[0])
    L, sf = ca.MX.sym("l", g.shape[0]), ca.MX.sym("sf")
    ref = ca.Function("ref", [w, pp, sf, L], [ca.jacobian(g, w), ca.triu(ca.hessian(sf * f + ca.dot(L, g), w)[0])])
    Jr, Hr = (np.asarray(ca.DM(v).full()) for v in ref(x, p, 0.7, lam))
    J = np.asarray(ca.DM(fns["jac_g"](x, p)[1]).full())
    H = np.asarray(ca.DM(fns["hess_lag"](x, p, 0.7, lam)).full())
    assert np.abs(J - Jr).max() <= 1e-10 * max(1.0, np.abs(Jr).max())
    assert np.abs(H - Hr).max() <= 1e-10 * max(1.0, np.abs(Hr).max())
    assert np.abs(H - np.asarray(ca.DM(fns["hess_lag"](x, tr.p_values, 0.7, lam)).full())).max() > 0  # p enters


def _max_errors(tr, fns, seed: int = 2):
    """Largest differences of the stage-wise Jacobian and Hessian from CasADi's, relative, at a random point
    (and the stage-wise Hessian there)."""
    nlp = tr.nlp()
    w, f, g = nlp["x"], nlp["f"], nlp["g"]
    rng = np.random.default_rng(seed)
    x = tr.initial_guess() + 0.05 * rng.standard_normal(tr.nw)
    lam = rng.standard_normal(g.shape[0])
    L, sf = ca.MX.sym("l", g.shape[0]), ca.MX.sym("sf")
    ref = ca.Function("ref", [w, sf, L], [ca.jacobian(g, w), ca.triu(ca.hessian(sf * f + ca.dot(L, g), w)[0])])
    Jr, Hr = (np.asarray(ca.DM(v).full()) for v in ref(x, 0.7, lam))
    J = np.asarray(ca.DM(fns["jac_g"](x, ca.DM(0, 1))[1]).full())
    H = np.asarray(ca.DM(fns["hess_lag"](x, ca.DM(0, 1), 0.7, lam)).full())
    return np.abs(J - Jr).max() / max(1.0, np.abs(Jr).max()), np.abs(H - Hr).max() / max(1.0, np.abs(Hr).max()), H


@pytest.mark.parametrize("example,grids", [("cartpole", (26, 51, 26)), ("acrobot", (17, 33)),
                                           ("luxo-jump", (21, 41))])
def test_grids_of_one_solve_share_the_stage_derivatives(example, grids, monkeypatch):
    """With one SharedDynamics (the grids of one solve) the stage Jacobian and Hessian are derived once,
    with the step an input, and each grid binds its own h: still CasADi's derivatives on every grid.
    Without it every transcription derives its own."""
    from spacetime.transcription import stagewise as sw
    from spacetime.transcription.shared import SharedDynamics

    calls = []
    real = sw._stage_function
    monkeypatch.setattr(sw, "_stage_function", lambda *a, **k: calls.append(1) or real(*a, **k))
    p = load_scene(EXAMPLES / f"{example}.toml").problem
    cse = set()
    shared = SharedDynamics()
    for n in grids:
        tr = transcribe(p.with_samples(n), shared=shared)
        ej, eh, _ = _max_errors(tr, tr.stagewise_derivatives())
        assert ej <= 1e-10 and eh <= 1e-10, (n, ej, eh)
        cse.add((n - 2) * tr.model.residual_for_derivatives_h().n_instructions() >= sw.CSE_MIN_WORK)
    assert len(calls) == len(cse)  # once per cse choice, not once per grid
    tr = transcribe(p.with_samples(grids[0]))
    tr.stagewise_derivatives()
    assert len(calls) == len(cse) + 1  # nothing shared: its own
    tr = transcribe(p.with_samples(grids[0]), shared=shared.with_stages(False))
    tr.stagewise_derivatives()
    assert len(calls) == len(cse) + 2  # the same store without shared stages: its own too


@pytest.mark.parametrize("basis", [None, "wavelet"])
def test_derivative_checker_checks_the_stagewise_functions(basis):
    from spacetime.basis import Basis

    p = load_scene(EXAMPLES / "luxo-jump.toml").problem.with_samples(15 if basis is None else 41)
    tr = transcribe(p.with_basis(Basis(basis)) if basis else p)
    assert tr.stagewise_derivatives() is not None
    chk = check_derivatives(tr, seed=2)
    assert chk.ok(1e-5), (str(chk), chk.worst[:3])


def _arm(basis):
    """A fully actuated arm: reduced position bases with sample forces are not overconstrained there (the
    underactuated examples' Newtonian rows outnumber their unknowns in a reduced position basis)."""
    from pathlib import Path

    import spacetime as st
    from spacetime.basis import Basis
    from spacetime.character.multibody import Multibody
    from spacetime.terms.articulated import Pose, Rest

    c = Multibody(Path(__file__).parent / "fixtures" / "arm2_motors.xml")
    q, u = (basis.split("/") + [None])[:2]
    p = st.Problem(c, 1.0, 41, basis=Basis(q), force_basis=Basis(u) if u else Basis())
    p.add(Pose((0.0, 0.0)).at_start(), Pose((2.0, -1.0)).at_end(), Rest().at_start(), Rest().at_end())
    return p.minimize(st.Effort())


@pytest.mark.parametrize("basis", [None, "bspline", "wavelet", "wavelet/bspline"])
def test_stagewise_solve_reaches_the_same_optimum(basis):
    """The stage-wise derivatives round differently from CasADi's, and on a nonconvex problem that may part
    two solves from the line: the solve with CasADi's derivatives, started at the stage-wise optimum, stays
    there (the same KKT point; wrong stage-wise derivatives would move it)."""
    p = load_scene(EXAMPLES / "cartpole.toml").problem.with_samples(41) if basis is None else _arm(basis)
    cp = CompiledProblem(p, SolverOptions())
    assert cp.stagewise
    m = cp.solve()
    ref_cp = CompiledProblem(p.replaced(formulation=Formulation(stagewise=False)), SolverOptions())
    assert not ref_cp.stagewise
    ref = ref_cp.solve(x0=cp.last["x"])
    assert m.ok and ref.ok
    assert abs(m.objective - ref.objective) <= 1e-8 * abs(ref.objective)
    assert np.abs(m.q - ref.q).max() < 1e-5


def test_reduced_bases_get_stage_derivatives_and_the_expert_api_rebuilds_them():
    from spacetime.basis import Basis

    p = load_scene(EXAMPLES / "cartpole.toml").problem.with_samples(21)
    plain = p.replaced(goals=[g for g in p.goals if type(g).__name__ not in ("JointLimits", "TorqueBound")])
    # reduced bases get them too (a free duration and derived forces keep CasADi's)
    assert transcribe(plain.with_basis(Basis(), Basis("bspline", control_points=8))).stagewise_derivatives() is not None
    assert transcribe(plain.with_basis(Basis("bspline", control_points=8))).stagewise_derivatives() is not None
    tr = transcribe(p)
    before = tr.stagewise_derivatives()
    tr.add_cost("extra", ca.sumsqr(tr.Q[:, 3]))  # the expert API: the functions are rebuilt with the NLP
    after = tr.stagewise_derivatives()
    assert after is not before
    x = tr.initial_guess()
    H = np.asarray(ca.DM(after["hess_lag"](x, ca.DM(0, 1), 1.0, np.zeros(tr.nlp()["g"].shape[0]))).full())
    assert np.allclose(H[tr.q_idx[3], tr.q_idx[3]], 2.0)  # d^2/dq^2 of |q_3|^2, nothing else on q


def test_derived_forces_on_a_fully_actuated_figure_reach_the_samples_optimum():
    """'derived' forces (u computed from q) on a fully actuated arm: the same optimum as force unknowns.
    (The default guess used to crash there: derived forces have no unknowns to guess.)"""
    from pathlib import Path

    import spacetime as st
    from spacetime.basis import Basis
    from spacetime.character.multibody import Multibody
    from spacetime.terms.articulated import Pose, Rest

    c = Multibody(Path(__file__).parent / "fixtures" / "arm2_motors.xml")

    def prob(fb):
        p = st.Problem(c, 1.0, 41, force_basis=fb)
        p.add(Pose((0.0, 0.0)).at_start(), Pose((2.0, -1.0)).at_end(), Rest().at_start(), Rest().at_end())
        return p.minimize(st.Effort())

    # (the arm's dynamics make it nonconvex: the force unknowns are solved from the derived forces' optimum,
    # which is theirs too; from the line the two need not meet, though they do here)
    b = CompiledProblem(prob(Basis("derived"))).solve()
    a = CompiledProblem(prob(Basis())).solve(init=b)
    assert a.ok and b.ok
    assert abs(a.objective - b.objective) <= 1e-6 * a.objective
    assert np.abs(a.q - b.q).max() < 1e-5
