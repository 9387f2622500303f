"""Exporters of a Motion: glTF (gltf.py), BVH (bvh.py), videos and frame strips (render.py), read from the
motion alone (frames.py: world axes, geometry.py: meshes, poses.py: body poses between samples)."""
