"""Every example scene solves to an optimum with its own settings (the README's promise)."""

from pathlib import Path

import numpy as np
import pytest

import spacetime as st
from spacetime.io.scene import load_scene

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("name", ["particle.toml", "particle-waypoints.toml",
                                  pytest.param("particle-hops.toml", marks=pytest.mark.slow)])
def test_example_solves(name):
    sc = load_scene(ROOT / "examples" / name)
    m = st.solve(sc.problem, sc.solver, **sc.strategy)
    assert m.ok, m.hint


@pytest.mark.slow
def test_hops_example_jumps_over_the_humps_with_few_coefficients():
    sc = load_scene(ROOT / "examples/particle-hops.toml")
    m = st.solve(sc.problem, sc.solver, **sc.strategy)
    assert m.ok and 2.0 <= m.free_duration <= 8.0
    for c in (1.0, 3.0, 5.0, 7.0):
        assert np.all(np.hypot(m.q[:, 0] - c, m.q[:, 1]) >= 1.0 - 1e-6)
    assert m.basis["unknowns_used"] * 10 < 2 * 401 + 2 * 399
