"""What a character looks like: triangle meshes per body, read from the motion alone.

An MJCF character's geoms come from its model file (``mujoco.MjModel.from_xml_path``; the path is the
motion's ``model``, else ``scene.character.model``, relative to ``scene_file``): boxes, capsules, spheres,
cylinders, ellipsoids, meshes and planes, each placed by ``geom_pos`` / ``geom_quat`` in its body's frame
and coloured by ``geom_rgba`` (or its material); geoms in group 3 or above (by convention collision-only,
hidden by MuJoCo's viewer too) and fully transparent ones are left out. A particle is a sphere of radius 2% of its path's extent.

Meshes are in the body's frame, in the motion's world axes (z-up for MJCF); ``to_yup`` turns a whole
geometry into the y-up frame that glTF and three.js expect.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..motion import Motion
from .frames import Axes, axes_of

PARTICLE_RGBA = (0.85, 0.35, 0.15, 1.0)
FLOOR_RGBA = (0.55, 0.58, 0.62, 1.0)


@dataclass
class Mesh:
    """One triangle mesh with flat or smooth normals and one colour."""

    name: str
    vertices: np.ndarray  # (m, 3) float
    normals: np.ndarray   # (m, 3) float, unit
    indices: np.ndarray   # (k, 3) int
    rgba: tuple[float, float, float, float]
    kind: str = ""        # the MJCF geom type it came from ("box", "plane", ...)

    def transformed(self, R: np.ndarray, p: np.ndarray | None = None) -> "Mesh":
        v = self.vertices @ R.T + (0.0 if p is None else p)
        return Mesh(self.name, v, self.normals @ R.T, self.indices.copy(), self.rgba, self.kind)


@dataclass
class BodyGeometry:
    name: str
    parent: str | None          # parent body name (None for a root or a static world body)
    meshes: list[Mesh] = field(default_factory=list)
    animated: bool = True       # False: a world body whose pose is the identity for all time


@dataclass
class CharacterGeometry:
    kind: str                   # "particle" or "mjcf"
    axes: Axes
    bodies: list[BodyGeometry]
    floor: float | None = None  # height of a floor plane along the up axis, if the model has one

    def body(self, name: str) -> BodyGeometry:
        return next(b for b in self.bodies if b.name == name)

    def to_yup(self) -> "CharacterGeometry":
        C = self.axes.matrix
        bodies = [BodyGeometry(b.name, b.parent, [m.transformed(C) for m in b.meshes], b.animated)
                  for b in self.bodies]
        return CharacterGeometry(self.kind, Axes("y"), bodies, self.floor)


# -- reading a motion's character -------------------------------------------------------------------------------
def model_path(motion: Motion) -> Path | None:
    """The MJCF file of an articulated motion (absolute), or None for a particle (``Motion.model_path``)."""
    return motion.model_path()


class GeometryError(ValueError):
    """The motion's character cannot be drawn (its MJCF file is missing or unreadable)."""


def character_geometry(motion: Motion) -> CharacterGeometry:
    """The geometry of the motion's character, per body in ``motion.bodies``."""
    axes = axes_of(motion)
    path = model_path(motion)
    if path is None:
        return _particle_geometry(motion, axes)
    if not path.is_file():
        named = (motion.articulated.model if motion.articulated else None) or motion.scene.get("character", {}).get("model")
        raise GeometryError(f"the character's MJCF model {path} does not exist (the motion names {named!r} "
                            f"relative to its scene file {motion.scene_file!r})")
    try:
        return mjcf_geometry(path, motion, axes)
    except ValueError as exc:  # MuJoCo's XML errors
        raise GeometryError(f"cannot read the MJCF model {path}: {exc}") from None


def _particle_geometry(motion: Motion, axes: Axes) -> CharacterGeometry:
    bodies = []
    for name, pose in motion.bodies.items():
        r = particle_radius(pose["position"])
        bodies.append(BodyGeometry(name, None, [uv_sphere(r, PARTICLE_RGBA, name=name, kind="sphere")]))
    return CharacterGeometry("particle", axes, bodies, None)


def particle_radius(positions: np.ndarray) -> float:
    """2% of the path's extent (its largest side), so the sphere reads at any scale."""
    ext = float(np.max(np.ptp(np.asarray(positions, float), axis=0))) if len(positions) else 0.0
    return 0.02 * ext if ext > 1e-9 else 0.05


