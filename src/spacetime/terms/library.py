"""The terms Spacetime knows. Each is data; ``spacetime.transcription.compile_terms`` gives it meaning."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Sequence

from .base import Cost, Goal


def _vec(v: Sequence[float] | float) -> tuple[float, ...]:
    if isinstance(v, (int, float)):
        return (float(v),)
    return tuple(float(x) for x in v)


@dataclass(frozen=True)
class Position(Goal):
    """A point of a body is at ``value`` (world frame). For a particle the point is the particle.

    ``value`` has one number per axis of the character's world (2 for a planar particle, else 3).
    """

    value: tuple[float, ...] = ()
    body: str | None = None
    point: tuple[float, float, float] = (0.0, 0.0, 0.0)
    kind: str = field(default="position", init=False, repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "value", _vec(self.value))
        object.__setattr__(self, "point", _vec(self.point))


@dataclass(frozen=True)
class Velocity(Goal):
    """The body point's velocity is ``value``, by first-order finite differences on the samples:
    v(t_i) = (x_i - x_{i-1}) / h, and v(t_0) = (x_1 - x_0) / h at the start.
    ``Velocity(0).at_start()`` is "starts at rest".
    """

    value: tuple[float, ...] = ()
    body: str | None = None
    point: tuple[float, float, float] = (0.0, 0.0, 0.0)
    kind: str = field(default="velocity", init=False, repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "value", _vec(self.value))
        object.__setattr__(self, "point", _vec(self.point))


@dataclass(frozen=True)
class ForceBound(Goal):
    """Bounds on a force channel.

    ``max``: a bound on the force's magnitude, |f| <= max. ``form`` chooses how it is posed:
    ``"squared"`` (|f|^2 <= max^2, smooth, the default) or ``"box"`` (each component in [-max, max],
    posed as simple bounds on the unknowns, what torque limits are). ``lower``/``upper`` give per-component
    bounds (box form).
    """

    force: str = "jet"
    max: float | None = None
    lower: tuple[float, ...] | None = None
    upper: tuple[float, ...] | None = None
    form: str = "squared"
    kind: str = field(default="force_bound", init=False, repr=False)


@dataclass(frozen=True)
class KeepOut(Goal):
    """The body point stays outside the sphere (circle in 2D) of ``center`` and ``radius``:
    |x(t) - c|^2 >= r^2 at every sample of ``when``."""

    center: tuple[float, ...] = ()
    radius: float = 0.0
    body: str | None = None
    point: tuple[float, float, float] = (0.0, 0.0, 0.0)
    kind: str = field(default="keep_out", init=False, repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "center", _vec(self.center))
        object.__setattr__(self, "point", _vec(self.point))


@dataclass(frozen=True)
class Effort(Cost):
    """The seed's fuel: E = h * sum_i |f_i|^2 over the samples that carry the force.

    ``force`` names one force channel; ``None`` sums all of them.
    """

    force: str | None = None
    kind: str = field(default="effort", init=False, repr=False)


@dataclass(frozen=True)
class Smoothness(Cost):
    """Penalizes how fast a force changes: h * sum_i |(f_{i+1} - f_i) / h|^2."""

    force: str | None = None
    kind: str = field(default="smoothness", init=False, repr=False)


@dataclass(frozen=True)
class Duration(Cost):
    """The duration itself, T (seconds): time-optimal alone, effort-plus-time with ``Effort``.

    Only meaningful when the duration is free (``Problem(duration_bounds=...)``); a constant otherwise.
    """

    kind: str = field(default="time", init=False, repr=False)
