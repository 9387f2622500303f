"""The passes after a sweep's chains: the seam repair and the audit, which re-solve variants from their
neighbours' optima and from scratch and keep what lands lower (the package docstring says when)."""

from __future__ import annotations

import time
from concurrent.futures import Future, FIRST_COMPLETED, wait
from pathlib import Path
from typing import TYPE_CHECKING, Callable

import numpy as np

from .grid import grid_neighbours, out_of_line, spread
from .output import _write_variant

if TYPE_CHECKING:
    from .backends import _Backend
    from .shared import States


#: A repair re-solve replaces a variant's motion only when it is optimal and lower by this relative margin.
REPAIR_GAIN = 1e-6


def _repaired_from(r: dict, src: int) -> str:
    return f"repaired (shared solver) from {src}" if r.get("shared") else f"repaired from {src}"


def _kept_if_lower(r: dict, old: dict, gain: float, out: Path, width: int, states: "States") -> bool:
    """Count re-solve ``r``'s solve; when it is optimal and lower than row ``old`` by ``gain`` (relative to
    the cost, or absolute below 1), or ``old`` is not optimal, write its files and keep its primal-dual
    point, and say True."""
    states.count(r)
    if not (r.get("ok") and (not old.get("ok") or r["cost"] < old["cost"] - gain * max(abs(old["cost"]), 1.0))):
        return False
    r.pop("traceback", None)
    r["dir"] = _write_variant(out, width, r).name
    states.keep(r)
    return True


def _put(rows: list[dict], by_index: dict[int, int], i: int, r: dict) -> None:
    """Row ``r`` as variant ``i``'s: in its place, or appended (``by_index``: variant -> position in rows)."""
    if i in by_index:
        rows[by_index[i]] = r
    else:
        by_index[i] = len(rows)
        rows.append(r)


def _repair_seams(be: "_Backend", chains: list[list[int]], rows: list[dict], job: Callable[[int, str], dict],
                  out: Path, width: int, on_row: Callable[[dict], object], states: "States") -> None:
    """The seam pass (module docstring): chain c's head again from chain c-1's last optimum, and on down
    chain c while the re-solves land lower; the chains in parallel. Replaced rows are rewritten in place
    and passed to ``on_row``."""
    by_index = {r["index"]: k for k, r in enumerate(rows)}

    def motion_of(i: int) -> str | None:
        r = rows[by_index[i]] if i in by_index else None
        if not (r and r.get("ok")):
            return None
        try:
            return (out / r["dir"] / "motion.json").read_text()
        except (OSError, KeyError):
            return None

    def submit(c: int, pos: int, init: str) -> None:
        src = chains[c - 1][-1] if pos == 0 else chains[c][pos - 1]
        running[be.submit(dict(job(chains[c][pos], init, src), cold_retry=False))] = (c, pos)

    running: dict[Future, tuple[int, int]] = {}  # -> chain, position
    for c in range(1, len(chains)):
        init = motion_of(chains[c - 1][-1])
        if init is not None:
            submit(c, 0, init)
    while running:
        finished, _ = wait(list(running), return_when=FIRST_COMPLETED)
        for f in finished:
            c, pos = running.pop(f)
            i = chains[c][pos]
            try:
                r = f.result()
            except Exception:  # noqa: BLE001 -- a lost repair keeps the variant as it was
                continue
            old = rows[by_index[i]] if i in by_index else {}
            if not _kept_if_lower(r, old, REPAIR_GAIN, out, width, states):
                continue
            if pos + 1 < len(chains[c]):
                submit(c, pos + 1, r["motion"])
            r.pop("motion", None)
            r.update(repaired=True, cost_before=old.get("cost"), start=_repaired_from(r, r["start_from"]))
            _put(rows, by_index, i, r)
            on_row(r)


#: The audit solves at least this fraction of the variants from scratch (counting those the chains already
#: solved so; at least one more), each the farthest from the others (``spread``).
COLD_CHECK = 0.125
#: An audit re-solve replaces a variant's motion only when it is optimal and lower by this relative margin
#: (a failed variant: by any optimum); each replacement is then tried on the variant's neighbours.
AUDIT_GAIN = 1e-4
#: Rounds of looking for costs out of line (each after the re-solves of the round before have settled).
AUDIT_ROUNDS = 3


