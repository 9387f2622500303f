"""Scene files (TOML) map one to one onto the Python API.

    [character]          type = "particle", mass, dim, gravity   (other types register themselves)
    [time]               duration (s) or duration = {min = .., max = .., guess = ..} (free), samples,
                         refine = [{during = [t0, t1], factor = k}] (finer stretches of the grid),
                         tolerance (error control: refine where MuJoCo's one-interval replays err, until
                         the local errors sum to at most this, rad; translations in m / figure length; by
                         default 0.05 on articulated figures; false: solve on the grid as posed)
    [basis]              type = "samples" | "bspline" | "wavelet", control_points, levels, coarse, phase_knots: the DOFs;
                         forces = "samples" | "derived" | {type = .., ...}: the force channels (the DOFs' own type
                         by name: the DOFs' basis, keys and all)
    [formulation]        the transcription's choices (``spacetime.formulation.Formulation``'s fields): weak_newton_finest,
                         redundant_sticking, linear_cone = true | false | "auto", ghost_rest, stagewise, ...
    [solver]             name ("ipopt" | "sqp" | "fatrop" | "auto"), max_iter, tol, constr_tol, options = {...}, direct = true,
                         continuation = true | false | "auto", init = "linear" | "static" | "path/motion.json",
                         adaptive = true (wavelet basis: coarse first, details where needed)
                         multistart = true | false | "auto" (articulated figures: also solve from the default guess, check on a finer grid)
                         through = "bspline" | "wavelet" (also solve in that basis first, then on the samples from it; the better kept)
    [[constraint]]       type = "position" | "velocity" | "force_bound" | "keep_out" | ...,
                         name, at = <time> | "start" | "end"  or  during = [t0, t1] (or phases [[t0, t1], ...])
                         (default: always),
                         weight = <w> makes it soft, then the term's own keys
    [[objective]]        type = "effort" | "smoothness" | ..., name, weight, during, the term's own keys
    [terrain]            type = "flat" | "slope" | "step", height, grade / angle, through, x, base, edge: the ground
                         that replaces an MJCF figure's floor (``spacetime.character.terrain``)

Every mistake is a SceneError naming the file, the key (``constraint[2].at``) and what was expected. This
module reads the sections; ``registry`` holds the character and term types by name and reads a term's
table, ``values`` the checks of single values. Both are re-exported here.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..basis import BASES, SAMPLES, Basis
from ..character.base import Character
from ..character.particle import Particle
from ..errors import SceneError
from ..formulation import Formulation
from ..problem import Problem, check_fits
from ..solver.backends import SOLVERS, SolverOptions
from .registry import (_CHARACTERS, _COSTS, _GOALS, CharacterFactory, _coerce, _term, _term_fields, kind_of,  # noqa: F401
                       register_character, register_cost, register_goal)
from .values import _array, _check_numbers, _number, _numbers, _only, _table


def _particle(table: dict, scene_dir: Path, key: str) -> Character:
    kw = {}
    if "mass" in table:
        kw["mass"] = _number(table["mass"], f"{key}.mass", "a positive mass in kg")
    if "dim" in table:
        kw["dim"] = table["dim"]
    if "gravity" in table:
        kw["gravity"] = _numbers(table["gravity"], f"{key}.gravity", "a list of numbers (m/s^2)")
    return Particle(**kw)


register_character("particle", _particle, {"type": "'particle'", "mass": "a positive mass in kg",
                                           "dim": "2 or 3", "gravity": "one number per axis (m/s^2)"})


@dataclass
class Scene:
    """A parsed scene: the problem, how to solve it, and the raw table it came from."""

    problem: Problem
    solver: SolverOptions
    path: Path | None = None
    raw: dict = field(default_factory=dict)
    strategy: dict = field(default_factory=dict)  # solve() keywords: continuation, init, adaptive, multistart, through


def attach_scene(motion, raw: dict, scene_file: str | Path) -> None:
    """Record in a solved Motion the scene it came from (the output contract): the scene's table, the scene
    file, and an MJCF model path relative to the scene file."""
    import os

    scene_file = Path(scene_file).resolve()
    motion.scene = raw
    motion.scene_file = str(scene_file)
    if motion.articulated is not None and motion.articulated.model is not None:
        motion.articulated.model = os.path.relpath(motion.articulated.model, scene_file.parent)


def load_scene(path: str | Path) -> Scene:
    """Read and validate a scene file. Raises SceneError naming the file on any mistake."""
    path = Path(path)
    if path.is_dir():
        raise SceneError("(file)", "a scene file (TOML), not a folder", None, file=str(path))
    try:
        with open(path, "rb") as f:
            raw = tomllib.load(f)
    except FileNotFoundError:
        raise SceneError("(file)", "an existing scene file", str(path)) from None
    except OSError as exc:
        raise SceneError("(file)", f"a readable scene file ({exc.strerror or exc})", None, file=str(path)) from None
    except UnicodeDecodeError as exc:
        raise SceneError("(file)", f"a UTF-8 text file (TOML); byte {exc.start} is not UTF-8", None,
                         file=str(path)) from None
    except tomllib.TOMLDecodeError as exc:
        raise SceneError("(syntax)", f"valid TOML ({exc})", None, file=str(path)) from None
    try:
        scene = scene_from_dict(raw, path.parent)
    except SceneError as exc:
        raise exc.in_file(str(path)) from None
    scene.path = path
    return scene


def scene_from_dict(raw: dict, scene_dir: Path | str = ".") -> Scene:
    """Build a Scene from an already-parsed table (what ``motion.json`` keeps under ``scene``)."""
    scene_dir = Path(scene_dir)
    if not isinstance(raw, dict):
        raise SceneError("(scene)", "a table of sections ([character], [time], ...)", type(raw).__name__)
    _check_numbers(raw, "")
    _only(raw, {"character", "time", "basis", "formulation", "solver", "constraint", "objective", "terrain"}, "")
    character = _character(_table(raw, "character", required=True), scene_dir)
    _terrain(raw, character)
    time = _table(raw, "time", required=True)
    _only(time, {"duration", "samples", "refine", "tolerance"}, "time")
    if "duration" not in time:
        raise SceneError("time.duration", "a positive duration in seconds", None)
    bounds = None
    if isinstance(time["duration"], dict):
        d = time["duration"]
        _only(d, {"min", "max", "guess"}, "time.duration")
        if "min" not in d or "max" not in d:
            raise SceneError("time.duration", "a free duration as {min = lo, max = hi} (guess optional)", d)
        bounds = (_number(d["min"], "time.duration.min", "a positive number of seconds"),
                  _number(d["max"], "time.duration.max", "a positive number of seconds"))
        duration = _number(d["guess"], "time.duration.guess", "seconds") if "guess" in d else None
    else:
        duration = _number(time["duration"], "time.duration", "a positive duration in seconds")
    samples = time.get("samples", 101)
    bq, bu = _bases(_table(raw, "basis"))
    formulation = Formulation.from_table(_table(raw, "formulation"))
    problem = Problem(character, duration, samples, basis=bq, force_basis=bu, duration_bounds=bounds,
                      refine=_refine(time.get("refine", [])), formulation=formulation)
    _check_wavelets(problem, "q" in _table(raw, "basis"))
    for i, t in enumerate(_array(raw, "constraint")):
        key = f"constraint[{i}]"
        problem.add(_term(t, key, _GOALS, "constraint"), key=key)
    for i, t in enumerate(_array(raw, "objective")):
        key = f"objective[{i}]"
        problem.minimize(_term(t, key, _COSTS, "objective"), key=key)
    _default_collisions(problem, _table(raw, "character", required=True))
    _check_terrain_goals(problem)
    if problem.switches and not (problem.basis.is_samples and problem.force_basis.is_samples):
        raise SceneError("basis", "the samples basis (positions and forces) when contact times are free",
                         _table(raw, "basis"))
    if problem.switches:  # the grid's knots: switches apart, named times on samples (transcription.grid)
        from ..transcription.grid import TimeGrid

        check_fits(problem)  # (before the grid is built: a grid too large to fit is refused, not allocated)
        TimeGrid(problem)
    solver_table = dict(_table(raw, "solver"))
    strategy = _strategy(solver_table, scene_dir)
    if problem.switches and (strategy.get("through") or strategy.get("adaptive")):
        key = "solver.through" if strategy.get("through") else "solver.adaptive"
        raise SceneError(key, "no reduced basis when contact times are free (the switch times need positions "
                         "and forces on the samples)", strategy.get("through") or True)
    if time.get("tolerance") is False:  # the grid as posed: no error control
        strategy["tolerance"] = False
    elif "tolerance" in time:
        from ..solver.error_control import check_applies, check_tolerance

        strategy["tolerance"] = check_tolerance(time["tolerance"])
        check_applies(problem, time["tolerance"])
    scene = Scene(problem, _solver(solver_table), None, raw, strategy)
    check_fits(problem)
    return scene


_BASIS_KEYS = {"type": str, "control_points": int, "levels": int, "coarse": int, "phase_knots": bool}


def _basis(table: Any, key: str) -> Basis:
    if isinstance(table, str):
        table = {"type": table}
    if not isinstance(table, dict):
        raise SceneError(key, f"a basis name ({', '.join(repr(b) for b in BASES)}) or a table", table)
    _only(table, set(_BASIS_KEYS), key)
    kw = {}
    for k, v in table.items():
        if _BASIS_KEYS[k] is int and (not isinstance(v, int) or isinstance(v, bool)):
            raise SceneError(f"{key}.{k}", "a whole number", v)
        kw[k] = v
    try:
        return Basis(**kw)
    except SceneError as exc:
        raise SceneError(f"{key}.{exc.key.split('.', 1)[-1]}", exc.expected, exc.got) from None


def _bases(table: dict) -> tuple[Basis, Basis]:
    """[basis]: the DOFs' basis (its own keys, or q = {...}) and the forces' (forces = ...)."""
    _only(table, set(_BASIS_KEYS) | {"q", "forces"}, "basis")
    own = {k: v for k, v in table.items() if k in _BASIS_KEYS}
    if "q" in table and own:
        raise SceneError("basis", "either q = {...} or the q basis's own keys, not both", None)
    bq = _basis(table["q"], "basis.q") if "q" in table else (_basis(own, "basis") if own else SAMPLES)
    if bq.is_derived:
        raise SceneError("basis.type", "'samples', 'bspline' or 'wavelet' for the DOFs", "derived")
    bu = _basis(table["forces"], "basis.forces") if "forces" in table else SAMPLES
    if isinstance(table.get("forces"), str) and table["forces"] == bq.type and not bq.is_samples:
        # forces named like the positions' basis take that basis, keys and all (phase knots, sizes): the
        # weak-Newton pairing a figure with undriven DOFs needs, and what the over-determination hint asks
        # for; a table ({type = ..., ...}) gives the forces their own keys
        bu = bq
    return bq, bu


def _check_wavelets(problem: Problem, q_table: bool) -> None:
    """A wavelet basis has at most one function per sample: coarse * 2^levels + 3 <= samples (more would
    not be determined by the grid, and their matrix would not fit)."""
    n = max(problem.samples, 4)
    for key, b in (("basis.q" if q_table else "basis", problem.basis), ("basis.forces", problem.force_basis)):
        if b.type != "wavelet":
            continue
        if b.coarse + 3 > n:
            raise SceneError(f"{key}.coarse", f"at most {n - 3} coarse intervals on {problem.samples} samples "
                             "(coarse + 3 functions, at most one per sample)", b.coarse)
        if b.levels is not None and (b.levels > 62 or b.coarse * 2 ** b.levels + 3 > n):
            raise SceneError(f"{key}.levels", f"detail levels with coarse * 2^levels + 3 <= {problem.samples} "
                             "(at most one function per sample)", b.levels)


def _strategy(table: dict, scene_dir: Path) -> dict:
    """Pop the [solver] keys that say how to get to the answer (not which NLP solver to use)."""
    out: dict[str, Any] = {}
    for key in ("continuation", "multistart"):  # tri-state: on, off, or where measured to help
        if key in table:
            v = table.pop(key)
            if not (isinstance(v, bool) or v == "auto"):
                raise SceneError(f"solver.{key}", "true, false or \"auto\"", v)
            out[key] = v
    if "init" in table:
        v = table.pop("init")
        if not isinstance(v, str) or not v:
            raise SceneError("solver.init", "\"linear\", \"static\" or the path of a motion.json", v)
        out["init"] = v if v in ("linear", "static") else str((scene_dir / v).resolve())
    if "adaptive" in table:
        v = table.pop("adaptive")
        if not isinstance(v, bool):
            raise SceneError("solver.adaptive", "true or false", v)
        out["adaptive"] = v
    if "through" in table:
        from ..solver.through import THROUGH_TYPES

        v = table.pop("through")
        if v not in THROUGH_TYPES:
            raise SceneError("solver.through", " or ".join(f'"{t}"' for t in THROUGH_TYPES), v)
        out["through"] = v
    return out


# -- sections -------------------------------------------------------------------------------------------
def _character(table: dict, scene_dir: Path) -> Character:
    kind = table.get("type")
    if not isinstance(kind, str) or kind not in _CHARACTERS:
        raise SceneError("character.type", f"one of {', '.join(repr(k) for k in _CHARACTERS)}", kind)
    factory, keys = _CHARACTERS[kind]
    _only(table, set(keys), "character")
    return factory(table, scene_dir, "character")


def _terrain(raw: dict, character: Character) -> None:
    """``[terrain]`` (``spacetime.character.terrain``): the ground that replaces an MJCF figure's floor."""
    if "terrain" not in raw:
        return
    from ..character.multibody import Multibody
    from ..character.terrain import terrain_from_table

    terrain = terrain_from_table(raw["terrain"])
    if not isinstance(character, Multibody):
        raise SceneError("terrain", "an MJCF figure ([character] type = 'mjcf'): only its contacts and geoms "
                         "stand on a terrain", raw["terrain"])
    character.terrain = terrain


