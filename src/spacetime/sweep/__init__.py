"""Sweeps: solve many variants of one scene, on a process pool or on Ray.

A variant is the scene with some of its values replaced (``time.duration = 1.2``, ``constraint[b].value[0] =
0.5``). The variants are the Cartesian product of the values given for each key, in order (the last key
varies fastest). Every variant is parsed and checked *before* anything is solved, so a bad value is an error
naming the variant and the key, and nothing is computed or written.

Neighbouring variants are usually close motions, so by default each variant is started from the previous
one's optimum (Witkin & Kass's "edit and re-solve"): the variants are ordered along a path on which each is one
step from the one before along one key, the key with the most values varying fastest (``walk``), and the
path is cut into as many contiguous chains as there are workers, each chain solved in order, every solve
warm-started from the one before it when that one succeeded (the first of a chain, and any variant after a
failure, start from the scene's own strategy).
A warm start that does not reach an optimum is retried from the scene's own strategy before giving up.
The head of every chain but the first starts cold and may land on another local optimum than its
neighbour's; so once every chain is done (``repair``, on by default with warm starts and several chains),
each head is solved again from the last optimum of the chain before it, and where that lands lower the new
motion replaces the old one and the repair walks on down the chain, until a re-solve no longer improves
(the chains' repairs run in parallel; rows so replaced say ``repaired`` and keep ``cost_before``).

A warm chain can still follow its neighbour onto a worse branch of optima, and a chain can sit on one from its
head on. So then (``audit``, on by default with warm starts) every variant whose cost is out of line with its
neighbours' along some key (``out_of_line``: above the mean of the two either side, or at a line's end above
the straight line through the next two and the parabola through the next three, by more than ``JUMP_TOL`` of
it; or not optimal beside an optimal one) is solved again from scratch and from each of its neighbours on the
grid, and a sample of the variants is solved from scratch too (``cold_check``: at least that fraction of all
variants solved from scratch, counting the chains' own cold solves, and at least one more, each the farthest
from the others, ``spread``). A re-solve that is optimal and lower by ``AUDIT_GAIN`` replaces the variant and
is then tried on its neighbours, and on while that lands lower; once that settles the rows are looked at
again, up to ``AUDIT_ROUNDS`` times. Each variant's sweep result is so at least as good as its own solve from
scratch wherever the audit solved it so (``cold_cost`` in its row), and with ``cold_check=1`` everywhere;
elsewhere that is likely, not certain: a branch whose costs run smoothly and that no cold solve reaches is not
seen. Every row says where its start came from: ``start`` is ``cold``, ``warm from I`` or ``repaired from J``
(``start_from`` the index), and ``audit`` why the audit looked at it.

Warm solves share builds (``share``, on by default; ``sweep.shared``): a warm solve that is a single solve
of the problem as posed runs on its worker's parametric NLP of the variant's structure (the scene with its
goal values and weights left out), built once per structure and worker, with the goal values and weights
set as its parameters, and started from the neighbour's primal-dual point when that came from a shared
build of the same structure (the parent hands it on with the next job). Such rows say ``warm (shared
solver) from I`` or ``repaired (shared solver) from J`` (``shared``; ``built``: this solve made the build).

Workers only compute: they return the motion, the report and the plot as text/bytes and the parent writes
them (each file atomically, so an interrupted sweep leaves only whole files) under ``OUT/NNNN/``, and
rewrites ``OUT/sweep.json`` and ``OUT/sweep.csv`` as variants finish (at most once a second, and at the end). That also makes the Ray backend work
on a cluster whose nodes do not share a disk. Backends: ``"process"`` (a local pool of spawned processes,
the default), ``"ray"`` (the ``sweep`` extra; connects to ``RAY_ADDRESS`` when set, else starts a local
Ray), ``"serial"`` (in this process, for debugging).
"""

from __future__ import annotations

import json
import os
import time
import traceback
from concurrent.futures import FIRST_COMPLETED, Future, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

from ..errors import SceneError
from . import shared
from .backends import BACKENDS, _Backend, _backend, _Serial
from .grid import JUMP_TOL, _chains, grid_neighbours, out_of_line, spread, walk
from .output import CSV_FIELDS, SUMMARY_EVERY_S, _solved_before, _write_summary, _write_variant
from .passes import AUDIT_GAIN, AUDIT_ROUNDS, COLD_CHECK, REPAIR_GAIN, _audit, _repair_seams
from .shared import STATE_BYTES
from .variants import Variant, _in_variant, _label, parse_vary, product, set_value, split_key

