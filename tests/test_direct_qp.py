"""The direct KKT path (spacetime.solver.direct): the same optimum and multipliers as IPOPT on the QPs it
takes, and IPOPT for everything it must not take (bounds, inequalities, nonlinear rows, nonconvex or
inconsistent problems)."""

import casadi as ca
import numpy as np
import pytest

import spacetime as st
from spacetime.solver.solve import CompiledProblem
from spacetime.solver.backends import SolverOptions
from spacetime.transcription.nlp import transcribe

G = (0.0, -9.81)


def rest_to_rest(n: int = 101, dim: int = 2) -> st.Problem:
    a, b = np.zeros(dim), np.r_[1.0, np.zeros(dim - 1)]
    p = st.Problem(st.Particle(mass=1.3, dim=dim, gravity=G if dim == 2 else (0, 0, -9.81)), duration=1.2, samples=n)
    p.add(st.Position(a).at_start(), st.Position(b).at_end(), st.Velocity(np.zeros(dim)).at_start(),
          st.Velocity(np.zeros(dim)).at_end())
    p.minimize(st.Effort("jet"))
    return p


@pytest.mark.parametrize("n", [11, 201])
def test_same_optimum_and_multipliers_as_ipopt(n):
    direct, ipopt = CompiledProblem(rest_to_rest(n)), CompiledProblem(rest_to_rest(n), SolverOptions(direct=False))
    a, b = direct.solve(), ipopt.solve()
    assert a.solver.name == "kkt" and b.solver.name == "ipopt"
    assert a.status == "optimal" and "direct KKT" in a.solver.return_status
    assert a.objective == pytest.approx(b.objective, rel=1e-10)
    assert np.allclose(a.q, b.q, atol=1e-9)
    assert np.allclose(a.forces["jet"][1:-1], b.forces["jet"][1:-1], atol=1e-6)
    la, lb = direct.last["lam_g"], ipopt.last["lam_g"]
    assert np.allclose(la, lb, atol=1e-6 * max(1.0, np.abs(lb).max()))
    assert a.max_violation < 1e-8


def test_waypoints_and_smoothness_in_3d_take_the_direct_path():
    p = rest_to_rest(61, dim=3)
    p.add(st.Position((0.5, 0.2, 0.3)).at(0.4))  # between samples: an interpolated row
    p.minimize(st.Smoothness("jet", weight=0.01))
    a, b = st.solve(p), st.solve(p, direct=False)
    assert a.solver.name == "kkt" and a.ok and b.ok
    assert a.objective == pytest.approx(b.objective, rel=1e-9)
    assert np.allclose(a.q, b.q, atol=1e-8)


def test_the_optimum_is_the_kkt_point_of_the_nlp():
    """Stationarity and feasibility checked with CasADi derivatives written here, not the solver's."""
    tr = transcribe(rest_to_rest(41))
    cp = CompiledProblem(tr)
    m = cp.solve()
    assert m.solver.name == "kkt"
    nlp = tr.nlp()
    x, lam = cp.last["x"], cp.last["lam_g"]
    J = ca.Function("J", [nlp["x"]], [ca.jacobian(nlp["g"], nlp["x"])])(x)
    grad = ca.Function("gf", [nlp["x"]], [ca.gradient(nlp["f"], nlp["x"])])(x)
    assert np.abs(np.asarray(grad + J.T @ lam)).max() < 1e-9
    g = np.asarray(ca.Function("g", [nlp["x"]], [nlp["g"]])(x)).ravel()
    assert np.abs(g - nlp["lbg"]).max() < 1e-12


@pytest.mark.parametrize("extra", [
    st.ForceBound("jet", max=30.0),                                   # bounds on the unknowns / a cone
    st.KeepOut(center=(0.5, 0.1), radius=0.05).during(0.3, 0.7),      # an inequality, nonconvex
])
def test_bounds_and_inequalities_go_to_ipopt(extra):
    p = rest_to_rest(51)
    p.add(extra)
    m = st.solve(p, continuation=False)
    assert m.solver.name == "ipopt"


