"""Interactive editing of a solved motion: move a goal, the motion re-solves warm (Cohen 1992).

    ed = spacetime.Editor("examples/cartpole.toml")    # solves once, keeps the solver built
    m = ed.set("upright", value=[1.01, 3.14159])       # a parameter update and a warm re-solve
    ed.window(0.5, 1.5)                                # re-solves touch only 0.5 s <= t <= 1.5 s
    ed.save("edited.toml")                             # the edited scene

One NLP is built with the goal targets and term weights as parameters (``Transcription(parametric=True)``,
its ``p``), so a new value or weight is a new ``p`` and a warm solve: IPOPT starts from the current motion
and its multipliers (``warm_start_init_point`` with ``lam_x0``, ``lam_g0``, a small ``mu_init``); an
equality-constrained convex QP (the jet particle) is one KKT solve with the factorization kept
(``solver.direct.ParametricQP``; in a window, of the window's unknowns, the others eliminated). A change
that alters the NLP's structure rebuilds it (``stats["rebuilds"]``): ``at``/``during`` (the goal moves to
other samples), or a hard goal made soft or a soft one hard (``weight``). After a rebuild the solve starts
from the current motion, the multipliers carried over row by row where a row (term, sample) survives.
A preview grid (``preview_samples``) is a second such NLP of the same problem on fewer, equal steps,
formulated as the full grid is.
"""

from __future__ import annotations

import copy
import dataclasses
import functools
import os
import time
from pathlib import Path
from typing import Any

import numpy as np

from .errors import SceneError
from .motion import Motion
from .problem import Problem, validate_term
from .terms.base import Goal, Term

#: IPOPT options of a warm re-solve: start from the given primal and dual point, barely pushed off the
#: bounds, with a small barrier parameter (the start is near an optimum).
WARM_OPTIONS = {
    "ipopt.warm_start_init_point": "yes",
    "ipopt.mu_init": 1e-6,
    "ipopt.warm_start_bound_push": 1e-9,
    "ipopt.warm_start_bound_frac": 1e-9,
    "ipopt.warm_start_slack_bound_push": 1e-9,
    "ipopt.warm_start_slack_bound_frac": 1e-9,
    "ipopt.warm_start_mult_bound_push": 1e-9,
}
#: ... of a full-grid re-solve started from the preview's change (``settle``): that start is off by a whole
#: drag, not by one small move, and a barrier start of 1e-3 with the point and its multipliers pushed 1e-3
#: into the bounds lets the first steps change the active set (luxo-jump: about 30 iterations a settle
#: against 42-103 with ``WARM_OPTIONS``; docs/performance.md, "Editing").
SETTLE_OPTIONS = {
    **WARM_OPTIONS,
    "ipopt.mu_init": 1e-3,
    "ipopt.warm_start_bound_push": 1e-3,
    "ipopt.warm_start_bound_frac": 1e-3,
    "ipopt.warm_start_slack_bound_push": 1e-3,
    "ipopt.warm_start_slack_bound_frac": 1e-3,
    "ipopt.warm_start_mult_bound_push": 1e-3,
}
FIELDS = ("value", "at", "during", "weight")


@functools.lru_cache(maxsize=None)
def _fields(cls: type) -> dict[str, Any]:
    from .io.scene import _term_fields

    return _term_fields(cls)


