"""Solve a scene with overrides: ``run_scene(scene, overrides) -> Motion``, what ``spacetime solve``, ``view``,
``edit`` and the sweep all do to a scene.

``Overrides`` are the command line's choices over the scene's own (``--samples``, ``--solver``, ``--init``,
...); a bad one raises SceneError named by its flag. ``plan(scene, overrides)`` applies them (so a caller can
refuse a bad one before it prepares anything), ``run_scene`` solves the plan and records in the Motion the
scene it came from (``io.scene.attach_scene``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

from .errors import SceneError
from .motion import Motion

CONTINUATION = {"on": True, "off": False, "auto": "auto"}


@dataclass(frozen=True)
class Overrides:
    """What to change in a scene before solving it (None: the scene's own).

    ``samples``: that many equally spaced samples (at least 3; drops the scene's refined stretches);
    ``refine``: keep ``[time] refine`` (False: the base grid alone); ``solver``: ipopt, sqp, fatrop or auto;
    ``init``: ``"linear"``, ``"static"``, a previous motion.json (or its folder) of the scene's character;
    ``continuation``: ``"on"``, ``"off"`` or ``"auto"``; ``adaptive``: the wavelet basis' adaptive rounds;
    ``through``: also solve in a reduced basis first (``solver.through.THROUGH_TYPES``); ``warm``: a
    neighbouring solve's Motion to start from, on its own route (no coarse grids, no multistart, no
    reduced-basis route: what a sweep's warm start does); ``tolerance``: error control's local-error budget
    (a positive number, rad; False: the grid as posed, no error control; None: the scene's ``[time]
    tolerance``, else the default, ``solver.error_control.budget``).
    """

    samples: int | None = None
    refine: bool = True
    solver: str | None = None
    init: str | None = None
    continuation: str | None = None
    adaptive: bool | None = None
    through: str | None = None
    warm: Motion | None = None
    tolerance: float | bool | None = None


@dataclass
class Plan:
    """A scene with its overrides applied: the problem, the scene's table as it will be recorded (a dropped
    refinement or new sample count written in), the solver options, ``solve()``'s strategy keywords and
    the scene file (None: not recorded)."""

    problem: Any
    raw: dict
    solver: Any
    strategy: dict = field(default_factory=dict)
    scene_file: Path | None = None


def plan(scene: Any, overrides: Overrides | None = None) -> Plan:
    """Apply ``overrides`` to ``scene`` (a ``Scene``, or a scene file's path). Raises SceneError named by the
    override's flag (``--samples``, ``--solver``, ``--init``, ``--continuation``, ``--adaptive``, ``--through``,
    ``--tolerance``)."""
    from .io.scene import Scene, load_scene
    from .problem import check_fits
    from .solver import SolverOptions

    sc: Scene = load_scene(scene) if isinstance(scene, (str, Path)) else scene
    o = overrides or Overrides()
    problem, raw = sc.problem, sc.raw
    if o.samples is not None and (isinstance(o.samples, bool) or not isinstance(o.samples, int) or o.samples < 3):
        raise SceneError("--samples", "a whole number of samples, at least 3", o.samples)
    if o.samples is not None or not o.refine:  # both drop the refinement; motion.json's scene says so
        raw = {**raw, "time": {k: v for k, v in raw.get("time", {}).items() if k != "refine"}}
        problem = problem.replaced(refine=())
    if o.samples is not None:
        try:
            problem = problem.with_samples(o.samples)
            check_fits(problem)
        except SceneError as exc:
            raise _flag_error("--samples", exc, "time.samples") from None
        raw["time"]["samples"] = o.samples
    opts = sc.solver
    if o.solver is not None:
        try:
            opts = SolverOptions(**{**opts.__dict__, "name": o.solver})
        except SceneError as exc:
            raise _flag_error("--solver", exc, "solver.name") from None
    strategy = dict(sc.strategy)
    if o.init is not None:
        if o.init not in ("linear", "static"):
            _check_init(o.init, problem)
        strategy["init"] = o.init
    if o.continuation is not None:
        if o.continuation not in CONTINUATION:
            raise SceneError("--continuation", "on, off or auto", o.continuation)
        strategy["continuation"] = CONTINUATION[o.continuation]
    if o.adaptive is not None:
        if o.adaptive and problem.basis.type != "wavelet":
            raise SceneError("--adaptive", 'a scene whose [basis] type is "wavelet"', problem.basis.type)
        strategy["adaptive"] = o.adaptive
    if o.through is not None:
        from .solver.through import THROUGH_TYPES

        if o.through not in THROUGH_TYPES:
            raise SceneError("--through", " or ".join(THROUGH_TYPES), o.through)
        strategy["through"] = o.through
    if o.tolerance is not None:
        from .solver.error_control import check_applies, check_tolerance

        if o.tolerance is not False:
            try:
                check_applies(problem, check_tolerance(o.tolerance))
            except SceneError as exc:
                raise _flag_error("--tolerance", exc, "time.tolerance") from None
        strategy["tolerance"] = o.tolerance if o.tolerance is False else float(o.tolerance)
        raw = {**raw, "time": {**raw.get("time", {}), "tolerance": strategy["tolerance"]}}
    if o.warm is not None:
        strategy = {k: v for k, v in strategy.items() if k not in ("init", "multistart", "continuation", "through")}
        strategy.update(init=o.warm, continuation=False)
    return Plan(problem, raw, opts, strategy, None if sc.path is None else Path(sc.path))


def run_scene(scene: Any, overrides: Overrides | None = None, *, on_iterate: Callable | None = None,
              keep_best: bool = True) -> Motion:
    """Solve ``scene`` (a ``Scene``, a scene file's path, or a ``Plan``) with ``overrides`` and return the
    Motion, with the scene it came from recorded when it has a file. ``on_iterate``: the solver's progress
    hook (``spacetime.solve``); ``keep_best``: a failed solve returns its least-violating iterate."""
    from .io.scene import attach_scene
    from .solver import solve

    p = scene if isinstance(scene, Plan) else plan(scene, overrides)
    if isinstance(scene, Plan) and overrides is not None:
        raise TypeError("run_scene: a Plan has its overrides applied already")
    motion = solve(p.problem, p.solver, on_iterate=on_iterate, keep_best=keep_best, **p.strategy)
    if p.scene_file is not None:
        attach_scene(motion, p.raw, p.scene_file)
    return motion


def _flag_error(flag: str, exc: SceneError, scene_key: str) -> SceneError:
    """A scene key's error raised by an override, named by its flag (and the scene key it met when it is
    another one)."""
    key = flag if exc.key == scene_key else f"{flag} (with the scene's {exc.key})"
    return SceneError(key, exc.expected, exc.got)


def _check_init(init: str, problem) -> None:
    """An --init motion: readable, and of this scene's character (else SceneError naming --init)."""
    expected = "linear, static or a motion.json (or its folder) of this scene's character"
    if not Path(init).exists():
        raise SceneError("--init", expected, init)
    try:
        m = Motion.load(init)
    except (OSError, ValueError, KeyError) as exc:
        raise SceneError("--init", expected, f"{init}: not a readable motion ({exc})") from None
    dofs = list(problem.character.dof_names)
    if list(m.dofs) != dofs:
        raise SceneError("--init", f"a motion of DOFs {dofs}", f"{init}, a motion of {list(m.dofs)}")
