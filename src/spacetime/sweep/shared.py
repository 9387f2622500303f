"""One built solver per structure in a sweep's worker: variants that differ only in parameters re-solve it.

A parametric NLP (``Transcription(parametric=True)``, as ``spacetime.Editor`` builds it) holds the goal
targets and term weights as its parameters ``p`` (``param_slices``: (term, field) -> entries of ``p``). Two
variants have one *structure* when their scene tables are equal once every such (term, field) of the
built NLP is blanked out (``structure_key``): the same figure, grid, terms, bases and solver settings, so the
same NLP up to ``p``. A worker keeps up to ``SHARED_BUILDS`` such NLPs built (``_BUILT``, least recently used
dropped first); a variant of a kept structure sets ``p`` from its own terms (``parameter_values``) and
re-solves, and a variant of a new structure builds one.

A variant goes this way only where its warm solve by ``run_scene`` would be the single solve of the problem
as posed (``shares``: the first strategy of ``solve.STRATEGIES`` that applies to the warm request is
``Single``, on IPOPT), so the shared solve is that solve on another build of the same NLP: the same start
(the neighbour's motion, ``init``), the same solver options, recorded as that solve records itself
(``solve_log`` with one ``single`` record, ``formulation["strategy"]``, the scene attached). When the
neighbour's solve was a shared solve of the same structure, its primal-dual point (``State``) is the start
instead: IPOPT from the neighbour's x, multipliers and a small barrier parameter (``editor.WARM_OPTIONS``),
which is what the Editor does for a moved goal.

In the sweep's own process, ``States`` keeps the kept rows' primal-dual points to hand on with the next jobs.
"""

from __future__ import annotations

import copy
import hashlib
import json
from collections import OrderedDict
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

#: Built NLPs a worker keeps (one per structure; the least recently used is dropped first).
SHARED_BUILDS = 2
#: Fields of a scene's goal and objective entries that a parametric NLP may hold as parameters.
PARAMETER_FIELDS = ("value", "weight", "center")
#: The ``note`` of a shared solve's record in ``motion.solve_log``.
NOTE = "sweep: a parametric build shared by the variants of one structure"


@dataclass
class State:
    """A shared solve's primal-dual point, the start of the next variant of its structure (``key``)."""

    key: str
    x: np.ndarray
    lam_x: np.ndarray
    lam_g: np.ndarray

    def nbytes(self) -> int:
        return int(self.x.nbytes + self.lam_x.nbytes + self.lam_g.nbytes)


def structure_key(raw: dict, scene_dir: str, slices: dict[tuple[str, str], slice]) -> str:
    """A digest of the scene table ``raw`` (its files relative to ``scene_dir``) with every goal's and
    objective's field that ``slices`` holds as a parameter replaced by a marker (its presence kept: a goal
    with a weight is soft, one without is hard)."""
    blank = copy.deepcopy(raw)
    params = set(slices)
    for section in ("constraint", "objective"):
        entries = blank.get(section)
        if not isinstance(entries, list):
            continue
        for e in entries:
            if not isinstance(e, dict):
                continue
            for f in PARAMETER_FIELDS:
                if f in e and (e.get("name"), f) in params:
                    e[f] = "<parameter>"
    text = json.dumps([scene_dir, blank], sort_keys=True, default=str)
    return hashlib.sha1(text.encode()).hexdigest()


def parameter_values(problem, slices: dict[tuple[str, str], slice], size: int) -> np.ndarray:
    """The parameter vector ``p`` of ``problem`` for an NLP with ``slices``: each (term, field)'s numbers,
    as ``Transcription.parameter`` takes them from the term. Raises ValueError when a term is missing or
    its field has another size."""
    terms = {t.name: t for t in problem.terms}
    p = np.zeros(size)
    for (name, field), s in slices.items():
        if name not in terms or not hasattr(terms[name], field):
            raise ValueError(f"no {field} of a term {name!r}")
        v = np.atleast_1d(np.asarray(getattr(terms[name], field), float)).ravel()
        if len(v) != s.stop - s.start:
            raise ValueError(f"{name!r}.{field}: {len(v)} numbers, the NLP holds {s.stop - s.start}")
        p[s] = v
    return p


