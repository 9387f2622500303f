"""The time grid of a transcription: sample times, steps, quadrature weights and the stage nearest a time.

Samples t_0 < ... < t_{n-1}; interval k is [t_k, t_{k+1}] with step h_k. On a uniform grid every step is
the base step h = T / (n - 1); a refined grid (``Problem.refine``) has its own steps, and interior sample
i has h- = h_{i-1} and h+ = h_i. Quadrature weighs sample i by (h- + h+) / 2 (the end samples by their one
half-step; h on a uniform grid, the rectangle rule over the interior samples). With a free duration
(``Problem.duration_bounds``) the grid is uniform and T, hence h = T / (n - 1), is symbolic: ``bind_duration``
sets it once the duration unknown exists, and every step-dependent quantity below uses it.

Free switch times (``Problem.switches``: a contact phase that ends or begins in a range): the grid is the
problem's own (the nominal grid, each switch at the sample nearest its guess) warped piecewise linearly.
Its knots are the horizon's ends, the switches' samples and every time a term names (``Problem.fixed_times``:
they stay where they are, so they must be samples); segment k
between knots a_k < b_k keeps its samples, and its nominal steps h0_i are stretched by
lambda_k = (t(b_k) - t(a_k)) / (tau(b_k) - tau(a_k)), t(knot) the switch unknown s_j or the fixed time:
h_i = lambda_k h0_i, t_i = t(a_k) + lambda_k (tau_i - tau(a_k)). ``bind_switches`` makes the steps a symbolic
row ``H`` (1 x n-1) of the switch unknowns; steps, quadrature weights and divided differences then use it.
Step ratios inside a segment are the nominal ones, so stencils that use only ratios (rest, the end
extrapolation ``to_end``) keep their numbers; every segment has at least two intervals.
"""

from __future__ import annotations

from typing import Sequence

import casadi as ca
import numpy as np

from ..problem import Problem
from ..terms.timing import nearest_sample


