"""Pictures of a motion without a display: video frames, MP4, GIF and a frame strip.

A small orthographic renderer drawn with matplotlib (Agg), so it runs anywhere the project installs
(no GPU, no OpenGL context): the character's triangles are shaded by one light and painted back to
front; the floor, the path, constraint targets, force arrows and gravity's direction are drawn on top.
Planar motions (everything in one vertical plane) are seen from the side, others from a three-quarter view.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from ..io.phases import during_intervals, switches_found
from ..motion import Motion
from .frames import axes_of
from .geometry import character_geometry
from .poses import PoseTrack, interp_rows

Progress = Callable[[int, int], None]


@dataclass
class Camera:
    view: np.ndarray    # unit vector from the scene toward the camera (y-up frame)
    right: np.ndarray
    up: np.ndarray

    @classmethod
    def looking_from(cls, view) -> "Camera":
        d = np.asarray(view, float)
        d = d / np.linalg.norm(d)
        right = np.cross([0.0, 1.0, 0.0], d)
        right /= np.linalg.norm(right)
        return cls(d, right, np.cross(d, right))

    def project(self, p: np.ndarray) -> np.ndarray:
        return np.stack([p @ self.right, p @ self.up], axis=-1)

    def depth(self, p: np.ndarray) -> np.ndarray:
        return p @ self.view


class Renderer:
    """Draws one motion at any time onto a matplotlib Axes, with fixed framing for the whole motion."""

    LIGHT = np.array([0.4, 0.8, 0.45]) / np.linalg.norm([0.4, 0.8, 0.45])

    def __init__(self, motion: Motion, width: int = 960, height: int = 540):
        self.motion = motion
        self.width, self.height = width, height
        self.axes = axes_of(motion)
        self.C = self.axes.matrix
        geom = character_geometry(motion).to_yup()
        self.geom = geom
        self.poses = PoseTrack(motion)
        self.is_particle = geom.kind == "particle"
        self.static = [m for b in geom.bodies if not b.animated for m in b.meshes]
        self.static = [m for m in self.static if m.kind != "plane"]  # the floor is drawn as a floor
        self.body_meshes = {b.name: b.meshes for b in geom.bodies if b.animated and b.name in motion.bodies}
        self.floor = geom.floor
        self.root = next(iter(motion.bodies)) if motion.bodies else None
        # where everything goes over the whole motion (y-up)
        pts = np.concatenate([self.axes.point(p["position"]) for p in motion.bodies.values()])
        planar = np.ptp(pts[:, 2]) < 1e-3 * (np.ptp(pts[:, :2]).max() + 1e-9)
        self.camera = Camera.looking_from([0, 0, 1] if planar else [-0.55, 0.45, 0.85])
        sample = np.linspace(motion.times[0], motion.times[-1], 16)
        cloud = [pts]
        for t in sample:
            cloud += [v for v in self._world_meshes(t, verts_only=True)]
        cloud = np.concatenate(cloud)
        if self.floor is not None:
            lo, hi = cloud.min(axis=0), cloud.max(axis=0)
            cloud = np.concatenate([cloud, [[lo[0], self.floor, lo[2]], [hi[0], self.floor, hi[2]]]])
        for c in motion.scene.get("constraint", []):
            for p, r in self._target_points(c):
                cloud = np.concatenate([cloud, p[None] - r, p[None] + r])
        xy = self.camera.project(cloud)
        lo, hi = xy.min(axis=0), xy.max(axis=0)
        centre, half = (lo + hi) / 2, np.maximum((hi - lo) / 2, 1e-3) * 1.15 + 0.02 * np.ptp(xy, axis=0).max()
        aspect = width / height
        if half[0] / half[1] < aspect:
            half[0] = half[1] * aspect
        else:
            half[1] = half[0] / aspect
        self.xlim = (centre[0] - half[0], centre[0] + half[0])
        self.ylim = (centre[1] - half[1], centre[1] + half[1])
        self.scale = float(2 * half[1])  # metres across the picture's height
        self._fmax = {name: _max_norm(F) for name, F in motion.forces.items()}
        self._contacts = {k: {"point": np.asarray(v.point, float), "force": np.asarray(v.force, float)}
                          for k, v in motion.contacts.items()}
        self._cmax = max([_max_norm(c["force"]) for c in self._contacts.values()] + [1e-9])

    # -- geometry at time t -------------------------------------------------------------------------------------
    def _world_meshes(self, t: float, verts_only: bool = False):
        poses = self.poses.at(t)
        for name, meshes in self.body_meshes.items():
            p, R = poses[name]
            Ry, py = self.C @ R @ self.C.T, self.C @ p
            for m in meshes:
                v = m.vertices @ Ry.T + py
                yield v if verts_only else (v, m)
        if not verts_only:
            for m in self.static:
                yield m.vertices, m

    def _target_points(self, c: dict):
        """(point y-up, radius) of a constraint's target, for targets with a place in space."""
        if "center" in c and "radius" in c:
            yield self._scene_point(c["center"]), float(c["radius"])
        elif "value" in c and "position" in str(c.get("type", "")):
            v = c["value"]
            if isinstance(v, list) and len(v) in (2, 3) and all(isinstance(x, (int, float)) for x in v):
                yield self._scene_point(v), 0.0

    def _scene_point(self, v) -> np.ndarray:
        v = [float(x) for x in v] + [0.0] * (3 - len(v))
        return self.axes.point(np.array(v[:3]))

    # -- drawing ----------------------------------------------------------------------------------------------------
    def draw(self, ax, t: float, trail: bool = True, label: bool = True) -> None:
        from matplotlib.collections import PolyCollection
        from matplotlib.patches import Circle

        cam = self.camera
        ax.set_xlim(*self.xlim)
        ax.set_ylim(*self.ylim)
        ax.set_aspect("equal")
        ax.set_axis_off()
        ax.set_facecolor("#f4f5f7")
        if self.floor is not None:
            self._draw_floor(ax)
        if trail and self.root:
            path = cam.project(self.axes.point(self.motion.bodies[self.root]["position"]))
            ax.plot(path[:, 0], path[:, 1], "-", color="#8a94a6", lw=1.0, alpha=0.7, zorder=2)
        tmax = self.motion.times[-1]
        for c in self.motion.scene.get("constraint", []):
            active = _active(c, t, tmax, found=switches_found(self.motion))
            for p, r in self._target_points(c):
                xy = cam.project(p)
                if r > 0:
                    ax.add_patch(Circle(xy, r, color="#6c7a89", alpha=0.35 if active else 0.12, zorder=3))
                else:
                    ax.plot(*xy, marker="s", ms=7, color="#c0392b" if active else "#e6b0aa", zorder=6)
        polys, colours, depth = [], [], []
        for v, m in self._world_meshes(t):
            tri = v[m.indices]
            n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
            ln = np.linalg.norm(n, axis=1)
            keep = ln > 1e-14
            n = n[keep] / ln[keep, None]
            tri = tri[keep]
            front = n @ cam.view > 0 if m.rgba[3] >= 1.0 else np.ones(len(n), bool)
            tri, n = tri[front], n[front]
            shade = 0.35 + 0.65 * np.clip(n @ self.LIGHT, 0.0, 1.0)
            rgb = np.clip(np.asarray(m.rgba[:3])[None] * shade[:, None], 0, 1)
            polys.append(cam.project(tri))
            colours.append(np.concatenate([rgb, np.full((len(rgb), 1), m.rgba[3])], axis=1))
            depth.append(cam.depth(tri.mean(axis=1)))
        if polys:
            P, Cc, D = np.concatenate(polys), np.concatenate(colours), np.concatenate(depth)
            order = np.argsort(D)
            ax.add_collection(PolyCollection(P[order], facecolors=Cc[order], edgecolors=Cc[order],
                                             linewidths=0.3, zorder=4))
        self._draw_forces(ax, t)
        self._draw_gravity(ax)
        if label:
            ax.text(0.98, 0.04, f"t = {t:5.2f} s", transform=ax.transAxes, ha="right", va="bottom",
                    fontsize=11, family="monospace", color="#2c3e50")

    def _draw_floor(self, ax) -> None:
        cam = self.camera
        x0, x1 = self.xlim
        y = self.floor
        if abs(cam.view[1]) < 1e-6:     # side view: the floor is a line with ground below it
            fy = cam.project(np.array([0.0, y, 0.0]))[1]
            ax.fill_between([x0, x1], [fy, fy], [self.ylim[0]] * 2, color="#d5d8dc", zorder=1)
            ax.plot([x0, x1], [fy, fy], color="#7f8c8d", lw=1.2, zorder=1)
            return
        span = self.scale * 2
        ticks = np.linspace(-span, span, 21)
        for a in ticks:
            for p, q in (((a, y, -span), (a, y, span)), ((-span, y, a), (span, y, a))):
                xy = cam.project(np.array([p, q]))
                ax.plot(xy[:, 0], xy[:, 1], color="#c8ccd2", lw=0.6, zorder=1)

    def _arrow(self, ax, p, f, fmax, colour) -> None:
        if fmax <= 1e-12 or not np.all(np.isfinite(f)):
            return
        length = 0.18 * self.scale * np.linalg.norm(f) / fmax
        if length < 1e-4 * self.scale:
            return
        d = self.camera.project(f / np.linalg.norm(f) * length)
        o = self.camera.project(p)
        ax.annotate("", xy=o + d, xytext=o, zorder=7,
                    arrowprops=dict(arrowstyle="-|>", color=colour, lw=2.0, mutation_scale=14))

    def _draw_forces(self, ax, t: float) -> None:
        times = self.motion.times
        if self.is_particle and self.root:
            p = self.axes.point(self.poses.at(t)[self.root][0])
            for name, F in self.motion.forces.items():
                f = interp_rows(times, F, t)
                if len(f) in (2, 3):
                    self._arrow(ax, p, self.axes.point(np.pad(f, (0, 3 - len(f)))), self._fmax[name], "#e67e22")
        for c in self._contacts.values():
            p = self.axes.point(interp_rows(times, c["point"], t))
            f = self.axes.point(interp_rows(times, c["force"], t))
            self._arrow(ax, p, f, self._cmax, "#16a085")

    def _draw_gravity(self, ax) -> None:
        g = self.axes.point(self.axes.world_gravity(self.motion))
        if np.linalg.norm(g) < 1e-9:
            return
        d = self.camera.project(g / np.linalg.norm(g))
        if np.linalg.norm(d) < 1e-6:
            return
        d = d / np.linalg.norm(d) * 0.07
        o = np.array([0.05, 0.9])
        ax.annotate("", xy=o + d, xytext=o, xycoords="axes fraction", textcoords="axes fraction",
                    arrowprops=dict(arrowstyle="-|>", color="#34495e", lw=1.5))
        ax.text(o[0] + 0.015, o[1] + d[1] / 2, "g", transform=ax.transAxes, fontsize=10, color="#34495e")

    # -- images --------------------------------------------------------------------------------------------------
    def frame(self, t: float) -> np.ndarray:
        """An RGB image (height, width, 3) of the motion at time ``t``."""
        import matplotlib

        matplotlib.use("Agg")
        from matplotlib.figure import Figure
        from matplotlib.backends.backend_agg import FigureCanvasAgg

        fig = Figure(figsize=(self.width / 100, self.height / 100), dpi=100)
        FigureCanvasAgg(fig)
        ax = fig.add_axes((0, 0, 1, 1))
        self.draw(ax, t)
        fig.canvas.draw()
        return np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()


