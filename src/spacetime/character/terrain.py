"""The ground under a figure (flat, a slope or steps along x): its height for the rows, its shapes for MuJoCo.

A scene's ``[terrain]`` table replaces the MJCF model's floor (every world plane facing up) by one of:

- ``type = "flat"``, ``height = z0``: the plane z = z0;
- ``type = "slope"``, ``grade = g`` (rise over run, 0.1 for 10 %) or ``angle = deg``, ``through = [x0, z0]``
  (default the origin): the plane z = z0 + g (x - x0), rising along +x;
- ``type = "step"``, ``x = x1`` and ``height = r`` (or lists ``x = [x1, x2, ..]``, ``height = [r1, r2, ..]``
  for stairs), ``base = z0``: the ground at z0, rising by r_k at each edge x_k (negative: down), and
  ``edge = w`` (m, default 5 mm), the width over which the contact rows round each edge.

Two views of the same ground. ``planes`` and ``boxes`` are its exact shapes (a step is a box standing on the
lowest level's plane); the collision rows keep every geom outside them and validation adds them to the MJCF
(``add_to_spec``), so MuJoCo's collision detection sees them. ``height(x)`` is the smooth profile the contact
and no-penetration rows stand on: exact for flat ground and slopes, and for steps the levels joined by
r_k (1 + tanh((x - x_k) / w)) / 2, within r_k e^-6 of the level 3 w from an edge. A point's clearance is its
distance to the profile's tangent line, (z - h(x)) / sqrt(1 + h'(x)^2): the exact distance to a plane. A
contact is not told which tread it is on: its point stands on the profile wherever the optimizer puts it,
and the collision rows against the step's box keep the foot out of the riser and off the rounded edge
(``spacetime.transcription.collisions``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import SceneError

TYPES = ("flat", "slope", "step")
#: the default width (m) over which a step's edge is rounded for the contact rows
EDGE = 5e-3
#: half-length (m) of a step's open-ended treads, and of the terrain's planes as drawn, along x and y
EXTENT = 20.0
#: how far (m) a step's box reaches below the lowest level
DEPTH = 1.0


@dataclass(frozen=True)
class Terrain:
    """The ground: ``kind`` "flat" (z = ``base``), "slope" (z = through z + ``grade`` (x - through x)) or
    "step" (z = ``base`` plus the ``rises`` of the ``edges`` behind x; ``edge``: the contact rows' rounding)."""

    kind: str = "flat"
    base: float = 0.0
    grade: float = 0.0
    through: tuple[float, float] = (0.0, 0.0)
    edges: tuple[float, ...] = ()
    rises: tuple[float, ...] = ()
    edge: float = EDGE

    # -- the smooth profile the contact rows use ------------------------------------------------------------
    def height(self, x):
        """h(x): the ground's height (smooth; a step's edges rounded over ``edge``). x: a number, an array or
        a CasADi expression."""
        if self.kind == "slope":
            return self.through[1] + self.grade * (x - self.through[0])
        if self.kind == "step":
            tanh = _tanh_of(x)
            h = self.base
            for e, r in zip(self.edges, self.rises):
                h = h + r * (1 + tanh((x - e) / self.edge)) / 2
            return h
        return self.base + 0 * x

    def slope(self, x):
        """h'(x)."""
        if self.kind == "slope":
            return self.grade + 0 * x
        if self.kind == "step":
            tanh = _tanh_of(x)
            s = 0 * x
            for e, r in zip(self.edges, self.rises):
                s = s + r * (1 - tanh((x - e) / self.edge) ** 2) / (2 * self.edge)
            return s
        return 0 * x

    def clearance(self, x, z):
        """The distance from (x, z) to the profile's tangent line at x: (z - h(x)) / sqrt(1 + h'(x)^2)."""
        if self.kind == "flat":
            return z - self.base
        s = self.slope(x)
        return (z - self.height(x)) / (1 + s**2) ** 0.5

    def frame(self, x):
        """The ground's (tangent along x, normal) at x, unit 3-vectors as 3 x k expressions for k points:
        t = (1, 0, h') / s, n = (-h', 0, 1) / s, s = sqrt(1 + h'^2) (the lateral tangent is y)."""
        import casadi as ca

        s = self.slope(x)
        k = ca.sqrt(1 + s**2)
        one = 1 + 0 * x
        return ca.vertcat(one / k, 0 * x, s / k), ca.vertcat(-s / k, 0 * x, one / k)

    # -- the exact shapes ------------------------------------------------------------------------------------
    def levels(self) -> list[float]:
        """A step's tread heights, from the one before its first edge on."""
        out = [self.base]
        for r in self.rises:
            out.append(out[-1] + r)
        return out

    def planes(self) -> list[tuple[np.ndarray, float]]:
        """The ground's planes (unit normal n, offset d: n . p >= d above): one, the lowest level for a step."""
        if self.kind == "slope":
            n = np.array([-self.grade, 0.0, 1.0]) / math.hypot(1.0, self.grade)
            return [(n, float(n @ np.array([self.through[0], 0.0, self.through[1]])))]
        z = min(self.levels()) if self.kind == "step" else self.base
        return [(np.array([0.0, 0.0, 1.0]), float(z))]

    def boxes(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """A step's treads above its lowest level as boxes (centre, half sizes), standing ``DEPTH`` below it;
        the first and last treads reach ``EXTENT`` beyond the edges."""
        if self.kind != "step":
            return []
        lv = self.levels()
        low = min(lv)
        xs = [self.edges[0] - EXTENT, *self.edges, self.edges[-1] + EXTENT]
        out = []
        for k, z in enumerate(lv):
            if z <= low:
                continue
            x0, x1, z0 = xs[k], xs[k + 1], low - DEPTH
            out.append((np.array([(x0 + x1) / 2, 0.0, (z0 + z) / 2]), np.array([(x1 - x0) / 2, EXTENT, (z - z0) / 2])))
        return out

    def describe(self) -> dict:
        """The scene's table for this terrain."""
        if self.kind == "slope":
            return {"type": "slope", "grade": self.grade, "through": list(self.through)}
        if self.kind == "step":
            return {"type": "step", "x": list(self.edges), "height": list(self.rises), "base": self.base,
                    "edge": self.edge}
        return {"type": "flat", "height": self.base}


def _tanh_of(x):
    if isinstance(x, (int, float, np.ndarray, np.floating)):
        return np.tanh
    import casadi as ca

    return ca.tanh


def _num(v: Any, key: str, expected: str) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(float(v)):
        raise SceneError(key, expected, v)
    return float(v)


def _nums(v: Any, key: str, expected: str) -> tuple[float, ...]:
    vs = v if isinstance(v, list) else [v]
    if not vs:
        raise SceneError(key, expected, v)
    return tuple(_num(x, key, expected) for x in vs)


_KEYS = {"flat": {"type", "height"}, "slope": {"type", "grade", "angle", "through"},
         "step": {"type", "x", "height", "base", "edge"}}


def terrain_from_table(table: Any, key: str = "terrain") -> Terrain:
    """A ``[terrain]`` table (module docstring) as a Terrain; a SceneError names the key and what it expects."""
    if not isinstance(table, dict):
        raise SceneError(key, "a [terrain] table: type = \"flat\" | \"slope\" | \"step\" and its keys", table)
    kind = table.get("type", "flat")
    if kind not in TYPES:
        raise SceneError(f"{key}.type", " or ".join(f'"{t}"' for t in TYPES), kind)
    for k in table:
        if k not in _KEYS[kind]:
            raise SceneError(f"{key}.{k}", f"(a {kind} terrain) one of the known keys: {', '.join(sorted(_KEYS[kind]))}",
                             None)
    if kind == "flat":
        return Terrain("flat", base=_num(table.get("height", 0.0), f"{key}.height", "the ground's height z in metres"))
    if kind == "slope":
        if ("grade" in table) == ("angle" in table):
            raise SceneError(f"{key}.grade", "either grade = rise over run (0.1 for 10 %) or angle = degrees, "
                             "one of them", None)
        if "grade" in table:
            g = _num(table["grade"], f"{key}.grade", "a grade, rise over run along +x (0.1 for 10 %)")
        else:
            a = _num(table["angle"], f"{key}.angle", "an angle in degrees, between -60 and 60")
            if not -60 <= a <= 60:
                raise SceneError(f"{key}.angle", "an angle in degrees, between -60 and 60", table["angle"])
            g = math.tan(math.radians(a))
        if not abs(g) <= math.sqrt(3):
            raise SceneError(f"{key}.grade", "a grade of at most 1.73 in size (60 degrees)", table["grade"])
        th = table.get("through", [0.0, 0.0])
        p = _nums(th, f"{key}.through", "a point [x, z] on the slope, in metres")
        if not isinstance(th, list) or len(p) != 2:
            raise SceneError(f"{key}.through", "a point [x, z] on the slope, in metres", th)
        return Terrain("slope", grade=g, through=(p[0], p[1]))
    if "x" not in table or "height" not in table:
        raise SceneError(key, "a step's edge x = metres and its height = metres (or lists of both, for stairs)",
                         None)
    xs = _nums(table["x"], f"{key}.x", "the x of the step's edge in metres, or a list of increasing edges")
    hs = _nums(table["height"], f"{key}.height", "the step's rise in metres (negative: down), or one per edge")
    if len(hs) != len(xs):
        raise SceneError(f"{key}.height", f"one rise per edge ({len(xs)})", table["height"])
    if any(b <= a for a, b in zip(xs, xs[1:])):
        raise SceneError(f"{key}.x", "increasing edges", table["x"])
    if any(h == 0 for h in hs):
        raise SceneError(f"{key}.height", "a rise other than 0", table["height"])
    w = _num(table.get("edge", EDGE), f"{key}.edge", "the width (m) over which the contact rows round an edge, > 0")
    if not w > 0:
        raise SceneError(f"{key}.edge", "the width (m) over which the contact rows round an edge, > 0", w)
    if any(b - a < 6 * w for a, b in zip(xs, xs[1:])):
        raise SceneError(f"{key}.x", f"edges at least 6 edge widths ({6 * w:g} m) apart", table["x"])
    base = _num(table.get("base", 0.0), f"{key}.base", "the height z (m) before the first edge")
    return Terrain("step", base=base, edges=xs, rises=hs, edge=w)


def terrain_of(character) -> Terrain | None:
    """The terrain a scene gave the figure (None: the MJCF model's own floor)."""
    return getattr(character, "terrain", None)


# -- MuJoCo -------------------------------------------------------------------------------------------------
def _quat_z_to(n: np.ndarray) -> list[float]:
    """The unit quaternion (w, x, y, z) turning +z to the unit vector n, about the axis z x n."""
    z = np.array([0.0, 0.0, 1.0])
    ax = np.cross(z, n)
    s, c = float(np.linalg.norm(ax)), float(z @ n)
    if s < 1e-12:
        return [1.0, 0.0, 0.0, 0.0]
    half = math.atan2(s, c) / 2
    return [math.cos(half), *(math.sin(half) * ax / s)]


def add_to_spec(spec, terrain: Terrain) -> None:
    """Replace an MjSpec's floor (its world planes facing up) by the terrain's planes and boxes. They collide
    as the floor did (its contype, conaffinity, condim, friction; 1, 1 without a floor) and look like it."""
    import mujoco

    floors = [g for g in spec.worldbody.geoms if g.type == mujoco.mjtGeom.mjGEOM_PLANE
              and np.allclose(_up_of(g), [0.0, 0.0, 1.0], atol=1e-9)]
    like = dict(contype=1, conaffinity=1, condim=3, friction=[1.0, 0.005, 0.0001], rgba=[0.8, 0.9, 0.8, 1.0])
    if floors:
        f = floors[0]
        like = dict(contype=f.contype, conaffinity=f.conaffinity, condim=f.condim, friction=list(f.friction),
                    rgba=list(f.rgba))
    for g in floors:
        spec.delete(g)
    for k, (n, d) in enumerate(terrain.planes()):
        spec.worldbody.add_geom(name=f"terrain_plane{k}", type=mujoco.mjtGeom.mjGEOM_PLANE,
                                size=[EXTENT, EXTENT, 0.1], pos=list(d * n), quat=_quat_z_to(n), **like)
    for k, (c, half) in enumerate(terrain.boxes()):
        spec.worldbody.add_geom(name=f"terrain_step{k}", type=mujoco.mjtGeom.mjGEOM_BOX, size=list(half),
                                pos=list(c), **like)


def _up_of(g) -> np.ndarray:
    w, x, y, z = (float(v) for v in g.quat)
    nrm = math.sqrt(w * w + x * x + y * y + z * z) or 1.0
    w, x, y, z = w / nrm, x / nrm, y / nrm, z / nrm
    return np.array([2 * (x * z + y * w), 2 * (y * z - x * w), 1 - 2 * (x * x + y * y)])


def compile_with_terrain(path: str | Path, strip: tuple[str, ...], terrain: Terrain | None):
    """The MJCF model at ``path`` (the stripped element kinds deleted) with its floor replaced by ``terrain``
    (``add_to_spec``); without a terrain, the model as it is (``compile_mjcf``)."""
    from .multibody import compile_mjcf

    if terrain is None:
        return compile_mjcf(Path(path), strip)
    import mujoco

    spec = mujoco.MjSpec.from_file(str(path))
    if "tendon" in strip:
        for t in list(spec.tendons):
            spec.delete(t)
    add_to_spec(spec, terrain)
    return spec.compile()


def scene_terrain(scene: Any) -> Terrain | None:
    """The terrain of a scene's table (a motion's ``scene``): None without a ``[terrain]``."""
    if not isinstance(scene, dict) or "terrain" not in scene:
        return None
    return terrain_from_table(scene["terrain"])


def stand_on(character, Q: np.ndarray) -> np.ndarray:
    """Guessed poses Q [n, nq] raised onto the terrain: the root's z (a free joint's, or a slide along z of
    the first body) plus the highest h within half the model's extent (``stat.extent``) of the root's x,
    less the model's floor height. A figure standing on its floor in Q then stands on the terrain's highest
    point under it, or above it: its feet clear a step's edge, so the solver can slide them over it to where
    the contacts put them. Q unchanged without a terrain or a root that slides along x and z."""
    t = terrain_of(character)
    if t is None:
        return Q
    ix = iz = None
    for j in character.joints:
        if j.body != 0:
            continue
        if j.type == "free":
            ix, iz = j.qadr, j.qadr + 2
        elif j.type == "slide" and np.allclose(np.abs(j.axis), [1, 0, 0]):
            ix = j.qadr
        elif j.type == "slide" and np.allclose(np.abs(j.axis), [0, 0, 1]):
            iz = j.qadr
    if ix is None or iz is None:
        return Q
    m = character.mj_model
    floors = [g for g in range(m.ngeom) if int(m.geom_bodyid[g]) == 0 and int(m.geom_type[g]) == 0]
    z0 = max((float(m.geom_pos[g][2]) for g in floors), default=0.0)
    Q = np.array(Q, float)
    a = 0.5 * float(m.stat.extent or 1.0)
    window = np.linspace(-a, a, 65)
    Q[:, iz] += np.max(t.height(Q[:, ix][:, None] + window[None, :]), axis=1) - z0
    return Q