__all__ = ["AUDIT_GAIN", "AUDIT_ROUNDS", "BACKENDS", "COLD_CHECK", "CSV_FIELDS", "JUMP_TOL", "REPAIR_GAIN",
           "STATE_BYTES", "SweepResult", "Variant", "check_variants", "grid_neighbours", "out_of_line", "parse_vary",
           "run", "set_value", "solve_variant", "split_key", "spread", "variants", "walk"]


def variants(raw: dict, vary: dict[str, list], scene_dir: Path | str = ".",
             scene_file: str | None = None, check: bool = True) -> list[Variant]:
    """Every variant of the scene table ``raw`` (``variants.product``), each with its keys set and
    (``check``) parsed and transcribed (what ``spacetime check`` does, short of building the NLP) so that a bad
    one is a ``SceneError`` naming the variant, the key and the file. ``check=False``: only the keys are set
    (``run`` then checks the variants on its workers, ``check_variants``)."""
    out = product(raw, vary, scene_file)
    if check:
        _check_on(_Serial(_work), out, 1, str(scene_dir), scene_file)
    return out


def check_variants(job: dict) -> dict | None:
    """Parse and transcribe each of ``job["variants"]`` ((index, values, raw) triples) in order: None when
    every one is sound, else the first bad one's SceneError as keywords (picklable, for a worker)."""
    from ..io.scene import scene_from_dict
    from ..transcription import transcribe

    for i, values, raw in job["variants"]:
        try:
            transcribe(scene_from_dict(raw, job["scene_dir"]).problem)  # terms against the character: 3-30 ms
        except SceneError as exc:
            e = _in_variant(exc, i, values, job["scene_file"])
            return {"key": e.key, "expected": e.expected, "got": e.got, "file": e.file}
    return None


def _work(job: dict) -> dict | None:
    """What a worker runs: a batch of checks or one variant's solve."""
    return check_variants(job) if "variants" in job else solve_variant(job)


#: The variants are checked on the workers in about this many batches per worker (fewer round trips than one
#: per variant, and still a balanced load); sweeps of at most CHECK_LOCALLY variants are checked in place.
CHECK_BATCHES_PER_WORKER = 4
CHECK_LOCALLY = 16


def _check_on(be: "_Backend", plan: list[Variant], workers: int, scene_dir: str, scene_file: str | None) -> None:
    """``check_variants`` over the plan on the backend's workers (in place on the serial backend and for
    small plans), in contiguous batches; raises the lowest-index bad variant's error."""
    local = isinstance(be, _Serial) or len(plan) <= CHECK_LOCALLY
    batches = [list(range(len(plan)))] if local else _chains(len(plan), workers * CHECK_BATCHES_PER_WORKER)
    jobs = [{"variants": [(plan[i].index, plan[i].values, plan[i].raw) for i in b], "scene_dir": scene_dir,
             "scene_file": scene_file} for b in batches]
    futures = [be.submit(j) for j in jobs]  # the serial backend runs each at once
    wait(futures)
    bad = next((b for b in (f.result() for f in futures) if b is not None), None)  # batches in plan order
    if bad is not None:
        raise SceneError(**bad)


# -- solving one variant (in a worker) -----------------------------------------------------------------------
def solve_variant(job: dict) -> dict:
    """Solve one variant and return what the parent writes: never raises (an error is part of the result)."""
    t0, c0 = time.perf_counter(), time.process_time()
    result: dict[str, Any] = {"index": job["index"], "values": job["values"], "warm": False, "retried_cold": False,
                              "start": "cold", "start_from": None}
    try:
        from ..io.plot import plot_svg
        from ..io.report import report_text
        from ..io.scene import scene_from_dict
        from ..motion import Motion
        from ..run import Overrides, run_scene

        sc = scene_from_dict(job["raw"], job["scene_dir"])
        sc.path = Path(job["scene_file"])  # recorded in the motion (``attach_scene``)
        motion = None
        if job.get("init_json") is not None:
            result["warm"] = True
            # a warm start from a neighbouring variant is its own route: no coarse grids, no reduced-basis route
            src, start = job.get("init_from"), None
            if job.get("share"):
                motion, start = _solve_on_shared_build(sc, job, result)
            if motion is None:
                start = start or Motion.from_dict(json.loads(job["init_json"]))
                motion = run_scene(sc, Overrides(warm=start))
                result.update(start=f"warm from {src}")
            result["start_from"] = src
            if not motion.ok and job.get("cold_retry", True):
                result.update(retried_cold=True, start="cold", start_from=None, shared=False)
                result.pop("state", None)
                motion = None
        if motion is None:
            motion = run_scene(sc)
        title = f"{job['scene_file']} variant {job['index']}: {_label(job['values'])}"
        result.update(motion=motion.to_json(), report=report_text(motion, title), ok=motion.ok,
                      status=motion.status, cost=float(motion.objective), violation=float(motion.max_violation),
                      iterations=int(motion.solver.iterations) if motion.solver else -1)
        if job["plots"]:
            result["plot"] = plot_svg(motion)
    except Exception as exc:  # noqa: BLE001 -- a variant's failure is reported, the sweep goes on
        result.update(ok=False, status="error", error=f"{type(exc).__name__}: {exc}",
                      traceback=traceback.format_exc(limit=8))
    result["wall_s"], result["cpu_s"] = time.perf_counter() - t0, time.process_time() - c0
    return result


