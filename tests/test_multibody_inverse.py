"""Our Lagrangian generalized forces against MuJoCo's inverse dynamics (mj_inverse), which we did not write."""

from __future__ import annotations

import os
from pathlib import Path

import mujoco
import numpy as np
import pytest

from spacetime.character.multibody import Multibody
from spacetime.transcription.multibody import MultibodyModel
from synth import mj_inverse_free

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def _gym(name: str) -> Path:
    import gymnasium

    return Path(os.path.dirname(gymnasium.__file__)) / "envs" / "mujoco" / "assets" / name


def _random_state(c: Multibody, rng):
    q = c.qpos0 + 0.5 * rng.standard_normal(c.nq)
    for j in c.joints:
        if j.type in ("ball", "free"):
            o = j.qadr + (3 if j.type == "free" else 0)
            quat = rng.standard_normal(4)
            q[o:o + 4] = quat / np.linalg.norm(quat)
    return q, rng.standard_normal(c.nv), rng.standard_normal(c.nv)




CASES = [
    (lambda: _gym("hopper.xml"), ()),
    (lambda: _gym("walker2d.xml"), ()),
    (lambda: _gym("ant.xml"), ()),
    # gymnasium's humanoid has two fixed tendons that only carry range limits (constraints, which the
    # check switches off anyway): stripped on purpose, visibly.
    (lambda: _gym("humanoid.xml"), ("tendon",)),
    (lambda: EXAMPLES / "cartpole.xml", ()),
    (lambda: EXAMPLES / "acrobot.xml", ()),
    (lambda: EXAMPLES / "luxo.xml", ()),
    (lambda: EXAMPLES / "luxo-heavy-base.xml", ()),
    (lambda: EXAMPLES / "luxo3d.xml", ()),
    (lambda: EXAMPLES / "luxo-muscles.xml", ()),
]


@pytest.mark.parametrize("dynamics", ["lagrange", "newton_euler"])
@pytest.mark.parametrize("case", range(len(CASES)))
def test_generalized_force_matchesmj_inverse_free(case, dynamics):
    path_of, strip = CASES[case]
    path = path_of()
    if not path.exists():
        pytest.skip(f"{path.name} not shipped")
    c = Multibody(path, strip=strip, dynamics=dynamics)
    f = MultibodyModel(c).inverse_function()
    m = c.mj_model
    rng = np.random.default_rng(case)
    for _ in range(5):
        q, v, a = _random_state(c, rng)
        ours = np.asarray(f(q, v, a)).ravel()
        ref = mj_inverse_free(m, q, v, a)
        assert np.max(np.abs(ours - ref)) <= 1e-8 * max(1.0, np.max(np.abs(ref))), (path.name, ours, ref)


def test_unsupported_feature_is_named():
    from spacetime.errors import SceneError

    with pytest.raises(SceneError, match="tendon 'left_hipknee'"):
        Multibody(_gym("humanoid.xml"))


def test_discrete_residual_is_the_continuous_one_with_central_differences():
    """The per-sample residual evaluates the continuous dynamics at (q_i, central q', central q'')."""
    import casadi as ca

    c = Multibody(EXAMPLES / "luxo3d.xml")
    model = MultibodyModel(c)
    h = 0.01
    rng = np.random.default_rng(3)
    q, v, a = _random_state(c, rng)
    m = c.mj_model
    qm, qp = np.zeros(c.nq), np.zeros(c.nq)
    # neighbours on the manifold: q (+) (+-h v + h^2 a / 2), so central differences give v and a exactly
    mujoco.mj_integratePos(m, qp := q.copy(), h * v + 0.5 * h * h * a, 1.0)
    mujoco.mj_integratePos(m, qm := q.copy(), -h * v + 0.5 * h * h * a, 1.0)
    u = np.zeros(model.nu)
    r = np.asarray(model.residual(h)(qm, q, qp, u)).ravel()
    ref = mj_inverse_free(m, q, v, a)
    assert np.max(np.abs(r - ref)) <= 1e-7 * max(1.0, np.max(np.abs(ref)))
