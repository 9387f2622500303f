"""The collision geometry of an MJCF figure, as the transcription's collision rows need it (numbers only).

Every collision geom of the figure (a geom MuJoCo can collide with something: contype / conaffinity, or an
explicit ``<pair>``) becomes a ``Shape``: a *core* convex set (a point for a sphere, a segment for a capsule,
the box, the cylinder; an ellipsoid or a mesh by its bounding box) grown by a *radius*, and a set of
*vertices* on its boundary (each with a radius): sphere centre; capsule end points (plus, in 3D, points along
the segment); box corners (plus, in 3D, points along the edges); cylinder rim points; ellipsoid axis and
diagonal points; a mesh's convex-hull vertices.

- **Floor.** The lowest point of a box, a capsule, a sphere, a cylinder or a convex mesh is one of its
  vertices, so "vertex height >= its radius" for every vertex is the whole geom above the floor (for a
  cylinder, exactly so in the plane of a planar figure and to r (1 - cos 15 deg) in 3D; an ellipsoid's
  lowest point has a closed form, used instead).
- **Pairs.** The figure's own geom pairs that MuJoCo would collide (``colliding_pairs``: its rules, read from
  the compiled model) are kept apart by "every vertex of one is at least its radius + the other's radius from
  the other's core". In the plane of a planar figure this is exact for convex sections that start apart (two
  convex polygons can only begin to overlap with a vertex of one entering the other); in 3D the extra edge
  and segment points bound the error by the sampling ``resolution``.

Planar figures (``Multibody.is_planar``): every geom whose frame keeps the world's y as one of its axes is
replaced by its section through its own centre plane, so only the vertices of that 2D section are kept.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

SPHERE, CAPSULE, ELLIPSOID, CYLINDER, BOX, MESH, PLANE = 2, 3, 4, 5, 6, 7, 0
TYPE_NAMES = {SPHERE: "sphere", CAPSULE: "capsule", ELLIPSOID: "ellipsoid", CYLINDER: "cylinder", BOX: "box",
              MESH: "mesh"}
#: cylinder rim points per cap in 3D (every 30 degrees)
RIM_POINTS = 12


def _quat_matrix(q) -> np.ndarray:
    w, x, y, z = (float(v) for v in q)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


@dataclass
class Shape:
    """One collision geom: ``core`` ("point", "segment", "box", "cylinder") of ``size`` in its own frame (``pos``,
    ``R`` in the frame of ``body``) grown by ``radius``; ``vertices`` (k x 3, body frame) with ``vradius``."""

    geom: int
    name: str
    body: str
    type: str
    pos: np.ndarray
    R: np.ndarray
    core: str
    size: np.ndarray
    radius: float
    vertices: np.ndarray
    vradius: float
    semi_axes: np.ndarray | None = None  # an ellipsoid's, for its exact lowest point
    floor_vertices: np.ndarray | None = None  # body frame: the vertices whose lowest is the geom's lowest point
    floor_radius: float = 0.0

    @property
    def round(self) -> bool:
        """A sphere or a capsule: its vertices grown by its radius are the whole geom (a capsule to its spacing)."""
        return self.core in ("point", "segment")


@dataclass
class Geometry:
    """The figure's collision shapes, which of them the floor touches, and the body pairs MuJoCo would collide."""

    shapes: list[Shape]
    floor: list[int] = field(default_factory=list)          # indices into shapes
    floor_height: float = 0.0
    pairs: list[tuple[int, int]] = field(default_factory=list)  # indices into shapes

    def pair_names(self) -> list[str]:
        return [f"{self.shapes[a].body}/{self.shapes[b].body}" for a, b in self.pairs]


def _name(m, objtype, i: int, fallback: str) -> str:
    import mujoco

    return mujoco.mj_id2name(m, objtype, i) or fallback


def _filtered(m, b1: int, b2: int) -> bool:
    """MuJoCo's body-pair filter (engine_collision_driver.c): same weld body, weld parent and child (unless
    the parent is the world or filterparent is disabled), or an ``<exclude>``."""
    import mujoco

    w1, w2 = int(m.body_weldid[b1]), int(m.body_weldid[b2])
    if w1 == w2:
        return True
    p1, p2 = int(m.body_weldid[m.body_parentid[w1]]), int(m.body_weldid[m.body_parentid[w2]])
    parent = not (m.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_FILTERPARENT)
    if parent and w1 != 0 and w2 != 0 and (w1 == p2 or w2 == p1):
        return True
    sig = (min(b1, b2) << 16) + max(b1, b2)
    return bool(m.nexclude) and sig in set(int(s) for s in m.exclude_signature)