def _check_terrain_goals(problem: Problem) -> None:
    """A heel strike lands on flat ground at its own height: it is refused on a slope or a step."""
    from ..character.terrain import terrain_of

    t = terrain_of(problem.character)
    if t is None or t.kind == "flat":
        return
    for g in problem.goals:
        if g.kind == "heel_strike":
            raise SceneError("terrain.type", "\"flat\" with a heel_strike goal (the strike lands on flat ground "
                             f"at its own height; {g.name!r} is one)", t.kind)


def _solver(table: dict) -> SolverOptions:
    allowed = {"name": str, "max_iter": int, "tol": float, "constr_tol": float, "verbose": bool, "options": dict,
               "compile": (bool, str), "direct": bool}
    _only(table, set(allowed) | {"continuation", "init", "adaptive", "multistart", "through"}, "solver")
    kw: dict[str, Any] = {}
    for k, v in table.items():
        want = allowed[k]
        key = f"solver.{k}"
        if want is float:
            kw[k] = _number(v, key, "a positive number")
        elif want is int:
            if not isinstance(v, int) or isinstance(v, bool) or v < 1:
                raise SceneError(key, "a positive whole number", v)
            kw[k] = v
        elif want is str:
            if v not in SOLVERS:
                raise SceneError(key, f"one of {', '.join(SOLVERS)}", v)
            kw[k] = v
        elif k == "compile":
            if not (isinstance(v, bool) or v == "auto"):
                raise SceneError(key, 'true, false or "auto"', v)
            kw[k] = v
        elif not isinstance(v, want):
            raise SceneError(key, f"a {want.__name__}", v)
        else:
            kw[k] = v
    return SolverOptions(**kw)


