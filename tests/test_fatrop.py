"""The Fatrop path (solver/fatrop.py): the stage-ordered lifting is the same NLP, has Fatrop's structure,
and Fatrop reaches IPOPT's optimum; the automatic choice says what ran and why."""

import casadi as ca
import numpy as np
import pytest

from spacetime.io.scene import load_scene
from spacetime.solver import CompiledProblem, SolverOptions
from spacetime.solver import fatrop as F
from spacetime.transcription import transcribe

from conftest import EXAMPLES  # noqa: F401

pytestmark = pytest.mark.skipif(not F.available(), reason="this casadi has no fatrop plugin")


def _problem(example, n):
    return load_scene(EXAMPLES / f"{example}.toml").problem.with_samples(n)


def _blocks(L):
    """Stage of every lifted unknown, and whether it is a state."""
    stage, state = [], []
    for k in range(L.N + 1):
        stage += [k] * (L.nx[k] + L.nu[k])
        state += [True] * L.nx[k] + [False] * L.nu[k]
    return np.array(stage), np.array(state)


@pytest.mark.parametrize("example,n", [("cartpole", 21), ("acrobot", 17), ("luxo-jump", 21), ("luxo-jump", 131),
                                       ("luxo-3d-turn", 7)])  # luxo-jump 131: h < 8 ms, the linear friction rows
def test_lifting_is_the_same_nlp_with_fatrops_structure(example, n):
    tr = transcribe(_problem(example, n))
    L = F.lift(tr)
    assert not isinstance(L, str), L
    nlp = tr.nlp()
    rng = np.random.default_rng(0)
    x = tr.initial_guess() + 0.05 * rng.standard_normal(tr.nw)
    z = x[L.copies]  # every copy equal to its original
    assert np.array_equal(z[L.canon], x)
    g = np.asarray(ca.Function("g", [tr.w], [nlp["g"]])(x)).ravel()
    gL = np.asarray(ca.Function("g", [L.z], [L.g])(z)).ravel()
    np.testing.assert_allclose(gL[L.row_of], g, rtol=1e-12, atol=1e-12)
    others = np.setdiff1d(np.arange(len(gL)), L.row_of)  # the gap rows: zero on a consistent point
    assert len(others) == sum(L.nx[1:]) and np.all(gL[others] == 0)
    f = float(ca.Function("f", [tr.w], [nlp["f"]])(x))
    assert abs(float(ca.Function("f", [L.z], [L.f])(z)) - f) <= 1e-12 * max(1.0, abs(f))
    # Fatrop's structure: rows in stage order, gap rows first; the Lagrangian Hessian block diagonal by stage
    # (Fatrop would silently drop entries outside the blocks).
    stage, _ = _blocks(L)
    lam = ca.MX.sym("lam", L.g.shape[0])
    H = ca.jacobian_sparsity(ca.gradient(L.f + ca.dot(lam, L.g), L.z), L.z)
    r, c = (np.asarray(v) for v in H.get_triplet())
    assert np.all(stage[r] == stage[c])
    J = ca.jacobian_sparsity(L.g, L.z)
    jr, jc = (np.asarray(v) for v in J.get_triplet())
    row_stage = np.repeat(np.arange(L.N + 1), [(L.nx[k + 1] if k < L.N else 0) + L.ng[k] for k in range(L.N + 1)])
    assert np.all(stage[jc] >= row_stage[jr]) and np.all(stage[jc] <= row_stage[jr] + 1)
    assert sum(L.nx) + sum(L.nu) == L.z.shape[0] and sum(L.ng) + sum(L.nx[1:]) == L.g.shape[0]


def test_fatrop_reaches_ipopts_optimum_on_the_cartpole():
    """From the straight line Fatrop solves the swing-up; from IPOPT's optimum it stays there (the same NLP,
    the same KKT point). Two solvers on a nonconvex problem need not land on one local optimum from the line."""
    p = _problem("cartpole", 31)
    ci = CompiledProblem(p, SolverOptions())
    mi = ci.solve()
    cp = CompiledProblem(p, SolverOptions(name="fatrop"))
    mf = cp.solve()
    assert mf.solver.name == "fatrop" and mf.formulation["solver_choice"].startswith("fatrop")
    assert mi.ok and mf.ok
    assert mf.max_violation <= 1e-6
    warm = cp.solve(x0=ci.last["x"])
    assert warm.solver.name == "fatrop" and warm.ok
    assert abs(warm.objective - mi.objective) <= 1e-6 * abs(mi.objective)
    assert warm.max_violation <= 1e-6
    np.testing.assert_allclose(warm.q, mi.q, atol=1e-4)


def test_auto_and_fallbacks_say_which_solver_ran():
    p = _problem("cartpole", 21)
    m = CompiledProblem(p, SolverOptions(name="auto")).solve()
    assert m.solver.name == "ipopt" and m.formulation["solver_choice"].startswith("ipopt: Fatrop was measured slower")
    free = load_scene(EXAMPLES / "particle-hops.toml").problem
    if free.duration_bounds is not None:
        cp = CompiledProblem(free, SolverOptions(name="fatrop"))
        assert cp.fatrop is None and "free duration" in cp.solver_choice
    seen = []
    m = CompiledProblem(p, SolverOptions(name="fatrop"), keep_best=True).solve(on_iterate=seen.append)
    assert m.solver.name == "fatrop" and m.ok and len(seen) == 1 and seen[0].iteration == m.solver.iterations
    m = CompiledProblem(p, SolverOptions(name="fatrop", max_iter=3)).solve()  # Fatrop fails: said so, not hidden
    assert m.solver.name == "fatrop" and m.status == "iteration_limit" and m.diagnosis is not None


def test_an_experts_row_on_w_is_lifted_like_any_other():
    import spacetime as st

    p = st.Problem(st.Particle(), duration=1.0, samples=21)
    p.add(st.Position((0, 0)).at_start(), st.Position((1, 0)).at_end())
    p.minimize(st.Effort())
    tr = transcribe(p)
    tr.add_constraint("apex", tr.Q[1, 10] - tr.Q[1, 4], lb=0.3, ub=0.3, time=0.5)  # couples samples 4 and 10
    L = F.lift(tr)
    x = np.random.default_rng(1).standard_normal(tr.nw)
    g = np.asarray(ca.Function("g", [tr.w], [tr.nlp()["g"]])(x)).ravel()
    gL = np.asarray(ca.Function("g", [L.z], [L.g])(x[L.copies])).ravel()
    np.testing.assert_allclose(gL[L.row_of], g, atol=1e-12)
    mi = CompiledProblem(tr, SolverOptions(direct=False)).solve()
    mf = CompiledProblem(tr, SolverOptions(name="fatrop")).solve()
    assert mi.ok and mf.ok and mf.solver.name == "fatrop"
    assert abs(mf.objective - mi.objective) <= 1e-6 * abs(mi.objective)
    assert abs(mf.q[10, 1] - mf.q[4, 1] - 0.3) < 1e-7
