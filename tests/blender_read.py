"""Run inside Blender (blender -b --factory-startup -P tests/blender_read.py -- KIND IN OUT.json [FPS]).

KIND glb: import a .glb with Blender's glTF importer and dump every object's keyframes (location,
rotation_quaternion) as {object: {path: [[frame, v0, v1, ...], ...]}}.
KIND bvh: import a .bvh with Blender's BVH importer and dump, for every frame, each pose bone's head
in world coordinates: {"frames": [f0, ...], "heads": {bone: [[x, y, z], ...]}}.
"""

import json
import sys

import numpy

numpy.bool = bool  # Blender 3.4's glTF importer still uses the removed alias

import bpy  # noqa: E402

argv = sys.argv[sys.argv.index("--") + 1:]
kind, src, dst = argv[0], argv[1], argv[2]
fps = float(argv[3]) if len(argv) > 3 else 0.0

for ob in list(bpy.data.objects):
    bpy.data.objects.remove(ob, do_unlink=True)
scene = bpy.context.scene
if fps:
    # The importers turn seconds into frames with the scene's rate: set it first.
    scene.render.fps = int(round(fps))
    scene.render.fps_base = scene.render.fps / fps

if kind == "glb":
    bpy.ops.import_scene.gltf(filepath=src)
    out = {}
    for ob in bpy.data.objects:
        ad = ob.animation_data
        entry = {"rotation_mode": ob.rotation_mode, "parent": ob.parent.name if ob.parent else None,
                 "static_location": list(ob.location), "type": ob.type}
        if ad and ad.action:
            tracks = {}
            for fc in ad.action.fcurves:
                pts = [(k.co[0], k.co[1]) for k in fc.keyframe_points]
                tracks.setdefault(fc.data_path, {})[fc.array_index] = pts
            for path, comps in tracks.items():
                n = len(comps[0])
                entry[path] = [[comps[0][i][0]] + [comps[c][i][1] for c in sorted(comps)] for i in range(n)]
        if ob.type == "MESH":
            entry["vertices"] = len(ob.data.vertices)
        out[ob.name] = entry
    json.dump(out, open(dst, "w"))
elif kind == "bvh":
    import builtins

    import addon_utils
    addon_utils.enable("io_anim_bvh")
    from io_anim_bvh import import_bvh

    # Blender 3.4's BVH importer opens files with mode 'rU', which Python 3.11 (Debian's) rejects.
    import_bvh.open = lambda f, mode="r", *a, **k: builtins.open(f, mode.replace("U", ""), *a, **k)
    bpy.ops.import_anim.bvh(filepath=src, update_scene_fps=not fps, update_scene_duration=True,
                            rotate_mode="NATIVE")
    arm = next(ob for ob in bpy.data.objects if ob.type == "ARMATURE")
    f0, f1 = arm.animation_data.action.frame_range
    frames = list(range(int(round(f0)), int(round(f1)) + 1))
    heads = {b.name: [] for b in arm.pose.bones}
    for f in frames:
        scene.frame_set(f)
        for b in arm.pose.bones:
            heads[b.name].append(list(arm.matrix_world @ b.head))
    json.dump({"frames": frames, "heads": heads, "fps": scene.render.fps / scene.render.fps_base}, open(dst, "w"))
else:
    raise SystemExit(f"unknown kind {kind}")
