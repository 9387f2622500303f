"""World axes: which way is up in a motion, and the one conversion to the y-up frame of glTF, BVH and three.js.

Spacetime keeps a motion in its own world frame: MJCF worlds and 3D particles are z-up (gravity along -z,
MuJoCo's convention), 2D particles are (x, y, 0) with gravity along -y, so they are already y-up.
Everything that leaves the program for a y-up consumer goes through ``Axes.point`` / ``Axes.quat`` here,
so there is exactly one place that says how axes map:

    z-up world (x, y, z)  ->  y-up (x, z, -y)       a -90 degree turn about x
    y-up world (x, y, z)  ->  y-up (x, y, z)        unchanged

Blender's glTF and BVH importers apply the inverse turn (y-up -> z-up), so a z-up motion comes back into
Blender with its own coordinates. Units are metres and seconds throughout.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..motion import Motion

# Rotation taking z-up world vectors to y-up vectors: (x, y, z) -> (x, z, -y).
_ZUP_TO_YUP = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])


@dataclass(frozen=True)
class Axes:
    """The world's up axis ("y" or "z") and its conversion to y-up."""

    up: str

    @property
    def matrix(self) -> np.ndarray:
        """3x3 rotation from world coordinates to y-up coordinates."""
        return _ZUP_TO_YUP if self.up == "z" else np.eye(3)

    def point(self, p: np.ndarray) -> np.ndarray:
        """Points or vectors (..., 3) in the world frame, in the y-up frame."""
        return np.asarray(p, float) @ self.matrix.T

    def quat(self, q: np.ndarray) -> np.ndarray:
        """Orientations (..., 4) as w, x, y, z in the world frame, in the y-up frame (C R C^T)."""
        q = np.asarray(q, float)
        if self.up != "z":
            return q.copy()
        # C is the quaternion (cos(-45deg), sin(-45deg), 0, 0); C q C^-1 maps the vector part by C and
        # keeps w, which is what the matrix above does to a rotation.
        v = q[..., 1:] @ self.matrix.T
        return np.concatenate([q[..., :1], v], axis=-1)

    def world_gravity(self, motion: Motion) -> np.ndarray:
        """Gravity as a 3-vector in the world frame (m/s^2)."""
        ch = motion.scene.get("character", {})
        g = ch.get("gravity")
        if g is None:
            dim = int(ch.get("dim", 3)) if ch.get("type") == "particle" else 3
            g = [0.0, -9.81] if dim == 2 else [0.0, 0.0, -9.81]
        g = [float(x) for x in g] + [0.0] * (3 - len(g))
        return np.array(g[:3])


def axes_of(motion: Motion) -> Axes:
    """The up axis of a motion's world: y for 2D particles (and any gravity along y), z otherwise."""
    ch = motion.scene.get("character", {})
    if ch.get("type") == "particle":
        g = ch.get("gravity")
        dim = int(ch.get("dim", len(g) if g else 2))
        if g and len(g) >= 2 and any(g):
            axis = int(np.argmax(np.abs(np.asarray(g, float))))
            return Axes("y" if axis == 1 else "z") if axis in (1, 2) else Axes("y" if dim == 2 else "z")
        return Axes("y" if dim == 2 else "z")
    return Axes("z")
