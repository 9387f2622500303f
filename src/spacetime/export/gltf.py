"""glTF 2.0 binary (.glb): the character's bodies as nodes with their geometry, and one animation.

Layout of the file:
  * one node per body of ``motion.bodies``, named as the body (for MJCF: the MJCF body name), all direct
    children of the scene: their transforms are the bodies' *world* poses, so every importer reads the same
    numbers back and Blender's keyframes equal the motion's poses (no parent chain to compose);
  * a ``world`` node (no animation) holding the world body's geoms (the floor), when there are any;
  * each body's geoms as the primitives of its mesh (vertices in the body frame, one material per colour);
  * one animation "motion" with a translation and a rotation channel per body, keyed at the motion's
    sample times in seconds, LINEAR interpolation (rotations: slerp), matching how Spacetime samples a motion.

Axes and units: glTF is y-up and in metres; z-up worlds (MJCF, 3D particles) are turned by
``frames.Axes`` ((x, y, z) -> (x, z, -y)); 2D particles are already y-up (x, y, 0).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..io.files import write_atomic
from ..motion import Motion
from .frames import axes_of
from .geometry import CharacterGeometry, Mesh, character_geometry

ARRAY_BUFFER = 34962
ELEMENT_ARRAY_BUFFER = 34963
FLOAT = 5126
UNSIGNED_INT = 5125


def continuous_quats(q: np.ndarray) -> np.ndarray:
    """Unit quaternions with signs chosen so consecutive ones are on the same side (shortest slerp)."""
    q = np.asarray(q, float)
    q = q / np.linalg.norm(q, axis=1, keepdims=True)
    out = q.copy()
    for i in range(1, len(out)):
        if np.dot(out[i], out[i - 1]) < 0:
            out[i] = -out[i]
    return out


def body_tracks(motion: Motion) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Per body: translations (n, 3) and rotations (n, 4; w, x, y, z) in the y-up frame."""
    axes = axes_of(motion)
    tracks = {}
    for name, pose in motion.bodies.items():
        p = axes.point(pose["position"])
        o = pose.get("orientation")
        o = np.tile([1.0, 0.0, 0.0, 0.0], (len(p), 1)) if o is None else np.asarray(o, float)
        tracks[name] = (p, continuous_quats(axes.quat(o)))
    return tracks


class _Buffer:
    """One binary buffer, bufferViews aligned to 4 bytes, one accessor per array."""

    def __init__(self, gltf):
        self.gltf = gltf
        self.data = bytearray()

    def add(self, arr: np.ndarray, kind: str, target: int | None, with_bounds: bool = False) -> int:
        import pygltflib as g

        arr = np.ascontiguousarray(arr, dtype=np.uint32 if kind == "SCALAR_INT" else np.float32)
        while len(self.data) % 4:
            self.data.append(0)
        offset = len(self.data)
        self.data += arr.tobytes()
        view = g.BufferView(buffer=0, byteOffset=offset, byteLength=arr.nbytes)
        if target is not None:
            view.target = target
        self.gltf.bufferViews.append(view)
        type_ = {"SCALAR_INT": g.SCALAR, "SCALAR": g.SCALAR, "VEC3": g.VEC3, "VEC4": g.VEC4}[kind]
        acc = g.Accessor(bufferView=len(self.gltf.bufferViews) - 1, byteOffset=0,
                         componentType=UNSIGNED_INT if kind == "SCALAR_INT" else FLOAT,
                         count=int(arr.shape[0]) if kind != "SCALAR_INT" else int(arr.size), type=type_)
        if with_bounds:
            a = arr.reshape(arr.shape[0], -1).astype(float)
            acc.min = [float(x) for x in a.min(axis=0)]
            acc.max = [float(x) for x in a.max(axis=0)]
        self.gltf.accessors.append(acc)
        return len(self.gltf.accessors) - 1