def _max_norm(F) -> float:
    F = np.asarray(F, float)
    n = np.linalg.norm(np.nan_to_num(F), axis=1) if F.ndim == 2 else np.abs(np.nan_to_num(F))
    return float(n.max()) if len(n) else 0.0


def _active(c: dict, t: float, tmax: float, tol: float = 1e-6, found: dict | None = None) -> bool:
    """Whether a constraint applies at time t (instants count within a frame's width; a free switch time at
    the time ``found`` for it)."""
    intervals = during_intervals(c, found)
    if intervals is not None:
        return any(t0 - tol <= t <= t1 + tol for t0, t1 in intervals)
    if "at" in c:
        at = {"start": 0.0, "end": tmax}.get(c["at"], c["at"]) if isinstance(c["at"], str) else c["at"]
        return abs(float(at) - t) <= max(tol, 0.02 * tmax)
    return True


def frame_times(motion: Motion, fps: float) -> np.ndarray:
    n = max(2, int(round(motion.duration * fps)) + 1)
    return np.linspace(motion.times[0], motion.times[-1], n)


def write_video(motion: Motion, path: str | Path, fps: float = 30.0, width: int = 960, height: int = 540,
                on_frame: Progress | None = None) -> Path:
    """Write an MP4 (H.264, through imageio-ffmpeg) or a GIF, chosen by the file's suffix."""
    import imageio.v2 as iio

    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in (".mp4", ".gif"):
        raise ValueError(f"{path}: expected a .mp4 or .gif file name")
    width, height = width - width % 2, height - height % 2  # H.264 wants even sizes
    r = Renderer(motion, width, height)
    times = frame_times(motion, fps)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp{suffix}")
    if suffix == ".mp4":
        writer = iio.get_writer(tmp, fps=fps, codec="libx264", pixelformat="yuv420p", macro_block_size=2,
                                ffmpeg_log_level="error")
    else:
        writer = iio.get_writer(tmp, mode="I", duration=1000.0 / fps, loop=0)
    try:
        for i, t in enumerate(times):
            writer.append_data(r.frame(float(t)))
            if on_frame:
                on_frame(i + 1, len(times))
    finally:
        writer.close()
    tmp.replace(path)
    return path


def write_strip(motion: Motion, path: str | Path, frames: int = 6, width: int = 1800, height: int = 300) -> Path:
    """A row of ``frames`` pictures at evenly spaced times, as one PNG (the README's picture)."""
    import imageio.v2 as iio

    from ..io.files import write_atomic_with

    w = max(2, width // frames)
    r = Renderer(motion, w, height)
    times = np.linspace(motion.times[0], motion.times[-1], frames)
    row = np.concatenate([np.pad(r.frame(float(t)), ((0, 0), (0, 2), (0, 0)), constant_values=255)
                          for t in times], axis=1)
    return write_atomic_with(path, lambda f: iio.imwrite(f, row, format="png"))