def _solve_on_shared_build(sc, job: dict, result: dict):
    """The warm solve of a variant on its worker's build of the variant's structure (``shared``), when its
    warm solve is a single solve: (the Motion, or None when it is not; the neighbour's Motion when it was
    read). The neighbour's motion is read only when its primal-dual point (``init_state``) does not fit a
    kept build. Sets the row's ``start`` (``warm (shared solver) from I``), ``shared``, ``built`` (this
    solve made the build) and ``state`` (the optimum's primal-dual point, the next variant's start)."""
    from ..motion import Motion
    from ..run import Overrides, plan

    p, state, start = plan(sc), job.get("init_state"), None
    b = shared.kept(p, job["scene_dir"]) if state is not None else None
    if b is None or state.key != b.key:
        start = Motion.from_dict(json.loads(job["init_json"]))
        p = plan(sc, Overrides(warm=start))
        if not shared.shares(p):
            return None, start
    try:
        motion, state_out, built = shared.solve_shared(p, job["scene_dir"], state, init=start)
        if not motion.ok and start is None:  # from the primal-dual point: once more from the motion, as built
            start = Motion.from_dict(json.loads(job["init_json"]))
            motion, state_out, _ = shared.solve_shared(p, job["scene_dir"], None, init=start)
    except ValueError:  # (a parameter of another size than the build's: a new structure after all)
        return None, start
    state = state_out
    result.update(start=f"warm (shared solver) from {job.get('init_from')}", shared=True, built=built)
    if state is not None:
        result["state"] = state
    return motion, start


# -- the sweep ---------------------------------------------------------------------------------------------
@dataclass
class SweepResult:
    out: Path
    rows: list[dict]
    wall_s: float

    @property
    def ok(self) -> bool:
        return all(r.get("ok") for r in self.rows)


