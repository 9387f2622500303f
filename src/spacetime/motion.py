"""The result of a solve: a trajectory you can sample, body poses, forces, and typed sections.

``Motion`` never imports the solver; exporters, the viewer and plots consume it (or its JSON file,
``spacetime.motion/2``; ``spacetime.motion/1`` files still load) alone. docs/motion-format.md documents
every key.
"""

from __future__ import annotations

import html
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .errors import MotionError
from .io.files import write_atomic
from .hints import Hint
from .sections import Articulated, Contact, Diagnosis, ErrorControlLog, MuscleTargets, Provenance, Reader
from .solve_log import LEGACY_KEYS as LOG_KEYS, Stage, from_legacy

FORMAT = "spacetime.motion/2"
FORMAT_1 = "spacetime.motion/1"  # read: its flat keys become the typed sections (``LEGACY_KEYS``)
FORMATS = (FORMAT_1, FORMAT)
STATUSES = ("optimal", "infeasible", "iteration_limit", "error")
REPORT_TOL = 1e-6  # a Motion's violations are the terms off by more than this (the constraint's units)

__all__ = ["FORMAT", "Articulated", "Contact", "Diagnosis", "ErrorControlLog", "Motion", "MuscleTargets",
           "Provenance", "SolverInfo", "Violation", "spacings"]

@dataclass(frozen=True)
class Violation:
    """How far a term at one time is from satisfied (in the units of the constraint as posed)."""

    term: str
    time: float
    value: float


@dataclass
class SolverInfo:
    name: str
    iterations: int
    wall_s: float
    build_s: float
    return_status: str = ""

    def to_dict(self) -> dict:
        return {"name": self.name, "iterations": self.iterations, "wall_s": self.wall_s,
                "build_s": self.build_s, "return_status": self.return_status}


