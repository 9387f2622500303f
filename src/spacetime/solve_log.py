"""The solve log: one typed record per solve a strategy ran (``Motion.solve_log``, motion.json ``solve_log``).

Plain data, no solver imports: the solver appends records, ``Motion`` stores and serializes them, the report
words them (``spacetime.io.report``). A record's ``strategy`` names the strategy that ran the solve:

- ``single``: one solve of the problem as posed;
- ``multistart``: a start on one grid (``label`` the start, ``"linear"``, ``"alternating refined"``,
  ``"finer: static"``, ...; ``note`` why a check was skipped);
- ``continuation``: a stage of the coarse-to-fine ladder (``note``: retried with the other barrier update);
- ``adaptive``: a round of wavelet refinement (``details``: coefficients on, added, the largest gain left);
- ``through``: a solve of the route through a reduced basis (``label`` ``"route"``, then ``"answer"``);
- ``error_control``: a warm re-solve on a grid refined by error control;
- ``free_timing``: free contact times solved warm from the solve with the switches pinned (``label``
  ``"from pinned"``; the pinned solves are the rest of the table's, labelled ``"pinned ..."``).

``chosen`` marks the solve whose motion its strategy returned (one per strategy run; for ``through``, set only
when the route's answer was kept over the solve without it).

Files written before the log existed carry ``extra["strategy" | "continuation" | "adaptive" | "through"]``
instead: ``from_legacy`` maps them onto records.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, replace
from typing import Any

STRATEGIES = ("single", "multistart", "continuation", "adaptive", "through", "error_control", "free_timing")
LEGACY_KEYS = ("strategy", "continuation", "adaptive", "through")


@dataclass(frozen=True)
class Stage:
    """One solve: which strategy ran it, from which start, on how many samples, and how it ended."""

    strategy: str
    label: str
    samples: int
    status: str
    cost: float
    iterations: int
    seconds: float
    build_s: float = 0.0
    violation: float | None = None
    unknowns: int | None = None
    basis: dict | None = None  # the solve's position basis (``Basis.describe()``)
    chosen: bool = False
    note: str = ""
    details: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> "Stage":
        """A record from its JSON table; unknown keys are ignored (a newer writer's additions)."""
        names = set(cls.__dataclass_fields__)
        return cls(**{k: v for k, v in d.items() if k in names})


def chosen_of(log: list[Stage], strategy: str) -> Stage | None:
    """The record ``strategy`` marked as the one it returned (the last such), or None."""
    marked = [s for s in log if s.strategy == strategy and s.chosen]
    return marked[-1] if marked else None


def of(log: list[Stage], strategy: str) -> list[Stage]:
    return [s for s in log if s.strategy == strategy]


def iterations(log: list[Stage], strategy: str | None = None) -> int:
    """Solver iterations summed over the records (of one strategy)."""
    return sum(s.iterations for s in log if strategy is None or s.strategy == strategy)


def seconds(log: list[Stage], strategy: str | None = None) -> float:
    """Build and solve seconds summed over the records (of one strategy)."""
    return sum(s.seconds + s.build_s for s in log if strategy is None or s.strategy == strategy)


def mark_chosen(log: list[Stage], index: int, chosen: bool = True) -> None:
    """Set record ``index``'s ``chosen`` flag (records are frozen: the entry is replaced)."""
    log[index] = replace(log[index], chosen=chosen)


def summary(log: list[Stage]) -> dict:
    """The strategy and its steps (``formulation["strategy"]``, docs/motion-format.md): ``{"name", "steps"
    [, "chosen"], "through", "free_timing"}``; a step is "label@samples" (multistart), "samples" (continuation) or "round k"
    (adaptive). The name is that of the strategy whose motion was kept ("single" for one solve, or when
    the route through a reduced basis was kept)."""
    route = of(log, "through")
    kept_route = bool(route) and route[-1].chosen
    out: dict = {"name": "single", "steps": []}
    if not kept_route:
        if of(log, "multistart"):
            c = chosen_of(log, "multistart")
            out = {"name": "multistart", "chosen": c.label if c else None,
                   "steps": [f"{s.label}@{s.samples}" for s in of(log, "multistart")]}
        elif of(log, "continuation"):
            out = {"name": "continuation", "steps": [f"{s.samples}" for s in of(log, "continuation")]}
        elif of(log, "adaptive"):
            out = {"name": "adaptive", "steps": [f"round {k}" for k, _ in enumerate(of(log, "adaptive"))]}
    timing = of(log, "free_timing")
    if timing:
        out["free_timing"] = {"kept": "from pinned" if timing[-1].chosen else "default"}
    if route:
        out["through"] = {"basis": route[0].basis, "stages": [(s.basis or {}).get("type") for s in route],
                          "kept": "through" if kept_route else "default"}
    return out


def from_legacy(extra: dict[str, Any]) -> list[Stage]:
    """Records from the four log tables of files written before ``solve_log`` (their keys are left in
    ``extra``; the caller drops them)."""
    log: list[Stage] = []
    th = extra.get("through")
    if isinstance(th, dict):
        stages = th.get("stages", [])
        for k, s in enumerate(stages):
            log.append(Stage("through", "route" if k == 0 else "answer", int(s.get("samples", 0)),
                             str(s.get("status", "")), float(s.get("objective", float("nan"))),
                             int(s.get("iterations", 0)), float(s.get("wall_s", 0.0)), float(s.get("build_s", 0.0)),
                             s.get("max_violation"), basis=s.get("basis"),
                             chosen=k == len(stages) - 1 and th.get("chosen", "through") == "through"))
        d = th.get("default")
        if isinstance(d, dict) and not any(k in extra for k in ("strategy", "continuation", "adaptive")):
            # the solve without the route, of which only the outcome was kept
            log.append(Stage("single", "default", 0, str(d.get("status", "")),
                             float(d.get("objective", float("nan"))), 0, 0.0, chosen=True))
    ms = extra.get("strategy")
    if isinstance(ms, dict):
        for s in ms.get("solves", []):
            log.append(Stage("multistart", str(s.get("candidate", "")), int(s.get("samples", 0)),
                             str(s.get("status", "")), float(s.get("objective", float("nan"))),
                             int(s.get("iterations", 0)), float(s.get("wall_s", 0.0)), float(s.get("build_s", 0.0)),
                             note=str(s.get("check", ""))))
        chosen = ms.get("chosen")
        for k in range(len(log) - 1, -1, -1):
            if log[k].strategy == "multistart" and log[k].label == chosen:
                mark_chosen(log, k)
                break
    c = extra.get("continuation")
    if isinstance(c, dict):
        stages = c.get("stages", [])
        for k, s in enumerate(stages):
            log.append(Stage("continuation", f"stage {k}", int(s.get("samples", 0)), str(s.get("status", "")),
                             float(s.get("objective", float("nan"))), int(s.get("iterations", 0)),
                             float(s.get("wall_s", 0.0)), float(s.get("build_s", 0.0)),
                             unknowns=s.get("unknowns"), basis=s.get("basis"),
                             chosen=k == len(stages) - 1,
                             note="retried with the other barrier update" if s.get("retried") else ""))
    a = extra.get("adaptive")
    if isinstance(a, dict):
        rounds = a.get("rounds", [])
        for k, r in enumerate(rounds):
            log.append(Stage("adaptive", f"round {r.get('round', k)}", 0, str(r.get("status", "")),
                             float(r.get("objective", float("nan"))), int(r.get("iterations", 0)), 0.0,
                             chosen=k == len(rounds) - 1,
                             details={x: r[x] for x in ("coefficients", "levels_in_nlp", "max_gain_left", "added")
                                      if x in r}))
    return log
