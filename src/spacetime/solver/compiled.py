"""A compiled problem: a transcription with its NLP solver built, solved again and again from any start."""

from __future__ import annotations

import subprocess
import time
from typing import Callable

import casadi as ca
import numpy as np

from ..hints import Hint
from ..motion import Motion, SolverInfo
from ..problem import Problem
from ..sections import Diagnosis, Provenance
from ..transcription.guess import make_guess
from ..transcription.nlp import Transcription, transcribe
from . import direct as _direct
from .backends import SolverOptions, status_of
from .context import Iterate
from .provenance import provenance
from .result import to_motion



# IPOPT return statuses of a solve that never iterated (its iter_count is then uninitialized memory).
NOT_STARTED = {"Not_Enough_Degrees_Of_Freedom", "Invalid_Problem_Definition", "Invalid_Option",
               "Unrecoverable_Exception", "Insufficient_Memory"}



class _IterationTap(ca.Callback):
    """CasADi calls this at every iteration; it keeps the best iterate and streams progress."""

    def __init__(self, nx: int, ng: int, measure: Callable[[np.ndarray, np.ndarray], float],
                 on_iterate: Callable[[Iterate], object] | None):
        ca.Callback.__init__(self)
        self.nx, self.ng = nx, ng
        self.measure = measure
        self.on_iterate = on_iterate
        self.k = 0
        self.best: tuple[float, float, np.ndarray] | None = None
        self.stop = False
        self.construct("iterations", {})

    def get_n_in(self):
        return ca.nlpsol_n_out()

    def get_n_out(self):
        return 1

    def get_name_in(self, i):
        return ca.nlpsol_out(i)

    def get_name_out(self, i):
        return "ret"

    def get_sparsity_in(self, i):
        name = ca.nlpsol_out(i)
        if name == "f":
            return ca.Sparsity.scalar()
        if name in ("x", "lam_x"):
            return ca.Sparsity.dense(self.nx)
        if name in ("g", "lam_g"):
            return ca.Sparsity.dense(self.ng)
        return ca.Sparsity(0, 0)

    def eval(self, arg):
        x = np.asarray(arg[0]).ravel()
        f = float(arg[1])
        g = np.asarray(arg[2]).ravel()
        viol = self.measure(x, g)
        if self.best is None or (viol, f) < (self.best[0], self.best[1]):
            self.best = (viol, f, x.copy())
        if self.on_iterate is not None:
            if self.on_iterate(Iterate(self.k, f, viol)) is False:
                self.stop = True
        self.k += 1
        return [1 if self.stop else 0]



