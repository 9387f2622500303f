"""MuJoCo's own collision detection along a solved motion, independently of Spacetime's transcription.

Reads only a ``Motion`` (motion.json) and the MJCF model it names (compiled by ``spacetime.validate.model_of``);
never imports the solver or CasADi. At every sample and at ``per_interval - 1`` points inside every interval
(q interpolated on the configuration manifold: ``mj_differentiatePos`` / ``mj_integratePos``, so hinges and
slides linearly and quaternions along the geodesic) the model's positions are computed (``mj_fwdPosition``,
which runs ``mj_collision``) and every contact MuJoCo reports is read: its penetration depth is ``-dist``.
Which geom pairs can collide is MuJoCo's decision (contype / conaffinity, parent-child filtering, ``<exclude>``
and ``<pair>`` elements of the MJCF), not ours.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..motion import Motion

#: Deepest acceptable penetration (m) of any two geoms MuJoCo would collide.
PENETRATION_TOLERANCE = 1e-3


@dataclass
class Penetration:
    """One contact MuJoCo reports: ``depth`` = -dist (m) between ``geom1`` of ``body1`` and ``geom2`` of
    ``body2`` at ``time`` (s)."""

    time: float
    depth: float
    body1: str
    body2: str
    geom1: str
    geom2: str

    @property
    def pair(self) -> str:
        return f"{self.body1}/{self.body2}"


@dataclass
class CollisionReport:
    """Penetrations along a motion. ``worst`` is the deepest (m, 0 when nothing touches), at ``worst_time``
    between ``worst_bodies``; ``penetrations`` lists, per body pair, its deepest penetration above
    ``threshold`` (deepest first); ``configurations`` how many poses were checked."""

    worst: float
    worst_time: float
    worst_bodies: tuple[str, str]
    penetrations: list[Penetration] = field(default_factory=list)
    threshold: float = PENETRATION_TOLERANCE
    configurations: int = 0

    @property
    def ok(self) -> bool:
        return self.worst <= self.threshold

    def summary(self) -> str:
        """One line: the verdict, the worst penetration, its bodies and time, and the other pairs over it."""
        if not self.penetrations:
            deep = f"deepest {self.worst * 1e3:.3g} mm" if self.worst > 0 else "no contact"
            return (f"collisions        none deeper than {self.threshold * 1e3:g} mm ({deep}; MuJoCo's collision "
                    f"detection at {self.configurations} poses): ok")
        pairs = ", ".join(f"{p.pair} {p.depth * 1e3:.3g} mm at t = {p.time:.4g} s" for p in self.penetrations)
        return (f"collisions        FAILED: penetration deeper than {self.threshold * 1e3:g} mm (MuJoCo's collision "
                f"detection at {self.configurations} poses): {pairs}")


def _name(m, objtype, i: int, fallback: str) -> str:
    import mujoco

    return mujoco.mj_id2name(m, objtype, i) or fallback


def poses(m, times: np.ndarray, q: np.ndarray, per_interval: int = 4) -> tuple[np.ndarray, np.ndarray]:
    """Times and qpos of every sample and of ``per_interval - 1`` equally spaced points inside every interval,
    interpolated on the configuration manifold (MuJoCo's ``mj_differentiatePos`` / ``mj_integratePos``)."""
    import mujoco

    if per_interval < 1:
        raise ValueError(f"per_interval: at least 1 (points per interval), not {per_interval}")
    n = len(times)
    ts, qs = [], []
    v = np.zeros(m.nv)
    for i in range(n - 1):
        a, b = np.asarray(q[i], float), np.asarray(q[i + 1], float)
        h = float(times[i + 1] - times[i])
        mujoco.mj_differentiatePos(m, v, 1.0, a, b)
        for k in range(per_interval):
            s = k / per_interval
            x = a.copy()
            mujoco.mj_integratePos(m, x, v, s)
            ts.append(float(times[i]) + s * h)
            qs.append(x)
    ts.append(float(times[-1]))
    qs.append(np.asarray(q[-1], float))
    return np.asarray(ts), np.asarray(qs)


def collision_check(motion: Motion, model=None, per_interval: int = 4,
                    threshold: float = PENETRATION_TOLERANCE) -> CollisionReport:
    """MuJoCo's collision detection at the motion's samples and ``per_interval - 1`` points inside each interval.

    ``model``: the compiled MjModel (default: the one the motion names, ``spacetime.validate.model_of``).
    ``threshold`` (m): penetrations deeper than it are listed and make the report fail."""
    import mujoco

    if model is None:
        from .common import model_of

        model = model_of(motion)
    m = model
    d = mujoco.MjData(m)
    ts, qs = poses(m, motion.times, motion.q, per_interval)
    OB, OG = mujoco.mjtObj.mjOBJ_BODY, mujoco.mjtObj.mjOBJ_GEOM
    worst, worst_t, worst_b = 0.0, float(ts[0]), ("", "")
    deepest: dict[tuple[str, str], Penetration] = {}
    for t, x in zip(ts, qs):
        d.qpos[:] = x
        mujoco.mj_fwdPosition(m, d)
        for c in d.contact[: d.ncon]:
            depth = -float(c.dist)
            g1, g2 = int(c.geom1), int(c.geom2)
            b1, b2 = int(m.geom_bodyid[g1]), int(m.geom_bodyid[g2])
            bn1 = _name(m, OB, b1, "world" if b1 == 0 else f"body{b1}")
            bn2 = _name(m, OB, b2, "world" if b2 == 0 else f"body{b2}")
            if depth > worst:
                worst, worst_t, worst_b = depth, float(t), (bn1, bn2)
            if depth > threshold:
                key = (bn1, bn2)
                if key not in deepest or depth > deepest[key].depth:
                    deepest[key] = Penetration(float(t), depth, bn1, bn2, _name(m, OG, g1, f"geom{g1}"),
                                               _name(m, OG, g2, f"geom{g2}"))
    pens = sorted(deepest.values(), key=lambda p: -p.depth)
    return CollisionReport(worst, worst_t, worst_b, pens, threshold, len(ts))
