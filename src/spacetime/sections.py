"""The typed sections of a motion (``spacetime.motion/2``) and the checked reading of a motion file's tables.

Each section is a dataclass with ``to_dict`` (its motion.json table) and ``read`` (that table, checked, naming
the key and what was expected on a mistake); docs/motion-format.md documents every key.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .errors import MotionError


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


def arr(v) -> np.ndarray:
    """A list (of lists) of numbers with ``None`` for NaN, as a float array."""
    return np.array([[np.nan if x is None else x for x in row] for row in v] if v and isinstance(v[0], list)
                    else [np.nan if x is None else x for x in v], dtype=float)


class Reader:
    """Checked access to a motion file's tables: every mistake is a MotionError naming ``file``, the key
    (dotted, ``articulated.contacts.foot.force[3]``) and what was expected."""

    def __init__(self, file: str | None):
        self.file = file

    def bad(self, key: str, expected: str, got: Any = None, missing: bool = False) -> MotionError:
        return MotionError(key, expected + (" (the key is missing)" if missing else ""),
                           None if missing else _what(got), file=self.file)

    def get(self, table: dict, key: str, where: str, expected: str) -> Any:
        if key not in table:
            raise self.bad(where, expected, missing=True)
        return table[key]

    def number(self, v: Any, key: str, expected: str = "a number", null: bool = False) -> float:
        if v is None and null:
            return math.nan
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise self.bad(key, expected + (" or null" if null else ""), v)
        return float(v)

    def text(self, v: Any, key: str, expected: str = "a string") -> str:
        if not isinstance(v, str):
            raise self.bad(key, expected, v)
        return v

    def flag(self, v: Any, key: str) -> bool:
        if not isinstance(v, bool):
            raise self.bad(key, "true or false", v)
        return v

    def names(self, v: Any, key: str, what: str) -> list[str]:
        if not isinstance(v, list) or not all(isinstance(x, str) for x in v):
            raise self.bad(key, f"{what}, a list of strings", v)
        return list(v)

    def table(self, v: Any, key: str, expected: str) -> dict:
        if not isinstance(v, dict):
            raise self.bad(key, expected, v)
        return v

    def matrix(self, v: Any, key: str, rows: int, cols: int | None, what: str) -> np.ndarray:
        want = f"{rows} rows (one per sample) of {cols if cols else 'the same number of'} numbers ({what})"
        if not isinstance(v, list) or len(v) != rows:
            raise self.bad(key, want, v)
        width = cols
        for i, row in enumerate(v):
            if not isinstance(row, list) or not row or (width is not None and len(row) != width):
                raise self.bad(f"{key}[{i}]", want, row)
            width = len(row)
            for x in row:
                if x is not None and (isinstance(x, bool) or not isinstance(x, (int, float))):
                    raise self.bad(f"{key}[{i}]", f"numbers or null ({what})", x)
        return arr(v)


@dataclass
class Contact:
    """One contact of an articulated figure: the ``point`` on ``body`` in the world [n][3] (m) and the
    ``force`` the ground applies there [n][3] (N; rows 0 and n-1 NaN, as every force channel)."""

    body: str
    point: np.ndarray
    force: np.ndarray

    def to_dict(self) -> dict:
        return {"body": self.body, "point": self.point, "force": self.force}


@dataclass
class MuscleTargets:
    """The muscles' activation targets: one column per actuator of ``actuators`` [n][k] (NaN at the ends)."""

    actuators: list[str]
    values: np.ndarray

    def to_dict(self) -> dict:
        return {"actuators": list(self.actuators), "values": self.values}


