"""When a term applies: at one instant, during an interval, or always.

Timings are resolved against the sample grid t_0 < t_1 < ... < t_{n-1} (t_i = i h, h = T / (n - 1),
unless stretches of it are refined). An instant between two samples is the linear interpolation of its
neighbours, which is exactly how the samples basis reads a motion between samples.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

_EPS = 1e-9


@dataclass(frozen=True)
class Timing:
    def describe(self) -> object:
        raise NotImplementedError

    def check(self, duration: float, key: str) -> None:
        """Raise a SceneError if the timing lies outside [0, duration]."""
        raise NotImplementedError

    def scaled(self, s: float) -> "Timing":
        """The same timing on a horizon stretched by ``s`` (every time in seconds times s)."""
        return self


@dataclass(frozen=True)
class At(Timing):
    """One instant. ``t`` is a time in seconds, or the strings ``"start"`` / ``"end"``."""

    t: float | str

    def time(self, duration: float) -> float:
        if self.t == "start":
            return 0.0
        if self.t == "end":
            return float(duration)
        return float(self.t)

    def describe(self) -> object:
        return self.t

    def scaled(self, s: float) -> "At":
        return self if isinstance(self.t, str) else At(self.t * s)

    def check(self, duration: float, key: str) -> None:
        from ..errors import SceneError

        if isinstance(self.t, str) and self.t not in ("start", "end"):
            raise SceneError(key, "a time in seconds or 'start' / 'end'", self.t)
        t = self.time(duration)
        if not (-_EPS <= t <= duration + _EPS):
            raise SceneError(key, f"a time within the horizon [0, {duration:g}] s", self.t)


@dataclass(frozen=True)
class During(Timing):
    """Every sample with t0 <= t_i <= t1."""

    t0: float
    t1: float

    def describe(self) -> object:
        return [self.t0, self.t1]

    def scaled(self, s: float) -> "During":
        return During(self.t0 * s, self.t1 * s)

    def check(self, duration: float, key: str) -> None:
        from ..errors import SceneError

        if not (self.t0 <= self.t1):
            raise SceneError(key, "an interval [t0, t1] with t0 <= t1", [self.t0, self.t1])
        if self.t0 < -_EPS or self.t1 > duration + _EPS:
            raise SceneError(key, f"an interval within the horizon [0, {duration:g}] s", [self.t0, self.t1])


@dataclass(frozen=True)
class Phases(Timing):
    """Every sample of any of several intervals [(t0, t1), ...] (disjoint, in order): one term that applies
    in several phases, e.g. a foot's contact with the floor on every landing of a run of hops, with one
    force unknown per sample for all of them instead of one channel per phase (``spacetime.hops``)."""

    intervals: tuple[tuple[float, float], ...]

    def __post_init__(self) -> None:
        object.__setattr__(self, "intervals", tuple((float(a), float(b)) for a, b in self.intervals))

    def describe(self) -> object:
        return [[a, b] for a, b in self.intervals]

    def scaled(self, s: float) -> "Phases":
        return Phases(tuple((a * s, b * s) for a, b in self.intervals))

    def check(self, duration: float, key: str) -> None:
        from ..errors import SceneError

        prev = -np.inf
        for a, b in self.intervals:
            if not (a <= b) or a < prev:
                raise SceneError(key, "intervals [[t0, t1], ...] with t0 <= t1, in order, not overlapping",
                                 self.describe())
            if a < -_EPS or b > duration + _EPS:
                raise SceneError(key, f"intervals within the horizon [0, {duration:g}] s", self.describe())
            prev = b


@dataclass(frozen=True)
class Always(Timing):
    def describe(self) -> object:
        return "always"

    def check(self, duration: float, key: str) -> None:
        return None


ALWAYS = Always()


def intervals_of(timing: Timing) -> list[tuple[float, float]]:
    """The [t0, t1] intervals of a During or Phases timing."""
    if isinstance(timing, During):
        return [(timing.t0, timing.t1)]
    if isinstance(timing, Phases):
        return list(timing.intervals)
    raise TypeError(timing)


def instant_weights(t: float, times: np.ndarray) -> list[tuple[int, float]]:
    """Samples and weights whose combination is the value at time ``t`` (linear interpolation)."""
    n = len(times)
    if n == 1:
        return [(0, 1.0)]
    i0 = min(max(int(np.searchsorted(times, t, side="right")) - 1, 0), n - 2)
    s = (t - times[i0]) / (times[i0 + 1] - times[i0])  # position in the interval [t_i0, t_i0+1]
    if abs(s) < 1e-7 or abs(s - 1) < 1e-7 or s < 0 or s > 1:
        i = i0 + int(round(min(max(s, 0.0), 1.0)))
        return [(i, 1.0)]
    return [(i0, 1.0 - float(s)), (i0 + 1, float(s))]


def nearest_sample(t: float, times: np.ndarray) -> int:
    """The index of the sample nearest to time ``t``."""
    return int(np.argmin(np.abs(np.asarray(times) - t)))


def samples_in(timing: Timing, times: np.ndarray, lo: int = 0, hi: int | None = None) -> list[int]:
    """Sample indices (restricted to lo..hi inclusive) at which an interval timing applies."""
    hi = len(times) - 1 if hi is None else hi
    if isinstance(timing, Always):
        return list(range(lo, hi + 1))
    if isinstance(timing, During):
        idx = np.nonzero((times >= timing.t0 - _EPS) & (times <= timing.t1 + _EPS))[0]
        return [int(i) for i in idx if lo <= i <= hi]
    if isinstance(timing, Phases):
        inside = np.zeros(len(times), bool)
        for a, b in timing.intervals:
            inside |= (times >= a - _EPS) & (times <= b + _EPS)
        return [int(i) for i in np.nonzero(inside)[0] if lo <= i <= hi]
    if isinstance(timing, At):
        i = nearest_sample(timing.time(times[-1]), times)
        return [i] if lo <= i <= hi else []
    raise TypeError(f"unknown timing {timing!r}")