def _compatible(m, g1: int, g2: int) -> bool:
    return bool((m.geom_contype[g1] & m.geom_conaffinity[g2]) or (m.geom_contype[g2] & m.geom_conaffinity[g1]))


def colliding(m, g1: int, g2: int) -> bool:
    """Whether MuJoCo would test geoms g1 and g2 for contact: an explicit ``<pair>``, or compatible
    contype / conaffinity on bodies the filter lets through."""
    for p in range(m.npair):
        if {int(m.pair_geom1[p]), int(m.pair_geom2[p])} == {g1, g2}:
            return True
    b1, b2 = int(m.geom_bodyid[g1]), int(m.geom_bodyid[g2])
    return _compatible(m, g1, g2) and not _filtered(m, b1, b2)


def _hull2(P: np.ndarray, keep_edges: bool = False) -> np.ndarray:
    """Rows of P (k x 2) that are vertices of their convex hull (both ends of a segment, one point of a dot)."""
    P = np.unique(np.round(P, 12), axis=0)
    if len(P) <= 2:
        return P
    c = P - P.mean(axis=0)
    if np.linalg.matrix_rank(c, tol=1e-10) < 2:
        d = np.linalg.svd(c)[2][0]
        s = c @ d
        return P[[int(np.argmin(s)), int(np.argmax(s))]]
    from scipy.spatial import ConvexHull

    return P[ConvexHull(P).vertices]


