"""The model interface of the transcription: what a character's symbolic face (CasADi) must provide.

Every character becomes a model (``Model``, implemented by subclassing ``SymbolicModel``): one Newtonian
residual per sample, written once as a CasADi ``Function`` of (q_{i-1}, q_i, q_{i+1}, u_i) and the step(s),
later mapped over all interior samples, plus the kinematic quantities terms refer to (positions of body
points, body poses). The residual has one entry point, ``stage_residual(step, h)``, whose ``Step`` says how
the grid's step enters it; a model declares the kinds it supports in ``steps``. Models receive the time
grid (``transcription.grid.TimeGrid``) where they need one, never the transcription.
"""

from __future__ import annotations

from enum import Enum
from typing import TYPE_CHECKING, Callable, Protocol, Sequence, runtime_checkable

import casadi as ca
import numpy as np

from ..character.base import Character, ForceChannel
from ..character.particle import Particle
from .shared import SharedDynamics

if TYPE_CHECKING:
    from .grid import TimeGrid


class Step(str, Enum):
    """How the grid's step enters a stage residual (its inputs after q_prev, q, q_next, u)."""

    FIXED = "fixed"  # r(q_prev, q, q_next, u): a uniform grid's numeric h folded in
    INPUT = "input"  # r(q_prev, q, q_next, u, h): h an input (a free duration; stage derivatives shared by grids)
    STEPS = "steps"  # r(q_prev, q, q_next, u, h_prev, h_next): the two steps of a refined grid


@runtime_checkable
class Model(Protocol):
    """What the transcription asks of a character's symbolic model.

    Sizes: ``nq`` positions, ``nu`` force components over ``channels`` (``effort_channels``: those an
    ``Effort`` without a ``force`` sums), ``nr`` Newtonian rows per sample. ``steps``: the ``Step`` kinds
    ``stage_residual`` supports (FIXED always).
    """

    character: Character
    shared: SharedDynamics | None
    steps: frozenset
    expand: bool

    @property
    def nq(self) -> int: ...
    @property
    def nu(self) -> int: ...
    @property
    def nr(self) -> int: ...
    @property
    def channels(self) -> list[ForceChannel]: ...
    @property
    def effort_channels(self) -> list[ForceChannel]: ...

    def stage_residual(self, step: Step, h: float | None = None, derivatives: bool = False) -> ca.Function | None:
        """The Newtonian residual of one sample, zero on a valid motion, with the step entering as ``step``
        says (``h``: the numeric step of ``Step.FIXED``). ``derivatives``: the same function in the form the
        stage-wise derivatives differentiate (may be cheaper; for ``Step.INPUT``, None unless the model
        shares its stage derivatives across grids)."""
        ...

    def residual_horizon(self, h, Qm: ca.MX, Q: ca.MX, Qp: ca.MX, U: ca.MX) -> ca.MX: ...
    def sample_constraints(self, q: ca.SX) -> ca.SX | None: ...
    def point(self, q: ca.SX, body: str | None, point: tuple[float, ...]) -> ca.SX: ...
    def points(self, Qs: ca.MX, body: str | None, point: tuple[float, ...]) -> ca.MX: ...
    def effort_of(self, grid: "TimeGrid", channel: str, F: ca.MX, samples: Sequence[int], Q: ca.MX,
                  U: ca.MX) -> ca.MX: ...
    def for_problem(self, problem) -> "Model": ...
    def guess(self, problem, times: np.ndarray) -> tuple[np.ndarray, np.ndarray | None] | None: ...
    def default_guess(self, times: np.ndarray, targets) -> tuple[np.ndarray, np.ndarray]: ...
    def body_poses(self, Q: np.ndarray) -> dict[str, tuple[np.ndarray, np.ndarray]]: ...
    def motion_extra(self, Q: np.ndarray, U: np.ndarray, times: np.ndarray) -> dict: ...


def unequal_step_differences(dp, dm, hm, hp):
    """q' and q'' at a sample from its steps dp = q_{i+1} - q_i over h+ and dm = q_i - q_{i-1} over h- (a
    refined grid): (h-^2 dp + h+^2 dm) / (h- h+ (h- + h+)), second order, and 2 (dp / h+ - dm / h-) / (h- + h+),
    second order on equal steps and first order where they change."""
    return (hm**2 * dp + hp**2 * dm) / (hm * hp * (hm + hp)), 2 * (dp / hp - dm / hm) / (hm + hp)


