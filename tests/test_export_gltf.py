"""glTF export: structure (ours), validity (Khronos gltf-validator), and what Blender reads back."""

import json
import subprocess

import numpy as np
import pygltflib
import pytest

from conftest import ROOT, need
from spacetime.export.frames import axes_of
from spacetime.export.gltf import write_glb
from spacetime.motion import Motion


def _accessor(gltf, i):
    a = gltf.accessors[i]
    v = gltf.bufferViews[a.bufferView]
    blob = gltf.binary_blob()
    comps = {"SCALAR": 1, "VEC3": 3, "VEC4": 4}[a.type]
    dtype = np.float32 if a.componentType == 5126 else np.uint32
    arr = np.frombuffer(blob, dtype=dtype, count=a.count * comps, offset=v.byteOffset + (a.byteOffset or 0))
    return arr.reshape(a.count, comps) if comps > 1 else arr


def _check_structure(motion: Motion, path):
    gltf = pygltflib.GLTF2().load(str(path))
    names = [n.name for n in gltf.nodes]
    for body in motion.bodies:
        assert body in names
    (anim,) = gltf.animations
    axes = axes_of(motion)
    seen = set()
    for ch in anim.channels:
        s = anim.samplers[ch.sampler]
        assert s.interpolation == "LINEAR"
        t = _accessor(gltf, s.input)
        np.testing.assert_allclose(t, motion.times, atol=1e-6)
        body = gltf.nodes[ch.target.node].name
        out = _accessor(gltf, s.output)
        pose = motion.bodies[body]
        if ch.target.path == "translation":
            np.testing.assert_allclose(out, axes.point(pose["position"]), atol=1e-6)
        else:
            q = axes.quat(pose["orientation"])[:, [1, 2, 3, 0]]
            dots = np.abs(np.sum(out * q, axis=1))       # same rotation up to the quaternion's sign
            np.testing.assert_allclose(dots, 1.0, atol=1e-6)
            assert np.all(np.sum(out[1:] * out[:-1], axis=1) > 0)  # no sign flips: slerp takes the short way
        seen.add((body, ch.target.path))
    assert seen == {(b, p) for b in motion.bodies for p in ("translation", "rotation")}
    return gltf


def test_arm_glb_structure(arm, tmp_path):
    m, _ = arm
    path = write_glb(m, tmp_path / "arm.glb")
    gltf = _check_structure(m, path)
    by_name = {n.name: n for n in gltf.nodes}
    # every MJCF geom became a primitive of its body's mesh: base has box + mesh, upper capsule + sphere ...
    prims = {name: len(gltf.meshes[n.mesh].primitives) for name, n in by_name.items() if n.mesh is not None}
    assert prims == {"world": 1, "base": 2, "upper": 2, "lower": 2}
    assert by_name["world"].translation is None  # the floor does not move
    # the transparent hand keeps its alpha
    assert any(mat.alphaMode == "BLEND" for mat in gltf.materials)


def test_particle_glb_structure(particle, tmp_path):
    m, _ = particle
    path = write_glb(m, tmp_path / "p.glb")
    gltf = _check_structure(m, path)
    (node,) = [n for n in gltf.nodes if n.name == "particle"]
    pos = _accessor(gltf, gltf.meshes[node.mesh].primitives[0].attributes.POSITION)
    radius = np.max(np.linalg.norm(pos, axis=1))
    assert radius == pytest.approx(0.02 * 1.0, rel=1e-3)  # 2% of the path's extent (1 m along x)


def test_axes_y_up(arm, tmp_path):
    """A z-up MJCF world lands y-up: the body that hops along +z hops along +y in the file."""
    m, _ = arm
    gltf = _check_structure(m, write_glb(m, tmp_path / "a.glb"))
    node = next(n for n in gltf.nodes if n.name == "base")
    assert node.translation[1] == pytest.approx(m.bodies["base"]["position"][0, 2])
    assert node.translation[2] == pytest.approx(-m.bodies["base"]["position"][0, 1])


def _validate(path):
    if not (ROOT / "node_modules" / "gltf-validator").is_dir():
        pytest.skip("node_modules/gltf-validator missing: run `make setup` (npm install)")
    node = need("node")
    r = subprocess.run([node, str(ROOT / "tests" / "gltf_validate.mjs"), str(path)], capture_output=True,
                       text=True, timeout=120, check=True)
    return json.loads(r.stdout)


def test_gltf_validator_arm(arm, tmp_path):
    m, _ = arm
    report = _validate(write_glb(m, tmp_path / "arm.glb"))
    assert report["issues"]["numErrors"] == 0, report["issues"]["messages"]
    assert report["issues"]["numWarnings"] == 0, report["issues"]["messages"]
    assert report["info"]["animationCount"] == 1


def test_gltf_validator_particle(particle, tmp_path):
    m, _ = particle
    report = _validate(write_glb(m, tmp_path / "p.glb"))
    assert report["issues"]["numErrors"] == 0, report["issues"]["messages"]


def blender_read(kind: str, src, dst, fps: float | None = None) -> dict:
    blender = need("blender")
    cmd = [blender, "-b", "--factory-startup", "--python-exit-code", "1", "-P",
           str(ROOT / "tests" / "blender_read.py"), "--", kind, str(src), str(dst)]
    if fps:
        cmd.append(repr(float(fps)))
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    return json.loads(dst.read_text())


def _blender_equals_motion(m: Motion, tmp_path):
    fps = 1.0 / (m.times[1] - m.times[0])
    got = blender_read("glb", write_glb(m, tmp_path / "m.glb"), tmp_path / "bl.json", fps)
    # Blender's importer turns glTF's y-up back into its own z-up: keys equal the motion's world poses
    # for z-up worlds; a y-up (2D) world appears turned by +90 degrees about x.
    back = np.linalg.inv(axes_of(m).matrix) if axes_of(m).up == "z" else np.array(
        [[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]])
    for body, pose in m.bodies.items():
        ob = got[body]
        assert ob["type"] == "MESH" and ob["vertices"] > 0 and ob["parent"] is None
        loc = np.array(ob["location"])
        frames = loc[:, 0]
        np.testing.assert_allclose(frames / fps, m.times, atol=1e-6)
        want = axes_of(m).point(pose["position"]) @ back.T
        np.testing.assert_allclose(loc[:, 1:], want, atol=1e-5)
        rot = np.array(ob["rotation_quaternion"])[:, 1:]
        qy = axes_of(m).quat(pose["orientation"])
        want_q = np.concatenate([qy[:, :1], qy[:, 1:] @ back.T], axis=1)
        err = np.minimum(np.abs(rot - want_q).max(axis=1), np.abs(rot + want_q).max(axis=1))
        assert err.max() < 1e-5, (body, err.max())


@pytest.mark.slow
def test_blender_reads_arm_keyframes(arm, tmp_path):
    m, _ = arm
    _blender_equals_motion(m, tmp_path)


@pytest.mark.slow
def test_blender_reads_particle_keyframes(particle, tmp_path):
    m, _ = particle
    _blender_equals_motion(m, tmp_path)