class _Built:
    """One structure's parametric NLP with its solver built, and its key."""

    def __init__(self, plan, scene_dir: str):
        from ..solver.compiled import CompiledProblem
        from ..transcription.nlp import Transcription

        self.cp = CompiledProblem(Transcription(plan.problem, parametric=True), plan.solver, keep_best=True)
        self.slices = self.cp.tr.param_slices
        self.key = structure_key(plan.raw, scene_dir, self.slices)
        from ..editor import WARM_OPTIONS

        self.warm = dict(WARM_OPTIONS)

    def matches(self, plan, scene_dir: str) -> bool:
        return structure_key(plan.raw, scene_dir, self.slices) == self.key


#: key -> _Built, in this process (a worker of the pool, a Ray worker, or the caller on the serial backend).
_BUILT: "OrderedDict[str, _Built]" = OrderedDict()
#: Builds made in this process (for tests and benchmarks).
BUILDS = {"count": 0}


def clear() -> None:
    """Drop this process's builds."""
    _BUILT.clear()


def kept(plan, scene_dir: str) -> _Built | None:
    """The kept build of the plan's structure (moved to the most recent), or None. Builds are made only for
    plans that ``shares``, and whether a plan shares depends on its structure alone (the strategy keys are
    in the scene table, a warm start is always a motion): a kept build's structure shares."""
    for key, b in _BUILT.items():
        if b.matches(plan, scene_dir):
            _BUILT.move_to_end(key)
            return b
    return None


def _built_for(plan, scene_dir: str) -> tuple[_Built, bool]:
    """The kept build of the plan's structure, or a new one; and whether new."""
    b = kept(plan, scene_dir)
    if b is not None:
        return b, False
    b = _Built(plan, scene_dir)
    BUILDS["count"] += 1
    _BUILT[b.key] = b
    while len(_BUILT) > SHARED_BUILDS:
        _BUILT.popitem(last=False)
    return b, True


def _request(plan):
    """The warm plan's ``solve()`` request and strategy settings, or None when it has keywords a Request
    does not hold."""
    from ..solver.context import Request
    from ..solver.settings import DEFAULT

    strategy = dict(plan.strategy)
    settings = strategy.pop("settings", DEFAULT)
    if set(strategy) - {"init", "x0", "continuation", "adaptive", "multistart", "through", "tolerance"}:
        return None
    return Request(**strategy, keep_best=True), settings


def shares(plan) -> bool:
    """Whether the warm plan's solve (``run_scene(scene, Overrides(warm=...))``) is one single solve of the
    problem as posed on IPOPT, or error control whose first solve is that single solve: then a shared build
    solves it (and error control, where the motion does not meet its budget, re-poses it on finer grids with
    builds of their own, as ``solve()`` does)."""
    from ..solver.single import Single
    from ..solver.solve import STRATEGIES

    if plan.solver.name != "ipopt" or plan.solver.compile is True:  # (compiled, a build of its own is another solver)
        return False
    req = _request(plan)
    if req is None:
        return False
    request, settings = req
    request = replace(request, tolerance=None)  # the first solve, error control or not
    first = next(s for s in STRATEGIES if s.applies(plan.problem, request, settings))
    return type(first) is Single


