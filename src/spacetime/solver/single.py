"""The single solve: the problem as posed, one compiled problem, from the start asked for."""

from __future__ import annotations

from ..motion import Motion
from .compiled import CompiledProblem
from .context import Request, SolveContext
from .settings import DEFAULT, StrategySettings


class Single:
    """The last row of the strategy table (``context.Strategy``): always applies. Its record's strategy is
    ``strategy`` ("single"; error control's re-solves say "error_control")."""

    def __init__(self, strategy: str = "single"):
        self.name = strategy

    def applies(self, problem, request: Request, settings: StrategySettings = DEFAULT) -> bool:
        return True

    def run(self, ctx: SolveContext) -> Motion:
        r = ctx.request
        cp = CompiledProblem(ctx.problem, ctx.options, keep_best=r.keep_best)
        m = cp.solve(x0=r.x0, init=r.init, on_iterate=ctx.on_iterate)
        k = ctx.record(self.name, start_label(r), cp.tr.n, m, cp)
        ctx.choose(m, self.name, k)
        return m


def start_label(r: Request) -> str:
    """The record label of a single solve's start: "x0", "linear", "static", "motion" or "given" (arrays)."""
    if r.x0 is not None:
        return "x0"
    if r.init is None:
        return "linear"
    if isinstance(r.init, str) and r.init in ("linear", "static"):
        return r.init
    if isinstance(r.init, Motion) or isinstance(r.init, str) or hasattr(r.init, "__fspath__"):
        return "motion"
    return "given"