def _refine(v: Any) -> tuple:
    """``[time] refine = [{during = [t0, t1], factor = k}, ...]``: finer stretches of the grid."""
    from ..problem import Refine

    if not isinstance(v, list):
        raise SceneError("time.refine", "a list of {during = [t0, t1], factor = k} tables", v)
    out = []
    for k, r in enumerate(v):
        key = f"time.refine[{k}]"
        if not isinstance(r, dict):
            raise SceneError(key, "a table {during = [t0, t1], factor = k}", r)
        _only(r, {"during", "factor"}, key)
        if "during" not in r or "factor" not in r:
            raise SceneError(key, "both 'during' = [t0, t1] and 'factor' = a whole number of steps per base "
                             "interval", r)
        during = _numbers(r["during"], f"{key}.during", "an interval [t0, t1] in seconds")
        if len(during) != 2:
            raise SceneError(f"{key}.during", "an interval [t0, t1] in seconds", r["during"])
        f = r["factor"]
        if isinstance(f, bool) or not isinstance(f, int):
            raise SceneError(f"{key}.factor", "a whole number of steps per base interval, at least 1", f)
        out.append(Refine(during[0], during[1], f))
    return tuple(out)


# -- articulated characters (MJCF) and their terms ----------------------------------------------------------
def _mjcf(table: dict, scene_dir: Path, key: str) -> Character:
    from ..character.multibody import Multibody

    if "model" not in table or not isinstance(table["model"], str) or not table["model"]:
        raise SceneError(f"{key}.model", "the MJCF file, a path relative to the scene file", table.get("model"))
    if (scene_dir / table["model"]).is_dir():
        raise SceneError(f"{key}.model", "the MJCF file, not a folder", table["model"])
    strip = table.get("strip", [])
    if not isinstance(strip, list) or not all(isinstance(s, str) for s in strip):
        raise SceneError(f"{key}.strip", "a list of MJCF sections to delete (only 'tendon')", strip)
    dyn = table.get("dynamics", "lagrange")
    if dyn not in ("lagrange", "newton_euler"):
        raise SceneError(f"{key}.dynamics", "'lagrange' (the seed's) or 'newton_euler'", dyn)
    disc = table.get("discretization", "central")
    if disc not in ("central", "variational"):
        raise SceneError(f"{key}.discretization", "'central' (default) or 'variational'", disc)
    return Multibody(scene_dir / table["model"], strip=tuple(strip), dynamics=dyn, discretization=disc)


