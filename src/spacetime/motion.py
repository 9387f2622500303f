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

from .io.files import write_atomic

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
        return _plain(d)

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), allow_nan=False, separators=(",", ":"))

    def save(self, path: str | Path) -> Path:
        """Write the motion as JSON, atomically."""
        return write_atomic(path, self.to_json())

    @classmethod
    def from_dict(cls, d: dict) -> "Motion":
        if d.get("format") != FORMAT:
            raise ValueError(f"not a Spacetime motion (format {d.get('format')!r}, expected {FORMAT!r})")
        known = {"format", "status", "times", "dofs", "q", "forces", "force_samples", "bodies", "objective",
                 "objective_terms", "max_violation", "violations", "solver", "scene"}
        s = d["solver"]
        return cls(
            status=d["status"],
            times=np.asarray(d["times"], float),
            dofs=list(d["dofs"]),
            q=_arr(d["q"]),
            forces={k: _arr(v) for k, v in d["forces"].items()},
            bodies={b: {k: _arr(v) for k, v in pose.items()} for b, pose in d["bodies"].items()},
            objective=float(d["objective"]),
            objective_terms={k: float(v) for k, v in d["objective_terms"].items()},
            max_violation=float(d["max_violation"]),
            violations=[Violation(v["term"], float(v["time"]), float(v["value"])) for v in d["violations"]],
            solver=SolverInfo(s["name"], int(s["iterations"]), float(s["wall_s"]), float(s["build_s"]),
                              s.get("return_status", "")),
            scene=d.get("scene", {}),
            extra={k: v for k, v in d.items() if k not in known},
        )

    @classmethod
    def load(cls, path: str | Path) -> "Motion":
        path = Path(path)
        if path.is_dir():
            path = path / "motion.json"
        with open(path) as f:
            return cls.from_dict(json.load(f))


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