@dataclass
class Articulated:
    """What an articulated (MJCF) figure's motion adds to the coordinates.

    ``model``: the MJCF file (absolute, or relative to the scene file's folder: ``Motion.model_path``
    resolves it); ``velocity_dofs``: the names of the nv velocity coordinates; ``generalized_forces`` [n][nv]:
    the actuation in generalized coordinates (NaN at the ends); ``com`` [n][3]: the centre of mass;
    ``contacts``: each contact's point and force; ``muscle_targets``: with muscles, their targets.
    """

    model: str | None = None
    velocity_dofs: list[str] = field(default_factory=list)
    generalized_forces: np.ndarray | None = None
    com: np.ndarray | None = None
    contacts: dict[str, Contact] = field(default_factory=dict)
    muscle_targets: MuscleTargets | None = None

    def to_dict(self) -> dict:
        d: dict = {"model": self.model, "velocity_dofs": list(self.velocity_dofs)}
        if self.generalized_forces is not None:
            d["generalized_forces"] = self.generalized_forces
        if self.com is not None:
            d["com"] = self.com
        d["contacts"] = {k: c.to_dict() for k, c in self.contacts.items()}
        if self.muscle_targets is not None:
            d["muscle_targets"] = self.muscle_targets.to_dict()
        return d

    @classmethod
    def of(cls, d: dict) -> "Articulated":
        """The section from a producer's table (the keys of ``to_dict``), unchecked."""
        mt = d.get("muscle_targets")
        return cls(model=d.get("model"), velocity_dofs=list(d.get("velocity_dofs") or []),
                   generalized_forces=None if d.get("generalized_forces") is None
                   else np.asarray(d["generalized_forces"], float),
                   com=None if d.get("com") is None else np.asarray(d["com"], float),
                   contacts={k: c if isinstance(c, Contact) else
                             Contact(c.get("body"), np.asarray(c["point"], float), np.asarray(c["force"], float))
                             for k, c in (d.get("contacts") or {}).items()},
                   muscle_targets=mt if mt is None or isinstance(mt, MuscleTargets) else
                   MuscleTargets(list(mt["actuators"]), np.asarray(mt["values"], float)))

    @classmethod
    def read(cls, d: dict, r: Reader, n: int, prefix: str, model_required: bool = True) -> "Articulated":
        """The section from a motion file's table ``d`` (keys named ``prefix + key``), checked."""
        model = r.get(d, "model", prefix + "model", "the MJCF file (a path)") if model_required else d.get("model")
        if model is not None:
            model = r.text(model, prefix + "model", "a file path (a string)")
        vd = r.names(d.get("velocity_dofs", []), prefix + "velocity_dofs", "the velocity coordinates' names")
        G = d.get("generalized_forces")
        G = None if G is None else r.matrix(G, prefix + "generalized_forces", n, len(vd) or None,
                                            "one per velocity dof, null at the ends")
        com = d.get("com")
        com = None if com is None else r.matrix(com, prefix + "com", n, 3, "x, y, z")
        contacts = {}
        for name, c in r.table(d.get("contacts", {}), prefix + "contacts", "a table of contacts").items():
            key = f"{prefix}contacts.{name}"
            c = r.table(c, key, "a table {body, point, force}")
            contacts[name] = Contact(r.text(r.get(c, "body", key + ".body", "the body's name"), key + ".body"),
                                     r.matrix(r.get(c, "point", key + ".point", "the contact point"), key + ".point",
                                              n, 3, "x, y, z"),
                                     r.matrix(r.get(c, "force", key + ".force", "the contact force"), key + ".force",
                                              n, 3, "x, y, z, null at the ends"))
        mt = d.get("muscle_targets")
        if mt is not None:
            key = prefix + "muscle_targets"
            mt = r.table(mt, key, "a table {actuators, values}")
            acts = r.names(r.get(mt, "actuators", key + ".actuators", "the muscles' names"), key + ".actuators",
                           "the muscles' names")
            mt = MuscleTargets(acts, r.matrix(r.get(mt, "values", key + ".values", "the targets"), key + ".values",
                                              n, len(acts) or None, "one per muscle, null at the ends"))
        return cls(model, vd, G, com, contacts, mt)