@dataclass(repr=False)
class Motion:
    """A motion on a sample grid, and what the solve knows about it in typed sections.

    ``q[i]`` are the generalized coordinates at ``times[i]`` (columns named by ``dofs``). ``forces[name][i]``
    is the force of channel ``name`` in the Newtonian constraint of sample i: only the interior samples
    1..n-2 carry one, so rows 0 and n-1 are NaN (``null`` in JSON).

    The sections (None or empty when the solve did not write them): ``articulated`` (an MJCF figure's model,
    generalized forces, centre of mass, contacts), ``basis`` (a reduced basis' report), ``free_duration``
    (free final time: the duration found), ``active_bounds`` and ``diagnosis`` (a failed solve's), ``hint``
    (the next thing to try, in words), ``hints`` (the same as data, ``spacetime.hints.Hint``: the report
    words them), ``formulation`` (the choices the solver made on its own), ``provenance`` (versions and
    thread settings), ``scene_file``, ``solve_log`` (one ``solve_log.Stage`` per solve the strategy ran) and
    ``error_control`` (``ErrorControlLog``: the rounds of ``[time] tolerance``), ``switch_times`` (free
    contact times: one table {time, min, max, contacts} per switch found; ``times`` are the warped samples). ``extra`` is a plain table for
    third-party additions only: each key is written at the top level of motion.json and read back from an
    unknown top-level key; a key Motion writes itself (or a motion/1 name, such as ``model``) is refused.
    """

    status: str
    times: np.ndarray
    dofs: list[str]
    q: np.ndarray
    forces: dict[str, np.ndarray]
    bodies: dict[str, dict[str, np.ndarray]]
    objective: float
    objective_terms: dict[str, float]
    max_violation: float
    violations: list[Violation]
    solver: SolverInfo
    scene: dict = field(default_factory=dict)
    extra: dict[str, Any] = field(default_factory=dict)
    scene_file: str | None = None
    articulated: Articulated | None = None
    basis: dict | None = None
    free_duration: float | None = None
    active_bounds: dict | None = None
    diagnosis: Diagnosis | None = None
    hint: str | None = None
    formulation: dict = field(default_factory=dict)
    provenance: Provenance | None = None
    solve_log: list[Stage] = field(default_factory=list)  # every solve of the strategy (spacetime.solve_log)
    hints: list[Hint] = field(default_factory=list)
    error_control: ErrorControlLog | None = None
    switch_times: list[dict] | None = None  # free contact times: [{time, min, max, contacts}] found

    def __post_init__(self) -> None:
        self.extra = dict(self.extra)
        _check_extra(self.extra)

    @property
    def ok(self) -> bool:
        return self.status == "optimal"

    @property
    def duration(self) -> float:
        return float(self.times[-1] - self.times[0])

    @property
    def uniform(self) -> bool:
        """Whether the samples are equally spaced (to rounding; see ``spacings``)."""
        dt = spacings(self.times)
        return bool(len(dt) == 0 or np.all(dt == dt[0]))

    @property
    def character(self) -> str:
        """A short name of the character: its MJCF file's stem, else the scene's character type."""
        ch = self.scene.get("character", {}) if isinstance(self.scene, dict) else {}
        model = (self.articulated.model if self.articulated is not None else None) or ch.get("model")
        return Path(model).stem if model else str(ch.get("type", "particle" if self.articulated is None else "?"))

    @property
    def contacts(self) -> dict[str, Contact]:
        """The contacts of an articulated figure, by name (empty for a particle or a figure without)."""
        return self.articulated.contacts if self.articulated is not None else {}

    def generalized_forces(self, nv: int) -> np.ndarray:
        """The actuation in generalized coordinates [n][nv] (NaN at the ends); zeros when the motion has none."""
        G = self.articulated.generalized_forces if self.articulated is not None else None
        return np.zeros((len(self.times), nv)) if G is None else np.asarray(G, float)

    def model_path(self, base: str | Path | None = None) -> Path | None:
        """The MJCF file of an articulated motion, or None for a particle: ``articulated.model`` (else the
        scene's ``character.model``) as is when absolute, else relative to ``base``, by default the folder of
        ``scene_file``, else the working folder. The one rule every reader of the model uses."""
        ch = self.scene.get("character", {}) if isinstance(self.scene, dict) else {}
        rel = (self.articulated.model if self.articulated is not None else None) or ch.get("model")
        if not rel:
            return None
        rel = Path(rel)
        if rel.is_absolute():
            return rel
        root = Path(base) if base is not None else Path(self.scene_file).parent if self.scene_file else Path.cwd()
        return (root / rel).resolve()

    def sample(self, t: float | np.ndarray) -> np.ndarray:
        """q at time(s) ``t``, interpolated the way the samples basis reads a motion (piecewise linear)."""
        t = np.asarray(t, float)
        out = np.stack([np.interp(t, self.times, self.q[:, j]) for j in range(self.q.shape[1])], axis=-1)
        return out

    def force(self, name: str, t: float | np.ndarray) -> np.ndarray:
        """Force ``name`` at time(s) ``t`` (linear between the samples that carry it)."""
        F = self.forces[name]
        ok = ~np.isnan(F[:, 0])
        t = np.asarray(t, float)
        return np.stack([np.interp(t, self.times[ok], F[ok, j]) for j in range(F.shape[1])], axis=-1)

    def violation_of(self, term: str) -> float:
        return max((v.value for v in self.violations if v.term == term), default=0.0)

    # -- display ------------------------------------------------------------------------------------
    def __repr__(self) -> str:
        return (f"Motion({self.character}: {len(self.times)} samples over {self.duration:g} s, "
                f"cost {self.objective:.6g}, {self.status})")

    def _repr_html_(self) -> str:
        """The summary as a small table (Jupyter)."""
        rows = [("character", self.character), ("samples", f"{len(self.times)} over {self.duration:g} s"),
                ("cost", f"{self.objective:.6g}"), ("status", self.status),
                ("max violation", f"{self.max_violation:.3g}"),
                ("solver", f"{self.solver.name}, {self.solver.iterations} iterations")]
        if self.hint:
            rows.append(("next thing to try", self.hint))
        body = "".join(f"<tr><th style='text-align:left'>{html.escape(k)}</th><td style='text-align:left'>"
                       f"{html.escape(str(v))}</td></tr>" for k, v in rows)
        return f"<table><caption style='text-align:left'>Motion</caption>{body}</table>"

    # -- files --------------------------------------------------------------------------------------
    def to_dict(self) -> dict:
        """The motion.json table (``spacetime.motion/2``)."""
        d: dict = {
            "format": FORMAT,
            "status": self.status,
            "times": self.times,
            "dofs": list(self.dofs),
            "q": self.q,
            "forces": self.forces,
            "force_samples": "interior: rows 0 and n-1 carry no Newtonian constraint and are null",
            "bodies": self.bodies,
            "objective": self.objective,
            "objective_terms": self.objective_terms,
            "max_violation": self.max_violation,
            "violations": [{"term": v.term, "time": v.time, "value": v.value} for v in self.violations],
            "solver": self.solver.to_dict(),
            "scene": self.scene,
        }
        if self.scene_file is not None:
            d["scene_file"] = self.scene_file
        if self.articulated is not None:
            d["articulated"] = self.articulated.to_dict()
        for key in ("basis", "free_duration", "active_bounds", "switch_times"):
            if getattr(self, key) is not None:
                d[key] = getattr(self, key)
        if self.diagnosis is not None:
            d["diagnosis"] = self.diagnosis.to_dict()
        if self.hint is not None:
            d["hint"] = self.hint
        if self.formulation:
            f = self.formulation
            d["formulation"] = f.to_dict() if hasattr(f, "to_dict") else f
        if self.provenance is not None:
            d["provenance"] = self.provenance.to_dict()
        if self.solve_log:
            d["solve_log"] = [s.to_dict() for s in self.solve_log]
        if self.hints:
            d["hints"] = [h.to_dict() for h in self.hints]
        if self.error_control is not None:
            d["error_control"] = self.error_control.to_dict()
        _check_extra(self.extra)
        d.update(self.extra)
        return _plain(d)

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), allow_nan=False, separators=(",", ":"))

    def save(self, path: str | Path) -> Path:
        """Write the motion as JSON, atomically."""
        return write_atomic(path, self.to_json())

    @classmethod
    def from_dict(cls, d: Any, file: str | None = None) -> "Motion":
        """A Motion from its JSON table (``to_dict``; a ``spacetime.motion/1`` table too). Raises MotionError
        naming ``file`` and the key when a key is missing or of the wrong type or shape (every array has one
        row per sample)."""
        return _motion_from_dict(cls, d, file)

    @classmethod
    def load(cls, path: str | Path) -> "Motion":
        """Read a motion.json (or the motion.json in the folder ``path``). Raises MotionError naming the file,
        and the key and what was expected, when it is missing, unreadable, not JSON or not a motion."""
        path = Path(path)
        if path.is_dir():
            path = path / "motion.json"
        file = str(path)
        try:
            text = path.read_bytes().decode("utf-8")
        except FileNotFoundError:
            raise MotionError("(file)", "an existing motion.json (a solve's output folder, or its motion.json)",
                              None, file=file) from None
        except OSError as exc:
            raise MotionError("(file)", f"a readable motion.json ({exc.strerror or exc})", None, file=file) from None
        except UnicodeDecodeError as exc:
            raise MotionError("(file)", f"a UTF-8 JSON file; byte {exc.start} is not UTF-8", None, file=file) from None
        try:
            d = json.loads(text)
        except json.JSONDecodeError as exc:
            raise MotionError("(syntax)", f"valid JSON ({exc.msg} at line {exc.lineno} column {exc.colno}; "
                              f"a truncated file?)", None, file=file) from None
        except RecursionError:
            raise MotionError("(syntax)", "JSON nested less deeply", None, file=file) from None
        return cls.from_dict(d, file=file)


