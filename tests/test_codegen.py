"""The compiled NLP (SolverOptions(compile=True)) gives the same motion, and a second build hits the cache."""

import shutil

import numpy as np
import pytest

import spacetime as st
from spacetime.solver import CompiledProblem, SolverOptions


def _problem(n=21):
    p = st.Problem(st.Particle(mass=1.0, dim=2, gravity=(0, -9.81)), duration=1.0, samples=n)
    p.add(st.Position((0, 0)).at_start(), st.Position((1, 0)).at_end(),
          st.Velocity((0, 0)).at_start(), st.Velocity((0, 0)).at_end())
    p.add(st.KeepOut(center=(0.5, 0.0), radius=0.1).during(0.3, 0.7))  # nonlinear rows, a real Hessian
    p.minimize(st.Effort("jet"))
    return p


@pytest.mark.skipif(shutil.which("gcc") is None, reason="needs gcc")
def test_compiled_nlp_matches_and_is_cached(tmp_path, monkeypatch):
    monkeypatch.setenv("SPACETIME_CACHE", str(tmp_path))
    ref = CompiledProblem(_problem()).solve()
    first = CompiledProblem(_problem(), SolverOptions(compile=True))
    assert first.cache_hit is False
    m1 = first.solve()
    second = CompiledProblem(_problem(), SolverOptions(compile=True))
    assert second.cache_hit is True and second.library == first.library
    m2 = second.solve()
    # The straight line runs through the obstacle's centre: passing above it or below it costs the same
    # (gravity adds a constant to the effort of a rest-to-rest flight), and which side the solver takes is
    # decided by rounding, which compiled code does its own way: the same motion up to that mirror.
    for m in (m1, m2):
        assert m.status == "optimal"
        assert abs(m.objective - ref.objective) <= 1e-7 * ref.objective
        assert np.abs(m.q[:, 1]).max() > 0.05  # it did go round
        assert np.allclose(m.q, ref.q, atol=1e-6) or np.allclose(m.q * [1, -1], ref.q, atol=1e-6)
    other = CompiledProblem(_problem(23), SolverOptions(compile=True))  # another NLP, another library
    assert other.cache_hit is False and other.library != first.library


def test_scene_solver_compile_key(tmp_path):
    from spacetime.errors import SceneError
    from spacetime.io.scene import load_scene

    base = '[character]\ntype = "particle"\nmass = 1.0\n[time]\nduration = 1.0\nsamples = 11\n[solver]\n'
    (tmp_path / "a.toml").write_text(base + "compile = true\n")
    assert load_scene(tmp_path / "a.toml").solver.compile is True
    (tmp_path / "b.toml").write_text(base + 'compile = "yes"\n')
    with pytest.raises(SceneError, match="compile"):
        load_scene(tmp_path / "b.toml")


@pytest.mark.skipif(shutil.which("gcc") is None, reason="needs gcc")
def test_articulated_compile_compiles_only_the_stage_functions(tmp_path, monkeypatch):
    from conftest import EXAMPLES
    from spacetime.io.scene import load_scene

    monkeypatch.setenv("SPACETIME_CACHE", str(tmp_path))
    p = load_scene(EXAMPLES / "cartpole.toml").problem.with_samples(31)
    ref_cp = CompiledProblem(p)
    ref = ref_cp.solve()
    assert ref.ok, ref.status
    first = CompiledProblem(p, SolverOptions(compile=True))
    assert first.stagewise and first.cache_hit is False
    assert sorted(f.name.split("-")[1] for f in tmp_path.glob("fn-*.so")) == ["stage_hess", "stage_jac"]
    # The cart-pole has many local optima, and compiled code rounds its own way (a C compiler may fuse
    # multiply-adds), so from the straight line the two could part: the compiled NLP is checked from the
    # interpreted one's optimum, which must be its optimum too (wrong compiled derivatives move off it).
    m1 = first.solve(x0=ref_cp.last["x"])
    second = CompiledProblem(p.with_samples(31), SolverOptions(compile=True))
    assert second.cache_hit is True and second.library == first.library
    m2 = second.solve(x0=ref_cp.last["x"])
    for m in (m1, m2):
        assert m.status == "optimal"
        assert abs(m.objective - ref.objective) <= 1e-7 * ref.objective
        assert np.abs(m.q - ref.q).max() < 1e-5


@pytest.mark.skipif(shutil.which("gcc") is None, reason="needs gcc")
def test_compile_auto_compiles_large_articulated_nlps_only(tmp_path, monkeypatch):
    """compile="auto" (the default) compiles the stage functions of an articulated NLP from
    AUTO_COMPILE_MIN_SAMPLES samples on, and nothing below; a bad value is a clear error."""
    from conftest import EXAMPLES
    from spacetime.errors import SceneError
    from spacetime.io.scene import load_scene
    from spacetime.solver.backends import AUTO_COMPILE_MIN_SAMPLES

    monkeypatch.setenv("SPACETIME_CACHE", str(tmp_path / "cache"))
    assert SolverOptions().compile == "auto"
    p = load_scene(EXAMPLES / "cartpole.toml").problem
    small = CompiledProblem(p.with_samples(AUTO_COMPILE_MIN_SAMPLES - 1))
    assert small.stagewise and small.library is None
    large = CompiledProblem(p.with_samples(AUTO_COMPILE_MIN_SAMPLES))
    assert large.stagewise and large.library is not None and large.library.exists()
    off = CompiledProblem(p.with_samples(AUTO_COMPILE_MIN_SAMPLES), SolverOptions(compile=False))
    assert off.library is None
    a = large.solve()
    b = off.solve(x0=large.last["x"])  # the compiled NLP's optimum is the uncompiled one's (nonconvex: not from the line)
    assert a.ok and b.ok and abs(a.objective - b.objective) < 1e-6 * b.objective
    with pytest.raises(SceneError, match="solver.compile"):
        SolverOptions(compile="yes")
    with pytest.raises(SceneError, match="solver.compile"):
        SolverOptions(compile=1)


@pytest.mark.skipif(shutil.which("gcc") is None, reason="needs gcc")
def test_compile_auto_falls_back_when_the_cache_cannot_be_written(tmp_path, monkeypatch):
    """"auto" only speeds things up: a cache that cannot be written leaves the NLP uncompiled, with the same
    optimum; an explicit compile=True says what went wrong."""
    from conftest import EXAMPLES
    from spacetime.io.scene import load_scene
    from spacetime.solver.backends import AUTO_COMPILE_MIN_SAMPLES

    blocker = tmp_path / "not-a-directory"
    blocker.write_text("")
    monkeypatch.setenv("SPACETIME_CACHE", str(blocker / "cache"))
    p = load_scene(EXAMPLES / "cartpole.toml").problem.with_samples(AUTO_COMPILE_MIN_SAMPLES)
    auto = CompiledProblem(p)
    assert auto.stagewise and auto.library is None
    assert auto.solve().ok
    with pytest.raises(OSError):
        CompiledProblem(p, SolverOptions(compile=True))
