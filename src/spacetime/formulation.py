"""The transcription's formulation choices as one frozen value: which rows, which forms, resolved per problem.

A ``Formulation`` names every choice the finite-difference transcription makes that a user might want to
set and that shapes the NLP (and so, on nonconvex problems, which local optimum a solve reaches). Several
choices may be ``"auto"``: ``resolve(problem)`` decides them once per problem (per grid) by the rule stated
on each field, and returns a fully concrete Formulation; the transcription only ever reads resolved values,
and the resolved value is written into ``motion.json`` (``formulation.transcription``,
docs/motion-format.md). Set it from a scene (a ``[formulation]`` table with the field names as keys) or in
Python (``Problem(..., formulation=Formulation(linear_cone=True))``, ``transcribe(problem, formulation=...)``).

Plain data, no solver imports. The measurements behind each default are in
docs/decisions/020-transcription-formulation-as-data.md.
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace
from typing import TYPE_CHECKING, Any, Literal, Union

from .errors import SceneError

if TYPE_CHECKING:
    from .problem import Problem

Auto = Literal["auto"]
Switch = Union[bool, Auto]
Push = Literal["coefficients", "samples"]
PUSHES = ("coefficients", "samples")
Scheme = Literal["finite-differences", "hermite-simpson", "hermite-simpson-separated"]
SCHEMES = ("finite-differences", "hermite-simpson", "hermite-simpson-separated")


@dataclass(frozen=True)
class Formulation:
    """The transcription's formulation choices (the defaults are the library's; see each field).

    - ``weak_newton_finest``: in a wavelet force basis, the weak (Galerkin) Newtonian rows are tested
      against the B-splines of the finest level (local; True) or against the hierarchy's own functions
      (False). Both have the same solutions. ``"auto"``: True when the problem has a ``Contact`` goal.
    - ``redundant_sticking``: planar figures keep the sticking row of a second contact point of a body that
      an earlier contact already holds (linearly dependent on the others at every feasible point: the same
      feasible set either way). ``"auto"``: kept on grids of at most ``redundant_sticking_max_samples``
      samples.
    - ``linear_cone``: the friction cone as linear rows (planar: mu F_z -+ F_x >= 0; 3D: the
      ``cone_facets``-sided pyramid inscribed in the cone) or as the quadratic row
      mu^2 F_z^2 - F_x^2 - F_y^2 >= 0. ``"auto"``: linear when the grid's finest step is at most
      ``linear_cone_max_step`` seconds.
    - ``reduced_push_bspline`` / ``reduced_push_wavelet``: how a contact force in a reduced force basis is
      held to push: ``"coefficients"`` (c_z >= 0, so F_z >= 0 wherever the basis functions are >= 0) or
      ``"samples"`` (rows F_z >= 0 on every sample of the phase).
    - ``ghost_rest``: rest at an end of the horizon of a contact-free figure is posed as the Newtonian row
      of the end sample with a mirrored ghost neighbour (False: the one-sided second-order difference).
    - ``stagewise``: articulated NLPs get their Jacobian and Lagrangian Hessian assembled stage by stage
      (``transcription.stagewise``; False: CasADi's over the whole expanded NLP). The same derivatives.
    - ``collision_aggregate``: one soft-minimum row per collision pair and pose (False: one row per vertex).
    - ``transcription``: the scheme that turns the dynamics into rows: ``"finite-differences"`` (the
      seed's three-point Newtonian rows on the samples, ``transcription.nlp``), ``"hermite-simpson"``
      (collocation with states and midpoints, compressed form, ``transcription.collocation``; contact-free
      figures on a uniform grid in the samples basis) or ``"hermite-simpson-separated"`` (the same scheme
      with the accelerations as unknowns held by inverse-dynamics rows).
    """

    weak_newton_finest: Switch = "auto"
    redundant_sticking: Switch = "auto"
    redundant_sticking_max_samples: int = 400
    linear_cone: Switch = "auto"
    linear_cone_max_step: float = 0.008
    cone_facets: int = 8
    reduced_push_bspline: Push = "coefficients"
    reduced_push_wavelet: Push = "samples"
    ghost_rest: bool = True
    stagewise: bool = True
    collision_aggregate: bool = True
    transcription: Scheme = "finite-differences"

    def __post_init__(self) -> None:
        for f in fields(self):
            check_field(f.name, getattr(self, f.name), f"formulation.{f.name}")

    # -- resolution ---------------------------------------------------------------------------------
    @property
    def resolved(self) -> bool:
        """Whether no field is ``"auto"``."""
        return not any(getattr(self, f.name) == "auto" for f in fields(self))

    def resolve(self, problem: "Problem") -> "Formulation":
        """This formulation with every ``"auto"`` decided for ``problem`` (its goals and its grid)."""
        if self.resolved:
            return self
        changes: dict[str, Any] = {}
        if self.weak_newton_finest == "auto":
            from .terms.articulated import Contact

            changes["weak_newton_finest"] = any(isinstance(g, Contact) for g in problem.goals)
        if self.redundant_sticking == "auto":
            changes["redundant_sticking"] = problem.n <= self.redundant_sticking_max_samples
        if self.linear_cone == "auto":
            changes["linear_cone"] = finest_step(problem) <= self.linear_cone_max_step
        return replace(self, **changes)

    def reduced_push(self, basis_type: str) -> str | None:
        """How a contact force in a reduced force basis of ``basis_type`` pushes (None: not a reduced type)."""
        return {"bspline": self.reduced_push_bspline, "wavelet": self.reduced_push_wavelet}.get(basis_type)

    # -- data ---------------------------------------------------------------------------------------------
    def describe(self) -> dict:
        """Every field by name (what ``[formulation]`` takes and ``motion.json`` records)."""
        return {f.name: getattr(self, f.name) for f in fields(self)}

    def changes(self) -> dict:
        """The fields that differ from the defaults (what a scene needs to say)."""
        default = Formulation()
        return {k: v for k, v in self.describe().items() if v != getattr(default, k)}

    @classmethod
    def from_table(cls, table: Any, key: str = "formulation") -> "Formulation":
        """A Formulation from a scene's ``[formulation]`` table (SceneError on unknown keys or bad values)."""
        if not isinstance(table, dict):
            raise SceneError(key, "a [formulation] table", table)
        names = {f.name for f in fields(cls)}
        for k in table:
            if k not in names:
                raise SceneError(f"{key}.{k}", f"one of the known keys: {', '.join(sorted(names))}", None)
        for k, v in table.items():
            check_field(k, v, f"{key}.{k}")
        return cls(**table)


_SWITCHES = {"weak_newton_finest", "redundant_sticking", "linear_cone"}
_FLAGS = {"ghost_rest", "stagewise", "collision_aggregate"}


def check_field(name: str, v: Any, key: str) -> None:
    """SceneError unless ``v`` is a valid value of field ``name``."""
    if name in _SWITCHES:
        if not (isinstance(v, bool) or v == "auto"):
            raise SceneError(key, 'true, false or "auto"', v)
    elif name in _FLAGS:
        if not isinstance(v, bool):
            raise SceneError(key, "true or false", v)
    elif name in ("redundant_sticking_max_samples", "cone_facets"):
        least = 3 if name == "cone_facets" else 0
        if not isinstance(v, int) or isinstance(v, bool) or v < least:
            raise SceneError(key, f"a whole number >= {least}", v)
    elif name == "linear_cone_max_step":
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not v >= 0:
            raise SceneError(key, "a step >= 0 in seconds", v)
    elif name in ("reduced_push_bspline", "reduced_push_wavelet"):
        if v not in PUSHES:
            raise SceneError(key, " or ".join(f'"{p}"' for p in PUSHES), v)
    elif name == "transcription":
        if v not in SCHEMES:
            raise SceneError(key, " or ".join(f'"{p}"' for p in SCHEMES), v)


def finest_step(problem: "Problem") -> float:
    """The smallest step of the problem's grid (its base step h when the grid is uniform)."""
    if problem.uniform:
        return problem.h
    import numpy as np

    return float(np.diff(problem.times).min())


DEFAULT = Formulation()
