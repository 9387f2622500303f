"""BVH (Biovision hierarchy): a skeleton and its motion, for mocap tools and Blender's BVH importer.

Skeleton: one joint per body of ``motion.bodies``, nested as the MJCF body tree (a particle is a single
ROOT joint). A joint sits where its body turns: at the anchor of the body's first hinge or ball joint (the
MJCF ``joint pos``), else at the body's origin, so a BVH bone rotates about the same point as the model.
The root has six channels (Xposition Yposition Zposition Zrotation Xrotation Yrotation) holding its world
pose; every other joint has the three rotation channels, relative to its parent, and a fixed OFFSET. A
joint whose offset from its parent changes over the motion (a slide joint inside the tree) also gets
position channels, holding that offset per frame.

Units and axes: lengths in metres (``units="m"``, the default; ``"cm"`` multiplies by 100), angles in
degrees, Z-X-Y Euler order (R = Rz Rx Ry, intrinsic), the y-up frame of ``frames.Axes`` (a z-up world
(x, y, z) is written (x, z, -y)), which is what Blender's importer expects by default (forward -Z, up Y).
Frames: BVH has one fixed ``Frame Time``. A motion on a uniform grid gets one frame per sample and its
sample spacing as the frame time. A motion on a non-uniform grid (a scene's ``[time] refine``), or any
motion given ``fps``, is resampled to uniform frames first (``frame_times``): at the motion's smallest step
(or 1 / fps), shortened so that a whole number of frames spans [t_0, t_end] exactly, the body poses
interpolated in the joint tree -- the root's position linearly, every joint's offset linearly and its
rotation relative to its parent by slerp (``_resample``: a hinge's angle linearly, so the frames are the
motion's q interpolated, rotations on the manifold, with bone lengths kept). At the smallest step every
interval of the motion gets at least one frame.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from ..io.files import write_atomic
from ..motion import Motion
from .frames import axes_of
from .geometry import character_geometry, model_path, particle_radius

UNITS = {"m": 1.0, "cm": 100.0}
_ROT_CHANNELS = ("Zrotation", "Xrotation", "Yrotation")
_POS_CHANNELS = ("Xposition", "Yposition", "Zposition")
_CONSTANT = 1e-7  # metres: an offset that moves less than this is a fixed bone


@dataclass
class Joint:
    name: str
    body: str
    parent: "Joint | None"
    origin: np.ndarray          # (n, 3) world position of the joint, y-up, metres
    rotation: np.ndarray        # (n, 3, 3) world orientation, y-up
    end: np.ndarray | None = None   # end site offset (metres, joint frame) for leaves
    children: list["Joint"] = field(default_factory=list)

    def relative(self) -> tuple[np.ndarray, np.ndarray]:
        """Offsets (n, 3) in the parent's frame and rotations (n, 3, 3) relative to the parent."""
        if self.parent is None:
            return self.origin, self.rotation
        Rp = self.parent.rotation
        d = self.origin - self.parent.origin
        offset = np.einsum("nji,nj->ni", Rp, d)
        return offset, np.einsum("nji,njk->nik", Rp, self.rotation)


def skeleton(motion: Motion) -> Joint:
    """The joint tree of a motion's character (root first)."""
    axes = axes_of(motion)
    C = axes.matrix
    n = len(motion.times)
    anchors: dict[str, np.ndarray] = {}
    parents: dict[str, str | None] = {b: None for b in motion.bodies}
    path = model_path(motion)
    if path is not None:
        import mujoco

        model = mujoco.MjModel.from_xml_path(str(path))
        for b in motion.bodies:
            bid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, b)
            if bid < 0:
                continue
            p = int(model.body_parentid[bid])
            while p > 0 and mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, p) not in motion.bodies:
                p = int(model.body_parentid[p])
            parents[b] = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, p) if p > 0 else None
            for j in range(int(model.body_jntadr[bid]), int(model.body_jntadr[bid] + model.body_jntnum[bid])):
                if int(model.jnt_type[j]) in (mujoco.mjtJoint.mjJNT_HINGE, mujoco.mjtJoint.mjJNT_BALL):
                    anchors[b] = np.asarray(model.jnt_pos[j], float)
                    break
    geom = character_geometry(motion)
    joints: dict[str, Joint] = {}
    for b, pose in motion.bodies.items():
        pos = np.asarray(pose["position"], float)
        quat = pose.get("orientation")
        quat = np.tile([1.0, 0, 0, 0], (n, 1)) if quat is None else np.asarray(quat, float)
        Rw = Rotation.from_quat(quat[:, [1, 2, 3, 0]]).as_matrix()        # world frame
        origin = pos + (Rw @ anchors[b] if b in anchors else 0.0)
        R = C @ Rw @ C.T                                                    # y-up frame
        joints[b] = Joint(_bvh_name(b), b, None, origin @ C.T, R)
        # a leaf's end site points from the joint toward the middle of its body's geometry
        try:
            verts = np.concatenate([m.vertices for m in geom.body(b).meshes])
            centre = verts.mean(axis=0) - (anchors.get(b, 0.0))
        except (StopIteration, ValueError):
            centre = np.zeros(3)
        if np.linalg.norm(centre) < 1e-3:
            r = particle_radius(pos) if path is None else 0.05
            centre = np.array([0.0, 0.0, 2 * r]) if axes.up == "z" else np.array([0.0, 2 * r, 0.0])
        joints[b].end = C @ centre
    roots = []
    for b, j in joints.items():
        if parents[b] is None:
            roots.append(j)
        else:
            j.parent = joints[parents[b]]
            j.parent.children.append(j)
    if len(roots) == 1:
        return roots[0]
    # several top-level bodies: hang them under a still root at the origin
    root = Joint("root", "", None, np.zeros((n, 3)), np.tile(np.eye(3), (n, 1, 1)), end=None)
    for j in roots:
        j.parent = root
        root.children.append(j)
    return root


