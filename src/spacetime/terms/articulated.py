"""Terms for articulated characters (plain data; ``spacetime.transcription.articulated`` compiles them).

Joint and dof names are the character's ``dof_names`` (MJCF joint names; a ball/free joint's components
are ``NAME:x, NAME:qw, ...``). Every goal is hard unless made soft with ``weight``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from .base import Cost, Goal


def _tup(v) -> tuple:
    if isinstance(v, (int, float, str)):
        return (v,)
    return tuple(v)


@dataclass(frozen=True)
class Pose(Goal):
    """The generalized coordinates are ``value`` (``dofs`` names them; all of q, in qpos order, when empty)."""

    value: tuple[float, ...] = ()
    dofs: tuple[str, ...] = ()
    kind: str = field(default="pose", init=False, repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "value", tuple(float(x) for x in _tup(self.value)))
        object.__setattr__(self, "dofs", tuple(str(x) for x in _tup(self.dofs)))


@dataclass(frozen=True)
class JointValue(Goal):
    """One joint (a hinge or slide, or one named dof) has ``value``."""

    joint: str = ""
    value: float = 0.0
    kind: str = field(default="joint_value", init=False, repr=False)


@dataclass(frozen=True)
class Rest(Goal):
    """Zero velocity of ``dofs`` (all when empty) at an instant, by second-order differences (one-sided at
    the ends: -3 q_0 + 4 q_1 - q_2 = 0 at the start, central inside). During an interval: q_i = q_{i-1}.
    Use ``.at_start()`` / ``.at_end()``."""

    dofs: tuple[str, ...] = ()
    kind: str = field(default="rest", init=False, repr=False)


@dataclass(frozen=True)
class JointLimits(Goal):
    """Joint values stay within their ranges: the MJCF ``range`` of every limited joint (or of ``joints``)."""

    joints: tuple[str, ...] = ()
    kind: str = field(default="joint_limits", init=False, repr=False)


@dataclass(frozen=True)
class TorqueBound(Goal):
    """Motor torques stay within gear * ctrlrange (MJCF); ``max`` overrides with |tau| <= max."""

    actuators: tuple[str, ...] = ()
    max: float | None = None
    kind: str = field(default="torque_bound", init=False, repr=False)


@dataclass(frozen=True)
class Periodic(Goal):
    """The state at the end equals the state at the start (positions and first-difference velocities).

    ``exclude``: dofs whose value may drift (e.g. the root's forward slide; its velocity still repeats).
    ``swap``: pairs ``"left=right"`` exchanged between start and end, ``negate``: dofs whose sign flips
    (a mirrored gait).
    """

    exclude: tuple[str, ...] = ()
    swap: tuple[str, ...] = ()
    negate: tuple[str, ...] = ()
    kind: str = field(default="periodic", init=False, repr=False)


@dataclass(frozen=True)
class Contact(Goal):
    """A body point touches the floor (z = ``height``) during ``when``: a mechanical constraint.

    During the phase the point stays put (sticking contact) and the floor pushes on it with a multiplier
    force F (an extra unknown per sample) that never pulls (F_z >= 0) and stays in the friction cone
    F_x^2 + F_y^2 <= mu^2 F_z^2. Outside the phase F = 0 and the point stays above the floor.
    """

    body: str = ""
    point: tuple[float, float, float] = (0.0, 0.0, 0.0)
    mu: float = 1.0
    height: float = 0.0
    kind: str = field(default="contact", init=False, repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "point", tuple(float(x) for x in _tup(self.point)))


@dataclass(frozen=True)
class NoPenetration(Goal):
    """A body point stays above the floor: z >= ``height`` on every sample of ``when``."""

    body: str = ""
    point: tuple[float, float, float] = (0.0, 0.0, 0.0)
    height: float = 0.0
    kind: str = field(default="no_penetration", init=False, repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "point", tuple(float(x) for x in _tup(self.point)))


@dataclass(frozen=True)
class MusclePower(Cost):
    """Witkin & Kass's muscle power: h * sum_i sum_j (tau_j q_j')^2, the squared mechanical power of every
    actuator (motor or muscle) along its joint, integrated over the samples that carry forces."""

    kind: str = field(default="muscle_power", init=False, repr=False)
