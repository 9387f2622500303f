"""Shared benchmark plumbing: interleaved repeats, medians, a table and a JSON file."""

from __future__ import annotations

import json
import platform
import statistics
import time
from pathlib import Path
from typing import Callable

RESULTS = Path(__file__).resolve().parent / "results"


def interleaved(runners: dict[str, Callable[[], dict]], repeats: int, skip: set[str] = frozenset()) -> dict[str, dict]:
    """Run every runner ``repeats`` times, A B C A B C ..., and keep the medians of each field."""
    samples: dict[str, list[dict]] = {k: [] for k in runners}
    for _ in range(repeats):
        for name, run in runners.items():
            if name in skip and samples[name]:
                continue
            samples[name].append(run())
    out = {}
    for name, rows in samples.items():
        med = {}
        for key in rows[0]:
            vals = [r[key] for r in rows]
            med[key] = statistics.median(vals) if isinstance(vals[0], (int, float)) else vals[0]
        med["repeats"] = len(rows)
        out[name] = med
    return out


def timed(fn: Callable[[], object]) -> tuple[object, float]:
    t = time.perf_counter()
    r = fn()
    return r, time.perf_counter() - t


def write(name: str, rows: list[dict], meta: dict) -> Path:
    RESULTS.mkdir(exist_ok=True)
    path = RESULTS / f"{name}.json"
    meta = dict(meta, python=platform.python_version(), machine=platform.machine(),
                when=time.strftime("%Y-%m-%d %H:%M:%S"))
    path.write_text(json.dumps({"meta": meta, "rows": rows}, indent=1))
    return path


def table(rows: list[dict], cols: list[tuple[str, str, str]]) -> str:
    """cols: (key, header, format)."""
    head = " | ".join(h for _, h, _ in cols)
    lines = [head, " | ".join("-" * len(h) for _, h, _ in cols)]
    for r in rows:
        cells = []
        for k, h, f in cols:
            v = r.get(k)
            cells.append(("-" if v is None else format(v, f) if f else str(v)).rjust(len(h)))
        lines.append(" | ".join(cells))
    return "\n".join(lines)


def fit(ns, ys) -> float | None:
    """Exponent b of y = a n^b (least squares in log-log, over the positive ys); None below two points."""
    import numpy as np

    ns, ys = np.asarray(ns, float), np.asarray(ys, float)
    ok = ys > 0
    return float(np.polyfit(np.log(ns[ok]), np.log(ys[ok]), 1)[0]) if ok.sum() >= 2 else None
