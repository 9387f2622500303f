"""The result of a solve: a trajectory you can sample, body poses, forces, and a typed report.

``Motion`` never imports the solver; exporters, the viewer and plots consume it (or its JSON file,
``spacetime.motion/1``) alone.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .errors import MotionError
from .io.files import write_atomic
from .solve_log import LEGACY_KEYS, Stage, from_legacy

FORMAT = "spacetime.motion/1"
STATUSES = ("optimal", "infeasible", "iteration_limit", "error")
REPORT_TOL = 1e-6  # a Motion's violations are the terms off by more than this (the constraint's units)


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


@dataclass
class Motion:
    """A motion on a sample grid.

    ``q[i]`` are the generalized coordinates at ``times[i]`` (columns named by ``dofs``). ``forces[name][i]``
    is the force of channel ``name`` in the Newtonian constraint of sample i: only the interior samples
    1..n-2 carry one, so rows 0 and n-1 are NaN (``null`` in JSON).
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
    solve_log: list[Stage] = field(default_factory=list)  # every solve of the strategy (spacetime.solve_log)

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

    @property
    def provenance(self) -> dict:
        """What produced the motion: versions, platform, thread settings (``extra["provenance"]``; empty for a
        motion written without it; docs/motion-format.md)."""
        return self.extra.get("provenance") or {}

    @property
    def formulation(self) -> dict:
        """Every choice the solver made on its own: strategy and steps, solver, linear solver, derivatives,
        rows (``extra["formulation"]``; empty for a motion written without it; docs/motion-format.md)."""
        return self.extra.get("formulation") or {}

    def violation_of(self, term: str) -> float:
        return max((v.value for v in self.violations if v.term == term), default=0.0)

    # -- files --------------------------------------------------------------------------------------
    def to_dict(self) -> dict:
        d = {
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
        d.update(self.extra)
        if self.solve_log:
            d["solve_log"] = [s.to_dict() for s in self.solve_log]
        return _plain(d)

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), allow_nan=False, separators=(",", ":"))

    def save(self, path: str | Path) -> Path:
        """Write the motion as JSON, atomically."""
        return write_atomic(path, self.to_json())

    @classmethod
    def from_dict(cls, d: Any, file: str | None = None) -> "Motion":
        """A Motion from its JSON table (``to_dict``). Raises MotionError naming ``file`` and the key when a
        key is missing or of the wrong type or shape (every array has one row per sample)."""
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


class _Said(str):
    """A short description of a bad value, shown as is (not the value itself, which may be huge)."""

    def __repr__(self) -> str:
        return str(self)


def _what(v: Any) -> _Said:
    if isinstance(v, list):
        return _Said(f"a list of {len(v)}")
    if isinstance(v, dict):
        return _Said(f"a table of {len(v)} keys")
    r = repr(v)
    return _Said(r if len(r) <= 60 else r[:57] + "...")


def _motion_from_dict(cls, d: Any, file: str | None) -> Motion:
    def bad(key: str, expected: str, got: Any = None, missing: bool = False) -> MotionError:
        return MotionError(key, expected + (" (the key is missing)" if missing else ""),
                           None if missing else _what(got), file=file)

    def get(table: dict, key: str, where: str, expected: str) -> Any:
        if key not in table:
            raise bad(where, expected, missing=True)
        return table[key]

    def number(v: Any, key: str, expected: str = "a number", null: bool = False) -> float:
        if v is None and null:
            return math.nan
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise bad(key, expected + (" or null" if null else ""), v)
        return float(v)

    def text(v: Any, key: str) -> str:
        if not isinstance(v, str):
            raise bad(key, "a string", v)
        return v

    def table(v: Any, key: str, expected: str) -> dict:
        if not isinstance(v, dict):
            raise bad(key, expected, v)
        return v

    def matrix(v: Any, key: str, rows: int, cols: int | None, what: str) -> np.ndarray:
        want = f"{rows} rows (one per sample) of {cols if cols else 'the same number of'} numbers ({what})"
        if not isinstance(v, list) or len(v) != rows:
            raise bad(key, want, v)
        width = cols
        for i, row in enumerate(v):
            if not isinstance(row, list) or not row or (width is not None and len(row) != width):
                raise bad(f"{key}[{i}]", want, row)
            width = len(row)
            for x in row:
                if x is not None and (isinstance(x, bool) or not isinstance(x, (int, float))):
                    raise bad(f"{key}[{i}]", f"numbers or null ({what})", x)
        return _arr(v)

    if not isinstance(d, dict):
        raise bad("(motion)", "a JSON object (a Spacetime motion)", d)
    if d.get("format") != FORMAT:
        raise bad("format", f"{FORMAT!r} (a Spacetime motion)", d.get("format"), missing="format" not in d)
    known = {"solve_log", "format", "status", "times", "dofs", "q", "forces", "force_samples", "bodies", "objective",
             "objective_terms", "max_violation", "violations", "solver", "scene"}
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
    for k in ("model", "scene_file"):
        if k in d and not isinstance(d[k], str):
            raise bad(k, "a file path (a string)", d[k])
    for k in ("provenance", "formulation"):
        if d.get(k) is not None and not isinstance(d[k], dict):
            raise bad(k, "a table", d[k])
    log = d.get("solve_log")
    if log is not None and not (isinstance(log, list) and all(isinstance(r, dict) for r in log)):
        raise bad("solve_log", "a list of solve records (tables)", log)
    if log is not None:
        try:
            solve_log = [Stage.from_dict(r) for r in log]
        except TypeError as exc:
            raise bad("solve_log", f"solve records {{strategy, label, samples, status, cost, iterations, seconds}} "
                      f"({exc})", log)
    else:
        try:  # a file from before the log: its strategy tables, mapped (what cannot be read is left out)
            solve_log = from_legacy(d)
        except (TypeError, ValueError, AttributeError, KeyError):
            solve_log = []
    legacy = set(LEGACY_KEYS) if log is None else set()  # (mapped onto solve_log above)
    return cls(
        status=status, times=t, dofs=list(dofs), q=q, forces=forces, bodies=bodies,
        objective=number(get(d, "objective", "objective", "a number"), "objective", null=True),
        objective_terms={k: number(v, f"objective_terms.{k}", null=True) for k, v in terms.items()},
        max_violation=number(get(d, "max_violation", "max_violation", "a number"), "max_violation", null=True),
        violations=violations, solver=info, scene=scene,
        extra={k: v for k, v in d.items() if k not in known and k not in legacy}, solve_log=solve_log,
    )


def spacings(t: np.ndarray) -> np.ndarray:
    """The sample spacings h_k = t_{k+1} - t_k [n-1]. A grid uniform to rounding (``np.linspace``: the
    spacings differ in their last bits) gets the one step t_1 - t_0 everywhere, as ``validate`` and the
    exporters read a motion before grids could be non-uniform, so a uniform motion's numbers do not change."""
    dt = np.diff(np.asarray(t, float))
    if len(dt) and np.ptp(dt) <= 1e-9 * abs(dt[0]):
        dt = np.full_like(dt, dt[0])
    return dt


def _arr(v) -> np.ndarray:
    return np.array([[np.nan if x is None else x for x in row] for row in v] if v and isinstance(v[0], list)
                    else [np.nan if x is None else x for x in v], dtype=float)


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