ARTICULATED_KEYS = ("model", "velocity_dofs", "generalized_forces", "com", "contacts", "muscle_targets")
LEGACY_KEYS = ARTICULATED_KEYS + ("scene_file", "basis", "duration", "active_bounds", "diagnosis", "hint",
                                  "formulation", "provenance", "solver_choice")  # motion/1's flat keys
#: Where a motion/1 key lives in a Motion (a key ``extra`` may not hold).
_FIELD_OF = {**{k: f"articulated.{k}" for k in ARTICULATED_KEYS}, "duration": "free_duration",
             "solver_choice": 'formulation["solver_choice"]'}


def _check_extra(extra: dict) -> None:
    """``Motion.extra`` holds third-party keys only: one that Motion writes itself (or motion/1 wrote) is a
    ValueError naming the field that holds it."""
    for k in extra:
        if k in _RESERVED:
            where = _FIELD_OF.get(k, k)
            raise ValueError(f"Motion.extra[{k!r}]: {k!r} is not a third-party key; set Motion.{where} instead")


_BASE_KEYS = {"format", "status", "times", "dofs", "q", "forces", "force_samples", "bodies", "objective",
              "objective_terms", "max_violation", "violations", "solver", "scene"}
_SECTION_KEYS = {"scene_file", "articulated", "basis", "free_duration", "active_bounds", "diagnosis", "hint",
                 "formulation", "provenance", "solve_log", "hints", "error_control", "switch_times"}
