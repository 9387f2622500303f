"""What the browser viewer draws, for one motion: a JSON-ready dict in three.js's y-up frame (metres, seconds).

Built from the Motion alone (never the solver): body poses, triangle meshes per body, the floor, gravity,
constraint targets with the times they apply, contact and jet forces, DOF and actuation curves, contact
phases and the solver report.
"""

from __future__ import annotations

import math

import numpy as np

from ..export.frames import axes_of
from ..export.geometry import character_geometry
from ..export.gltf import body_tracks
from ..io.phases import contact_phases, during_intervals, is_contact_channel, merged_phases, switches_found
from ..io.report import report_text
from ..motion import Motion


def _r(a, nd: int = 6):
    """Rounded nested lists with NaN as None (JSON null), to keep the page's download small."""
    a = np.asarray(a, float)
    out = np.round(a, nd).tolist()
    if np.isnan(a).any():
        def fix(v):
            if isinstance(v, list):
                return [fix(x) for x in v]
            return None if v is None or (isinstance(v, float) and math.isnan(v)) else v
        out = fix(out)
    return out


def view_data(motion: Motion, label: str = "") -> dict:
    axes = axes_of(motion)
    geom = character_geometry(motion).to_yup()
    tracks = body_tracks(motion)
    t = np.asarray(motion.times, float)
    T = float(t[-1])

    def meshes_of(body):
        return [{"name": m.name, "kind": m.kind, "rgba": [round(float(c), 4) for c in m.rgba],
                 "positions": _r(m.vertices.reshape(-1), 5), "normals": _r(m.normals.reshape(-1), 4),
                 "indices": np.asarray(m.indices, int).reshape(-1).tolist()} for m in body.meshes]

    bodies, static = {}, []
    for b in geom.bodies:
        if b.name in tracks:
            p, q = tracks[b.name]
            bodies[b.name] = {"position": _r(p), "quaternion": _r(q[:, [1, 2, 3, 0]]), "meshes": meshes_of(b)}
        elif not b.animated:
            static += meshes_of(b)
    for name, (p, q) in tracks.items():  # bodies without geometry still move (and get a marker)
        bodies.setdefault(name, {"position": _r(p), "quaternion": _r(q[:, [1, 2, 3, 0]]), "meshes": []})

    pts = np.concatenate([p for p, _ in tracks.values()]) if tracks else np.zeros((1, 3))
    extent = float(max(np.ptp(pts, axis=0).max(), 0.2))
    planar = bool(np.ptp(pts[:, 2]) < 1e-3 * (np.ptp(pts[:, :2]).max() + 1e-9))

    targets = []
    found = switches_found(motion)  # free contact times: the phases where the solve put them
    for i, c in enumerate(motion.scene.get("constraint", [])):
        name = c.get("name", f"constraint[{i}]")
        for t0, t1 in _when(c, T, found):
            if "center" in c and "radius" in c:
                targets.append({"name": name, "kind": "sphere", "p": _point(axes, c["center"]),
                                "r": float(c["radius"]), "t0": t0, "t1": t1, "type": c.get("type", "")})
            elif "position" in str(c.get("type", "")) and _is_point(c.get("value")):
                targets.append({"name": name, "kind": "point", "p": _point(axes, c["value"]), "r": 0.0,
                                "t0": t0, "t1": t1, "type": c.get("type", ""), "body": c.get("body")})

    contacts = {}
    for name, c in motion.contacts.items():
        contacts[name] = {"body": c.body, "point": _r(axes.point(_nan(c.point))),
                          "force": _r(axes.point(_nan(c.force)))}
    for i, c in enumerate(motion.scene.get("constraint", [])):
        # a contact constraint's target is its point on the body, held on the ground while it applies
        name = c.get("name", f"constraint[{i}]")
        if "contact" in str(c.get("type", "")) and name in contacts:
            for t0, t1 in _when(c, T, found):
                targets.append({"name": name, "kind": "contact", "track": name, "p": contacts[name]["point"][0],
                                "r": 0.0, "t0": t0, "t1": t1, "type": c.get("type", "")})
    body_forces = {}
    if geom.kind == "particle" and motion.bodies:
        body = next(iter(motion.bodies))
        for name, F in motion.forces.items():
            F = np.asarray(F, float)
            if F.ndim == 2 and F.shape[1] in (2, 3):
                body_forces[name] = {"body": body, "force": _r(axes.point(np.pad(F, ((0, 0), (0, 3 - F.shape[1])))))}

    actuation = {k: _r(v) for k, v in motion.forces.items() if not is_contact_channel(k, contacts)}
    gen = motion.articulated.generalized_forces if motion.articulated is not None else None
    return {
        "label": label,
        "status": motion.status,
        "kind": geom.kind,
        "source_up": axes.up,
        "duration": T,
        "times": _r(t, 9),
        "dofs": list(motion.dofs),
        "q": _r(motion.q),
        "actuation": actuation,
        "generalized_forces": None if gen is None else _r(_nan(gen)),
        "bodies": bodies,
        "static": static,
        "floor": geom.floor,
        "gravity": _r(axes.point(axes.world_gravity(motion))),
        "extent": extent,
        "planar": planar,
        "targets": targets,
        "contacts": contacts,
        "body_forces": body_forces,
        "phases": [{"name": n, "t0": a, "t1": b} for n, a, b in merged_phases(contact_phases(motion))],
        "report": report_text(motion, label),
        "objective": motion.objective,
        "max_violation": motion.max_violation,
    }


def _nan(v) -> np.ndarray:
    return np.asarray([[np.nan if x is None else x for x in row] for row in v], float) \
        if len(v) and isinstance(v[0], (list, tuple)) else np.asarray(v, float)


def _is_point(v) -> bool:
    return isinstance(v, list) and len(v) in (2, 3) and all(isinstance(x, (int, float)) for x in v)


def _point(axes, v) -> list[float]:
    v = [float(x) for x in v] + [0.0] * (3 - len(v))
    return [round(float(x), 6) for x in axes.point(np.array(v[:3]))]


def _when(c: dict, T: float, found: dict | None = None) -> list[tuple[float, float]]:
    """The intervals [t0, t1] in which a constraint applies (an instant is [t, t]; no timing: always;
    several phases, ``during = [[t0, t1], ...]``: one interval each; a free switch time at the time
    ``found`` for it)."""
    intervals = during_intervals(c, found)
    if intervals is not None:
        return intervals
    at = c.get("at")
    if at is not None:
        a = {"start": 0.0, "end": T}.get(at, 0.0) if isinstance(at, str) else float(at)
        return [(a, a)]
    return [(0.0, T)]
