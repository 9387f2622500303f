"""Free final time for articulated figures: the duration T is an unknown, h = T / (n - 1) symbolic in the
Newtonian rows, the ghost rest rows, the efforts and the muscle terms (Witkin & Kass let time "float")."""

from __future__ import annotations

import numpy as np
import pytest

import spacetime as st
from spacetime.character.multibody import MUSCLE_CHANNEL, Multibody
from spacetime.errors import SceneError
from spacetime.io.scene import load_scene
from spacetime.problem import Problem
from spacetime.terms.articulated import Pose, Rest
from spacetime.terms.library import Effort
from spacetime.transcription import transcribe
from spacetime.transcription.derivcheck import check_derivatives
from spacetime.validate import inverse_check

from conftest import EXAMPLES

W = 10.0  # weight of the time in effort + W T


def _cartpole(n: int = 51, bounds=(1.0, 4.0)) -> tuple[Problem, Problem]:
    base = load_scene(EXAMPLES / "cartpole.toml").problem.with_samples(n)
    free = base.replaced(duration_bounds=bounds)
    free.minimize(st.Duration(), weight=W)
    return base, free


def test_cartpole_effort_plus_time_is_the_minimum_over_fixed_durations():
    """The free optimum T* is where effort(T) + W T is least: the same problem with the duration fixed at T*
    (solved warm from it) has the same effort, and fixed at 0.95 T* or 1.05 T* a larger total. MuJoCo's
    inverse dynamics agrees with the forces on the solved grid (times scaled to T*)."""
    base, free = _cartpole()
    m = st.solve(free)
    assert m.ok, m.status
    T = m.free_duration
    assert 1.0 < T < 4.0 and abs(m.times[-1] - T) < 1e-12
    effort = m.objective_terms["effort"]
    assert abs(m.objective_terms["time"] - W * T) < 1e-9 * W * T
    at = st.solve(base.replaced(duration=T), init=m)
    assert at.ok and abs(at.objective - effort) < 1e-6 * effort, (at.objective, effort)
    for f in (0.95, 1.05):
        other = st.solve(base.replaced(duration=T * f), init=m)
        assert other.ok and other.objective + W * T * f > m.objective + 1e-3, (f, other.objective, m.objective)
    assert inverse_check(m).max_rel < 1e-8


def test_free_time_derivatives_match_finite_differences():
    _, free = _cartpole(21)
    chk = check_derivatives(transcribe(free), seed=3)
    assert chk.ok(1e-5), chk


def _pendulum(tmp_path) -> Multibody:
    path = tmp_path / "pendulum.xml"
    path.write_text("""<mujoco><option gravity="0 0 -9.81"/><worldbody><body name="arm">
  <joint name="shoulder" type="hinge" axis="0 1 0"/>
  <inertial pos="0 0 -0.5" mass="1" diaginertia="0.02 0.02 0.02"/></body></worldbody>
  <actuator><position name="biceps" joint="shoulder" kp="40" kv="2"/></actuator></mujoco>""")
    return Multibody(path)


def test_muscle_effort_with_free_time_integrates_over_the_solved_steps(tmp_path):
    """A muscle's effort is the integral of its force f = kp (target - q) - kv q' over the motion: with the
    duration free, the reported effort equals that integral recomputed from the motion on its solved grid
    (central differences at the solved h), not at the nominal one."""
    c = _pendulum(tmp_path)
    p = Problem(c, 1.5, 61, duration_bounds=(0.8, 3.0))
    p.add(Pose((0.0,)).at_start(), Pose((1.0,)).at_end(), Rest().at_start(), Rest().at_end())
    p.minimize(Effort(force=MUSCLE_CHANNEL))
    p.minimize(st.Duration(), weight=0.5)
    m = st.solve(p)
    assert m.ok, m.status
    T = m.free_duration
    assert abs(T - 1.5) > 0.05  # it did float
    h = T / 60
    q = np.asarray(m.q, float)[:, 0]
    target = np.asarray(m.articulated.muscle_targets.values, float)[1:-1, 0]
    v = (q[2:] - q[:-2]) / (2 * h)
    act = c.muscles[0]
    f = act.kp * (target - act.gear * q[1:-1]) - act.kv * act.gear * v
    assert abs(m.objective_terms["effort"] - h * np.sum(f**2)) < 1e-6 * m.objective_terms["effort"]
    assert inverse_check(m).max_rel < 1e-8


def test_free_time_errors_name_the_key(tmp_path):
    c = Multibody(_pendulum(tmp_path).path, discretization="variational")
    p = Problem(c, 1.5, 31, duration_bounds=(0.8, 3.0))
    p.add(Pose((0.0,)).at_start(), Pose((1.0,)).at_end())
    p.minimize(Effort(force=MUSCLE_CHANNEL))
    with pytest.raises(SceneError, match="time.duration.*variational"):
        st.solve(p)


def test_cartpole_free_time_example():
    """examples/cartpole-free-time.toml: [time] duration = {min, max, guess} and a "time" objective. The
    fixed-duration optimum (cartpole.toml, 2 s) is feasible here, so the free optimum costs at most its
    effort + 10 N^2 s per s x 2 s; the optimum the example documents (measured: 2.36 s, effort 44.77 + time
    23.63 = 68.40) is a local one of a nonconvex swing-up: the solve is never more than 1 % worse."""
    fixed = st.solve(load_scene(EXAMPLES / "cartpole.toml").problem)
    m = st.solve(load_scene(EXAMPLES / "cartpole-free-time.toml").problem)
    assert m.ok, m.status
    T = m.free_duration
    assert 1.0 <= T <= 4.0 and abs(m.objective_terms["time"] - W * T) < 1e-9 * W * T, (T, m.objective_terms)
    assert abs(m.objective_terms["effort"] + m.objective_terms["time"] - m.objective) < 1e-9 * m.objective
    assert fixed.ok and m.objective < fixed.objective + W * 2.0, (m.objective, fixed.objective)
    assert m.objective < 68.40 * 1.01, (T, m.objective_terms)