def run(scene: str | Path, vary: dict[str, list], out: str | Path, *, workers: int | None = None,
        backend: str = "process", warm: bool = True, plots: bool = False, resume: bool = False,
        repair: bool = True, audit: bool = True, cold_check: float = COLD_CHECK, share: bool = True,
        progress: Callable[[dict, int, int], object] | None = None) -> SweepResult:
    """Solve every variant of the scene file ``scene`` (``vary``: key -> values, see ``parse_vary`` and
    ``set_value``) and write ``OUT/NNNN/{motion.json, report.txt, plot.svg}``, ``OUT/sweep.json`` and
    ``OUT/sweep.csv``. ``progress(row, done, total)`` is called in this process after each variant.
    ``resume``: variants that ``OUT/sweep.json`` already lists as optimal, with the same values and their
    motion.json in place, are kept as they are (and still warm-start their chain's next variant).
    ``repair`` (with ``warm`` and more than one chain): the seam pass of the module docstring; ``audit``
    (with ``warm``): the audit, with ``cold_check`` (0 to 1, else a SceneError naming ``--cold-check``) the
    fraction of variants it solves from scratch at least; ``progress`` is called for each row either
    replaces too. ``OUT/sweep.json``'s ``audit`` counts the audit's solves and replacements and its time.
    ``share`` (with ``warm``): a warm solve that is a single solve runs on its worker's build of the
    variant's structure (``sweep.shared``). ``OUT/sweep.json``'s ``solves`` counts every solve the sweep
    ran (``solves``, kept or not) and their time on the workers (``seconds``) by start (``cold``: the scene's
    own strategy; ``shared``: warm on a shared build; ``built``: warm on a build of its own), and the shared
    builds made (``builds``); ``phases`` the wall time of the checks (with a pool's start), the chains and
    the seam repair (the audit's is in ``audit``)."""
    from ..io.scene import load_scene

    scene = Path(scene)
    plan = variants(load_scene(scene).raw, vary, scene.parent, scene_file=str(scene), check=False)
    if backend not in BACKENDS:
        raise SceneError("--backend", f"one of {', '.join(BACKENDS)}", backend)
    if not (isinstance(cold_check, (int, float)) and 0 <= cold_check <= 1):
        raise SceneError("--cold-check", "a fraction of the variants from 0 to 1", cold_check)
    workers = max(1, workers or os.cpu_count() or 1)
    out = Path(out)
    width = max(4, len(str(len(plan) - 1)))
    meta = {"scene": str(scene.resolve()), "vary": {k: list(v) for k, v in vary.items()}, "backend": backend,
            "workers": workers, "warm": warm, "share": bool(share and warm), "total": len(plan)}
    t0 = time.perf_counter()
    states = shared.States(meta.setdefault("solves", {"solves": {}, "seconds": {}, "builds": 0}))

    def job(i: int, init_json: str | None, init_from: int | None = None) -> dict:
        v = plan[i]
        return {"index": i, "values": v.values, "raw": v.raw, "scene_dir": str(scene.parent.resolve()),
                "scene_file": str(scene.resolve()), "init_json": init_json if warm else None,
                "init_from": init_from, "plots": plots, "share": bool(share and warm),
                "init_state": states.get(init_from) if share and warm and init_json is not None else None}

    rows: list[dict] = []
    written = 0.0  # when the summaries were last rewritten: at most once a second (each rewrite is O(rows))

    def record(r: dict) -> None:
        """A row is in (new or replaced): the summaries when a second has passed, and the caller's progress."""
        nonlocal written
        if time.perf_counter() - written >= SUMMARY_EVERY_S:
            _write_summary(out, meta, rows)
            written = time.perf_counter()
        if progress is not None:
            progress(r, len(rows), len(plan))

    be = _backend(backend, workers, _work)
    try:
        _check_on(be, plan, workers, str(scene.parent.resolve()), str(scene))  # every variant, before anything is written
        t_checked = time.perf_counter()
        out.mkdir(parents=True, exist_ok=True)
        done = _solved_before(out, plan) if resume else {}
        order = walk(tuple(len(v) for v in vary.values()))
        chains = [[order[p] for p in piece] for piece in _chains(len(plan), workers if backend != "serial" else 1)]
        running: dict[Future, tuple[int, int, str | None, int]] = {}  # -> chain, position, init, attempt

        def start(c: int, pos: int, init: str | None, attempt: int = 0) -> None:
            while pos < len(chains[c]) and chains[c][pos] in done:  # solved by an earlier run: kept
                row, init = done.pop(chains[c][pos])
                rows.append(row)
                if progress is not None:
                    progress(row, len(rows), len(plan))
                pos += 1
            if pos < len(chains[c]):
                src = chains[c][pos - 1] if init is not None and pos > 0 else None
                running[be.submit(job(chains[c][pos], init, src))] = (c, pos, init, attempt)

        for c in range(len(chains)):
            start(c, 0, None)
        while running:
            finished, _ = wait(list(running), return_when=FIRST_COMPLETED)
            for f in finished:
                c, pos, init, attempt = running.pop(f)
                try:
                    r = f.result()
                except BrokenProcessPool:
                    if attempt == 0 and backend == "process":  # maybe another variant's crash: once more
                        start(c, pos, init, 1)
                        continue
                    r = {"index": chains[c][pos], "values": plan[chains[c][pos]].values, "ok": False,
                         "status": "error", "error": "the worker process died (a crash or out of memory); "
                         "scripts that sweep on the process backend need `if __name__ == '__main__':`"}
                except Exception as exc:  # noqa: BLE001 -- e.g. a Ray task lost with its node
                    r = {"index": chains[c][pos], "values": plan[chains[c][pos]].values, "ok": False,
                         "status": "error", "error": f"{type(exc).__name__}: {exc}"}
                folder = _write_variant(out, width, r)
                states.count(r)
                states.keep(r)
                if pos + 1 < len(chains[c]):  # the chain goes on, warm from this optimum if there is one
                    start(c, pos + 1, r.get("motion") if r.get("ok") else None)
                r.pop("motion", None)
                r.pop("traceback", None)
                r["dir"] = folder.name
                rows.append(r)
                record(r)
        phases = meta["phases"] = {"checks_s": t_checked - t0, "chains_s": time.perf_counter() - t_checked}
        if repair and warm and len(chains) > 1:
            t = time.perf_counter()
            _repair_seams(be, chains, rows, job, out, width, record, states)
            phases["repair_s"] = time.perf_counter() - t
        if audit and warm:
            shape = tuple(len(v) for v in vary.values())
            meta["audit"] = _audit(be, shape, rows, job, out, width, record, cold_check, states)
    finally:
        be.close()
        if isinstance(be, _Serial):  # (the builds were this process's: not kept beyond the sweep)
            shared.clear()
    wall = time.perf_counter() - t0
    meta["wall_s"] = wall
    _write_summary(out, meta, rows)
    return SweepResult(out, sorted(rows, key=lambda r: r["index"]), wall)