register_character("mjcf", _mjcf, {"type": "'mjcf'", "model": "an MJCF file, relative to the scene file",
                                   "strip": "a list of MJCF sections to delete (only 'tendon')",
                                   "dynamics": "'lagrange' (default) or 'newton_euler'",
                                   "discretization": "'central' (default) or 'variational' (hinge/slide "
                                                     "joints only)",
                                   "collisions": "false (default), true, or a table {margin = m, floor = "
                                                 "true, bodies = true, between = true}"})

_COLLISION_KEYS = {"margin": "a clearance >= 0 in metres", "floor": "true or false", "bodies": "true or false",
                   "between": "true or false"}


def _default_collisions(problem: Problem, table: dict) -> None:
    """An articulated figure's whole geometry as a constraint when the scene asks: ``[character] collisions
    = true`` adds the ``Collisions`` term, a table sets its keys; ``false`` (the default: the rows are costly
    on long refined grids, docs/articulated.md "Collisions") adds nothing. A scene
    with its own ``type = "collisions"`` constraint keeps only that one."""
    from ..character.multibody import Multibody
    from ..terms.articulated import Collisions

    v = table.get("collisions", False)
    if not isinstance(problem.character, Multibody):
        return
    if isinstance(v, bool):
        kw: dict[str, Any] = {}
        on = v
    elif isinstance(v, dict):
        _only(v, set(_COLLISION_KEYS), "character.collisions")
        kw = {}
        for k, x in v.items():
            if k == "margin":
                if isinstance(x, bool) or not isinstance(x, (int, float)) or not x >= 0:
                    raise SceneError("character.collisions.margin", _COLLISION_KEYS[k], x)
                kw[k] = float(x)
            elif not isinstance(x, bool):
                raise SceneError(f"character.collisions.{k}", _COLLISION_KEYS[k], x)
            else:
                kw[k] = x
        on = True
    else:
        raise SceneError("character.collisions", "true, false or a table {margin = .., floor = .., bodies = .., "
                         "between = ..}", v)
    if on and not any(isinstance(g, Collisions) for g in problem.goals):
        problem.add(Collisions(**kw).named("collisions"), key="character.collisions")