@dataclass
class Diagnosis:
    """Why a solve that is not optimal failed, as data (``solver.diagnosis``; the words are in ``Motion.hint``).

    ``return_status``: the solver's; ``restoration_failed``: IPOPT's restoration phase failed; ``violated``:
    per term, its worst violation, the time spans and the count; ``active``: per inequality term at its limit,
    the count, of how many rows, and the spans."""

    return_status: str = ""
    restoration_failed: bool = False
    violated: dict[str, dict] = field(default_factory=dict)
    active: dict[str, dict] = field(default_factory=dict)

    def to_dict(self) -> dict:
        return {"return_status": self.return_status, "restoration_failed": self.restoration_failed,
                "violated": self.violated, "active": self.active}

    @classmethod
    def read(cls, d: Any, r: Reader, key: str = "diagnosis") -> "Diagnosis":
        d = r.table(d, key, "a table {return_status, restoration_failed, violated, active}")
        rf = r.flag(d.get("restoration_failed", False), key + ".restoration_failed")
        return cls(r.text(d.get("return_status", ""), key + ".return_status"), rf,
                   r.table(d.get("violated", {}), key + ".violated", "a table of terms"),
                   r.table(d.get("active", {}), key + ".active", "a table of terms"))


PROVENANCE_VERSIONS = ("spacetime", "casadi", "ipopt", "mujoco", "numpy", "scipy", "python")


@dataclass
class Provenance:
    """What produced a motion: the versions (None where unreadable), the platform and the thread settings
    (``solver.provenance``; docs/motion-format.md, "provenance")."""

    spacetime: str | None = None
    casadi: str | None = None
    ipopt: str | None = None
    mujoco: str | None = None
    numpy: str | None = None
    scipy: str | None = None
    python: str | None = None
    python_implementation: str | None = None
    platform: str | None = None
    machine: str | None = None
    threads: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        return dict(self.__dict__)

    @classmethod
    def of(cls, d: dict) -> "Provenance":
        """The section from ``solver.provenance()``'s table (unknown keys are not kept)."""
        return cls(**{k: v for k, v in d.items() if k in cls.__dataclass_fields__})

    @classmethod
    def read(cls, d: Any, r: Reader, key: str = "provenance") -> "Provenance":
        d = r.table(d, key, "a table")
        for k in cls.__dataclass_fields__:
            if k != "threads" and d.get(k) is not None:
                r.text(d[k], f"{key}.{k}")
        r.table(d.get("threads", {}), key + ".threads", "a table {env, cpu_count, blas}")
        return cls.of(d)


@dataclass
class ErrorControlLog:
    """What error control did (``solver.error_control``, with ``[time] tolerance``): the ``tolerance`` on the
    one-interval replays' local errors summed, whether it was ``met`` and how it ``ended`` (``"met"`` or why it
    stopped), one table per solve in ``rounds`` (docs/motion-format.md, "error_control"), the final ``grid``
    {samples, refine, n} as a scene ``[time]`` table would write it, and the ``seconds`` in all."""

    tolerance: float
    met: bool
    ended: str
    rounds: list[dict] = field(default_factory=list)
    grid: dict = field(default_factory=dict)
    seconds: float = 0.0

    def to_dict(self) -> dict:
        return {"tolerance": self.tolerance, "met": self.met, "ended": self.ended, "rounds": self.rounds,
                "grid": self.grid, "seconds": self.seconds}

    @classmethod
    def read(cls, d: Any, r: Reader, key: str = "error_control") -> "ErrorControlLog":
        d = r.table(d, key, "a table {tolerance, met, ended, rounds, grid, seconds}")
        met = r.flag(r.get(d, "met", key + ".met", "true or false"), key + ".met")
        rounds = r.get(d, "rounds", key + ".rounds", "a list of rounds (tables)")
        if not isinstance(rounds, list) or not all(isinstance(x, dict) for x in rounds):
            raise r.bad(key + ".rounds", "a list of rounds (tables)", rounds)
        return cls(r.number(r.get(d, "tolerance", key + ".tolerance", "a number"), key + ".tolerance"), met,
                   r.text(r.get(d, "ended", key + ".ended", "a string"), key + ".ended"), rounds,
                   r.table(r.get(d, "grid", key + ".grid", "a table {samples, refine, n}"), key + ".grid",
                           "a table {samples, refine, n}"),
                   r.number(r.get(d, "seconds", key + ".seconds", "seconds"), key + ".seconds", null=True))