def solve_shared(plan, scene_dir: str, state: State | None = None, init=None) -> tuple[Any, State | None, bool]:
    """Solve a variant's warm start on the build of its structure (``plan``: ``run.plan`` of the variant,
    which ``shares`` with a warm start): from ``state`` when it is of that structure (its primal-dual point,
    ``WARM_OPTIONS``), else from the neighbour's Motion ``init`` as a single solve starts from it (ValueError
    when neither applies). Returns the Motion (recorded as ``run_scene`` records it), its State (None when
    not optimal) and whether the build was made now."""
    from ..io.scene import attach_scene
    from ..solver.context import Request, SolveContext
    from ..solver.single import Single, start_label
    from ..solver.solve import STRATEGIES, strategy_of

    from ..solver.error_control import ErrorControl, budget

    b, new = _built_for(plan, scene_dir)
    cp = b.cp
    dual = state is not None and state.key == b.key and len(state.x) == cp.tr.nw
    if not dual and init is None:
        raise ValueError("a shared solve needs the neighbour's motion or its primal-dual point")
    asked, settings = _request(plan)  # (a plan that ``shares`` has a Request)
    tolerance = budget(plan.problem, asked.tolerance, asked.x0)  # error control's, as ``solve()`` reads it
    # recorded as a warm start from the neighbour's Motion (its primal-dual point is that motion's optimum)
    request = Request(init=init, continuation=False, keep_best=True, tolerance=tolerance)
    ctx = SolveContext(plan.problem, plan.solver, request, None, settings, STRATEGIES)
    single = Single()
    made = []

    def on_shared_build(problem) -> Any:
        cp.tr.p_values = parameter_values(plan.problem, b.slices, len(cp.tr.p_values))
        cp.tr.problem = plan.problem  # (the report reads the goals' values from it)
        if dual:
            m = cp.solve(x0=state.x, lam_x0=state.lam_x, lam_g0=state.lam_g, warm_options=b.warm)
        else:
            m = cp.solve(init=init)
        if not new:  # the build is an earlier variant's: this solve's own is the set-up of a solver variant
            m.solver = replace(m.solver, build_s=max(0.0, m.solver.build_s - cp.build_s))
        k = ctx.record(single.name, start_label(replace(request, init=init if init is not None else m)),
                       cp.tr.n, m)
        ctx.choose(m, single.name, k)
        ctx.annotate(k, NOTE)
        made.append(m)
        return m

    m = on_shared_build(plan.problem) if tolerance is None else ErrorControl().run(ctx, first=on_shared_build)
    m.solve_log = list(ctx.log)
    m.formulation["strategy"] = strategy_of(m)
    if plan.scene_file is not None:
        attach_scene(m, plan.raw, plan.scene_file)
    out = None
    if m is made[0] and m.status == "optimal" and cp.last.get("lam_g") is not None \
            and cp.last.get("lam_x") is not None:  # (a motion on a refined grid is not of this build)
        last = cp.last
        out = State(b.key, np.array(last["x"], float), np.array(last["lam_x"], float), np.array(last["lam_g"], float))
    return m, out, new


#: The primal-dual points of shared solves the sweep keeps to start the next (``States``), in bytes at most.
STATE_BYTES = 64 * 2**20


class States:
    """The kept rows' primal-dual points (``State``, from ``solve_variant``'s ``state``), each the start
    of a later solve from that row; at most ``STATE_BYTES`` (the oldest dropped first: those solves then
    start from the motion alone). Counts the shared solves and builds into ``counts``."""

    def __init__(self, counts: dict):
        self.kept: "OrderedDict[int, State]" = OrderedDict()
        self.bytes = 0
        self.counts = counts

    def get(self, i: int | None) -> "State | None":
        return None if i is None else self.kept.get(i)

    def count(self, r: dict) -> None:
        """A solve's result came in (kept or not): count it by its start, with its worker's time."""
        kind = "cold" if not r.get("warm") or r.get("retried_cold") else "shared" if r.get("shared") else "built"
        self.counts["solves"][kind] = self.counts["solves"].get(kind, 0) + 1
        self.counts["seconds"][kind] = self.counts["seconds"].get(kind, 0.0) + float(r.get("wall_s", 0.0))
        self.counts["builds"] += bool(r.get("built"))

    def keep(self, r: dict) -> None:
        """Row ``r`` is kept: its state (popped from the row) replaces the variant's, or drops it."""
        i, state = r["index"], r.pop("state", None)
        old = self.kept.pop(i, None)
        if old is not None:
            self.bytes -= old.nbytes()
        if state is None:
            return
        self.kept[i] = state
        self.bytes += state.nbytes()
        while self.bytes > STATE_BYTES and self.kept:
            self.bytes -= self.kept.popitem(last=False)[1].nbytes()
