"""What every check shares: the model a motion names, the transcription's differences, the controls."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..motion import Motion, spacings


def model_of(motion: Motion, base: str | Path | None = None):
    """The compiled MuJoCo model a motion was solved with (``Motion.model_path``: relative to ``base``, by
    default its scene file's folder), its floor replaced by the scene's ``[terrain]`` when it has one
    (``spacetime.character.terrain.add_to_spec``: MuJoCo's collision detection sees the slope or the step).
    Raises ValueError for a motion that is not an articulated one."""
    from ..character.terrain import compile_with_terrain, scene_terrain

    path = motion.model_path(base)
    if path is None:
        raise ValueError("not an articulated (mjcf) motion: nothing for MuJoCo to check")
    strip = motion.scene.get("character", {}).get("strip", []) if isinstance(motion.scene, dict) else []
    return compile_with_terrain(path, tuple(strip), scene_terrain(motion.scene))


def central(dm, dp, hm: float, hp: float):
    """Velocity and acceleration at sample i from the steps dm = q_i - q_{i-1} over h- = t_i - t_{i-1} and
    dp = q_{i+1} - q_i over h+ (tangent space: ``mj_differentiatePos``), second order on any grid -- the
    differences of the Newtonian rows:

        v = (h-^2 dp + h+^2 dm) / (h- h+ (h- + h+)),   a = 2 (dp / h+ - dm / h-) / (h- + h+).

    Written as the uniform (dp + dm) / 2h and (dp - dm) / h^2 plus terms in (h- - h+), so that on equal
    steps they are those to the last bit."""
    s = hm + hp
    v = (dp + dm) / s + (hm - hp) / s * (dp / hp - dm / hm)
    a = (dp - dm) / (hm * hp) + (hm - hp) * (dp + dm) / (hm * hp * s)
    return v, a


def one_sided(d1, d2, h1: float, h2: float):
    """Second-order one-sided velocity at sample 0 from d1 = q_1 - q_0 and d2 = q_2 - q_0 (both in the
    tangent space at q_0), h1 = t_1 - t_0, h2 = t_2 - t_1: (H^2 d1 - h1^2 d2) / (h1 h2 H), H = h1 + h2;
    on equal steps exactly the uniform (4 d1 - d2) / 2h."""
    H = h1 + h2
    return (4 * d1 - d2) / (2 * h1) + (h1 - h2) / (h1 * h2) * (d1 - (h2 + 2 * h1) / (2 * H) * d2)


def _differences(m, Q: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    import mujoco

    n = Q.shape[0]
    dt = spacings(t)
    V = np.zeros((n - 2, m.nv))
    A = np.zeros((n - 2, m.nv))
    dp, dm = np.zeros(m.nv), np.zeros(m.nv)
    for i in range(1, n - 1):
        mujoco.mj_differentiatePos(m, dp, 1.0, Q[i], Q[i + 1])
        mujoco.mj_differentiatePos(m, dm, 1.0, Q[i], Q[i - 1])
        V[i - 1], A[i - 1] = central(-dm, dp, dt[i - 1], dt[i])
    return V, A


def discretization_of(motion: Motion) -> str:
    """'central' or 'variational': how the motion's Newtonian rows read the samples (its scene says)."""
    ch = motion.scene.get("character", {}) if isinstance(motion.scene, dict) else {}
    return ch.get("discretization", "central") if isinstance(ch, dict) else "central"


def controls(motion: Motion, m) -> np.ndarray:
    """MuJoCo ctrl on every sample [n, nu] (motors: torque / gear; muscles: the target), ends held;
    actuators are read by ``character.multibody.actuator_name`` (an unnamed one as ``actuator<a>``)."""
    from ..character.multibody import actuator_name

    n = len(motion.times)
    C = np.zeros((n, m.nu))
    dt = spacings(motion.times)
    targets = motion.articulated.muscle_targets if motion.articulated is not None else None
    for a in range(m.nu):
        name = actuator_name(m, a)
        if name in motion.forces:
            col = np.asarray(motion.forces[name], float)[:, 0] / m.actuator_gear[a, 0]
        elif targets is not None and name in targets.actuators:
            col = np.asarray(targets.values, float)[:, targets.actuators.index(name)]
        else:
            continue
        ok = ~np.isnan(col)
        C[:, a] = np.interp(motion.times, motion.times[ok], col[ok])
        # The ends carry no force of their own: extrapolate linearly from their neighbours (in time: the
        # second term vanishes on equal steps).
        if not ok[0] and n > 3:
            C[0, a] = 2 * C[1, a] - C[2, a] + (dt[0] / dt[1] - 1) * (C[1, a] - C[2, a])
        if not ok[-1] and n > 3:
            C[-1, a] = 2 * C[-2, a] - C[-3, a] + (dt[-1] / dt[-2] - 1) * (C[-2, a] - C[-3, a])
    return C



def plan_velocities(m, Q: np.ndarray, t: np.ndarray, half: int = 3) -> np.ndarray:
    """v on every sample from the samples alone: a not-a-knot cubic spline through the 2 half + 1 samples
    around each (fewer at the ends), in MuJoCo's tangent space at that sample (``mj_differentiatePos``, so
    quaternions are differenced on the manifold), differentiated there. More accurate than the transcription's
    central differences (O(h^2)), whose error the feedback would otherwise have to fight."""
    import mujoco
    from scipy.interpolate import CubicSpline

    n = Q.shape[0]
    V = np.zeros((n, m.nv))
    for i in range(n):
        a, b = max(0, i - half), min(n, i + half + 1)
        D = np.zeros((b - a, m.nv))
        for r, k in enumerate(range(a, b)):
            mujoco.mj_differentiatePos(m, D[r], 1.0, Q[i], Q[k])
        V[i] = CubicSpline(t[a:b], D, axis=0, bc_type="not-a-knot" if b - a >= 4 else "natural")(t[i], 1)
    return V



def _copy_model(m):
    import copy

    return copy.deepcopy(m)