_RESERVED = _BASE_KEYS | _SECTION_KEYS | set(LEGACY_KEYS)  # keys Motion writes (or motion/1 wrote) itself


def _motion_from_dict(cls, d: Any, file: str | None) -> Motion:
    r = Reader(file)
    bad, get, number, text, table, matrix = r.bad, r.get, r.number, r.text, r.table, r.matrix
    if not isinstance(d, dict):
        raise bad("(motion)", "a JSON object (a Spacetime motion)", d)
    if d.get("format") not in FORMATS:
        raise bad("format", f"{FORMAT!r} or {FORMAT_1!r} (a Spacetime motion)", d.get("format"),
                  missing="format" not in d)
    status = get(d, "status", "status", f"one of {', '.join(STATUSES)}")
    if status not in STATUSES:
        raise bad("status", f"one of {', '.join(STATUSES)}", status)
    times = get(d, "times", "times", "the sample times, a list of increasing numbers (s)")
    if not isinstance(times, list) or len(times) < 2:
        raise bad("times", "the sample times, a list of at least 2 increasing numbers (s)", times)
    t = np.array([number(x, "times", "the sample times, a list of increasing numbers (s)") for x in times])
    if not np.all(np.isfinite(t)) or not np.all(np.diff(t) > 0):
        raise bad("times", "the sample times, a list of finite, increasing numbers (s)", times)
    n = len(t)
    dofs = get(d, "dofs", "dofs", "the names of the dofs, a list of strings")
    if not isinstance(dofs, list) or not dofs or not all(isinstance(x, str) for x in dofs):
        raise bad("dofs", "the names of the dofs, a non-empty list of strings", dofs)
    q = matrix(get(d, "q", "q", f"the positions, {n} rows of {len(dofs)} numbers (one per dof)"), "q", n,
               len(dofs), "one per dof")
    forces = {}
    for name, v in table(get(d, "forces", "forces", "a table of force channels"), "forces",
                         "a table of force channels").items():
        forces[name] = matrix(v, f"forces.{name}", n, None, "the channel's components, null at the ends")
    bodies: dict[str, dict[str, np.ndarray]] = {}
    for b, pose in table(get(d, "bodies", "bodies", "a table of body poses"), "bodies",
                         "a table of body poses").items():
        pose = table(pose, f"bodies.{b}", "a table {position = [[x, y, z], ...], orientation = ...}")
        get(pose, "position", f"bodies.{b}.position", "the body's positions")
        bodies[b] = {k: matrix(v, f"bodies.{b}.{k}", n, {"position": 3, "orientation": 4}.get(k), k)
                     for k, v in pose.items()}
    terms = table(get(d, "objective_terms", "objective_terms", "a table of costs"), "objective_terms",
                  "a table of costs")
    violations = []
    vs = get(d, "violations", "violations", "a list of {term, time, value}")
    if not isinstance(vs, list):
        raise bad("violations", "a list of {term, time, value}", vs)
    for i, v in enumerate(vs):
        key = f"violations[{i}]"
        v = table(v, key, "a table {term, time, value}")
        violations.append(Violation(text(get(v, "term", f"{key}.term", "a term name"), f"{key}.term"),
                                    number(get(v, "time", f"{key}.time", "a time"), f"{key}.time"),
                                    number(get(v, "value", f"{key}.value", "a number"), f"{key}.value", null=True)))
    s = table(get(d, "solver", "solver", "a table {name, iterations, wall_s, build_s}"), "solver",
              "a table {name, iterations, wall_s, build_s}")
    iters = get(s, "iterations", "solver.iterations", "a whole number")
    if isinstance(iters, bool) or not isinstance(iters, int):
        raise bad("solver.iterations", "a whole number", iters)
    info = SolverInfo(text(get(s, "name", "solver.name", "the solver's name"), "solver.name"), iters,
                      number(get(s, "wall_s", "solver.wall_s", "seconds"), "solver.wall_s", null=True),
                      number(get(s, "build_s", "solver.build_s", "seconds"), "solver.build_s", null=True),
                      text(s.get("return_status", ""), "solver.return_status"))
    scene = d.get("scene", {})
    if not isinstance(scene, dict):
        raise bad("scene", "the scene's table", scene)
    log = d.get("solve_log")
    if log is not None and not (isinstance(log, list) and all(isinstance(x, dict) for x in log)):
        raise bad("solve_log", "a list of solve records (tables)", log)
    if log is not None:
        try:
            solve_log = [Stage.from_dict(x) for x in log]
        except TypeError as exc:
            raise bad("solve_log", f"solve records {{strategy, label, samples, status, cost, iterations, seconds}} "
                      f"({exc})", log)
    else:
        try:  # a file from before the log: its strategy tables, mapped (what cannot be read is left out)
            solve_log = from_legacy(d)
        except (TypeError, ValueError, AttributeError, KeyError):
            solve_log = []
    mapped = set(LOG_KEYS) if log is None else set()  # (the old strategy tables, mapped onto solve_log above)
    if d["format"] == FORMAT_1:
        sections = _sections_of_1(d, r, n)
        logs = {k: v for k, v in d.items() if k not in _BASE_KEYS and k not in LEGACY_KEYS and k not in mapped
                and k not in ("hints", "error_control")}
    else:
        sections = _sections_of_2(d, r, n)
        logs = {k: v for k, v in d.items() if k not in _RESERVED and k not in mapped}
    return cls(
        status=status, times=t, dofs=list(dofs), q=q, forces=forces, bodies=bodies,
        objective=number(get(d, "objective", "objective", "a number"), "objective", null=True),
        objective_terms={k: number(v, f"objective_terms.{k}", null=True) for k, v in terms.items()},
        max_violation=number(get(d, "max_violation", "max_violation", "a number"), "max_violation", null=True),
        violations=violations, solver=info, scene=scene, extra=logs, solve_log=solve_log, **sections,
    )


