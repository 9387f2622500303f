"""The Hermite-Simpson transcription: exact where the optimum is a cubic, higher order than the finite
differences elsewhere, physical by MuJoCo's one-interval replays, exact derivatives, a normal Motion through
the CLI, and a clear refusal of what it does not handle yet."""

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

import spacetime
from spacetime.cli import app
from spacetime.errors import SceneError
from spacetime.formulation import Formulation
from spacetime.io.scene import load_scene, scene_from_dict
from spacetime.transcription import transcribe
from spacetime.transcription.collocation import HermiteSimpson, SeparatedHermiteSimpson
from spacetime.transcription.derivcheck import check_derivatives
from spacetime.validation.intervals import interval_replays

EX = Path(__file__).resolve().parents[1] / "examples"
HS = Formulation(transcription="hermite-simpson")
SEPARATED = Formulation(transcription="hermite-simpson-separated")


def _problem(name: str, samples: int, formulation: Formulation = Formulation()):
    return replace(load_scene(EX / f"{name}.toml").problem, samples=samples, formulation=formulation)


def _as_posed(problem, **kw):
    """A solve on the problem's own grid (no error control): these tests compare transcriptions grid for grid."""
    return spacetime.solve(problem, tolerance=False, **kw)


def test_the_formulation_selects_the_transcription():
    assert type(transcribe(_problem("particle", 11))).__name__ == "Transcription"
    assert type(transcribe(_problem("particle", 11, HS))) is HermiteSimpson
    assert type(transcribe(_problem("particle", 11, SEPARATED))) is SeparatedHermiteSimpson


def test_the_two_forms_have_one_solution():
    """Compressed and separated Hermite-Simpson are one discretization: from one start they reach the same
    optimum, the compressed with 2 nq + 2 nu unknowns per interval instead of 4 nq + 2 nu."""
    a = _problem("cartpole", 31, HS)
    b = _problem("cartpole", 31, SEPARATED)
    start = _as_posed(_problem("cartpole", 61))
    ma = _as_posed(a, init=start, multistart=False)
    mb = _as_posed(b, init=start, multistart=False)
    assert ma.status == mb.status == "optimal"
    assert ma.objective == pytest.approx(mb.objective, rel=1e-7)
    assert np.allclose(ma.q, mb.q, atol=1e-5)
    assert np.allclose(ma.extra["accelerations"], mb.extra["accelerations"], atol=1e-3)
    assert transcribe(a).nw == 31 * 5 + 30 * 1 and transcribe(b).nw == 31 * 7 + 30 * 3


@pytest.mark.parametrize("n", [3, 6, 11])
def test_particle_is_the_analytic_optimum_on_any_grid(n):
    """The seed's minimum-fuel particle: the optimum is the cubic x = a + (b - a)(3 s^2 - 2 s^3), which
    Hermite-Simpson represents exactly, so its cost is the analytic 108.2361 on every grid, where the finite
    differences are off by O(h^2)."""
    p = _problem("particle", n, HS)
    m = spacetime.solve(p)
    assert m.status == "optimal"
    assert m.objective == pytest.approx(108.2361, abs=1e-6)
    s = m.times / m.times[-1]
    assert np.allclose(m.q[:, 0], 3 * s**2 - 2 * s**3, atol=1e-9)
    assert np.allclose(m.q[:, 1], 0.0, atol=1e-9)
    fd = spacetime.solve(_problem("particle", n))
    assert abs(fd.objective - 108.2361) > 1e3 * abs(m.objective - 108.2361)


def test_particle_waypoints_closer_to_the_fine_optimum_than_fd():
    """The 3D particle threading waypoints around a sphere under a thrust limit (active arcs: first order for
    every scheme at the switches): the cost's error against a fine Hermite-Simpson solve is a tenth of the
    finite differences' or less on the same grid."""
    ref = spacetime.solve(_problem("particle-waypoints", 321, HS)).objective
    for n in (81, 161):
        hs = spacetime.solve(_problem("particle-waypoints", n, HS))
        fd = spacetime.solve(_problem("particle-waypoints", n))
        assert hs.status == fd.status == "optimal"
        assert abs(hs.objective - ref) < 0.1 * abs(fd.objective - ref)


