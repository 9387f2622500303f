"""The variational (discrete Euler-Lagrange) Newtonian rows: O(h^2) to MuJoCo's inverse dynamics on a
smooth motion, exact derivatives, scene key, and refusal of quaternion figures."""

from __future__ import annotations

from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from spacetime.character.multibody import Multibody
from spacetime.errors import SceneError
from spacetime.io.scene import load_scene, scene_from_dict
from spacetime.transcription import transcribe
from spacetime.transcription.derivcheck import check_derivatives
from spacetime.transcription.multibody import MultibodyModel
from synth import mj_inverse_free

EX = Path(__file__).resolve().parents[1] / "examples"




@pytest.mark.parametrize("name", ["cartpole.xml", "acrobot.xml", "luxo.xml", "luxo-muscles.xml"])
def test_variational_row_converges_to_mj_inverse_at_second_order(name):
    c = Multibody(EX / name, discretization="variational")
    model = MultibodyModel(c)
    rng = np.random.default_rng(1)
    A, w, ph = rng.standard_normal(c.nq), 1 + rng.random(c.nq), 6 * rng.random(c.nq)

    def q(t):
        return c.qpos0 + A * np.sin(w * t + ph)

    t0 = 0.3
    v0, a0 = A * w * np.cos(w * t0 + ph), -A * w * w * np.sin(w * t0 + ph)
    u = rng.standard_normal(model.nu)
    qs, vs, us = ca.SX.sym("q", c.nq), ca.SX.sym("v", c.nv), ca.SX.sym("u", model.nu)
    act = ca.Function("act", [qs, vs, us], [model.actuation(qs, vs, us)])
    ref = mj_inverse_free(c.mj_model, q(t0), v0, a0) - np.asarray(act(q(t0), v0, u)).ravel()
    errs = []
    for h in (0.04, 0.02, 0.01):
        r = np.asarray(model.residual(h)(q(t0 - h), q(t0), q(t0 + h), u)).ravel()
        errs.append(np.max(np.abs(r - ref)))
    assert errs[-1] < 1e-3 * max(1.0, np.max(np.abs(ref)))
    for e0, e1 in zip(errs, errs[1:]):
        assert 3.5 < e0 / e1 < 4.5, errs  # second order


def test_variational_row_differs_from_central_only_by_discretization():
    # The two rows agree to O(h^2) but are not the same function (the test above could not tell).
    cv, cc = (MultibodyModel(Multibody(EX / "acrobot.xml", discretization=k)) for k in ("variational", "central"))
    rng = np.random.default_rng(2)
    qm, q, qp = (rng.standard_normal(2) for _ in range(3))
    u = rng.standard_normal(cv.nu)
    rv = np.asarray(cv.residual(0.05)(qm, q, qp, u)).ravel()
    rc = np.asarray(cc.residual(0.05)(qm, q, qp, u)).ravel()
    assert np.max(np.abs(rv - rc)) > 1e-3


def test_variational_momentum_is_conserved_without_forces():
    # The cart-pole's Lagrangian does not depend on the cart's position (horizontal slide, vertical gravity),
    # so with no force on the cart the rows conserve the discrete momentum D2 L_d(q_{i-1}, q_i) of the slide
    # exactly (discrete Noether), whatever h. The central rows do not (checked: they drift).
    drift = {}
    for kind in ("variational", "central"):
        model = MultibodyModel(Multibody(EX / "cartpole.xml", discretization=kind))
        h = 0.05
        f = model.residual(h)
        qs = [np.array([0.0, 0.3]), np.array([0.02, 0.6])]
        z = ca.SX.sym("z", 2)
        for _ in range(8):
            g = ca.Function("g", [z], [f(qs[-2], qs[-1], z, np.zeros(model.nu))])
            qs.append(np.asarray(ca.rootfinder("s", "newton", g)(2 * qs[-1] - qs[-2])).ravel())
        a, b = ca.SX.sym("a", 2), ca.SX.sym("b", 2)
        p = ca.Function("p", [a, b], [ca.gradient(MultibodyModel(Multibody(EX / "cartpole.xml"))
                                                  .discrete_lagrangian(a, b, h), b)])
        mom = [float(p(qs[i - 1], qs[i])[0]) for i in range(1, len(qs))]
        drift[kind] = np.ptp(mom) / max(1.0, abs(mom[0]))
    assert drift["variational"] < 1e-9, drift
    assert drift["central"] > 1e-6, drift


def test_variational_derivatives_check():
    problem = load_scene(EX / "luxo-jump.toml").problem.with_samples(11)
    problem = problem.replaced(character=Multibody(EX / "luxo.xml", discretization="variational"))
    tr = transcribe(problem)
    assert tr.model.character.discretization == "variational"
    chk = check_derivatives(tr, max_columns=120)
    assert chk.ok(1e-5), str(chk)


def test_scene_key_and_errors():
    base = {"type": "mjcf", "model": "acrobot.xml"}
    time = {"duration": 1.0, "samples": 11}
    sc = scene_from_dict({"character": {**base, "discretization": "variational"}, "time": time}, EX)
    assert sc.problem.character.discretization == "variational"
    assert sc.problem.character.describe()["discretization"] == "variational"
    assert "discretization" not in scene_from_dict({"character": base, "time": time}, EX) \
        .problem.character.describe()
    with pytest.raises(SceneError, match="character.discretization"):
        scene_from_dict({"character": {**base, "discretization": "midpoint"}, "time": time}, EX)
    with pytest.raises(SceneError, match=r"character\.discretization.*ball/free joints.*root"):
        scene_from_dict({"character": {"type": "mjcf", "model": "luxo3d.xml", "discretization": "variational"},
                         "time": time}, EX)


def test_validate_checks_a_variational_motion_against_its_own_rows():
    # spacetime validate rebuilds the variational rows from MuJoCo's mass matrix and mj_inverse: a solved
    # variational motion agrees with them, and disagrees (by the O(h^2) discretization gap) with the
    # central-difference check that a central motion gets.
    import dataclasses

    from spacetime.solver import solve
    from spacetime.validate import inverse_check

    sc = load_scene(EX / "cartpole.toml")
    problem = sc.problem.with_samples(31).replaced(
        character=Multibody(EX / "cartpole.xml", discretization="variational"))
    motion = solve(problem, tolerance=False)  # the coarse grid as posed: the check is of the rows, not the grid
    assert motion.status == "optimal"
    assert motion.scene["character"]["discretization"] == "variational"
    own = inverse_check(motion)
    assert own.max_abs < 1e-6, own.max_abs
    central = dataclasses.replace(motion, scene={**motion.scene, "character": {
        k: v for k, v in motion.scene["character"].items() if k != "discretization"}})
    assert inverse_check(central).max_abs > 1e-3