def _motion_file(out: Path, r: dict) -> str | None:
    if not r.get("ok"):
        return None
    try:
        return (out / r["dir"] / "motion.json").read_text()
    except (OSError, KeyError):
        return None


def _audit(be: "_Backend", shape: tuple[int, ...], rows: list[dict], job: Callable[..., dict], out: Path,
           width: int, on_row: Callable[[dict], object], cold_check: float, states: "States") -> dict:
    """The audit (module docstring). Replaced rows are rewritten in place and passed to ``on_row``; every
    row gets ``cold_cost`` (its solve from scratch: a cost, None when that failed, absent when not solved
    so) and ``audit`` (``"out of line"``, ``"cold check"`` or absent). Returns counts for the summary."""
    t0 = time.perf_counter()
    n = int(np.prod(shape))
    by_index = {r["index"]: k for k, r in enumerate(rows)}

    def row(i: int) -> dict:
        return rows[by_index[i]] if i in by_index else {}

    cold_cost: dict[int, float | None] = {}
    for i in by_index:
        r = row(i)
        if r.get("start") == "cold" and "cost" in r:
            cold_cost[i] = r["cost"] if r.get("ok") else None
        elif "cold_cost" in r:  # kept from an earlier, audited run
            cold_cost[i] = r["cold_cost"]
    cold_asked = set(cold_cost)
    running: dict[Future, tuple[int, int | None]] = {}  # -> variant, the variant its start came from (None: cold)
    tag: dict[int, str] = {}
    counts = {"solves": 0, "replaced": 0}

    def submit(i: int, src: int | None, init: str | None = None) -> None:
        if src is None:
            if i in cold_asked:
                return
            cold_asked.add(i)
        else:
            init = init if init is not None else _motion_file(out, row(src))
            if init is None:
                return
        counts["solves"] += 1
        running[be.submit(dict(job(i, init, src), cold_retry=False))] = (i, src)

    def costs() -> dict[int, float | None]:
        return {i: (row(i)["cost"] if row(i).get("ok") else None) for i in by_index}

    def look(round_: int) -> None:
        suspects = sorted(out_of_line(shape, costs()) - set(tag))
        if round_ == 0 and cold_check > 0:
            k = min(n - len(cold_asked), max(1, int(np.ceil(cold_check * n)) - len(cold_asked)))
            for i in spread(shape, cold_asked, k):
                tag[i] = "cold check"
                submit(i, None)
        for i in suspects:
            tag[i] = "out of line"
            submit(i, None)
            for j in grid_neighbours(shape, i):
                if j != row(i).get("start_from"):
                    submit(i, j)

    round_ = 0
    look(round_)
    while running:
        finished, _ = wait(list(running), return_when=FIRST_COMPLETED)
        for f in finished:
            i, src = running.pop(f)
            try:
                r = f.result()
            except Exception:  # noqa: BLE001 -- a lost re-solve keeps the variant as it was
                continue
            if src is None:
                cold_cost[i] = float(r["cost"]) if r.get("ok") else None
            old = row(i)
            if not _kept_if_lower(r, old, AUDIT_GAIN, out, width, states):
                continue
            motion = r.pop("motion", None)
            r.update(repaired=True, cost_before=old.get("cost"),
                     start="cold" if src is None else _repaired_from(r, src))
            _put(rows, by_index, i, r)
            counts["replaced"] += 1
            on_row(r)
            for j in grid_neighbours(shape, i):  # the better optimum is tried on the neighbours
                if j != src:
                    submit(j, i, motion)
        if not running and round_ + 1 < AUDIT_ROUNDS:
            round_ += 1
            look(round_)
    for i, k in by_index.items():
        if i in cold_cost:
            rows[k]["cold_cost"] = cold_cost[i]
        if i in tag:
            rows[k]["audit"] = tag[i]
    return dict(counts, wall_s=time.perf_counter() - t0)