class TimeGrid:
    """Where a problem is sampled: the numbers of its grid and the quadrature on it."""

    def __init__(self, problem: Problem):
        self.times: np.ndarray = problem.times
        self.n: int = len(self.times)
        self.h: float = problem.h  # the base step: every interval's unless the grid is refined (``steps``)
        self.uniform: bool = problem.uniform
        self.steps: np.ndarray = np.diff(self.times)  # of every interval [t_i, t_{i+1}]
        self.duration: float = problem.duration
        self.free_time: bool = problem.duration_bounds is not None
        self.T = problem.duration  # the duration: a number, or (``bind_duration``) a symbol
        self.hs = self.h  # the step as it enters the rows: h, or T / (n - 1) with T symbolic
        #: the free switch times (``Problem.switches``) and the warp's knots: [(sample, switch index or None)]
        self.switches = problem.switches
        self.switching: bool = bool(self.switches)
        self.knots: list[tuple[int, int | None]] = self._knots(problem) if self.switching else []
        if self.switching:
            self.uniform = False
        self.H = None  # the steps as a symbolic row (``bind_switches``)

    def _knots(self, problem: Problem) -> list[tuple[int, int | None]]:
        """The warp's knots: (sample, index of its switch in ``switches``, or None for a fixed time)."""
        from ..errors import SceneError

        t, n = self.times, self.n
        knots: dict[int, int | None] = {0: None, n - 1: None}
        for j, sw in enumerate(self.switches):
            i = nearest_sample(sw.nominal, t)
            if i in knots:
                raise SceneError("time.samples", f"more samples: the free switch time {sw.describe()} falls on "
                                 f"the same sample ({t[i]:g} s) as another end of a phase or the horizon's", self.n)
            knots[i] = j
        for g, e in problem.fixed_times():  # times a term names stay where they are: knots on samples
            i = nearest_sample(e, t)
            if abs(t[i] - e) > 1e-7 * float(self.steps.min()):
                raise SceneError(f"term {g.name!r}", f"times on samples of the grid when contact times are free "
                                 f"(it names {e:g} s, between samples {t[max(i - 1, 0)]:g} .. {t[min(i + 1, n - 1)]:g} s: "
                                 "it would move with the switches)", e)
            if knots.get(i) is not None:
                raise SceneError("time.samples", f"more samples: the free switch time "
                                 f"{self.switches[knots[i]].describe()} falls on the sample of {e:g} s "
                                 f"(term {g.name!r})", self.n)
            knots.setdefault(i, None)
        out = sorted(knots.items())
        for (a, _), (b, _) in zip(out[:-1], out[1:]):
            if b - a < 2:
                raise SceneError("time.samples", f"more samples: at least two intervals between the ends of "
                                 f"phases with free switch times ({t[a]:g} s and {t[b]:g} s are {b - a} apart)",
                                 self.n)
        return out

    def bind_switches(self, S: ca.MX) -> None:
        """Free switch times: the symbols S of the switch unknowns, and with them every step (``H``)."""
        parts = []
        for (a, ja), (b, jb) in zip(self.knots[:-1], self.knots[1:]):
            ta = self.times[a] if ja is None else S[ja]
            tb = self.times[b] if jb is None else S[jb]
            parts.append((tb - ta) / float(self.times[b] - self.times[a]) * ca.DM(self.steps[a:b]).T)
        self.H = ca.horzcat(*parts)

    def step_affine(self) -> list[tuple[float, dict[int, float]]]:
        """Every interval's step as an affine function of the switch unknowns: (c0, {switch j: c_j}) with
        h_k = c0 + sum_j c_j S[j] (h0_k / (tau(b) - tau(a)) times t(b) - t(a) of its segment)."""
        out = []
        for (a, ja), (b, jb) in zip(self.knots[:-1], self.knots[1:]):
            for k in range(a, b):
                c = float(self.steps[k] / (self.times[b] - self.times[a]))
                c0, cs = 0.0, {}
                for j, t, sign in ((jb, self.times[b], 1.0), (ja, self.times[a], -1.0)):
                    if j is None:
                        c0 += sign * c * float(t)
                    else:
                        cs[j] = cs.get(j, 0.0) + sign * c
                out.append((c0, cs))
        return out

    def switch_times(self, S: np.ndarray) -> np.ndarray:
        """The sample times for switch times ``S`` (the warped nominal grid)."""
        S = np.asarray(S, float).ravel()
        out = self.times.copy()
        for (a, ja), (b, jb) in zip(self.knots[:-1], self.knots[1:]):
            ta = self.times[a] if ja is None else S[ja]
            tb = self.times[b] if jb is None else S[jb]
            out[a:b + 1] = ta + (self.times[a:b + 1] - self.times[a]) * (tb - ta) / (self.times[b] - self.times[a])
        return out

    def weight_row(self, samples: Sequence[int]):
        """Quadrature weights of ``samples`` as a 1 x len(samples) row: symbolic with free switch times."""
        if self.H is None:
            return ca.DM(self.weights(samples)).T
        i = np.asarray(samples, int)
        pad = ca.horzcat(ca.MX(1, 1), self.H, ca.MX(1, 1))
        return 0.5 * (pad[:, i.tolist()] + pad[:, (i + 1).tolist()])

    def time_row(self, samples: Sequence[int]):
        """The times of ``samples`` as a row (symbolic with free switch times)."""
        i = np.asarray(samples, int)
        if self.H is None:
            return ca.DM(self.times[i]).T
        T = ca.horzcat(ca.MX(1, 1), ca.cumsum(self.H.T).T)
        return T[:, i.tolist()]

    def bind_duration(self, T: ca.MX) -> None:
        """A free duration: the symbol T of the duration unknown, and with it the step h = T / (n - 1)."""
        self.T = T
        self.hs = T / (self.n - 1)

    # -- stages -------------------------------------------------------------------------------------------
    def stage_at(self, centers: np.ndarray) -> np.ndarray:
        """The sample nearest each normalized time of ``centers`` (a basis function's centre)."""
        if self.uniform:
            last = self.n - 1
            return np.clip(np.rint(np.asarray(centers) * last).astype(int), 0, last)
        t = self.times
        c = t[0] + np.asarray(centers, float) * (t[-1] - t[0])
        j = np.clip(np.searchsorted(t, c), 1, self.n - 1)
        return np.where(np.abs(t[j - 1] - c) <= np.abs(t[j] - c), j - 1, j).astype(int)

    def velocity_sample(self, t: float) -> int:
        """The sample i whose backward difference over [t_{i-1}, t_i] measures a velocity at time t: the
        sample at t, or the first one after it (at least 1)."""
        if self.uniform:
            s = t / self.h
            i = int(round(s)) if abs(s - round(s)) < 1e-7 else int(np.ceil(s))
        else:
            j = nearest_sample(t, self.times)
            i = j if abs(t - self.times[j]) < 1e-7 * self.steps.min() else int(np.searchsorted(self.times, t))
        return min(max(i, 1), self.n - 1)

    # -- steps ------------------------------------------------------------------------------------------
    def step_of(self, interval: int):
        """The step of interval [t_k, t_{k+1}]: a number, or MX when the duration floats."""
        if self.H is not None:
            return self.H[interval]
        return self.hs if self.uniform else float(self.steps[interval])

    def divided(self, D: ca.MX, intervals: Sequence[int]) -> ca.MX:
        """Columns of D (differences over the given intervals [t_k, t_{k+1}]) divided by their steps."""
        if self.uniform:
            return D / self.hs
        if self.H is not None:
            return D / ca.repmat(self.H[:, [int(k) for k in intervals]], D.shape[0], 1)
        return D * ca.repmat(ca.DM(1.0 / self.steps[np.asarray(intervals, int)]).T, D.shape[0], 1)

    def interior_steps(self, samples: Sequence[int] | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(h-, h+) of interior samples (all of them by default)."""
        i = np.arange(1, self.n - 1) if samples is None else np.asarray(samples, int)
        return self.steps[i - 1], self.steps[i]

    def step_rows(self, samples: Sequence[int]) -> tuple:
        """(h-, h+) of ``samples`` as 1 x len(samples) rows for a mapped stage function: h (symbolic,
        T / (n - 1), when the duration is free) on a uniform grid, the grid's own steps on a refined one."""
        if self.uniform:
            row = ca.repmat(self.hs, 1, len(samples))
            return row, row
        if self.H is not None:
            i = np.asarray(samples, int)
            return self.H[:, (i - 1).tolist()], self.H[:, i.tolist()]
        hm, hp = self.interior_steps(samples)
        return ca.DM(hm).T, ca.DM(hp).T

    def to_end(self, first, second, start: bool):
        """The linear extrapolation in time to an end sample (0 with ``start``, else n-1) of the values at the
        two interior samples next to it, ``first`` the nearer: 2 first - second on a uniform grid."""
        if self.uniform:
            return 2 * first - second
        k = (0, 1) if start else (-1, -2)
        return first + (first - second) * float(self.steps[k[0]] / self.steps[k[1]])

    # -- quadrature -------------------------------------------------------------------------------------
    def weights(self, samples: Sequence[int]) -> np.ndarray:
        """Quadrature weights of samples (h on a uniform grid; (h- + h+) / 2 on a refined one; the end
        samples their one half-step)."""
        i = np.asarray(samples, int)
        pad = np.r_[0.0, self.steps, 0.0]
        return 0.5 * (pad[i] + pad[i + 1])

    def integral_sumsqr(self, X: ca.MX, samples: Sequence[int]) -> ca.MX:
        """The quadrature of |X[:, k]|^2 over ``samples`` (X's columns): h sum |X|^2 on a uniform grid."""
        if self.uniform:
            return self.hs * ca.sumsqr(X)
        if self.H is not None:
            return ca.mtimes(self.weight_row(samples), ca.sum1(X * X).T)
        return ca.mtimes(ca.sum1(X * X), ca.DM(self.weights(samples)))

    def integral(self, row: ca.MX, samples: Sequence[int]) -> ca.MX:
        """The quadrature of a 1 x len(samples) row over ``samples``: h sum on a uniform grid."""
        if self.uniform:
            return self.hs * ca.sum2(row)
        if self.H is not None:
            return ca.mtimes(self.weight_row(samples), row.T)
        return ca.mtimes(row, ca.DM(self.weights(samples)))

    # -- numbers of a solution ---------------------------------------------------------------------------
    def times_for(self, duration: float, switches: np.ndarray | None = None) -> np.ndarray:
        """The sample times for a solution of this ``duration`` (they stretch with it when it is free) and,
        with free switch times, these ``switches``."""
        if self.switching:
            return self.switch_times(switches)
        if not self.uniform:
            return self.times.copy()
        return np.linspace(0.0, duration, self.n)
