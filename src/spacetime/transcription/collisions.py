"""Compiling ``Collisions`` (``spacetime.terms.articulated``): the figure's own geometry, from its MJCF model,
as rows on every sample (and every interval's midpoint).

The shapes, the floor and the pairs come from ``spacetime.character.geometry.figure_geometry`` (MuJoCo's
rules for which geoms collide). Rows, all ">= 0" and in metres:

- floor: (world height of a vertex) - (floor height + the vertex's radius + margin); an ellipsoid: its
  centre's height minus its closed-form half extent along z.
- pair (A, B): for every vertex v of A (radius r_v), (s(v, B) - R^2) / (2 max(R, 5 mm)) with R = r_v + r_B +
  margin (at least MIN_CLEARANCE), and s the *signed squared distance* from v to B's core (its squared
  distance outside, minus the squared depth inside for a box or a cylinder, so that a vertex inside is
  pushed out): continuously differentiable. Both directions, except that a sphere's centre against the other
  geom is the whole pair.

On a scene's terrain (``spacetime.character.terrain``) the floor is the terrain's exact shapes instead:
its planes (a slope; a step's lowest level) and a step's boxes (``terrain_rows``), against the geoms that
collide with the model's floor.

A vertex that a ``Contact`` of the problem holds on the floor (the contact point lies on the vertex's sphere)
has no floor (plane) row on the samples that contact holds (the contact's own row puts it at the floor; a second
row would be the same constraint, and degenerate). Rows of one sample depend on that sample's q only (the
midpoint rows on the interval's two samples): they keep the transcription's stage structure.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from ..character.geometry import Geometry, Shape, figure_geometry
from ..character.terrain import Terrain, terrain_of
from ..errors import SceneError
from ..terms.articulated import Collisions, Contact
from .articulated import _char
from .contact import _held
from .compilers import register_goal_compiler
from .nlp import Transcription
from .rows import Rows as _Block

#: The soft minimum's temperature (m) of ``Formulation.collision_aggregate``'s rows: one row per floor geom /
#: body pair and pose, m - log(sum exp(-(r_k - m) / SOFTMIN)) * SOFTMIN with m = min r_k, which is at most
#: min r_k and within SOFTMIN log(k) of it.
SOFTMIN = 5e-4
#: the least clearance R of a pair row (m): two boxes' vertex-to-core rows need R > 0 to mean anything
MIN_CLEARANCE = 5e-4
#: rows are divided by 2 max(R, ROW_SCALE): about metres near the boundary
ROW_SCALE = 5e-3
#: how much (m) a contact-held vertex's clearance from a step's box is less than its radius
HELD_SLACK = 5e-4


def geometry_of(character) -> Geometry:
    """The figure's collision geometry (cached on the character)."""
    geo = character.__dict__.get("_collision_geometry")
    if geo is None:
        geo = figure_geometry(character.mj_model, character.is_planar)
        character.__dict__["_collision_geometry"] = geo
    return geo


def _ssd(core: str, size: np.ndarray, p) -> ca.SX:
    """Signed squared distance from p (core frame) to the core: >= 0 outside, <= 0 inside."""
    if core == "point":
        return ca.sumsqr(p)
    if core == "segment":
        t = ca.fmin(ca.fmax(p[2], -size[0]), size[0])
        return p[0] ** 2 + p[1] ** 2 + (p[2] - t) ** 2
    if core == "box":
        d = [ca.fabs(p[i]) - size[i] for i in range(3)]
        out = sum(ca.fmax(di, 0) ** 2 for di in d)
        return out - ca.fmin(ca.fmax(ca.fmax(d[0], d[1]), d[2]), 0) ** 2
    if core == "cylinder":
        rho = ca.sqrt(p[0] ** 2 + p[1] ** 2 + 1e-18)
        dr, dz = rho - size[0], ca.fabs(p[2]) - size[1]
        return ca.fmax(dr, 0) ** 2 + ca.fmax(dz, 0) ** 2 - ca.fmin(ca.fmax(dr, dz), 0) ** 2
    raise ValueError(core)


