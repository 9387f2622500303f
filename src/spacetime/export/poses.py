"""Body poses between samples, read the way the motion was solved: positions linear, orientations slerp."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from ..motion import Motion


class PoseTrack:
    """World poses of every body of a motion at any time in [t0, t1] (clamped outside)."""

    def __init__(self, motion: Motion):
        self.times = np.asarray(motion.times, float)
        self._pos = {b: np.asarray(p["position"], float) for b, p in motion.bodies.items()}
        self._rot = {}
        for b, p in motion.bodies.items():
            q = p.get("orientation")
            q = np.tile([1.0, 0, 0, 0], (len(self.times), 1)) if q is None else np.asarray(q, float)
            self._rot[b] = Slerp(self.times, Rotation.from_quat(q[:, [1, 2, 3, 0]]))

    @property
    def bodies(self) -> list[str]:
        return list(self._pos)

    def at(self, t: float) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """{body: (position (3,), rotation matrix (3, 3))} at time ``t``, world frame."""
        t = float(np.clip(t, self.times[0], self.times[-1]))
        out = {}
        for b, P in self._pos.items():
            p = np.array([np.interp(t, self.times, P[:, k]) for k in range(3)])
            out[b] = (p, self._rot[b](t).as_matrix())
        return out


def interp_rows(times: np.ndarray, values: np.ndarray, t: float) -> np.ndarray:
    """Linear interpolation of a (n, k) table at ``t``, skipping NaN rows (forces of end samples)."""
    values = np.asarray(values, float)
    ok = ~np.isnan(values).any(axis=1)
    if not ok.any():
        return np.zeros(values.shape[1])
    return np.array([np.interp(t, times[ok], values[ok, k]) for k in range(values.shape[1])])