def test_cartpole_cost_converges_faster_than_second_order():
    """On one branch of Kelly's cart-pole (the forces inside their limits: a smooth optimum), the cost's
    error against 201 knots falls by more than 8x from 26 to 51 knots (above O(h^3); the finite differences'
    against the same reference by about 4x, O(h^2))."""
    ref = _as_posed(_problem("cartpole", 201, HS))
    assert ref.status == "optimal"
    err, fd_err = {}, {}
    for n in (26, 51):
        hs = _as_posed(_problem("cartpole", n, HS), init=ref, multistart=False)
        fd = _as_posed(_problem("cartpole", n), init=ref, multistart=False)
        assert hs.status == fd.status == "optimal"
        err[n], fd_err[n] = abs(hs.objective - ref.objective), abs(fd.objective - ref.objective)
    assert err[51] < err[26] / 8, err
    assert err[51] < 0.1 * fd_err[51], (err, fd_err)


def _replay_worst(m) -> float:
    return float(interval_replays(m).normalized.max())


def test_cartpole_reaches_kellys_branch_and_replays_better_than_fd():
    """Kelly's cart-pole at 51 knots: an optimum at most 1 % above Kelly's 58.8 (the default strategy may find
    the lower branch that swings the cart back first), MuJoCo's one-interval replays from the plan's states
    closer than the finite differences' at the same samples; started on Kelly's branch (the finite
    differences' optimum) it is Kelly's 58.8 within 1 %."""
    hs = _as_posed(_problem("cartpole", 51, HS))
    fd = _as_posed(_problem("cartpole", 51))
    assert hs.status == fd.status == "optimal"
    assert hs.objective <= 58.8 * 1.01
    assert _replay_worst(hs) < 0.1 * _replay_worst(fd)
    kelly = _as_posed(_problem("cartpole", 51, HS), init=fd, multistart=False)
    assert kelly.status == "optimal"
    assert kelly.objective == pytest.approx(58.8, rel=0.01)
    assert np.abs(kelly.forces["push"][1:-1]).max() <= 20.0 + 1e-6


def test_acrobot_replays_better_than_fd():
    hs = _as_posed(_problem("acrobot", 51, HS))
    fd = _as_posed(_problem("acrobot", 51))
    assert hs.status == fd.status == "optimal"
    assert _replay_worst(hs) < _replay_worst(fd)
    assert np.allclose(hs.q[-1], [np.pi, 0.0], atol=1e-6)
    assert np.allclose(hs.extra["velocities"][-1], 0.0, atol=1e-6)


@pytest.mark.parametrize("form", [HS, SEPARATED], ids=["compressed", "separated"])
@pytest.mark.parametrize("name", ["particle", "cartpole", "acrobot"])
def test_derivatives_are_exact(name, form):
    """CasADi's derivatives, and for the figures the ones assembled per interval, against central
    differences."""
    tr = transcribe(_problem(name, 7, form))
    chk = check_derivatives(tr)
    assert chk.columns_checked > 0
    assert chk.ok(1e-5), str(chk)


@pytest.mark.parametrize("form", [HS, SEPARATED], ids=["compressed", "separated"])
def test_contacts_are_refused_clearly(form):
    with pytest.raises(SceneError, match="hermite-simpson does not handle contact terms yet"):
        transcribe(_problem("luxo-jump", 41, form))


def test_a_bad_transcription_is_a_scene_error():
    raw = {"character": {"type": "particle"}, "time": {"duration": 1.0, "samples": 11},
           "formulation": {"transcription": "rk4"}}
    with pytest.raises(SceneError, match="formulation.transcription"):
        scene_from_dict(raw, ".")


def test_cli_solve_validate_export(tmp_path):
    scene = tmp_path / "cartpole-hs.toml"
    text = (EX / "cartpole.toml").read_text().replace('model = "cartpole.xml"', f'model = "{EX / "cartpole.xml"}"')
    scene.write_text(text.replace("samples = 101", "samples = 41") + '\n[formulation]\ntranscription = "hermite-simpson"\n')
    out = tmp_path / "out"
    r = CliRunner().invoke(app, ["solve", str(scene), "--out", str(out), "-q"])
    assert r.exit_code == 0, r.output
    m = spacetime.Motion.load(out)
    assert m.formulation["transcription"]["transcription"] == "hermite-simpson"
    assert len(m.times) == 41 and np.shape(m.extra["velocities"]) == (41, 2)
    v = CliRunner().invoke(app, ["validate", str(out)])
    assert v.exit_code == 0, v.output
    e = CliRunner().invoke(app, ["export", str(out), "--gltf", str(tmp_path / "a.glb"), "--bvh", str(tmp_path / "a.bvh")])
    assert e.exit_code == 0, e.output
    assert (tmp_path / "a.glb").read_bytes()[:4] == b"glTF"
