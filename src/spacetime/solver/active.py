"""Which bounds and inequality rows of a posed NLP are at (or near) their limit at a point."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

#: ``rel`` for "pressed against its limit" (diagnosis of a failed solve).
AT_LIMIT = 1e-6
#: ``rel`` for "within 1% of its limit" (the report's list of the usual suspects of a failed solve).
NEAR_LIMIT = 1e-2


@dataclass
class ActiveTerm:
    """One term's limits: how many rows (bounded unknowns and inequality rows) it has and how many are
    active, and the (term, time) pairs behind them."""

    rows: int = 0
    active_rows: int = 0
    times: set = field(default_factory=set)         # every time the term limits something
    active_times: list = field(default_factory=list)  # the time of every active row (in row order)


def active_set(tr, nlp: dict, x: np.ndarray, g: np.ndarray, bounds, rel: float) -> dict[str, ActiveTerm]:
    """Terms with a limit within ``rel * max(1, |lo|, |hi|)`` of ``x`` (bounds) or ``g`` (inequality rows,
    lbg < ubg) under ``bounds = (lbx, ubx, lbg, ubg)``; unknowns fixed by ``lbx == ubx`` are not limits
    anyone chose and are skipped. Times are the motion's (stretched with a free duration, warped with free
    switch times), rounded to 1e-9 s.
    Only terms with at least one active row are returned."""
    lbx, ubx, lbg, ubg = bounds
    times = tr.times_of(x)
    stretch = times[-1] / tr.times[-1]
    out: dict[str, ActiveTerm] = {}

    def mark(term: str, t: float, value: float, lo: float, hi: float) -> None:
        a = out.setdefault(term, ActiveTerm())
        t = round(float(t), 9)
        a.rows += 1
        a.times.add(t)
        tol = rel * max(1.0, abs(lo) if np.isfinite(lo) else 0.0, abs(hi) if np.isfinite(hi) else 0.0)
        if (np.isfinite(lo) and value <= lo + tol) or (np.isfinite(hi) and value >= hi - tol):
            a.active_rows += 1
            a.active_times.append(t)

    for k in np.nonzero((np.isfinite(lbx) | np.isfinite(ubx)) & (lbx != ubx))[0]:
        mark(str(tr.x_term[k]), times[tr.x_stage[k]], x[k], lbx[k], ubx[k])
    row_times = np.interp(nlp["g_time"], tr.times, times) if tr.switching else nlp["g_time"] * stretch
    for k in np.nonzero(lbg < ubg)[0]:  # (free switch times: the grid's warp, linear between the samples)
        mark(str(nlp["g_term"][k]), row_times[k], g[k], lbg[k], ubg[k])
    return {t: a for t, a in out.items() if a.active_rows}