def _bvh_name(name: str) -> str:
    return re.sub(r"\s+", "_", name) or "joint"


def frame_times(motion: Motion, fps: float | None = None) -> np.ndarray:
    """Uniform frame times over [t_0, t_end]: the motion's own samples when its grid is uniform and no
    ``fps`` is asked for; else a step of at most 1 / fps (default: the motion's smallest sample spacing),
    shortened so that the frames end on t_end."""
    t = np.asarray(motion.times, float)
    if len(t) < 2 or (fps is None and motion.uniform):
        return t.copy()
    if fps is not None and not fps > 0:
        raise ValueError(f"fps must be > 0, got {fps!r}")
    step = 1.0 / fps if fps is not None else float(np.min(np.diff(t)))
    frames = max(2, int(math.ceil(motion.duration / step - 1e-9)) + 1)
    return np.linspace(t[0], t[-1], frames)


def _resample(root: Joint, t: np.ndarray, frames: np.ndarray) -> None:
    """Every joint's poses at the frame times, interpolated in the tree: the root's world position linearly
    and its orientation by slerp, every other joint's offset from its parent linearly and its rotation
    relative to its parent by slerp, then recomposed from the root down. A hinge's relative rotation is a
    turn about its axis, so its angle is interpolated linearly: the frames are the motion's q interpolated
    (rotations on the manifold), and a fixed bone keeps its length, which interpolating every body's world
    pose on its own (as the glTF keys and the viewer do between samples) would not quite."""
    joints: list[Joint] = []

    def walk(j: Joint) -> None:
        joints.append(j)
        for c in j.children:
            walk(c)

    walk(root)
    rel = [j.relative() for j in joints]                  # on the samples, before any parent moves
    for j, (offset, R) in zip(joints, rel):
        off = np.stack([np.interp(frames, t, offset[:, k]) for k in range(3)], axis=1)
        Rf = Slerp(t, Rotation.from_matrix(R))(frames).as_matrix()
        if j.parent is None:
            j.origin, j.rotation = off, Rf
        else:                                             # the parent is already at the frames (preorder)
            Rp = j.parent.rotation
            j.origin = j.parent.origin + np.einsum("nij,nj->ni", Rp, off)
            j.rotation = Rp @ Rf


def bvh_text(motion: Motion, units: str = "m", fps: float | None = None) -> str:
    """The motion as BVH text (see the module's doc for units, axes and frames)."""
    if units not in UNITS:
        raise ValueError(f"units must be one of {', '.join(UNITS)}, got {units!r}")
    s = UNITS[units]
    root = skeleton(motion)
    frames = np.asarray(motion.times, float)
    if len(frames) > 1 and (fps is not None or not motion.uniform):
        frames = frame_times(motion, fps)
        _resample(root, np.asarray(motion.times, float), frames)
    n = len(frames)
    lines: list[str] = ["HIERARCHY"]
    columns: list[np.ndarray] = []

    def emit(j: Joint, depth: int) -> None:
        pad = "  " * depth
        offset, rel = j.relative()
        if j.parent is None:
            fixed, off0 = False, np.zeros(3)
        else:
            fixed = float(np.max(np.abs(offset - offset[0]))) < _CONSTANT
            off0 = offset[0]
        head = "ROOT" if j.parent is None else "JOINT"
        lines.append(f"{pad}{head} {j.name}")
        lines.append(f"{pad}{{")
        lines.append(f"{pad}  OFFSET {_f(off0[0] * s)} {_f(off0[1] * s)} {_f(off0[2] * s)}")
        chans = list(_ROT_CHANNELS) if fixed else list(_POS_CHANNELS + _ROT_CHANNELS)
        lines.append(f"{pad}  CHANNELS {len(chans)} {' '.join(chans)}")
        if not fixed:
            columns.append(offset * s)
        eul = Rotation.from_matrix(rel).as_euler("ZXY")                  # intrinsic: R = Rz Rx Ry
        columns.append(np.degrees(np.unwrap(eul, axis=0)))
        for c in j.children:
            emit(c, depth + 1)
        if not j.children:
            e = (j.end if j.end is not None else np.array([0.0, 0.05, 0.0])) * s
            lines.extend([f"{pad}  End Site", f"{pad}  {{",
                          f"{pad}    OFFSET {_f(e[0])} {_f(e[1])} {_f(e[2])}", f"{pad}  }}"])
        lines.append(f"{pad}}}")

    emit(root, 0)
    h = float(frames[1] - frames[0]) if n > 1 else 1.0
    lines += ["MOTION", f"Frames: {n}", f"Frame Time: {h:.9g}"]
    table = np.concatenate(columns, axis=1)
    lines += [" ".join(_f(x) for x in row) for row in table]
    return "\n".join(lines) + "\n"


def _f(x: float) -> str:
    x = float(x)
    return "0" if abs(x) < 5e-13 else f"{x:.9g}"


def write_bvh(motion: Motion, path: str | Path, units: str = "m", fps: float | None = None) -> Path:
    """Write the motion as a BVH file, atomically (``fps``: see ``frame_times``)."""
    return write_atomic(path, bvh_text(motion, units, fps))