def _world(W, V: np.ndarray) -> ca.SX:
    """World positions (3 x k) of body-frame points V (k x 3) of a body with transform W."""
    return W[:3, :3] @ ca.DM(V.T) + ca.repmat(W[:3, 3], 1, V.shape[0])


def pair_rows(model, geo: Geometry, a: int, b: int, q: ca.SX, margin: float) -> ca.SX:
    """The rows of pair (a, b) of ``geo.pairs`` at q (one per vertex and direction)."""
    c = model.character
    W = model._frames(q, model._zero_d)
    rows = []
    A, B = geo.shapes[a], geo.shapes[b]
    dirs = [(A, B)] if A.core == "point" else [(B, A)] if B.core == "point" else [(A, B), (B, A)]
    for S, T in dirs:
        WS, WT = W[c.body_index(S.body)], W[c.body_index(T.body)]
        P = _world(WS, S.vertices)
        # into T's geom frame: R_g^T (R_T^T (p - o_T) - pos_g)
        L = ca.DM(T.R.T) @ (WT[:3, :3].T @ (P - ca.repmat(WT[:3, 3], 1, P.shape[1])) - ca.repmat(ca.DM(T.pos), 1, P.shape[1]))
        R = max(S.vradius + T.radius + margin, MIN_CLEARANCE)
        for k in range(P.shape[1]):
            rows.append((_ssd(T.core, T.size, L[:, k]) - R**2) / (2 * max(R, ROW_SCALE)))
    return ca.vertcat(*rows)


def floor_rows(model, geo: Geometry, s: int, q: ca.SX, margin: float, terrain: Terrain | None = None,
               contact_vertices: frozenset[int] = frozenset()) -> ca.SX:
    """One row per vertex of shape s (an ellipsoid: one row), >= 0 when it is above the floor (a flat terrain's
    height instead of the model's floor); on a slope or a step ``terrain_rows``."""
    c = model.character
    S = geo.shapes[s]
    W = model._frames(q, model._zero_d)[c.body_index(S.body)]
    if terrain is not None and terrain.kind != "flat":
        return terrain_rows(W, S, terrain, margin, contact_vertices)
    lift = (geo.floor_height if terrain is None else terrain.base) + margin
    if S.semi_axes is not None:
        Rw = W[:3, :3] @ ca.DM(S.R)
        centre = W[:3, :3] @ ca.DM(S.pos) + W[:3, 3]
        half = ca.sqrt(sum((Rw[2, i] * float(S.semi_axes[i])) ** 2 for i in range(3)))
        return centre[2] - half - lift
    P = _world(W, S.floor_vertices)
    return (P[2, :] - (S.floor_radius + lift)).T


def terrain_rows(W, S: Shape, terrain: Terrain, margin: float, contact_vertices: frozenset[int]) -> ca.SX:
    """Shape S (body transform W) outside the terrain's exact shapes: per plane (n, d), one row per floor
    vertex, n . v - d - (radius + margin) (an ellipsoid: one row, its centre's height along n minus its half
    extent along n); then per step box, one row per floor vertex, (s(v, box) - R^2) / (2 max(R, 5 mm)) as
    for a pair, R = radius + margin (at least MIN_CLEARANCE), less HELD_SLACK for a vertex a contact holds
    (``contact_vertices``): its row stays slack on a tread (where its contact row already puts it) and keeps
    it out of the riser and off the edge to within half of validation's 1 mm."""
    rows = []
    if S.semi_axes is not None:
        Rw = W[:3, :3] @ ca.DM(S.R)
        centre = W[:3, :3] @ ca.DM(S.pos) + W[:3, 3]
        for n, d in terrain.planes():
            if _level(n):  # a horizontal plane: the rows of the model's own floor
                rows.append(centre[2] - ca.sqrt(sum((Rw[2, i] * float(S.semi_axes[i])) ** 2 for i in range(3)))
                            - d - margin)
                continue
            a = Rw.T @ ca.DM(n)
            half = ca.sqrt(sum((a[i] * float(S.semi_axes[i])) ** 2 for i in range(3)))
            rows.append(ca.dot(ca.DM(n), centre) - d - half - margin)
        r_v = 0.0
    else:
        P = _world(W, S.floor_vertices)
        r_v = S.floor_radius
        for n, d in terrain.planes():
            rows.append((P[2, :] if _level(n) else ca.DM(n).T @ P).T - (d + r_v + margin))
    V = _world(W, S.floor_vertices)
    for centre, half in terrain.boxes():
        for k in range(V.shape[1]):
            R = max(r_v + margin - (HELD_SLACK if k in contact_vertices else 0.0), MIN_CLEARANCE)
            rows.append((_ssd("box", half, V[:, k] - ca.DM(centre)) - R**2) / (2 * max(R, ROW_SCALE)))
    return ca.vertcat(*rows)


