"""What a sweep writes: each variant's files, the summaries sweep.json and sweep.csv, and what an earlier
run of the sweep left (for ``resume``)."""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path

from .variants import Variant


SUMMARY_EVERY_S = 1.0  # sweep.json / sweep.csv are rewritten at most this often while a sweep runs, and at its end
CSV_FIELDS = ["index", "ok", "status", "cost", "violation", "iterations", "wall_s", "cpu_s", "start", "warm", "shared",
              "retried_cold", "resumed", "repaired", "cost_before", "audit", "cold_cost", "dir", "error"]
def _write_summary(out: Path, meta: dict, rows: list[dict]) -> None:
    from ..io.files import write_atomic

    done = sorted(rows, key=lambda r: r["index"])
    summary = dict(meta, solved=len(done), optimal=sum(bool(r.get("ok")) for r in done), variants=done)
    write_atomic(out / "sweep.json", json.dumps(summary, indent=1, default=float))
    keys = meta["vary"]
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(["index", *keys, *CSV_FIELDS[1:]])
    for r in done:
        vals = [json.dumps(r["values"][k]) if isinstance(r["values"][k], (list, dict)) else r["values"][k] for k in keys]
        w.writerow([r["index"], *vals, *(r.get(f, "") for f in CSV_FIELDS[1:])])
    write_atomic(out / "sweep.csv", buf.getvalue())


def _write_variant(out: Path, width: int, r: dict) -> Path:
    """Write one solved variant's files (each atomically) and return its folder."""
    from ..io.files import write_atomic

    folder = out / f"{r['index']:0{width}d}"
    folder.mkdir(exist_ok=True)
    if "motion" in r:
        files = {"motion.json": r["motion"], "report.txt": r.pop("report")}
        if "plot" in r:
            files["plot.svg"] = r.pop("plot")
    else:
        files = {"error.txt": r.get("traceback", r.get("error", ""))}
    for name, data in files.items():
        write_atomic(folder / name, data)
    for stale in {"motion.json", "report.txt", "plot.svg", "plot.png", "error.txt"} - set(files):  # an earlier result's
        (folder / stale).unlink(missing_ok=True)
    return folder


def _solved_before(out: Path, plan: list[Variant]) -> dict[int, tuple[dict, str]]:
    """index -> (its row, its motion.json text) for the variants an earlier run of this sweep solved."""
    try:
        earlier = json.loads((out / "sweep.json").read_text())["variants"]
    except (OSError, ValueError, KeyError):
        return {}
    found = {}
    for row in earlier:
        i = row.get("index")
        if not isinstance(i, int) or not 0 <= i < len(plan) or not row.get("ok"):
            continue
        if json.loads(json.dumps(plan[i].values, default=float)) != row.get("values"):
            continue  # the same index of another sweep
        try:
            found[i] = (dict(row, resumed=True), (out / str(row.get("dir", "")) / "motion.json").read_text())
        except OSError:
            continue
    return found