def _common_sections(d: dict, r: Reader, duration_key: str) -> dict:
    """The sections a motion/1 and a motion/2 table name alike (``duration_key``: the free duration's key)."""
    out: dict = {}
    if d.get("scene_file") is not None:
        out["scene_file"] = r.text(d["scene_file"], "scene_file", "a file path (a string)")
    if d.get("basis") is not None:
        out["basis"] = r.table(d["basis"], "basis", "a table (the basis report)")
    if d.get(duration_key) is not None:
        out["free_duration"] = r.number(d[duration_key], duration_key, "the duration found (s)")
    if d.get("active_bounds") is not None:
        out["active_bounds"] = r.table(d["active_bounds"], "active_bounds", "a table {term: {active, of}}")
    if d.get("diagnosis") is not None:
        out["diagnosis"] = Diagnosis.read(d["diagnosis"], r)
    if d.get("hint") is not None:
        out["hint"] = r.text(d["hint"], "hint")
    if d.get("formulation") is not None:
        out["formulation"] = r.table(d["formulation"], "formulation", "a table")
    if d.get("provenance") is not None:
        out["provenance"] = Provenance.read(d["provenance"], r)
    if d.get("hints") is not None:
        out["hints"] = _hints(d["hints"], r)
    if d.get("error_control") is not None:
        out["error_control"] = ErrorControlLog.read(d["error_control"], r)
    if d.get("switch_times") is not None:
        out["switch_times"] = _switch_times(d["switch_times"], r)
    return out