def mjcf_geometry(path: str | Path, motion: Motion | None = None, axes: Axes | None = None) -> CharacterGeometry:
    """Triangulated geoms of an MJCF model, grouped by body (body frames, z-up world)."""
    import mujoco

    from ..character.terrain import compile_with_terrain, scene_terrain

    terrain = scene_terrain(motion.scene) if motion is not None else None
    # a scene's terrain replaces the model's floor (spacetime.character.terrain), drawn as its planes and boxes
    model = mujoco.MjModel.from_xml_path(str(path)) if terrain is None else compile_with_terrain(path, (), terrain)
    axes = axes or Axes("z")
    names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, i) or f"body{i}" for i in range(model.nbody)]
    extent = _scene_extent(motion)
    bodies: dict[int, BodyGeometry] = {}
    for i in range(model.nbody):
        parent = int(model.body_parentid[i])
        bodies[i] = BodyGeometry(names[i], names[parent] if i > 0 and parent > 0 else None,
                                 animated=motion is None or names[i] in motion.bodies)
        if i == 0:
            bodies[i].animated = False
    floor = None
    for g in range(model.ngeom):
        m = geom_mesh(model, g, extent)
        if m is None:
            continue
        b = int(model.geom_bodyid[g])
        bodies[b].meshes.append(m)
        if m.kind == "plane" and b == 0:
            h = float(model.geom_pos[g][2])
            floor = h if floor is None else min(floor, h)
    out = [bodies[i] for i in range(model.nbody) if bodies[i].meshes or (i > 0)]
    return CharacterGeometry("mjcf", axes, out, floor)


def _scene_extent(motion: Motion | None) -> float:
    """Half-size for infinite planes: a little more than the motion covers."""
    if motion is None or not motion.bodies:
        return 2.0
    pts = np.concatenate([np.asarray(p["position"], float) for p in motion.bodies.values()])
    return float(max(2.0, 1.5 * np.max(np.abs(pts)) + 1.0))


_GEOM_TYPES = {0: "plane", 1: "hfield", 2: "sphere", 3: "capsule", 4: "ellipsoid", 5: "cylinder", 6: "box",
               7: "mesh", 8: "sdf"}


def geom_mesh(model, g: int, plane_extent: float = 2.0) -> Mesh | None:
    """Geom ``g`` of an MjModel as a mesh in its body's frame (None for invisible or unsupported geoms)."""
    kind = _GEOM_TYPES.get(int(model.geom_type[g]), "unknown")
    rgba = tuple(float(x) for x in model.geom_rgba[g])
    if int(model.geom_matid[g]) >= 0 and np.allclose(rgba, (0.5, 0.5, 0.5, 1.0)):
        rgba = tuple(float(x) for x in model.mat_rgba[int(model.geom_matid[g])])
    if rgba[3] <= 0.0 or int(model.geom_group[g]) >= 3:
        return None  # hidden: transparent, or in a group MuJoCo's viewer hides by default (collision geoms)
    size = np.asarray(model.geom_size[g], float)
    import mujoco

    name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) or f"geom{g}"
    if kind == "sphere":
        m = uv_sphere(size[0], rgba)
    elif kind == "ellipsoid":
        m = uv_sphere(1.0, rgba)
        m.vertices = m.vertices * size[:3]
        n = m.normals / size[:3]
        m.normals = n / np.linalg.norm(n, axis=1, keepdims=True)
    elif kind == "capsule":
        m = capsule(size[0], size[1], rgba)
    elif kind == "cylinder":
        m = cylinder(size[0], size[1], rgba)
    elif kind == "box":
        m = box(size[:3], rgba)
    elif kind == "plane":
        hx = size[0] if size[0] > 0 else plane_extent
        hy = size[1] if size[1] > 0 else plane_extent
        m = box((hx, hy, 0.0), rgba, top_only=True)
    elif kind == "mesh":
        mid = int(model.geom_dataid[g])
        va, vn = int(model.mesh_vertadr[mid]), int(model.mesh_vertnum[mid])
        fa, fn = int(model.mesh_faceadr[mid]), int(model.mesh_facenum[mid])
        m = flat_mesh(np.asarray(model.mesh_vert[va:va + vn], float),
                      np.asarray(model.mesh_face[fa:fa + fn], int), rgba)
    else:
        return None  # height fields and SDFs: not drawn (yet)
    m.name, m.kind = name, kind
    R = quat_matrix(np.asarray(model.geom_quat[g], float))
    return m.transformed(R, np.asarray(model.geom_pos[g], float))