def _level(n: np.ndarray) -> bool:
    return bool(np.allclose(n, [0.0, 0.0, 1.0], atol=0.0))


def softmin(r: ca.SX, tau: float = SOFTMIN) -> ca.SX:
    """A smooth lower bound of min(r) (within tau log(len(r)) of it)."""
    if r.shape[0] == 1:
        return r
    m = r[0]
    for k in range(1, r.shape[0]):
        m = ca.fmin(m, r[k])
    return m - tau * ca.log(ca.sum1(ca.exp(-(r - m) / tau)))


def _held_vertices(tr: Transcription, S: Shape, planar: bool) -> list[tuple[int, set[int]]]:
    """(vertex, samples) pairs: the vertices a Contact holds on the floor, and on which samples."""
    out = []
    for g in tr.problem.goals:
        if not isinstance(g, Contact) or g.body != S.body or g.is_soft:
            continue
        p = np.asarray(g.point, float)
        for k, v in enumerate(S.floor_vertices):
            d = (v - p)[[0, 2]] if planar else v - p
            if np.linalg.norm(d) <= S.floor_radius + 1e-9:
                out.append((k, set(_held(tr, g))))
    return out


def _midpoints(tr: Transcription) -> ca.MX:
    """q at the middle of every interval (nq x n-1): the mean of its samples, quaternions normalized."""
    Q = tr.Q
    M = (Q[:, :-1] + Q[:, 1:]) / 2
    adrs = tr.model._quat_adrs
    if not adrs:
        return M
    rows = []
    k = 0
    while k < M.shape[0]:
        if k in adrs:
            qq = M[k:k + 4, :]
            rows.append(qq / ca.repmat(ca.sqrt(ca.sum1(qq * qq)), 4, 1))
            k += 4
        else:
            rows.append(M[k, :])
            k += 1
    return ca.vertcat(*rows)