def _switch_times(v: Any, r: Reader) -> list[dict]:
    """The ``switch_times`` list, checked: tables {time, min, max, contacts}."""
    if not isinstance(v, list):
        raise r.bad("switch_times", "a list of tables {time, min, max, contacts}", v)
    out = []
    for i, s in enumerate(v):
        s = r.table(s, f"switch_times[{i}]", "a table {time, min, max, contacts}")
        row = {k: r.number(r.get(s, k, f"switch_times[{i}].{k}", "a time in seconds"), f"switch_times[{i}].{k}",
                           "a time in seconds") for k in ("time", "min", "max")}
        names = s.get("contacts", [])
        if not isinstance(names, list) or not all(isinstance(x, str) for x in names):
            raise r.bad(f"switch_times[{i}].contacts", "a list of contact names", names)
        row["contacts"] = list(names)
        out.append(row)
    return out


def _hints(v: Any, r: Reader) -> list[Hint]:
    """The ``hints`` list, checked: tables with a ``kind`` (a kind this version does not know is kept; the
    report then prints the stored ``hint``)."""
    if not isinstance(v, list):
        raise r.bad("hints", "a list of hints (tables {kind, ...})", v)
    out = []
    for i, h in enumerate(v):
        h = r.table(h, f"hints[{i}]", "a table {kind, ...}")
        r.text(r.get(h, "kind", f"hints[{i}].kind", "the hint's kind (a string)"), f"hints[{i}].kind")
        out.append(Hint.from_dict(h))
    return out


def _sections_of_1(d: dict, r: Reader, n: int) -> dict:
    """A motion/1 table's flat keys as the typed sections."""
    out = _common_sections(d, r, "duration")
    if any(k in d for k in ARTICULATED_KEYS):
        flat = {k: d[k] for k in ARTICULATED_KEYS if k in d}
        if "model" not in flat:
            flat["model"] = None
        out["articulated"] = Articulated.read(flat, r, n, "", model_required=False)
    if d.get("solver_choice") is not None and "solver_choice" not in out.get("formulation", {}):
        out.setdefault("formulation", {})["solver_choice"] = d["solver_choice"]
    return out


def _sections_of_2(d: dict, r: Reader, n: int) -> dict:
    out = _common_sections(d, r, "free_duration")
    if d.get("articulated") is not None:
        out["articulated"] = Articulated.read(r.table(d["articulated"], "articulated",
                                                      "a table {model, velocity_dofs, ...}"), r, n, "articulated.")
    return out



def spacings(t: np.ndarray) -> np.ndarray:
    """The sample spacings h_k = t_{k+1} - t_k [n-1]. A grid uniform to rounding (``np.linspace``: the
    spacings differ in their last bits) gets the one step t_1 - t_0 everywhere, as ``validate`` and the
    exporters read a motion before grids could be non-uniform, so a uniform motion's numbers do not change."""
    dt = np.diff(np.asarray(t, float))
    if len(dt) and np.ptp(dt) <= 1e-9 * abs(dt[0]):
        dt = np.full_like(dt, dt[0])
    return dt


def _plain(v):
    """JSON-ready: arrays to lists, NaN and inf to null."""
    if isinstance(v, np.ndarray):
        return _plain(v.tolist())
    if isinstance(v, dict):
        return {str(k): _plain(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_plain(x) for x in v]
    if isinstance(v, (float, np.floating)):
        x = float(v)
        return x if math.isfinite(x) else None
    if isinstance(v, np.integer):
        return int(v)
    return v