class Editor:
    """A scene (a path, a ``Scene`` or a ``Problem``) solved once with its default strategy and kept with
    its solver built, to be edited goal by goal.

    ``set(name, value=, at=, during=, weight=)`` changes one goal (or an objective's weight) and re-solves
    warm, returning the new Motion (``status == "optimal"``, or not, with the solver's ``diagnosis`` and
    ``hint``); the warm start is always the last optimal motion with its multipliers. ``window(t0, t1)``
    holds every unknown outside [t0, t1] fixed (bounds lbx = ubx at their current values, so the NLP keeps
    its structure; the states at the window's boundary are held with them), ``window(None)`` lifts it.
    ``motion`` is the current motion, ``scene`` the edited scene as a raw table (None for a ``Problem``),
    ``save(path)`` writes it as TOML, ``stats`` counts solves, parameter updates and rebuilds.

    ``preview_samples=N`` adds a preview grid: the same problem on N equal steps, a second parametric NLP
    edited with the first. ``set(..., preview=True)`` solves only the preview (``preview_motion``; fast,
    for a drag) and ``settle()`` then solves the full grid warm from it; a plain ``set`` does both.
    """

    def __init__(self, scene: str | Path | Problem | Any, *, solve_first: bool = True,
                 preview_samples: int | None = None):
        from .io.scene import Scene, load_scene
        from .solver.backends import SolverOptions
        from .run import run_scene
        from .solver.solve import solve

        t0 = time.perf_counter()
        if isinstance(scene, (str, Path)):
            scene = load_scene(scene)
        if isinstance(scene, Scene):
            self._raw: dict | None = copy.deepcopy(scene.raw)
            self._dir = Path(scene.path).resolve().parent if scene.path is not None else Path.cwd()
            problem, opts, strategy = scene.problem, scene.solver, dict(scene.strategy)
        elif isinstance(scene, Problem):
            self._raw, self._dir = None, Path.cwd()
            problem, opts, strategy = scene, SolverOptions(), {}
        else:
            raise SceneError("(scene)", "a scene file path, a Scene or a Problem", type(scene).__name__)
        self._problem = problem
        # (IPOPT, for its warm starts; ``compile`` as the scene says: the stage functions of the stage-wise
        # derivatives, the only code a parametric NLP compiles, are those the scene's own solve compiled)
        self._options = dataclasses.replace(opts, name="ipopt", verbose=False)
        self.stats: dict[str, Any] = {"solves": 0, "parameter_updates": 0, "rebuilds": 0, "builds": 0,
                                      "last_iterations": None, "last_solve_s": None}
        first = None
        if solve_first:  # the scene's own solve (``run_scene``), the start of the editable one
            first = run_scene(scene, keep_best=False) if isinstance(scene, Scene) else solve(problem, opts, **strategy)
            if first.error_control is not None and first.error_control.grid["refine"] and not problem.switches:
                # the editable NLP is posed on the grid error control chose (its edits are solved as posed)
                from .problem import Refine

                problem = problem.replaced(refine=tuple(Refine(r["during"][0], r["during"][1], r["factor"])
                                                        for r in first.error_control.grid["refine"]))
                self._problem = problem
        self._build()
        x0 = None if first is None else self._pack(first)
        self._x = self._lam_x = self._lam_g = None
        self._window: tuple[float, float] | None = None
        self._preview: Editor | None = None
        self._preview_ref: np.ndarray | None = None
        self._stale = False
        self.motion: Motion = self._solve(x0, warm=False)
        self.preview_motion: Motion | None = None
        self.stats["first_solve"] = None if first is None else {"status": first.status, "objective": first.objective}
        if preview_samples is not None:
            self._make_preview(preview_samples)
        self.stats["setup_s"] = time.perf_counter() - t0

    def _make_preview(self, samples: int) -> None:
        """The preview grid: the same problem on ``samples`` equal steps (``Problem.with_samples``) with the
        full grid's resolved formulation, its own parametric NLP, solved once: ``spacetime.solve`` with its
        default strategy from the current motion resampled onto it, then the parametric NLP from that
        optimum (for its multipliers)."""
        from .solver.solve import solve

        if isinstance(samples, bool) or not isinstance(samples, (int, np.integer)) or samples < 3:
            raise SceneError("preview_samples", "a whole number of samples, at least 3, or None", samples)
        sub = Editor.__new__(Editor)
        sub._raw, sub._dir, sub._options = None, self._dir, self._options
        # formulated as the full grid is (its resolved choices, not the preview grid's own "auto" ones: on
        # luxo-jump the linear friction rows of its fine steps, no dependent sticking rows)
        sub._problem = self._problem.with_samples(int(samples)).replaced(formulation=self._cp.tr.formulation)
        sub.stats = {"solves": 0, "parameter_updates": 0, "rebuilds": 0, "builds": 0,
                     "last_iterations": None, "last_solve_s": None}
        sub._build()
        sub._x = sub._lam_x = sub._lam_g = None
        sub._window, sub._preview, sub._preview_ref, sub._stale = None, None, None, False
        sub.preview_motion = None
        first = solve(sub._problem, self._options, init=self.motion, tolerance=False)
        sub.motion = sub._solve(sub._pack(first), warm=False)
        self._preview, self.preview_motion = sub, sub.motion
        self._cp.solver_variant(False, None, self._settle_warm)  # (the settle's, built now)
        self._preview_ref = None if sub._x is None else sub._x.copy()

    # -- the built NLP ---------------------------------------------------------------------------------
    def _build(self) -> None:
        from .solver.solve import CompiledProblem
        from .transcription.nlp import Transcription

        import casadi as ca

        self._cp = cp = CompiledProblem(Transcription(self._problem, parametric=True), self._options)
        self._slices = cp.tr.param_slices
        nlp = cp.tr.nlp()
        self._warm = dict(WARM_OPTIONS)
        if ca.is_linear(nlp["g"], nlp["x"]) and ca.is_quadratic(nlp["f"], nlp["x"]):
            # (a QP, the jet particle's: IPOPT evaluates its derivatives once per solve)
            self._warm.update({"ipopt.hessian_constant": "yes", "ipopt.jac_c_constant": "yes",
                               "ipopt.jac_d_constant": "yes"})
        self._settle_warm = {**self._warm, **SETTLE_OPTIONS}
        cp.solver_variant(False, None, self._warm)  # built now, not on the first edit
        if getattr(self, "_preview", None) is not None:  # (a rebuild of an editor with a preview grid)
            cp.solver_variant(False, None, self._settle_warm)
        self.stats["builds"] += 1

    def _pack(self, m: Motion) -> np.ndarray:
        tr = self._cp.tr
        U = np.hstack([m.forces[name][1:-1] for name in tr._channel_cols]) if tr.nu else np.zeros((tr.n - 2, 0))
        from .transcription.guess import motion_switches

        extra = {"switches": motion_switches(tr, m)} if tr.switching else {}
        return tr.pack(np.asarray(m.q, float), U, m.free_duration, **extra)

    def _bounds(self) -> tuple[np.ndarray, np.ndarray]:
        tr = self._cp.tr
        lbx, ubx = tr.lbx.copy(), tr.ubx.copy()
        if self._window is not None and self._x is not None:
            held = getattr(self, "_outside", None)  # (the window, its NLP, the unknowns outside it)
            if held is None or held[0] != self._window or held[1] is not tr:
                t0, t1 = self._window
                t = tr.times[tr.x_stage]
                eps = 1e-9 * max(tr.problem.duration, 1.0)
                held = self._outside = (self._window, tr, (t < t0 - eps) | (t > t1 + eps))
            out = held[2]
            lbx[out] = ubx[out] = self._x[out]
        return lbx, ubx

    def _solve(self, x0: np.ndarray | None, warm: bool, on_iterate=None, options: dict | None = None) -> Motion:
        cp = self._cp
        lbx, ubx = self._bounds()
        kw: dict[str, Any] = {"on_iterate": on_iterate} if on_iterate is not None else {}
        if warm and self._lam_g is not None:
            kw |= {"lam_x0": self._lam_x, "lam_g0": self._lam_g, "warm_options": options or self._warm}
        t0 = time.perf_counter()
        m = cp.solve(x0=x0, lbx=lbx, ubx=ubx, **kw)
        fixed = lbx == ubx
        x = np.asarray(cp.last["x"], float)
        if self._window is not None and not np.array_equal(x[fixed], lbx[fixed]):
            # IPOPT returns fixed unknowns up to ~1e-9 off (its bound relaxation): put them back, so the
            # motion outside the window is the one held, and judge the result as it is then
            from .solver.backends import status_of

            x = x.copy()
            x[fixed] = lbx[fixed]
            g = cp.constraints(x)
            last = cp.last
            status = status_of(last["stats"], cp.violation(x, g), cp.options.constr_tol)
            m = cp.finish(x, g, status, last["stats"], last["lam_g"], last["lam_x"], m.solver)
        self.stats["last_solve_s"] = time.perf_counter() - t0
        self.stats["solves"] += 1
        self.stats["last_iterations"] = m.solver.iterations
        if m.status == "optimal":
            last = cp.last
            self._x = np.asarray(last["x"], float).copy()
            self._lam_x = None if last["lam_x"] is None else np.asarray(last["lam_x"], float).copy()
            self._lam_g = None if last["lam_g"] is None else np.asarray(last["lam_g"], float).copy()
        if self._raw is not None:
            m.scene = copy.deepcopy(self._raw)
        return m

    # -- editing ---------------------------------------------------------------------------------------
    def _find(self, name: str) -> tuple[str, int, Term]:
        for section, terms in (("constraint", self._problem.goals), ("objective", self._problem.costs)):
            for i, t in enumerate(terms):
                if t.name == name:
                    return section, i, t
        names = ", ".join(repr(t.name) for t in self._problem.terms)
        raise SceneError(f"goal {name!r}", f"the name of one of the scene's goals or objectives ({names})", name)

    def set(self, name: str, *, on_iterate=None, preview: bool = False, **fields: Any) -> Motion:
        """Change goal (or objective) ``name``: ``value`` (its target), ``at`` (a time in seconds, "start",
        "end") or ``during`` ([t0, t1], or several phases), ``weight`` (a soft goal's or an objective's; on a
        hard goal it makes the goal soft). Re-solves warm and returns the new motion (also ``motion``).
        ``value`` and the weight of a soft goal or an objective are parameter updates (no rebuild); ``at``,
        ``during``, and a weight that makes a goal soft, rebuild the NLP (``stats["rebuilds"]``). Raises
        SceneError naming the goal and the field for an unknown name or field or a bad value.
        ``on_iterate`` (optional) hears every solver iteration (``solver.solve.Iterate``; the QP's KKT path:
        one, at the end); returning ``False`` stops the re-solve, which then returns a motion that is not
        optimal and does not become the next warm start.

        With a preview grid (``Editor(..., preview_samples=N)``) the edit is made on both NLPs and the
        preview is solved first, warm (``preview_motion``); ``preview=True`` stops there and returns the
        preview motion (``motion`` stays the last full-resolution one, ``stale`` is then True, until
        ``settle()``); otherwise the full-resolution NLP is solved next, warm from the preview (``settle``)."""
        if preview and self._preview is None:
            raise SceneError("preview", "an editor made with a preview grid (Editor(scene, preview_samples=N))", True)
        if self._preview is not None:
            self._preview._apply(name, fields)
        self._apply(name, fields)
        if self._preview is not None:
            self._stale = True
            pv = self._preview
            self._active_cp = pv._cp
            m = pv._solve(pv._x, warm=True, on_iterate=on_iterate)
            pv.motion = m
            if self._raw is not None:
                m.scene = copy.deepcopy(self._raw)
            self.preview_motion = m
            self.stats["preview_solves"] = self.stats.get("preview_solves", 0) + 1
            if preview:
                return m
        return self._solve_full(on_iterate)

    @property
    def stale(self) -> bool:
        """Whether edits were solved on the preview grid only (``set(..., preview=True)``): ``motion`` is then
        the last full-resolution motion, not yet the edited scene's; ``settle()`` solves it."""
        return self._stale

    def settle(self, on_iterate=None) -> Motion:
        """The full-resolution re-solve of the edits solved so far on the preview grid only, warm: primal
        start the last full-resolution optimum plus the preview's change since it (interpolated in time
        onto the full grid), multipliers the last optimum's, IPOPT's options ``SETTLE_OPTIONS``. Returns
        ``motion`` (unchanged when not ``stale``)."""
        if not self._stale:
            return self.motion
        return self._solve_full(on_iterate)

    def _solve_full(self, on_iterate=None, warm: bool = True) -> Motion:
        self._active_cp = self._cp
        x0 = self._start()
        moved = x0 is not None and self._x is not None and x0 is not self._x  # (by the preview's change)
        m = self._solve(x0, warm=warm, on_iterate=on_iterate, options=self._settle_warm if moved else None)
        self.motion = m
        if m.status == "optimal":
            self._stale = False
            pv = self._preview
            self._preview_ref = None if pv is None or pv._x is None else pv._x.copy()
        return m

    def _start(self) -> np.ndarray | None:
        """The full-resolution start: the last optimum, shifted by the preview's change since it."""
        x, pv, ref = self._x, self._preview, self._preview_ref
        if pv is None or x is None or pv._x is None or ref is None or len(ref) != len(pv._x) \
                or np.array_equal(ref, pv._x):
            return x
        tp, tr = pv._cp.tr, self._cp.tr
        Q1, U1 = tp.values(pv._x)
        Q0, U0 = tp.values(ref)
        src, dst = tp.times / tp.times[-1], tr.times / tr.times[-1]
        Q, U = tr.values(x)
        Q = Q + np.column_stack([np.interp(dst, src, (Q1 - Q0)[:, j]) for j in range(tr.nq)])
        if tr.nu:
            dU = U1 - U0
            U = U + np.column_stack([np.interp(dst[1:-1], src[1:-1], dU[:, j]) for j in range(dU.shape[1])])
        extra = {"switches": tr.switches_of(x)} if tr.switching else {}
        return tr.pack(Q, U, tr.duration_of(x) if tr.free_time else None, **extra)

    def _apply(self, name: str, fields: dict[str, Any]) -> None:
        """Make the edit ``set`` describes on this editor's problem, NLP and scene table, without solving."""
        from .io.scene import _coerce

        section, i, term = self._find(name)
        key = f"goal {name!r}"
        for f in fields:
            if f not in FIELDS:
                raise SceneError(f"{key}.{f}", f"one of the fields {', '.join(FIELDS)}", fields[f])
        if "at" in fields and "during" in fields:
            raise SceneError(key, "either 'at' or 'during', not both", None)
        new, table = term, {}
        if "value" in fields:
            own = _fields(type(term))
            if "value" not in own:
                raise SceneError(f"{key}.value", f"a field the term has (a {term.kind!r} term has no value; "
                                 f"its fields: {', '.join([*own, 'at', 'during', 'weight'])})", fields["value"])
            v = _coerce(fields["value"], own["value"], f"{key}.value")
            new = dataclasses.replace(new, value=v)
            table["value"] = list(v) if isinstance(v, tuple) else v
        if "at" in fields:
            at = fields["at"]
            if isinstance(at, str) and at not in ("start", "end"):
                raise SceneError(f"{key}.at", "a time in seconds or 'start' / 'end'", at)
            if not isinstance(at, str) and (isinstance(at, bool) or not isinstance(at, (int, float))):
                raise SceneError(f"{key}.at", "a time in seconds or 'start' / 'end'", at)
            new = new.at(at if isinstance(at, str) else float(at))
            table["at"] = at if isinstance(at, str) else float(at)
        if "during" in fields:
            d = fields["during"]
            want = "an interval [t0, t1] in seconds, or several: [[t0, t1], [t2, t3], ...]"
            try:
                if len(d) and all(isinstance(x, (list, tuple)) for x in d):
                    ivs = [tuple(float(y) for y in x) for x in d]
                    if any(len(x) != 2 for x in ivs):
                        raise ValueError
                    new, table["during"] = new.during_phases(*ivs), [list(x) for x in ivs]
                else:
                    a, b = (float(y) for y in d)
                    new, table["during"] = new.during(a, b), [a, b]
            except (TypeError, ValueError):
                raise SceneError(f"{key}.during", want, d) from None
        if "weight" in fields:
            w = fields["weight"]
            if isinstance(w, bool) or not isinstance(w, (int, float)) or not np.isfinite(w):
                raise SceneError(f"{key}.weight", "a positive number", w)
            new = new.soft(float(w)) if isinstance(new, Goal) else new.weighted(float(w))
            table["weight"] = float(w)
        validate_term(self._problem.character, self._problem.duration, new, key)

        # Parameter update, or a new structure?
        rebuild = new.when != term.when or (isinstance(term, Goal) and term.is_soft != new.is_soft)
        updates: list[tuple[slice, np.ndarray]] = []
        if not rebuild:
            for f in ("value", "weight"):
                if f in fields:
                    s = self._slices.get((name, f))
                    v = np.atleast_1d(np.asarray(getattr(new, f), float)).ravel()
                    if s is None:  # (a term kind whose numbers the transcription does not parametrize)
                        rebuild = True
                    elif s.stop - s.start != len(v):
                        raise SceneError(f"{key}.{f}", f"{s.stop - s.start} numbers", v.tolist())
                    else:
                        updates.append((s, v))
        terms = list(self._problem.goals if section == "constraint" else self._problem.costs)
        terms[i] = new
        problem = self._problem.replaced(**{"goals" if section == "constraint" else "costs": terms})
        if rebuild:
            old_cp, old = self._cp, self._problem
            self._problem = problem
            try:
                self._build()
            except SceneError as exc:  # (e.g. a pose's value checked by the transcription)
                self._problem, self._cp = old, old_cp
                raise SceneError(f"{key}.{exc.key.rsplit('.', 1)[-1]}", exc.expected, exc.got) from None
            self._carry_multipliers(old_cp)
            self.stats["rebuilds"] += 1
        else:
            self._problem = problem
            self._cp.tr.problem = problem
            for s, v in updates:
                self._cp.tr.p_values[s] = v
            self.stats["parameter_updates"] += 1
        if self._raw is not None:
            entry = self._raw.setdefault(section, [])[i]
            if "at" in table:
                entry.pop("during", None)
            if "during" in table:
                entry.pop("at", None)
            entry.update(table)

    def _carry_multipliers(self, old_cp) -> None:
        """After a rebuild: the multipliers of the rows that survive it (same term, sample and ordinal)."""
        if self._lam_g is None:
            return
        old, new = old_cp.tr.nlp(), self._cp.tr.nlp()

        def keys(nlp):
            seen: dict = {}
            out = []
            for term, st in zip(nlp["g_term"], nlp["g_stage"]):
                k = (str(term), int(st))
                seen[k] = seen.get(k, 0) + 1
                out.append((*k, seen[k]))
            return out

        lam = dict(zip(keys(old), self._lam_g))
        self._lam_g = np.array([lam.get(k, 0.0) for k in keys(new)], float)
        if self._x is not None and len(self._x) != self._cp.tr.nw:
            self._x = self._lam_x = self._lam_g = None

    def window(self, t0: float | None, t1: float | None = None) -> None:
        """Restrict later re-solves to t0 <= t <= t1 (seconds): the unknowns of samples outside it are held
        at their current values, bit for bit (bounds lbx = ubx; IPOPT returns such unknowns up to ~1e-9 off,
        from its bound relaxation, and the editor puts them back before judging the motion).
        ``window(None)`` lifts the restriction. A goal moved outside the window cannot be met there: the
        re-solve then reports it as violated. A preview grid gets the same window."""
        if self._preview is not None:
            self._preview.window(t0, t1)
        if t0 is None:
            self._window = None
            return
        T = self._problem.duration
        try:
            a, b = float(t0), float(T if t1 is None else t1)
        except (TypeError, ValueError):
            raise SceneError("window", "two times in seconds, t0 < t1, or None", (t0, t1)) from None
        if not (0.0 <= a < b <= T + 1e-12):
            raise SceneError("window", f"two times with 0 <= t0 < t1 <= {T:g} (the duration), or None", (t0, t1))
        self._window = (a, b)

    # -- reading and writing ---------------------------------------------------------------------------
    @property
    def problem(self) -> Problem:
        """The edited problem."""
        return self._problem

    @property
    def scene(self) -> dict | None:
        """The edited scene as a raw table (what the TOML file holds), None for an editor of a Problem."""
        return copy.deepcopy(self._raw) if self._raw is not None else None

    def save(self, path: str | Path) -> Path:
        """Write the edited scene as TOML (file paths in it, such as an MJCF model, re-pointed relative to
        the new file). Returns the path. An editor made from a Problem has no scene to save (SceneError)."""
        import tomli_w

        if self._raw is None:
            raise SceneError("(scene)", "an editor made from a scene (a file or a Scene) to save", "a Problem")
        path = Path(path)
        raw = self.scene
        where = path.resolve().parent

        def repoint(table: dict, key: str) -> None:
            v = table.get(key)
            if isinstance(v, str) and not (key == "init" and v in ("linear", "static")):
                table[key] = os.path.relpath((self._dir / v).resolve(), where)

        if isinstance(raw.get("character"), dict):
            repoint(raw["character"], "model")
        if isinstance(raw.get("solver"), dict):
            repoint(raw["solver"], "init")
        path.write_bytes(tomli_w.dumps(raw).encode())
        return path