# -- primitives (z is each primitive's axis, as in MuJoCo) ----------------------------------------------------------
def quat_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrix of a unit quaternion w, x, y, z."""
    w, x, y, z = np.asarray(q, float) / np.linalg.norm(q)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def flat_mesh(verts: np.ndarray, faces: np.ndarray, rgba, name: str = "", kind: str = "mesh") -> Mesh:
    """Triangles with one normal per face (vertices repeated per face), for crisp edges."""
    tri = verts[faces]                                   # (k, 3, 3)
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    ln = np.linalg.norm(n, axis=1, keepdims=True)
    n = np.where(ln > 1e-15, n / np.maximum(ln, 1e-15), np.array([0.0, 0.0, 1.0]))
    v = tri.reshape(-1, 3)
    normals = np.repeat(n, 3, axis=0)
    idx = np.arange(len(v)).reshape(-1, 3)
    return Mesh(name, v, normals, idx, tuple(rgba), kind)


def box(half: tuple[float, float, float] | np.ndarray, rgba, top_only: bool = False, name: str = "") -> Mesh:
    hx, hy, hz = (float(x) for x in half)
    faces = []
    # (normal axis, sign): each face as a quad with outward normal and counter-clockwise winding
    for axis in ((2,) if top_only else (0, 1, 2)):
        for sign in ((1.0,) if top_only else (1.0, -1.0)):
            u, w = (axis + 1) % 3, (axis + 2) % 3   # cyclic, so u x w points along +axis
            if sign < 0:
                u, w = w, u
            corners = []
            for a, b in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
                c = [0.0, 0.0, 0.0]
                c[axis] = sign
                c[u], c[w] = a, b
                corners.append(c)
            faces.append((corners, axis, sign))
    verts, normals, idx = [], [], []
    for corners, axis, sign in faces:
        base = len(verts)
        n = [0.0, 0.0, 0.0]
        n[axis] = sign
        for c in corners:
            verts.append([c[0] * hx, c[1] * hy, c[2] * hz])
            normals.append(n)
        idx += [[base, base + 1, base + 2], [base, base + 2, base + 3]]
    return Mesh(name, np.array(verts), np.array(normals), np.array(idx), tuple(rgba), "box")


def _lathe(profile: list[tuple[float, float, float, float]], segments: int = 24) -> tuple[np.ndarray, ...]:
    """Surface of revolution about z from a profile of (radius, z, normal_r, normal_z) rows, top to bottom."""
    th = np.linspace(0.0, 2 * math.pi, segments + 1)
    verts, normals = [], []
    for r, z, nr, nz in profile:
        for t in th:
            verts.append([r * math.cos(t), r * math.sin(t), z])
            normals.append([nr * math.cos(t), nr * math.sin(t), nz])
    idx = []
    ring = segments + 1
    for i in range(len(profile) - 1):
        for j in range(segments):
            a, b = i * ring + j, i * ring + j + 1
            c, d = (i + 1) * ring + j, (i + 1) * ring + j + 1
            if profile[i + 1][0] > 1e-12:
                idx.append([a, c, d])       # not a sliver at a pole
            if profile[i][0] > 1e-12:
                idx.append([a, d, b])
    n = np.array(normals, float)
    ln = np.linalg.norm(n, axis=1, keepdims=True)
    return np.array(verts, float), n / np.where(ln > 0, ln, 1.0), np.array(idx, int)


def uv_sphere(r: float, rgba, rings: int = 12, segments: int = 24, name: str = "", kind: str = "sphere") -> Mesh:
    prof = []
    for i in range(rings + 1):
        phi = math.pi * i / rings               # 0 at the top
        prof.append((r * math.sin(phi), r * math.cos(phi), math.sin(phi), math.cos(phi)))
    v, n, idx = _lathe(prof, segments)
    return Mesh(name, v, n, idx, tuple(rgba), kind)


def capsule(r: float, half: float, rgba, rings: int = 6, segments: int = 24) -> Mesh:
    prof = []
    for i in range(rings + 1):                  # top hemisphere
        phi = 0.5 * math.pi * i / rings
        prof.append((r * math.sin(phi), half + r * math.cos(phi), math.sin(phi), math.cos(phi)))
    for i in range(rings + 1):                  # bottom hemisphere
        phi = 0.5 * math.pi + 0.5 * math.pi * i / rings
        prof.append((r * math.sin(phi), -half + r * math.cos(phi), math.sin(phi), math.cos(phi)))
    v, n, idx = _lathe(prof, segments)
    return Mesh("", v, n, idx, tuple(rgba), "capsule")


def cylinder(r: float, half: float, rgba, segments: int = 24) -> Mesh:
    side = _lathe([(r, half, 1.0, 0.0), (r, -half, 1.0, 0.0)], segments)
    top = _lathe([(0.0, half, 0.0, 1.0), (r, half, 0.0, 1.0)], segments)
    bottom = _lathe([(r, -half, 0.0, -1.0), (0.0, -half, 0.0, -1.0)], segments)
    vs, ns, ids, off = [], [], [], 0
    for v, n, idx in (side, top, bottom):
        vs.append(v)
        ns.append(n)
        ids.append(idx + off)
        off += len(v)
    return Mesh("", np.concatenate(vs), np.concatenate(ns), np.concatenate(ids), tuple(rgba), "cylinder")