def _collisions(tr: Transcription, goal: Collisions) -> list[_Block]:
    c = _char(tr, goal)
    if not goal.margin >= 0:
        raise SceneError(f"goal {goal.name!r}.margin", "a clearance >= 0 in metres", goal.margin)
    geo = geometry_of(c)
    model = tr.model
    n = tr.n
    from ..terms.timing import samples_in

    idx = samples_in(goal.when, tr.times)
    inside = set(idx)
    mids = [i for i in range(n - 1) if i in inside and i + 1 in inside] if goal.between else []
    Qm = _midpoints(tr) if mids else None
    qs = ca.SX.sym("q", c.nq)
    blocks: list[_Block] = []

    def add(f: ca.Function, name: str, samples: list[int], mid: list[int], keep=None) -> None:
        """Rows of f on the samples and the midpoints (stage of a midpoint: its interval's second sample);
        ``keep(k, i, midpoint)`` drops row k of f on sample / interval i when False."""
        for pts, X, times, stages in (
                (samples, tr.Q, tr.times, samples),
                (mid, Qm, None, [i + 1 for i in mid])):
            if not pts:
                continue
            if tr.formulation.collision_aggregate:
                _add_aggregate(f, name, pts, X, tt_of(pts, times is None), stages, keep, times is None)
                continue
            m = f.size1_out(0)
            F = f(X[:, pts[0]]) if len(pts) == 1 else f.map(len(pts))(X[:, pts])
            tt = tr.times[pts] if times is not None else (tr.times[pts] + tr.times[[i + 1 for i in pts]]) / 2
            mask = np.ones((m, len(pts)), bool)
            if keep is not None:
                for j, i in enumerate(pts):
                    for k in range(m):
                        mask[k, j] = keep(k, i, times is None)
            sel = np.nonzero(mask.T.ravel())[0]         # column-major: rows grouped by sample
            if not len(sel):
                continue
            e = ca.vec(F)[sel.tolist()]
            blocks.append(_Block(e, np.zeros(len(sel)), np.full(len(sel), np.inf), name,
                                 np.repeat(tt, m)[sel], np.repeat(np.asarray(stages, int), m)[sel]))

    def tt_of(pts, mid):
        return (tr.times[pts] + tr.times[[i + 1 for i in pts]]) / 2 if mid else tr.times[pts]

    def _add_aggregate(f, name, pts, X, tt, stages, keep, mid):
        """One soft-min row per pose; the poses grouped by which of f's rows they keep."""
        m = f.size1_out(0)
        groups: dict[tuple, list[int]] = {}
        for j, i in enumerate(pts):
            mask = tuple(keep(k, i, mid) for k in range(m)) if keep is not None else (True,) * m
            groups.setdefault(mask, []).append(j)
        for mask, js in groups.items():
            rows = [k for k in range(m) if mask[k]]
            if not rows:
                continue
            g = ca.Function("softmin", [qs], [softmin(f(qs)[rows])])
            cols = [pts[j] for j in js]
            e = g(X[:, cols[0]]) if len(cols) == 1 else g.map(len(cols))(X[:, cols]).T
            blocks.append(_Block(ca.vec(e), np.zeros(len(cols)), np.full(len(cols), np.inf), name,
                                 np.asarray(tt)[js], np.asarray(stages, int)[js]))

    terrain = terrain_of(c)
    ground = _ground_shapes(c, geo) if terrain is not None else geo.floor
    if goal.floor and ground:
        for s in ground:
            S = geo.shapes[s]
            held = _held_vertices(tr, S, c.is_planar) if S.semi_axes is None else []
            # on a terrain: the plane rows come first, one per floor vertex and plane (excused where held)
            nv = len(S.floor_vertices) if S.semi_axes is None else 1
            planes = len(terrain.planes()) * nv if terrain is not None and terrain.kind != "flat" else nv
            f = ca.Function("floor", [qs], [floor_rows(model, geo, s, qs, goal.margin, terrain,
                                                       frozenset(v for v, _ in held))])
            keep = None
            if held:
                def keep(k, i, mid, held=held, nv=nv, planes=planes):
                    if k >= planes:
                        return True
                    for v, hs in held:
                        if v == k % nv and (i in hs and (not mid or i + 1 in hs)):
                            return False
                    return True
            add(f, f"{goal.name}: floor/{S.body} ({S.type} {S.name})", idx, mids, keep)
    if goal.bodies:
        for a, b in geo.pairs:
            A, B = geo.shapes[a], geo.shapes[b]
            f = ca.Function("pair", [qs], [pair_rows(model, geo, a, b, qs, goal.margin)])
            add(f, f"{goal.name}: {A.body}/{B.body} ({A.type} {A.name}, {B.type} {B.name})", idx, mids)
    return blocks


def _ground_shapes(c, geo: Geometry) -> list[int]:
    """The shapes a scene's terrain collides with: those that collide with the model's floor, or, for a model
    without one, those a default geom (contype = conaffinity = 1) would collide with."""
    if geo.floor:
        return geo.floor
    m = c.mj_model
    return [k for k, S in enumerate(geo.shapes) if int(m.geom_contype[S.geom]) & 1 or int(m.geom_conaffinity[S.geom]) & 1]


def row_counts(tr: Transcription, goal: Collisions) -> dict[str, int]:
    """Rows per block name (for reports and tests)."""
    out: dict[str, int] = {}
    for b in _collisions(tr, goal):
        out[b.term] = out.get(b.term, 0) + len(b.lb)
    return out


register_goal_compiler(Collisions, _collisions)
