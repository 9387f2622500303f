"""NLP solvers, all through CasADi: IPOPT (default), SQP (CasADi's sqpmethod with a sparse QP solver)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from .settings import FatropSettings

SOLVERS = ("ipopt", "sqp", "fatrop", "auto")
AUTO_COMPILE_MIN_SAMPLES = 150  # compile="auto": articulated NLPs from this many samples get compiled stage functions


@dataclass
class SolverOptions:
    """How to solve. ``name``: ``"ipopt"`` (interior point, MUMPS) or ``"sqp"`` (CasADi's sqpmethod with the
    sparse active-set QP solver qrqp: the seed's method, warm-starts well). ``options`` passes raw plugin
    options through (e.g. ``{"ipopt.linear_solver": "ma27"}``). ``compile``: generate C for the NLP's
    functions and derivatives, compile it with gcc and cache the library on disk by a hash of the NLP
    (``spacetime.solver.codegen``): the first build pays the compiler, every later build of the same NLP
    loads it in milliseconds and evaluates several times faster. ``direct``: when the NLP is an
    equality-constrained convex QP with no bounds (the jet particle's), IPOPT is replaced by one sparse
    KKT factorization (``spacetime.solver.direct``; the Motion's ``solver.name`` is then ``"kkt"``); any
    other NLP, ``direct=False``, ``verbose`` or ``compile`` (which ask for IPOPT itself), and ``"sqp"`` go to
    the solver named. ``"fatrop"``: CasADi's Fatrop on the stage-ordered lifting of the NLP
    (``spacetime.solver.fatrop``), IPOPT where the lifting does not apply (the Motion's ``solver.name`` and
    ``formulation["solver_choice"]`` say which ran and why); ``"auto"``: IPOPT, always (Fatrop was measured slower
    on every benchmark problem: docs/decisions/012-solver-fatrop-auto.md; the name stays so that a scene can
    ask for "the recommended solver"). Fatrop's own options go in ``options`` as ``{"fatrop.mu_init": 0.01}``,
    its settings in ``fatrop`` (``settings.FatropSettings``). ``compile="auto"`` (default): compiled stage functions
    for articulated NLPs of at least AUTO_COMPILE_MIN_SAMPLES samples when gcc is there (``compiles``),
    nothing compiled otherwise."""

    name: str = "ipopt"
    max_iter: int = 1000
    tol: float = 1e-8
    constr_tol: float = 1e-8
    verbose: bool = False
    options: dict = field(default_factory=dict)
    compile: bool | str = "auto"
    direct: bool = True
    #: the symbolic dynamics the grids of one solve share (``transcription.shared.SharedDynamics``): set by
    #: the strategy that owns the solve (``solver.multistart``) on the options it hands down; None otherwise
    shared: Any = field(default=None, compare=False, repr=False)
    fatrop: FatropSettings = field(default_factory=FatropSettings)

    def __post_init__(self) -> None:
        from ..errors import SceneError

        if self.name not in SOLVERS:
            raise SceneError("solver.name", f"one of {', '.join(SOLVERS)}", self.name)
        if not (isinstance(self.compile, bool) or self.compile == "auto"):
            raise SceneError("solver.compile", 'true, false or "auto"', self.compile)

    def compiles(self, stage_samples: int) -> bool:
        """Whether to compile the stage functions of an articulated NLP of ``stage_samples`` samples: always
        with ``compile=True``; with "auto", from AUTO_COMPILE_MIN_SAMPLES samples on (below it a problem gains
        less than gcc costs it the first time: docs/decisions/014-solver-derivatives-and-compilation.md)."""
        if self.compile == "auto":
            return stage_samples >= AUTO_COMPILE_MIN_SAMPLES
        return bool(self.compile)

    def plugin(self) -> tuple[str, dict]:
        """CasADi plugin name and its options."""
        if self.name in ("ipopt", "fatrop", "auto"):  # (fatrop, auto: IPOPT is the fallback)
            opts = {
                "print_time": False,
                "ipopt.print_level": 5 if self.verbose else 0,
                "ipopt.sb": "yes",
                "ipopt.max_iter": self.max_iter,
                "ipopt.tol": self.tol,
                "ipopt.constr_viol_tol": self.constr_tol,
            }
        else:
            opts = {
                "qpsol": "qrqp",
                "qpsol_options": {"print_iter": False, "print_header": False, "print_info": False,
                                  "error_on_fail": False},
                "max_iter": self.max_iter,
                "tol_pr": self.constr_tol,
                "tol_du": self.tol,
                "print_header": self.verbose,
                "print_iteration": self.verbose,
                "print_status": self.verbose,
                "print_time": False,
                "error_on_fail": False,
            }
        opts.update({k: v for k, v in self.options.items() if not k.startswith("fatrop.")})
        return ("sqpmethod" if self.name == "sqp" else "ipopt"), opts


def status_of(stats: dict, max_violation: float, tol: float) -> str:
    """Map a plugin's return status to Spacetime's: optimal, infeasible, iteration_limit, error."""
    rs = str(stats.get("return_status", ""))
    if "Maximum_Iterations" in rs or "Maximum_CpuTime" in rs or "Maximum_WallTime" in rs:
        return "iteration_limit"
    if stats.get("success") or rs in ("Solve_Succeeded", "Solved_To_Acceptable_Level"):
        return "optimal" if max_violation <= max(1e3 * tol, 1e-6) else "infeasible"
    if "Infeasible" in rs or "Restoration" in rs or "infeasib" in rs.lower():
        return "infeasible"
    return "error"
