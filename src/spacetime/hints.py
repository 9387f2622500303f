"""Hints to the user as data (``Hint``: a kind and its numbers), and their words (``word``, ``paragraph``).

The solver's diagnosis of a failed solve (``solver.diagnosis``) and the motion builder produce hints;
``Motion.hints`` holds them (motion.json: ``hints``, as tables); the report words them. No solver imports.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Iterable


@dataclass(frozen=True)
class Hint:
    """One next step for the user: ``kind`` (one of ``KINDS``) and the numbers its words need."""

    kind: str
    data: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict:
        return {"kind": self.kind, **self.data}

    @classmethod
    def from_dict(cls, d: dict) -> "Hint":
        d = dict(d)
        return cls(str(d.pop("kind")), d)


def spans_text(spans: list) -> str:
    """'t = 0.1 s, t = 0.2..0.4 s and more' for [[t0, t1], ...] (three at most)."""
    parts = [f"t = {a:.3g} s" if abs(b - a) < 1e-12 else f"t = {a:.3g}..{b:.3g} s" for a, b in spans[:3]]
    return ", ".join(parts) + (" and more" if len(spans) > 3 else "")


def _overdetermined(d: dict) -> str:
    top = ", ".join(f"'{t}' {c}" for t, c in d["top"])
    msg = (f"the NLP has {d['rows']} equality rows for {d['free']} free unknowns ({top} rows): it is "
           "over-determined before any solver runs")
    if d.get("basis") and d.get("forces_on_samples"):
        b = d["basis"]
        msg += (f"; positions in the {b} basis ({d['size']} coefficients per DOF) with forces on the samples "
                "keep every sample's Newtonian rows of the DOFs no force drives: pose the forces in the same "
                f"basis ([basis] forces = \"{b}\", weak Newtonian rows), or use more "
                "coefficients, or the samples basis")
    elif d.get("basis"):
        msg += f"; use more coefficients in the {d['basis']} basis, or the samples basis"
    return msg


def _violated(d: dict) -> str:
    return "still violated: " + "; ".join(f"{t['term']!r} ({t['kind']}) at {spans_text(t['spans'])} by up to "
                                          f"{t['worst']:.2g}" for t in d["terms"])


def _weak_newton(d: dict) -> str:
    # derived forces need as many force components as DOFs, and forces on the samples under reduced positions
    # over-determine the rows of DOFs no force drives: only a fully actuated figure has those two ways out
    fix = ("use [basis] forces = \"samples\" or \"derived\", or a richer force basis" if d["fully_actuated"] else
           "for Newton at every sample use the samples basis for the DOFs and the forces (forces on "
           "the samples alone over-determine the rows of the DOFs no force drives; derived forces "
           "need a fully actuated figure), or a richer basis")
    return (f"the forces' {d['basis']} basis holds Newton's laws only on average: pointwise they are off by up "
            f"to {d['residual']:.3g} (forces reach {d['forces']:.3g}); " + fix)


_WORDS = {
    "overdetermined": _overdetermined,
    "iteration_limit": lambda d: (f"the solver stopped after {d['iterations']} iterations while still improving: "
                                  "raise [solver] max_iter, or start closer to the answer (--continuation on, or "
                                  "--init a previous motion.json)"),
    "restoration_failed": lambda d: ("IPOPT's restoration phase failed: it could not find any nearby point that "
                                     "violates the constraints less, which usually means the constraints "
                                     "contradict each other near this start, or the start is far from every "
                                     "feasible motion"),
    "infeasible_detected": lambda d: "IPOPT concluded the constraints are locally infeasible",
    "still_violated": _violated,
    "too_weak_to_stand": lambda d: (f"{d['term']!r} is below the force that merely holds the character still "
                                    "against gravity along the straight-line path: no duration can fix that; "
                                    "raise the limit"),
    "duration_at_bound": lambda d: "the duration is pressed against its bound: widen [time] duration {min, max}",
    "force_limit_active": lambda d: (f"the limit {d['term']!r} is active on {d['percent']:.0f}% of its samples "
                                     f"({spans_text(d['spans'])}): the motion needs more force than it allows; "
                                     "raise it, lengthen the duration, or let the duration float ([time] "
                                     "duration = {min, max})"),
    "through_obstacle": lambda d: (f"the path still passes through {', '.join(repr(o) for o in d['terms'])}: start "
                                   "from a guess that goes around it (--init a motion.json, or user-given arrays), "
                                   "or solve coarse-to-fine (--continuation on)"),
    "dynamics_violated": lambda d: ("the motion cannot obey Newton's laws as posed: check that the goals can be "
                                    "reached in the given time, or try --continuation on / --init static"),
    "solver_failed": lambda d: (f"the solver returned {d['return_status']!r}; try --continuation on, another "
                                "--init, or --solver sqp"),
    "weak_newton": _weak_newton,
}
KINDS = tuple(_WORDS)


def word(h: Hint) -> str:
    """The hint in words (lower case first letter, no final stop)."""
    return _WORDS[h.kind](h.data)


def paragraph(hints: Iterable[Hint]) -> str:
    """The hints as one paragraph: sentences, each capitalized, joined by ". ", ending with a stop."""
    words = [word(h) for h in hints]
    return ". ".join(w[0].upper() + w[1:] for w in words) + "." if words else ""