def test_sqp_and_free_duration_are_not_taken():
    assert st.solve(rest_to_rest(31), "sqp").solver.name == "sqp"
    p = st.Problem(st.Particle(mass=1.0, dim=2, gravity=G), duration=1.0, samples=31, duration_bounds=(0.5, 2.0))
    p.add(st.Position((0, 0)).at_start(), st.Position((1, 0)).at_end())
    p.minimize(st.Effort("jet"))
    p.minimize(st.Duration())
    assert st.solve(p, continuation=False).solver.name == "ipopt"  # h is an unknown: rows are not linear


def test_inconsistent_rows_fail_like_ipopt():
    p = rest_to_rest(21)
    p.add(st.Position((0.0, 0.5)).at_start())  # contradicts Position((0, 0)).at_start()
    m = st.solve(p)
    assert m.solver.name == "ipopt"
    assert m.status != "optimal"
    assert any(v.term == "position" and v.time == 0.0 for v in m.violations)


def test_a_nonconvex_quadratic_is_left_to_ipopt():
    tr = transcribe(rest_to_rest(21))
    tr.add_cost("anti", -10.0 * ca.sumsqr(tr.Q[:, 5] - tr.Q[:, 6]))  # indefinite Hessian
    cp = CompiledProblem(tr, SolverOptions(max_iter=50))
    assert cp.direct is None
    assert cp.solve().solver.name == "ipopt"


def test_an_indefinite_hessian_with_a_positive_diagonal_is_left_to_ipopt():
    tr = transcribe(rest_to_rest(21))
    a, b = tr.Q[0, 5], tr.Q[0, 6]
    tr.add_cost("saddle", a**2 + b**2 + 4 * a * b)  # diagonal 2, 2 and off-diagonal 4: eigenvalue -2
    cp = CompiledProblem(tr, SolverOptions(max_iter=50))
    assert cp.direct is None


def test_a_gram_hessian_in_a_wavelet_basis_takes_the_direct_path():
    # derived forces in a wavelet basis: the effort's Hessian is B^T D^T D B, PSD but not diagonally dominant
    p = rest_to_rest(101).with_basis(st.Basis("wavelet"), st.Basis("derived"))
    a, b = st.solve(p, continuation=False), st.solve(p, continuation=False, direct=False)
    assert a.solver.name == "kkt" and b.solver.name == "ipopt" and a.ok and b.ok
    assert a.objective == pytest.approx(b.objective, rel=1e-8)
    assert np.allclose(a.q, b.q, atol=1e-7)


def test_direct_off_from_a_scene(tmp_path):
    from spacetime.io.scene import load_scene

    src = (tmp_path / "s.toml")
    src.write_text("""
[character]
type = "particle"
mass = 1.0
dim = 2
gravity = [0, -9.81]
[time]
duration = 1.0
samples = 21
[solver]
direct = false
[[constraint]]
type = "position"
at = "start"
value = [0, 0]
[[constraint]]
type = "position"
at = "end"
value = [1, 0]
[[objective]]
type = "effort"
force = "jet"
""")
    sc = load_scene(src)
    assert sc.solver.direct is False
    assert st.solve(sc.problem, sc.solver).solver.name == "ipopt"
    assert st.solve(sc.problem).solver.name == "kkt"


def test_the_report_says_which_path_solved_it(tmp_path):
    from spacetime.io.report import report_text

    m = st.solve(rest_to_rest(21))
    text = report_text(m)
    assert "kkt" in text and "direct KKT solve" in text
    d = m.to_dict()
    assert d["solver"]["name"] == "kkt" and d["solver"]["iterations"] == 1
    assert "ipopt" in report_text(st.solve(rest_to_rest(21), direct=False))
