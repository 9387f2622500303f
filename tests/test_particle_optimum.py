"""The jet particle against things we did not write: the analytic continuous optimum, an independent
KKT solve of the discrete problem, and Newton's law re-checked from the written file alone."""

import json

import numpy as np
import pytest
import scipy.sparse as sp
import scipy.sparse.linalg as spla

import spacetime as st

M, T, G = 1.0, 1.0, np.array([0.0, -9.81])
A, B = np.array([0.0, 0.0]), np.array([1.0, 0.0])
E_STAR = M**2 * (12 * np.sum((B - A) ** 2) / T**3 + np.sum(G**2) * T)  # 108.2361


def rest_to_rest(n: int, mass: float = M) -> st.Problem:
    p = st.Problem(st.Particle(mass=mass, dim=2, gravity=G), duration=T, samples=n)
    p.add(st.Position(A).at_start(), st.Position(B).at_end(), st.Velocity((0, 0)).at_start(), st.Velocity((0, 0)).at_end())
    p.minimize(st.Effort("jet"))
    return p


def kkt_optimum(n: int, mass: float = M) -> float:
    """The discrete problem solved as one sparse KKT system, written independently of the library."""
    h = T / (n - 1)
    nx, nf = 2 * n, 2 * (n - 2)
    # Unknowns z = [x (n x 2, row-major), f ((n-2) x 2)].
    rows, cols, vals, rhs = [], [], [], []
    r = 0
    for i in range(1, n - 1):
        for d in range(2):
            for j, c in ((i - 1, 1.0), (i, -2.0), (i + 1, 1.0)):
                rows.append(r); cols.append(2 * j + d); vals.append(mass * c / h**2)
            rows.append(r); cols.append(nx + 2 * (i - 1) + d); vals.append(-1.0)
            rhs.append(mass * G[d]); r += 1
    for d in range(2):
        rows += [r]; cols += [d]; vals += [1.0]; rhs.append(A[d]); r += 1
        rows += [r]; cols += [2 * (n - 1) + d]; vals += [1.0]; rhs.append(B[d]); r += 1
        rows += [r, r]; cols += [2 + d, d]; vals += [1 / h, -1 / h]; rhs.append(0.0); r += 1
        rows += [r, r]; cols += [2 * (n - 1) + d, 2 * (n - 2) + d]; vals += [1 / h, -1 / h]; rhs.append(0.0); r += 1
    Aeq = sp.csr_matrix((vals, (rows, cols)), shape=(r, nx + nf))
    H = sp.diags(np.r_[np.zeros(nx), np.full(nf, 2 * h)])
    K = sp.bmat([[H, Aeq.T], [Aeq, None]], format="csc")
    z = spla.spsolve(K, np.r_[np.zeros(nx + nf), rhs])
    f = z[nx: nx + nf]
    return float(h * f @ f)


@pytest.mark.parametrize("n", [11, 101, 1001])
def test_discrete_optimum_matches_independent_kkt_solve(n):
    m = st.solve(rest_to_rest(n))
    assert m.status == "optimal"
    assert m.objective == pytest.approx(kkt_optimum(n), rel=1e-8)


def test_discrete_optimum_converges_to_the_analytic_continuous_optimum():
    ns = [26, 51, 101, 201, 401]
    errs = [abs(st.solve(rest_to_rest(n)).objective - E_STAR) for n in ns]
    assert all(b < a for a, b in zip(errs, errs[1:])), errs
    # First-order convergence: halving h halves the error (the rest conditions are first-order differences).
    orders = [np.log2(a / b) for a, b in zip(errs, errs[1:])]
    assert all(0.8 < o < 1.3 for o in orders), orders
    assert errs[-1] / E_STAR < 2e-3


def test_mass_scales_the_optimum_quadratically():
    m2 = st.solve(rest_to_rest(201, mass=2.0)).objective
    m1 = st.solve(rest_to_rest(201, mass=1.0)).objective
    assert m2 == pytest.approx(4 * m1, rel=1e-9)


def test_path_is_the_hermite_cubic():
    n = 401
    m = st.solve(rest_to_rest(n))
    s = m.times / T
    cubic = A + np.outer(3 * s**2 - 2 * s**3, B - A)
    assert np.max(np.abs(m.q - cubic)) < 5e-3


def test_every_newtonian_constraint_holds_from_the_file_alone(tmp_path):
    m = st.solve(rest_to_rest(101))
    m.save(tmp_path / "motion.json")
    d = json.loads((tmp_path / "motion.json").read_text())
    assert d["format"] == "spacetime.motion/2" and d["status"] == "optimal"
    x = np.array(d["q"])
    f = np.array(d["forces"]["jet"][1:-1], dtype=float)
    assert d["forces"]["jet"][0] == [None, None] and d["forces"]["jet"][-1] == [None, None]
    t = np.array(d["times"])
    h = t[1] - t[0]
    mass = d["scene"]["character"]["mass"]
    g = np.array(d["scene"]["character"]["gravity"])
    residual = mass * (x[2:] - 2 * x[1:-1] + x[:-2]) / h**2 - f - mass * g
    assert np.max(np.abs(residual)) < 1e-6 * np.max(np.abs(f))
    assert np.allclose(x[0], A) and np.allclose(x[-1], B)
    assert d["objective"] == pytest.approx(h * np.sum(f**2), rel=1e-10)
    assert d["objective_terms"] == {"effort": pytest.approx(d["objective"])}
    assert set(d["solver"]) >= {"name", "iterations", "wall_s", "build_s"}
    assert d["bodies"]["particle"]["position"][5][:2] == pytest.approx(d["q"][5])


def test_sqp_reaches_the_same_optimum():
    p = rest_to_rest(101)
    a = st.solve(p, "ipopt")
    b = st.solve(p, "sqp")
    assert b.status == "optimal"
    assert b.objective == pytest.approx(a.objective, rel=1e-7)
    assert np.allclose(a.q, b.q, atol=1e-7)


def test_motion_round_trips_through_json(tmp_path):
    m = st.solve(rest_to_rest(21))
    m2 = st.Motion.load(m.save(tmp_path / "motion.json"))
    assert np.allclose(m2.q, m.q) and m2.status == m.status and m2.objective == m.objective
    assert np.isnan(m2.forces["jet"][0]).all()
    assert m2.sample(0.5) == pytest.approx(m.sample(0.5))