class CompiledProblem:
    """A transcription with its solver built: solve it again and again (warm starts, sweeps).

    ``keep_best``: watch every iteration so that a solve that fails returns the least-violating iterate
    it visited (what the CLI writes), at the price of a Python callback per iteration; without it a failed
    solve returns the solver's last iterate.
    ``lazy``: set the solver up on the first solve rather than here (its time then counts in that solve's
    ``build_s``), so that a solver only ever used with another ``max_iter`` is not set up twice.
    """

    def __init__(self, problem: Problem | Transcription, options: SolverOptions | None = None,
                 keep_best: bool = False, lazy: bool = False):
        t0 = time.perf_counter()
        self.options = options or SolverOptions()
        self.tr = problem if isinstance(problem, Transcription) else transcribe(problem, shared=self.options.shared)
        self.keep_best = keep_best
        nlp = self.tr.nlp()
        self._nlp = nlp
        self.parametric = "p" in nlp  # goal targets and weights are parameters (Transcription(parametric=True))
        if self.parametric:  # then g and the costs are evaluated at the transcription's current p_values
            from ..transcription.parametric import WithParameters

            self._g = WithParameters(ca.Function("g", [nlp["x"], nlp["p"]], [nlp["g"]]), self.tr)
        else:
            self._g = ca.Function("g", [nlp["x"]], [nlp["g"]])
        self._plugin, self._opts = self.options.plugin()
        self.stagewise = False  # derivatives assembled per stage (transcription.stagewise)?
        self._shared_step = False  # ... with the step h an input, shared by the grids of one solve?
        self.cache_hit: bool | None = None  # with SolverOptions(compile=True): was the library cached?
        self.library = None  # its path (stagewise: the stage Hessian's)
        if getattr(self.tr.model, "expand", False) and "expand" not in self._opts:
            # Models made of small SX stage functions (articulated figures) evaluate their derivatives
            # several times faster once CasADi expands the MX graph to SX (docs/decisions/014-solver-derivatives-and-compilation.md).
            self._opts["expand"] = True
            if self.tr.formulation.stagewise and self._plugin == "ipopt" and not {"jac_g", "hess_lag"} & set(self._opts):
                # ... but deriving the whole expanded graph is most of the build: the Newtonian rows are
                # differentiated once per stage instead. Compiled (compile=True, or "auto" on large NLPs:
                # SolverOptions.compiles) are only those two stage functions (codegen.compiled_function).
                compile_fn = self._stage_compiler() if self.options.compiles(self.tr.n) else None
                self._shared_step = self.tr.shared is not None and self.tr.shared.stages
                fns = self.tr.stagewise_derivatives(expand=True, compile_fn=compile_fn)
                if fns is not None:
                    # Not expanded: expanding these functions again is no faster, and an expanded oracle
                    # costs nlpsol its Lagrangian gradient; the MX oracle evaluates f and g about as fast.
                    self._opts.update(fns)
                    del self._opts["expand"]
                    self.stagewise = True
        self._solvers: dict[tuple[bool, int | None], ca.Function] = {}  # (with the tap, iteration limit)
        self._tap: _IterationTap | None = None
        # Equality-constrained convex QPs (the jet particle) skip IPOPT: one KKT factorization (solver/direct.py).
        self._direct = None
        if _direct.applies(self.options):
            self._direct = _direct.ParametricQP.recognize(nlp, self.tr.lbx, self.tr.ubx, self.tr.p_values) \
                if self.parametric else _direct.DirectQP.recognize(nlp, self.tr.lbx, self.tr.ubx, self._g)
        # name "fatrop" / "auto": Fatrop on the stage-ordered lifting where it applies (solver/fatrop.py).
        self.fatrop, self.solver_choice = None, None
        if self.options.name in ("fatrop", "auto") and self._direct is None and not self.parametric:
            from . import fatrop as _fatrop

            self.fatrop, self.solver_choice = _fatrop.choose(self.tr, self.options)
        self._chosen = self.solver_choice  # what was chosen at build; a solve's fallback note does not stick
        if self._direct is None and self.fatrop is None and not lazy:  # lazy: set up by the first solve
            self._solver_for(with_tap=keep_best)
        self.build_s = time.perf_counter() - t0

    def _stage_compiler(self):
        from . import codegen

        if not codegen.available():
            return None
        libs: list = []

        def compile_fn(f: ca.Function) -> ca.Function:
            try:
                fc, hit, lib = codegen.compiled_function(f)
            except (OSError, subprocess.CalledProcessError):
                if self.options.compile is True:
                    raise
                return f  # "auto" only speeds up: without a working compiler or cache the VM evaluates it
            libs.append((hit, lib))
            self.cache_hit = all(h for h, _ in libs)
            self.library = lib
            return fc

        return compile_fn

    def _expanded_size(self) -> int:
        """Estimated SX instructions of the expanded dynamics: stage residual size times stages."""
        try:
            return int(self.tr.model.residual(self.tr.h).n_instructions()) * max(self.tr.n - 2, 1)
        except NotImplementedError:
            return 0

    @property
    def problem(self) -> Problem:
        return self.tr.problem

    @property
    def nlp(self) -> dict:
        """The transcription's NLP (``Transcription.nlp()``: x, f, g, lbg, ubg, costs, row terms and times)."""
        return self._nlp

    @property
    def direct(self):
        """The direct KKT path (``solver.direct``) when the NLP is an equality-constrained convex QP, else None."""
        return self._direct

    def constraints(self, x: np.ndarray) -> np.ndarray:
        """g(x), the NLP's constraint rows at ``x`` (a parametric NLP at the transcription's p_values)."""
        return np.asarray(self._g(x)).ravel()

    @property
    def best_iterate(self) -> np.ndarray | None:
        """The least-violating iterate the running (or last) solve has visited so far, when the iteration
        tap watches it (``keep_best`` or an ``on_iterate``), else None."""
        tap = self._tap
        return None if tap is None or tap.best is None else tap.best[2]

    @property
    def bounds(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(lbx, ubx, lbg, ubg) of the last solve (a solve may override them), else the NLP's own."""
        return self.current_bounds()

    def solver_variant(self, with_tap: bool, max_iter: int | None = None, extra: dict | None = None) -> ca.Function:
        """The CasADi solver of this NLP, built once per (iteration tap, ``max_iter``, ``extra`` options)."""
        return self._solver_for(with_tap, max_iter, extra)

    def _solver_for(self, with_tap: bool, max_iter: int | None = None, extra: dict | None = None):
        """The solver with or without the iteration tap, each built once, on first use; with ``max_iter``
        (other than the options'), a variant with that iteration limit, also built once: it shares the
        derivative functions, so it costs only CasADi's solver set-up;
        likewise with ``extra`` plugin options (a warm start's)."""
        limit = None if max_iter is None or max_iter == self.options.max_iter else int(max_iter)
        key = (with_tap, limit) if not extra else (with_tap, limit, tuple(sorted(extra.items())))
        if key not in self._solvers:
            nlp = self._nlp
            opts = dict(self._opts, **(extra or {}))
            if limit is not None:
                opts["ipopt.max_iter" if self._plugin == "ipopt" else "max_iter"] = limit
            if with_tap:
                if self._tap is None:
                    self._tap = _IterationTap(self.tr.nw, len(nlp["lbg"]), self.violation, None)
                opts["iteration_callback"] = self._tap
            prob = {"x": nlp["x"], "f": nlp["f"], "g": nlp["g"]}
            if self.parametric:
                prob["p"] = nlp["p"]
            self._solvers[key] = self._nlpsol(prob, opts)
        return self._solvers[key]

    def _nlpsol(self, prob: dict, opts: dict) -> ca.Function:
        if self.options.compile is True and not self.stagewise and not self.parametric:
            from . import codegen

            if codegen.available():
                if "expand" not in self.options.options and opts.get("expand"):
                    # Compiled, the MX graph of mapped stage functions becomes loops over small C functions
                    # (gcc takes seconds), the expanded SX graph one long straight line (gcc takes minutes on
                    # large NLPs). The expanded code evaluates faster, so small NLPs keep it.
                    opts = dict(opts, expand=self._expanded_size() <= codegen.EXPAND_MAX_INSTRUCTIONS)
                solver, self.cache_hit, self.library = codegen.compiled_solver("spacetime", self._plugin, prob, opts)
                return solver
        return ca.nlpsol("spacetime", self._plugin, prob, opts)

    def solve(self, x0: np.ndarray | None = None, on_iterate: Callable[[Iterate], object] | None = None, *,
              init=None, lbx: np.ndarray | None = None, ubx: np.ndarray | None = None,
              lbg: np.ndarray | None = None, ubg: np.ndarray | None = None, max_iter: int | None = None,
              lam_x0: np.ndarray | None = None, lam_g0: np.ndarray | None = None,
              warm_options: dict | None = None) -> Motion:
        """Solve from ``x0`` (else from ``init``, see ``transcription.guess.make_guess``; the default initial
        guess when both are None) and return the Motion.

        ``on_iterate`` receives an ``Iterate`` per solver iteration; returning ``False`` stops the solve.
        ``lbx``/``ubx``/``lbg``/``ubg`` override the bounds for this solve (adaptive refinement fixes
        coefficients this way); ``max_iter`` overrides the iteration limit for this solve (IPOPT, SQP;
        Fatrop keeps the options' limit); ``lam_x0``/``lam_g0`` start the multipliers (IPOPT, with
        ``warm_options`` such as ``{"ipopt.warm_start_init_point": "yes"}``, passed to a solver variant built
        once for them). A parametric NLP is solved at ``self.tr.p_values``. A solve that does not reach an optimum is returned flagged, with
        a diagnosis in ``motion.diagnosis``, ``hints`` and ``hint`` (and, with ``keep_best``, as its least-violating iterate).
        The raw solution stays in ``self.last``. An equality-constrained convex QP without bounds is solved
        by one KKT factorization instead (``solver.direct``, ``motion.solver.name == "kkt"``; the start
        does not matter there); when that path cannot vouch for its answer the named solver runs.
        An ``on_iterate`` with an ``on_solve`` attribute has it called with this CompiledProblem first (a
        progress display names each solve of a strategy: its grid, basis and solver).
        """
        if getattr(on_iterate, "on_solve", None) is not None:
            on_iterate.on_solve(self)
        nlp = self._nlp
        lbx = self.tr.lbx if lbx is None else lbx
        ubx = self.tr.ubx if ubx is None else ubx
        lbg = nlp["lbg"] if lbg is None else lbg
        ubg = nlp["ubg"] if ubg is None else ubg
        self._bounds = (lbx, ubx, lbg, ubg)
        if self._direct is not None:
            if x0 is None and init is not None:
                make_guess(self.tr, init)  # the optimum does not depend on it, but a bad init is still an error
            m = self._solve_direct(on_iterate)
            if m is not None:
                return m
        if x0 is None:
            x0 = make_guess(self.tr, init)
        x0 = np.clip(np.asarray(x0, float), lbx, ubx)
        with_tap = self.keep_best or on_iterate is not None
        self.solver_choice = self._chosen
        if self.fatrop is not None:  # (no iteration callback in Fatrop: on_iterate hears the end only)
            from . import fatrop as _fatrop

            m, err = _fatrop.solve_motion(self, self.fatrop, x0, self._bounds)
            if m is not None and (m.ok or self.options.name == "fatrop"):
                if on_iterate is not None:
                    on_iterate(Iterate(m.solver.iterations, m.objective, m.max_violation))
                return m
            self.solver_choice = f"ipopt: Fatrop failed ({err or m.status}), IPOPT from the same start"
        t_b = time.perf_counter()
        solver = self._solver_for(with_tap, max_iter, warm_options)
        late_build = time.perf_counter() - t_b
        tap = self._tap if with_tap else None
        if tap is not None:
            tap.k, tap.best, tap.stop, tap.on_iterate = 0, None, False, on_iterate
        t0 = time.perf_counter()
        lam_g = lam_x = g = None
        try:
            args = {}
            if self.parametric:
                args["p"] = self.tr.p_values
            if lam_x0 is not None:
                args["lam_x0"] = lam_x0
            if lam_g0 is not None:
                args["lam_g0"] = lam_g0
            sol = solver(x0=x0, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg, **args)
            stats = solver.stats()
            x = np.asarray(sol["x"]).ravel()
            g = np.asarray(sol["g"]).ravel()  # the solver's own g(x): no second evaluation
            lam_g, lam_x = np.asarray(sol["lam_g"]).ravel(), np.asarray(sol["lam_x"]).ravel()
        except RuntimeError as exc:  # a solver that throws still leaves its best iterate behind
            stats = {"return_status": f"error: {exc}", "success": False, "iter_count": tap.k if tap else 0}
            x = tap.best[2] if tap is not None and tap.best else np.asarray(x0, float)
        wall = time.perf_counter() - t0
        if g is None or g.shape != lbg.shape:
            g = np.asarray(self._g(x)).ravel()
        violation = self.violation(x, g)
        status = status_of(stats, violation, self.options.constr_tol)
        if status != "optimal" and tap is not None and tap.best is not None and tap.best[0] < violation:
            x = tap.best[2]
            g = np.asarray(self._g(x)).ravel()
        iters = int(stats.get("iter_count", tap.k if tap else 0))
        limit = max_iter if max_iter is not None else self.options.max_iter
        if not 0 <= iters <= limit or str(stats.get("return_status")) in NOT_STARTED:
            iters = tap.k if tap is not None else 0  # IPOPT that stops before iterating leaves iter_count unset
        info = SolverInfo("sqp" if self.options.name == "sqp" else "ipopt", iters, wall, self.build_s + late_build,
                          str(stats.get("return_status", "")))
        return self.finish(x, g, status, stats, lam_g, lam_x, info)

    def finish(self, x: np.ndarray, g: np.ndarray, status: str, stats: dict, lam_g, lam_x,
               info: SolverInfo) -> Motion:
        """What every solver path ends with: keep the raw solution in ``self.last``, build the Motion, say
        which solver was chosen and, when it is not optimal, why (``diagnosis``, ``hint``)."""
        self.last = {"x": x, "lam_g": lam_g, "lam_x": lam_x, "stats": stats}
        m = self.motion(x, status, info, g)
        m.provenance = Provenance.of(provenance())
        m.formulation = self.formulation(info.name)  # (with ``solver_choice``)
        if status != "optimal":
            from .diagnosis import diagnose

            diag = diagnose(self.tr, self._nlp, self.current_bounds(), x, g, m, stats)
            m.diagnosis = Diagnosis(diag["return_status"], diag["restoration_failed"], diag["violated"],
                                    diag["active"])
            m.hints = [Hint.from_dict(h) for h in diag["hints"]]
            m.hint = diag["hint"]
        return m

    def formulation(self, solver: str) -> dict:
        """Every choice this build made on its own that shapes the numbers (docs/motion-format.md,
        "formulation"): the solver that ran (``solver``: ipopt, sqp, kkt, fatrop) and its linear solver, the
        plugin options that are not printing, how the derivatives are assembled, which dynamics formulation
        the rows hold and which one their stage derivatives differentiate, the bases and whether the rows
        are weak."""
        tr, opts = self.tr, self._opts
        if solver == "ipopt":
            linear = str(opts.get("ipopt.linear_solver", "mumps"))
        elif solver == "sqp":
            linear = str(opts.get("qpsol", "qrqp"))
        elif solver == "kkt":  # banded LU (LAPACK gbtrf) up to direct.BAND_MAX, else SuperLU
            factor = getattr(self._direct, "_factor", None)
            linear = "superlu" if getattr(factor, "_splu", None) is not None else "lapack gbtrf"
        else:
            linear = solver
        shown = {k: v for k, v in opts.items()
                 if isinstance(v, (bool, int, float, str)) and "print" not in k and k not in ("ipopt.sb",)}
        if solver == "kkt":
            shown = {}
        elif solver == "fatrop":
            shown = {**{"fatrop." + k: v for k, v in self.options.fatrop.options.items()},
                     **{k: v for k, v in self.options.options.items() if k.startswith("fatrop.")}}
        out: dict = {
            "solver": solver,
            "solver_choice": self.solver_choice,
            "linear_solver": linear,
            "solver_options": dict(sorted(shown.items())),
            "derivatives": "stagewise" if self.stagewise else "casadi",
            "expand": bool(opts.get("expand", False)),
            "compiled": self.library is not None,
            "basis": {"q": tr.problem.basis.describe(), "forces": tr.problem.force_basis.describe()},
            "weak_rows": not tr.basis_q.is_identity,
            "weak_newton": not (tr.basis_u.is_identity or tr.basis_u.is_derived),
            "transcription": tr.formulation.describe(),  # spacetime.formulation, resolved for this problem
        }
        if out["weak_newton"]:
            finest = tr.weak_newton_finest and tr.basis_u.basis.type == "wavelet"
            out["weak_newton_test"] = "finest B-splines" if finest else "force basis"
        ch = tr.problem.character
        if hasattr(ch, "dynamics") or hasattr(ch, "discretization"):  # articulated figures
            rows = getattr(ch, "dynamics", "lagrange")
            out["dynamics"] = {"rows": rows, "derivatives": getattr(tr.model, "derivative_dynamics", rows)
                               if self.stagewise else rows}
            out["discretization"] = getattr(ch, "discretization", "central")
            if self.stagewise:
                out["stage_step"] = ("per-interval steps" if not tr.uniform else
                                     "input (shared by the solve's grids)" if self._shared_step else "numeric")
        return out

    def _solve_direct(self, on_iterate) -> Motion | None:
        """The direct KKT path (``solver.direct``); None when it does not apply to these bounds or cannot
        vouch for its answer, and the named solver takes over."""
        t0 = time.perf_counter()
        if self.parametric:
            try:
                self._direct.set_p(self.tr.p_values)
            except ValueError:  # (weights that leave the QP nonconvex: the named solver decides)
                return None
        sol = self._direct.solve(*self._bounds, tol=self.options.tol, constr_tol=self.options.constr_tol)
        wall = time.perf_counter() - t0
        if sol is None:
            return None
        x, lam_g, g, note = sol
        violation = self.violation(x, g)
        stats = {"return_status": _direct.STATUS, "success": True, "iter_count": 1}
        m = self.finish(x, g, status_of(stats, violation, self.options.constr_tol), stats, lam_g, np.zeros_like(x),
                        SolverInfo("kkt", 1, wall, self.build_s, note))
        if on_iterate is not None:
            on_iterate(Iterate(1, m.objective, violation))
        return m

    def current_bounds(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(lbx, ubx, lbg, ubg) of the last solve (a solve may override them), else the NLP's own."""
        return getattr(self, "_bounds", (self.tr.lbx, self.tr.ubx, self._nlp["lbg"], self._nlp["ubg"]))

    def violation(self, x: np.ndarray, g: np.ndarray) -> float:
        """Largest violation of the NLP as posed (scaled rows): what the best iterate is chosen by."""
        lbx, ubx, lbg, ubg = self.current_bounds()
        v = 0.0
        if len(g):
            v = max(v, float(np.max(np.maximum(lbg - g, g - ubg), initial=0.0)))
        v = max(v, float(np.max(np.maximum(lbx - x, x - ubx), initial=0.0)))
        return v

    def motion(self, x: np.ndarray, status: str, info: SolverInfo, g: np.ndarray | None = None) -> Motion:
        """Turn a vector of unknowns into a Motion with its report (``result.to_motion``)."""
        if g is None:
            g = self.constraints(x)
        return to_motion(self.tr, self._nlp, x, g, status, info, getattr(self, "_bounds", None))