def build_gltf(motion: Motion, geometry: CharacterGeometry | None = None):
    """The motion as a ``pygltflib.GLTF2`` with its binary blob set."""
    import pygltflib as g

    geom = (geometry or character_geometry(motion)).to_yup()
    axes = axes_of(motion)
    gltf = g.GLTF2(asset=g.Asset(version="2.0", generator="spacetime"))
    gltf.extras = {"spacetime": {"units": "metres, seconds", "source_up_axis": axes.up,
                                 "axes": "y-up; a z-up world (x, y, z) is stored as (x, z, -y)"}}
    buf = _Buffer(gltf)
    materials: dict[tuple, int] = {}

    def material(rgba) -> int:
        key = tuple(round(float(c), 6) for c in rgba)
        if key not in materials:
            m = g.Material(name=f"rgba {key[0]:.2f} {key[1]:.2f} {key[2]:.2f} {key[3]:.2f}",
                           pbrMetallicRoughness=g.PbrMetallicRoughness(baseColorFactor=list(key),
                                                                        metallicFactor=0.0, roughnessFactor=0.8),
                           doubleSided=False)
            if key[3] < 1.0:
                m.alphaMode = "BLEND"
            gltf.materials.append(m)
            materials[key] = len(gltf.materials) - 1
        return materials[key]

    def mesh_of(name: str, meshes: list[Mesh]) -> int | None:
        prims = []
        for m in meshes:
            if len(m.indices) == 0:
                continue
            pos = buf.add(m.vertices, "VEC3", ARRAY_BUFFER, with_bounds=True)
            nrm = buf.add(m.normals, "VEC3", ARRAY_BUFFER)
            idx = buf.add(m.indices.reshape(-1), "SCALAR_INT", ELEMENT_ARRAY_BUFFER)
            prims.append(g.Primitive(attributes=g.Attributes(POSITION=pos, NORMAL=nrm), indices=idx,
                                     material=material(m.rgba), mode=g.TRIANGLES))
        if not prims:
            return None
        gltf.meshes.append(g.Mesh(name=name, primitives=prims))
        return len(gltf.meshes) - 1

    tracks = body_tracks(motion)
    roots: list[int] = []
    body_node: dict[str, int] = {}
    for b in geom.bodies:
        if b.name in tracks or not b.animated:
            if b.name not in tracks and not b.meshes:
                continue
            node = g.Node(name=b.name if b.name in tracks else "world")
            mi = mesh_of(b.name, b.meshes)
            if mi is not None:
                node.mesh = mi
            if b.name in tracks:
                p, q = tracks[b.name]
                node.translation = [float(x) for x in p[0]]
                node.rotation = [float(q[0, 1]), float(q[0, 2]), float(q[0, 3]), float(q[0, 0])]
            gltf.nodes.append(node)
            roots.append(len(gltf.nodes) - 1)
            if b.name in tracks:
                body_node[b.name] = len(gltf.nodes) - 1
    for name in tracks:  # bodies the geometry does not know (no geoms): still animated nodes
        if name not in body_node:
            gltf.nodes.append(g.Node(name=name))
            roots.append(len(gltf.nodes) - 1)
            body_node[name] = len(gltf.nodes) - 1

    gltf.scenes.append(g.Scene(name="spacetime", nodes=roots))
    gltf.scene = 0

    times = np.asarray(motion.times, float) - float(motion.times[0])
    t_acc = buf.add(times, "SCALAR", None, with_bounds=True)
    anim = g.Animation(name="motion")
    for name, node in body_node.items():
        p, q = tracks[name]
        for path, data in (("translation", p), ("rotation", q[:, [1, 2, 3, 0]])):
            out = buf.add(data, "VEC3" if path == "translation" else "VEC4", None)
            anim.samplers.append(g.AnimationSampler(input=t_acc, output=out, interpolation="LINEAR"))
            anim.channels.append(g.AnimationChannel(sampler=len(anim.samplers) - 1,
                                                    target=g.AnimationChannelTarget(node=node, path=path)))
    gltf.animations.append(anim)

    gltf.buffers.append(g.Buffer(byteLength=len(buf.data)))
    gltf.set_binary_blob(bytes(buf.data))
    return gltf


def glb_bytes(motion: Motion, geometry: CharacterGeometry | None = None) -> bytes:
    """The motion as a .glb file's bytes."""
    return b"".join(bytes(part) for part in build_gltf(motion, geometry).save_to_bytes())


def write_glb(motion: Motion, path: str | Path) -> Path:
    """Write the motion as a binary glTF file, atomically."""
    return write_atomic(path, glb_bytes(motion))