class SymbolicModel:
    """The symbolic face of a character, used by the transcription: the base of every ``Model``.

    Subclasses implement ``residual(h)`` (``Step.FIXED``) and, for the kinds they list in ``steps``,
    ``residual_h()`` (``Step.INPUT``) and ``residual_steps()`` (``Step.STEPS``); ``stage_residual`` is the
    one entry point the transcription calls. ``residual_for_derivatives(h)``,
    ``residual_for_derivatives_h()`` and ``residual_steps_for_derivatives()`` may return a cheaper form of
    the same function for the stage-wise derivatives."""

    character: Character
    steps: frozenset = frozenset({Step.FIXED})
    #: whether the solver should expand the NLP to SX (models made of small SX stage functions)
    expand: bool = False
    #: the dynamics the transcriptions of one solve share (``transcription.shared``), or None
    shared: "SharedDynamics | None" = None

    @property
    def nq(self) -> int:
        return self.character.nq

    @property
    def channels(self) -> list[ForceChannel]:
        return self.character.force_channels

    @property
    def nu(self) -> int:
        return sum(c.dim for c in self.channels)

    @property
    def nr(self) -> int:
        """Newtonian rows per sample (nq, or nv for characters with quaternion coordinates)."""
        return self.nq

    @property
    def effort_channels(self) -> list[ForceChannel]:
        """The channels an ``Effort`` without a ``force`` sums (actuation, not contact multipliers)."""
        return self.channels

    def effort_of(self, grid: "TimeGrid", channel: str, F: ca.MX, samples: Sequence[int], Q: ca.MX,
                  U: ca.MX) -> ca.MX:
        """The ``Effort`` cost of ``channel``: the quadrature of its squared values F (dim x len(samples)) over
        ``samples``, h sum |F|^2 on a uniform grid (Q, U: all positions and forces, for models whose effort
        depends on the state)."""
        return grid.integral_sumsqr(F, samples)  # symbolic when the duration floats

    def stage_residual(self, step: Step, h: float | None = None, derivatives: bool = False) -> ca.Function | None:
        """``Model.stage_residual``: dispatches to the residual of that step kind."""
        if step is Step.FIXED:
            return self.residual_for_derivatives(h) if derivatives else self.residual(h)
        if step is Step.INPUT:
            return self.residual_for_derivatives_h() if derivatives else self.residual_h()
        return self.residual_steps_for_derivatives() if derivatives else self.residual_steps()

    def residual_for_derivatives(self, h: float) -> ca.Function:
        """``residual(h)`` in the form the stage-wise derivatives differentiate (by default itself)."""
        return self.residual(h)

    def residual_for_derivatives_h(self) -> ca.Function | None:
        """``residual_h()`` for stage derivatives shared by the grids of a solve; None: not shared."""
        return None

    def residual_steps_for_derivatives(self) -> ca.Function:
        """``residual_steps()`` in the form the stage-wise derivatives differentiate (by default itself)."""
        return self.residual_steps()

    def for_problem(self, problem) -> "SymbolicModel":
        """The model specialised to a problem (e.g. with the contact multipliers its terms ask for)."""
        return self

    def sample_constraints(self, q: ca.SX) -> ca.SX | None:
        """Equality rows every sample must satisfy (e.g. unit quaternions), or None."""
        return None

    def guess(self, problem, times: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
        """A problem-aware initial guess, or None for ``default_guess`` from root position targets."""
        return None

    def motion_extra(self, Q: np.ndarray, U: np.ndarray, times: np.ndarray) -> dict:
        """What this character adds to the Motion (``times``: the samples'): the keys of ``sections.Articulated``
        become ``Motion.articulated``, any other ``Motion.extra``."""
        return {}

    def residual(self, h: float) -> ca.Function:
        """The Newtonian constraint of one sample: f(q_prev, q, q_next, u) -> r (nq), zero on a valid motion."""
        raise NotImplementedError

    def residual_h(self) -> ca.Function:
        """The Newtonian constraint with the step as an input, f(q_prev, q, q_next, u, h) -> r, for free
        final time. Models that support a floating duration implement it."""
        raise NotImplementedError(
            f"{type(self).__name__} has no residual_h(): the duration of {self.character.name!r} cannot float yet")

    def residual_steps(self) -> ca.Function:
        """The Newtonian constraint on a refined grid, f(q_prev, q, q_next, u, h_prev, h_next) -> r, with the
        steps to the previous and the next sample as inputs (``transcription.nlp``: the non-uniform
        differences). Models that support refined grids implement it."""
        from ..errors import SceneError

        raise SceneError("time.refine", f"a uniform grid: {type(self).__name__} has no dynamics on a refined "
                         "grid yet", "refine")

    def residual_horizon(self, h: float | ca.MX, Qm: ca.MX, Q: ca.MX, Qp: ca.MX, U: ca.MX) -> ca.MX:
        """Residuals of all interior samples at once (nq x n-2): the stage function mapped over time.

        ``h`` is a number, or an MX scalar when the duration is free (then ``residual_h`` is mapped).
        Models whose residual is plain linear algebra may override this with whole-matrix operations,
        which CasADi differentiates faster than a map of a tiny function.
        """
        N = Q.shape[1]
        if isinstance(h, (ca.MX, ca.SX)):
            return self.residual_h().map(N)(Qm, Q, Qp, U, ca.repmat(h, 1, N))
        return self.residual(h).map(N)(Qm, Q, Qp, U)

    def point(self, q: ca.SX, body: str | None, point: tuple[float, ...]) -> ca.SX:
        """World position of ``point`` (body frame) on ``body`` (the root body when None)."""
        raise NotImplementedError

    def points(self, Qs: ca.MX, body: str | None, point: tuple[float, ...]) -> ca.MX:
        """World positions of a body point for each column of ``Qs`` (dim x columns)."""
        cache = self.__dict__.setdefault("_point_functions", {})
        key = (body, tuple(float(x) for x in point))
        if key not in cache:  # one symbol for every point: the model's frames of it are built once
            qs = self.__dict__.setdefault("_point_q", ca.SX.sym("q", self.nq))
            cache[key] = ca.Function("point", [qs], [self.point(qs, body, point)])
        f = cache[key]
        return f(Qs) if Qs.shape[1] == 1 else f.map(Qs.shape[1])(Qs)

    def body_poses(self, Q: np.ndarray) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """Numeric poses of every body along the motion: name -> (position [n, 3], quaternion wxyz [n, 4])."""
        raise NotImplementedError

    def default_guess(self, times: np.ndarray, targets: list[tuple[float, np.ndarray]]) -> tuple[np.ndarray, np.ndarray]:
        """A starting point: q on every sample [n, nq] and u on every interior sample [n-2, nu].

        ``targets`` are the (time, position) pairs of the problem's point goals on the root body.
        """
        raise NotImplementedError


class ParticleModel(SymbolicModel):
    """n_i = m (x_{i+1} - 2 x_i + x_{i-1}) / h^2 - f_i - m g, the seed's Newtonian constraint."""

    steps = frozenset(Step)

    def __init__(self, character: Particle):
        self.character = character

    def residual(self, h: float) -> ca.Function:
        p = self.character
        d = p.dim
        qm, q, qp, u = (ca.SX.sym(s, d) for s in ("q_prev", "q", "q_next", "u"))
        g = ca.DM(p.g)
        r = p.mass * (qp - 2 * q + qm) / h**2 - u - p.mass * g
        return ca.Function("newton", [qm, q, qp, u], [r], ["q_prev", "q", "q_next", "u"], ["r"])

    def residual_h(self) -> ca.Function:
        p = self.character
        qm, q, qp, u = (ca.SX.sym(s, p.dim) for s in ("q_prev", "q", "q_next", "u"))
        h = ca.SX.sym("h")
        r = p.mass * (qp - 2 * q + qm) / h**2 - u - p.mass * ca.DM(p.g)
        return ca.Function("newton_h", [qm, q, qp, u, h], [r], ["q_prev", "q", "q_next", "u", "h"], ["r"])

    def residual_steps(self) -> ca.Function:
        p = self.character
        qm, q, qp, u = (ca.SX.sym(s, p.dim) for s in ("q_prev", "q", "q_next", "u"))
        hm, hp = ca.SX.sym("h_prev"), ca.SX.sym("h_next")
        _, a = unequal_step_differences(qp - q, q - qm, hm, hp)
        r = p.mass * a - u - p.mass * ca.DM(p.g)
        return ca.Function("newton_steps", [qm, q, qp, u, hm, hp], [r],
                           ["q_prev", "q", "q_next", "u", "h_prev", "h_next"], ["r"])

    def residual_horizon(self, h, Qm, Q, Qp, U):
        p = self.character
        g = ca.repmat(ca.DM(p.g), 1, Q.shape[1])
        return p.mass * (Qp - 2 * Q + Qm) / h**2 - U - p.mass * g

    def point(self, q: ca.SX, body: str | None, point: tuple[float, ...]) -> ca.SX:
        return q

    def points(self, Qs, body, point):
        return Qs

    def body_poses(self, Q: np.ndarray) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        n = Q.shape[0]
        pos = np.zeros((n, 3))
        pos[:, : self.character.dim] = Q
        quat = np.tile([1.0, 0.0, 0.0, 0.0], (n, 1))
        return {"particle": (pos, quat)}

    def default_guess(self, times, targets):
        n, d = len(times), self.character.dim
        if targets:
            ts = np.array([t for t, _ in targets])
            order = np.argsort(ts, kind="stable")
            ts = ts[order]
            vals = np.array([targets[k][1] for k in order])
            Q = np.column_stack([np.interp(times, ts, vals[:, j]) for j in range(d)])
        else:
            Q = np.zeros((n, d))
        # Hovering thrust: with it, a straight line at constant speed already obeys Newton exactly.
        U = np.tile(-self.character.mass * np.asarray(self.character.g), (n - 2, 1))
        return Q, U


_BUILDERS: dict[type, Callable[[Character], SymbolicModel]] = {Particle: ParticleModel}


def register_model(character_type: type, builder: Callable[[Character], SymbolicModel]) -> None:
    """Teach the transcription a new kind of character."""
    _BUILDERS[character_type] = builder


def symbolic_model(character: Character) -> SymbolicModel:
    for t in type(character).__mro__:
        if t in _BUILDERS:
            return _BUILDERS[t](character)
    raise TypeError(f"no symbolic model for characters of type {type(character).__name__}")
