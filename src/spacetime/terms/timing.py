"""When a term applies: at one instant, during an interval, or always.

Timings are resolved against the sample grid t_0 < t_1 < ... < t_{n-1} (t_i = i h, h = T / (n - 1),
unless stretches of it are refined). An instant between two samples is the linear interpolation of its
neighbours, which is exactly how the samples basis reads a motion between samples.

A contact's phases may end or begin at a free switch time (``Switch``: a range [min, max] the optimizer
chooses in; ``FreePhases``). On the grid such an end is the sample nearest its guess (the nominal grid);
the transcription moves that sample to the switch time (``transcription.grid``), so the phase keeps its
samples and ``samples_in`` reads it on the nominal grid.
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


@dataclass(frozen=True)
class Switch:
    """A free switch time in [``min``, ``max``] seconds, chosen by the optimizer; ``guess`` (default: the
    middle of the range) is where the search starts. Ends with the same range are one switch."""

    min: float
    max: float
    guess: float | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "min", float(self.min))
        object.__setattr__(self, "max", float(self.max))
        if self.guess is not None:
            object.__setattr__(self, "guess", float(self.guess))

    @property
    def nominal(self) -> float:
        """Where the search starts: the guess, or the middle of the range."""
        return 0.5 * (self.min + self.max) if self.guess is None else self.guess

    @property
    def key(self) -> tuple[float, float]:
        """What identifies the switch (its range): ends with one range share one unknown."""
        return (self.min, self.max)

    def describe(self) -> dict:
        d = {"min": self.min, "max": self.max}
        if self.guess is not None:
            d["guess"] = self.guess
        return d

    def scaled(self, s: float) -> "Switch":
        return Switch(self.min * s, self.max * s, None if self.guess is None else self.guess * s)


End = float | Switch


def _lo(e: End) -> float:
    return e.min if isinstance(e, Switch) else float(e)


def _hi(e: End) -> float:
    return e.max if isinstance(e, Switch) else float(e)


@dataclass(frozen=True)
class FreePhases(Timing):
    """The phases [(t0, t1), ...] of a contact (disjoint, in order) where an end may be a free ``Switch``."""

    intervals: tuple[tuple[End, End], ...]

    def __post_init__(self) -> None:
        object.__setattr__(self, "intervals", tuple(
            tuple(e if isinstance(e, Switch) else float(e) for e in iv) for iv in self.intervals))

    @property
    def switches(self) -> list[Switch]:
        """The free ends, in order."""
        return [e for iv in self.intervals for e in iv if isinstance(e, Switch)]

    @property
    def fixed_ends(self) -> list[float]:
        return [e for iv in self.intervals for e in iv if not isinstance(e, Switch)]

    def describe(self) -> object:
        out = [[e.describe() if isinstance(e, Switch) else e for e in iv] for iv in self.intervals]
        return out[0] if len(out) == 1 else out

    def scaled(self, s: float) -> "FreePhases":
        return FreePhases(tuple(tuple(e.scaled(s) if isinstance(e, Switch) else e * s for e in iv)
                                for iv in self.intervals))

    def check(self, duration: float, key: str) -> None:
        from ..errors import SceneError

        for sw in self.switches:
            if not sw.min <= sw.max:
                raise SceneError(key, "a free switch time {min = t0, max = t1} with min <= max", sw.describe())
            if sw.min < -_EPS or sw.max > duration + _EPS:
                raise SceneError(key, f"a free switch time within the horizon [0, {duration:g}] s", sw.describe())
            if not sw.min <= sw.nominal <= sw.max:
                raise SceneError(key, "a free switch time whose guess lies in [min, max]", sw.describe())
        for e in self.fixed_ends:
            if e < -_EPS or e > duration + _EPS:
                raise SceneError(key, f"an interval within the horizon [0, {duration:g}] s", self.describe())
        prev: End | None = None
        for a, b in self.intervals:
            for x, y in ((prev, a), (a, b)):
                if x is None:
                    continue
                fixed = not isinstance(x, Switch) and not isinstance(y, Switch)
                if (fixed and not _lo(y) >= _hi(x)) or (not fixed and not _lo(y) > _hi(x)):
                    raise SceneError(key, "phases in order whose ends cannot cross: every range of a free end "
                                     "(min..max) after the ends before it, not overlapping them", self.describe())
            prev = b

    def nominal(self, times: np.ndarray) -> tuple[tuple[float, float], ...]:
        """The phases on the nominal grid ``times``: a free end at the sample nearest its guess."""
        def at(e: End) -> float:
            return float(times[nearest_sample(e.nominal, times)]) if isinstance(e, Switch) else float(e)
        return tuple((at(a), at(b)) for a, b in self.intervals)


def switches_of(terms) -> list[Switch]:
    """The free switch times of the terms' phases, one per range, in time order."""
    seen: dict[tuple[float, float], Switch] = {}
    for g in terms:
        if isinstance(g.when, FreePhases):
            for sw in g.when.switches:
                seen.setdefault(sw.key, sw)
    return sorted(seen.values(), key=lambda sw: sw.min)


def fixed_times(terms, duration: float) -> list[tuple[object, float]]:
    """(term, t) for every time in seconds strictly inside [0, duration] that a term names."""
    eps = 1e-9 * max(duration, 1.0)
    out = []
    for g in terms:
        w = g.when
        ts = ([w.time(duration)] if isinstance(w, At) else [w.t0, w.t1] if isinstance(w, During) else
              [e for iv in w.intervals for e in iv] if isinstance(w, Phases) else
              w.fixed_ends if isinstance(w, FreePhases) else [])
        out += [(g, float(t)) for t in ts if eps < t < duration - eps]
    return out


def check_switches(switches: list[Switch], fixed: list[tuple[object, float]], free_duration: bool, term,
                   key: str) -> None:
    """Raise a SceneError naming ``key`` (the term just added) unless free ``switches`` can move: a fixed
    duration, ranges that do not overlap, and none containing a time a term names (``fixed``: those stay
    where they are)."""
    from ..errors import SceneError

    if not switches:
        return
    wkey = f"{key}.{'at' if isinstance(term.when, At) else 'during'}"
    if free_duration:
        raise SceneError(wkey, "fixed times, or a fixed duration: free switch times need a fixed time.duration",
                         term.when.describe())
    for a, b in zip(switches[:-1], switches[1:]):
        if not a.max < b.min:
            raise SceneError(wkey, "free switch times whose ranges do not overlap (ends with the same range are "
                             "one switch)", [a.describe(), b.describe()])
    for g, t in fixed:
        hit = [sw for sw in switches if sw.min - _EPS <= t <= sw.max + _EPS]
        if hit:
            raise SceneError(wkey, f"free switch times whose ranges contain no time a term names (term "
                             f"{g.name!r} is timed at {t:g} s, which stays where it is)", hit[0].describe())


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
    if isinstance(timing, (Phases, FreePhases)):
        inside = np.zeros(len(times), bool)
        for a, b in (timing.intervals if isinstance(timing, Phases) else timing.nominal(times)):
            inside |= (times >= a - _EPS) & (times <= b + _EPS)
        return [int(i) for i in np.nonzero(inside)[0] if lo <= i <= hi]
    if isinstance(timing, At):
        i = nearest_sample(timing.time(times[-1]), times)
        return [i] if lo <= i <= hi else []
    raise TypeError(f"unknown timing {timing!r}")