def _box_vertices(a: np.ndarray, edge_step: float | None) -> np.ndarray:
    corners = np.array([[sx * a[0], sy * a[1], sz * a[2]] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
    if not edge_step:
        return corners
    pts = [corners]
    for ax in range(3):
        k = int(np.ceil(2 * a[ax] / edge_step))
        if k < 2:
            continue
        s = np.linspace(-a[ax], a[ax], k + 1)[1:-1]
        o = [i for i in range(3) if i != ax]
        for s1 in (-1, 1):
            for s2 in (-1, 1):
                e = np.zeros((len(s), 3))
                e[:, ax] = s
                e[:, o[0]] = s1 * a[o[0]]
                e[:, o[1]] = s2 * a[o[1]]
                pts.append(e)
    return np.vstack(pts)


def _local_shape(m, g: int, planar: bool, resolution: float):
    """(core, size, radius, vertices in the geom frame, vertex radius, semi-axes) of geom g."""
    t, s = int(m.geom_type[g]), np.asarray(m.geom_size[g], float)
    three_d = not planar
    if t == SPHERE:
        return "point", s[:1], s[0], np.zeros((1, 3)), s[0], None
    if t == CAPSULE:
        r, h = s[0], s[1]
        k = max(1, int(np.ceil(2 * h / min(r, resolution)))) if three_d else 1
        z = np.linspace(-h, h, k + 1)
        V = np.column_stack([np.zeros_like(z), np.zeros_like(z), z])
        # spheres of radius r spaced by dz dip between them by r - sqrt(r^2 - dz^2 / 4): grow them to cover it
        dz = 2 * h / k
        vr = float(np.sqrt(r**2 + dz**2 / 4)) if three_d and k > 1 else r
        return "segment", np.array([h]), r, V, vr, None
    if t == BOX:
        return "box", s[:3], 0.0, _box_vertices(s[:3], resolution if three_d else None), 0.0, None
    if t == CYLINDER:
        r, h = s[0], s[1]
        th = 2 * np.pi * np.arange(RIM_POINTS) / RIM_POINTS
        rim = np.column_stack([r * np.cos(th), r * np.sin(th)])
        V = np.vstack([np.column_stack([rim, np.full(len(th), z)]) for z in (-h, h)])
        return "cylinder", np.array([r, h]), 0.0, V, 0.0, None
    if t == ELLIPSOID:
        a = s[:3]
        V = [np.eye(3)[i] * sg * a[i] for i in range(3) for sg in (-1, 1)]
        V += [np.array([sx, sy, sz]) * a / np.sqrt(3) for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]
        return "box", a, 0.0, np.array(V), 0.0, a
    if t == MESH:
        mid = int(m.geom_dataid[g])
        adr, num = int(m.mesh_vertadr[mid]), int(m.mesh_vertnum[mid])
        V = np.asarray(m.mesh_vert[adr:adr + num], float)
        try:
            from scipy.spatial import ConvexHull

            V = V[ConvexHull(V).vertices]
        except Exception:  # noqa: BLE001 - a flat mesh: all its vertices
            pass
        lo, hi = V.min(axis=0), V.max(axis=0)
        # the core is the vertices' bounding box, centred: shift the vertices with it
        return "box", (hi - lo) / 2, 0.0, V, 0.0, ("mesh_centre", (hi + lo) / 2)
    raise ValueError(f"geom type {t}")


def figure_geometry(m, planar: bool, resolution: float | None = None) -> Geometry:
    """The collision shapes of every body of the figure (all bodies but the world), which of them MuJoCo would
    collide with a world plane facing up (the floor; its height ``floor_height``), and which pairs of them
    with each other. ``resolution`` (m): spacing of the 3D edge and segment points (default 2 % of the
    model's extent, ``stat.extent``)."""
    import mujoco

    OB, OG = mujoco.mjtObj.mjOBJ_BODY, mujoco.mjtObj.mjOBJ_GEOM
    if resolution is None:
        resolution = 0.02 * float(m.stat.extent or 1.0)
    floors = [g for g in range(m.ngeom) if int(m.geom_bodyid[g]) == 0 and int(m.geom_type[g]) == PLANE]
    up = [g for g in floors if np.allclose(_quat_matrix(m.geom_quat[g])[:, 2], [0, 0, 1], atol=1e-9)]
    shapes: list[Shape] = []
    geoms = [g for g in range(m.ngeom) if int(m.geom_bodyid[g]) != 0 and int(m.geom_type[g]) in TYPE_NAMES
             and (m.geom_contype[g] or m.geom_conaffinity[g] or any(g in (m.pair_geom1[p], m.pair_geom2[p])
                                                                    for p in range(m.npair)))]
    for g in geoms:
        b = int(m.geom_bodyid[g])
        core, size, radius, V, vr, extra = _local_shape(m, g, planar, resolution)
        pos = np.asarray(m.geom_pos[g], float).copy()
        R = _quat_matrix(m.geom_quat[g])
        semi = None
        if isinstance(extra, tuple):  # a mesh: its box core is centred on its vertices' bounding box
            pos = pos + R @ extra[1]
            V = V - extra[1]
        elif extra is not None:
            semi = extra
        Vb = V @ R.T + pos                                    # body frame
        section = planar and int(m.geom_type[g]) != MESH and _keeps_y(R)
        if section:
            # its section through its own centre plane (body y = pos y): that section's 2D hull
            xz = _hull2(Vb[:, [0, 2]])
            Vb = np.column_stack([xz[:, 0], np.full(len(xz), pos[1]), xz[:, 1]])
        # the floor needs only the extreme points: corners, end points (the edge and segment points between
        # them are convex combinations)
        t = int(m.geom_type[g])
        if t == BOX and not section:
            Fb, fr = Vb[:8], 0.0
        elif t == CAPSULE and not section:
            Fb, fr = Vb[[0, -1]], float(radius)
        else:
            Fb, fr = Vb, float(vr)
        shapes.append(Shape(g, _name(m, OG, g, f"geom{g}"), _name(m, OB, b, f"body{b}"), TYPE_NAMES[t],
                            pos, R, core, size, float(radius), Vb, float(vr), semi, Fb, fr))
    geo = Geometry(shapes)
    if up:
        geo.floor_height = float(max(m.geom_pos[g][2] for g in up))
        geo.floor = [k for k, s in enumerate(shapes) if any(colliding(m, s.geom, f) for f in up)]
    for a in range(len(shapes)):
        for b in range(a + 1, len(shapes)):
            if shapes[a].body != shapes[b].body and colliding(m, shapes[a].geom, shapes[b].geom):
                geo.pairs.append((a, b))
    return geo


def _keeps_y(R: np.ndarray) -> bool:
    """Whether a geom frame (columns: its axes in the body frame) has one axis along the body's y."""
    return bool(np.any(np.isclose(np.abs(R[1]), 1.0, atol=1e-9)))
