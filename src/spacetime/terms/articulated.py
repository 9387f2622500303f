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
    """Actuators stay within their MJCF ranges. A motor's generalized force within gear x ctrlrange clipped
    to forcerange (``ctrllimited`` / ``forcelimited``); ``max`` overrides with |tau| <= max. A muscle
    (position servo) named in ``actuators``, or any muscle with MJCF ranges when none is named: its target
    within ctrlrange and its force kp (target - gear q) - kv gear q' within forcerange, as MuJoCo clamps
    them."""

    actuators: tuple[str, ...] = ()
    max: float | None = None
    kind: str = field(default="torque_bound", init=False, repr=False)


@dataclass(frozen=True)
class Motor(Goal):
    """What an electric motor can do, on each of ``actuators`` (default: every actuator, motors and muscles),
    at every sample: its joint's speed, its torque at that speed, its mechanical power. Every limit is
    optional; none is on unless given.

    - ``max_speed`` w (rad/s; m/s on a slide): |q_{i+1} - q_i| <= w h_i on every interval, so the central
      velocity of every sample (a convex combination of its two chords) is within w too.
    - ``torque_speed`` (needs ``max_speed``): the DC motor's line |tau| <= tau_max (1 - |q'|/w), at every
      sample that carries forces, as four linear rows in (tau, q'): tau +- (hi / w) q' <= hi and
      tau -+ (|lo| / w) q' >= lo, with [lo, hi] (lo <= 0 <= hi) the actuator's generalized-force range
      (gear x ctrlrange clipped to forcerange for a motor, gear x forcerange for a muscle) or
      [-max_torque, max_torque].
    - ``max_power`` P (W): |tau q'| <= P at every sample that carries forces.

    tau is the actuator's generalized force along its joint (a muscle's spring force times its gear) and
    q' the central difference of the transcription (what ``mj_inverse`` is checked against)."""

    actuators: tuple[str, ...] = ()
    max_speed: float | None = None
    max_power: float | None = None
    torque_speed: bool = False
    max_torque: float | None = None
    kind: str = field(default="motor", init=False, repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "actuators", tuple(str(x) for x in _tup(self.actuators)))
        for k in ("max_speed", "max_power", "max_torque"):
            v = getattr(self, k)
            if v is not None:
                object.__setattr__(self, k, float(v))


@dataclass(frozen=True)
class FloorForce(Goal):
    """The floor pushes with at most ``max_weights`` times the figure's weight: at every sample, the sum of
    the normal (z) forces of ``contacts`` (names of contact goals; default every contact) is at most
    max_weights x m |g|."""

    max_weights: float = 4.0
    contacts: tuple[str, ...] = ()
    kind: str = field(default="floor_force", init=False, repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "max_weights", float(self.max_weights))
        object.__setattr__(self, "contacts", tuple(str(x) for x in _tup(self.contacts)))


@dataclass(frozen=True)
class MaxStep(Goal):
    """A rotation of at most ``max`` radians between consecutive samples, on every rotational dof (hinges,
    and the rotation vector log(q_i^* q_{i+1}) of ball and free joints, component-wise), or on those of
    ``joints`` (hinge, ball or free joints; a named slide too, its bound in metres).

    Why: the Newtonian rows differentiate the samples with three-point stencils, which are exact only to
    O(step^2). For a body turning by theta per step the stencil's centripetal and tangential
    accelerations are off by the relative factor 1 - 2 (1 - cos theta) / theta^2 ~ theta^2 / 12, so a
    step of 0.35 rad is good to 1 %, but at 3 rad (a joint's whole range in one step) by 56 %: an
    optimizer can then gain momentum from nowhere with a one-step whip of a light limb, and the motion
    does not converge as samples are added. The bound keeps every step where the stencils are accurate;
    with a resolved motion it is inactive (the report says when it is not)."""

    max: float = 0.35
    joints: tuple[str, ...] = ()
    kind: str = field(default="max_step", init=False, repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "joints", tuple(str(x) for x in _tup(self.joints)))
        object.__setattr__(self, "max", float(self.max))


@dataclass(frozen=True)
class _GridGuard(Goal):
    """A second discretization of the figure's dynamics that must agree with the Newtonian rows to within
    ``tol`` (or, with ``timescale`` tau > 0, the grid's own (h / tau)^2)."""

    tol: float = 0.05
    timescale: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "tol", float(self.tol))
        object.__setattr__(self, "timescale", float(self.timescale))

    def tolerance(self, h: float) -> float:
        """``tol``, or with ``timescale`` tau > 0 the grid's own (h / tau)^2: a resolved motion's disagreement
        shrinks as O(h^2), so the budget the optimizer may spend shrinks with it and the guarded optimum
        converges to the physical one as samples are added."""
        return (h / self.timescale) ** 2 if self.timescale > 0 else self.tol


@dataclass(frozen=True)
class ComConsistency(_GridGuard):
    """Newton's second law for the whole figure, differenced exactly: on every sample with both neighbours,
    M (c_{i+1} - 2 c_i + c_{i-1}) / h^2 = M g + sum of contact forces, to within ``tol`` x M |g|, along the
    translations the world does not hold (unactuated, undamped root slides, or a free root). c is the
    figure's centre of mass at the samples.

    Why: the Newtonian rows (central differences of q fed to Lagrange's equations, the default) say the
    same to O(h^2) -- and exactly what ``mj_inverse`` says at the samples -- but their error grows with
    the step's square: a joint swinging a limb through a large angle between two samples (a light limb
    whipping between its joint limits) makes the rows' COM acceleration differ from the samples' COM by
    metres per second squared, momentum from nowhere that an optimizer finds and uses. This row is a
    second discretization of the same law; both must agree, so the motion must be resolved by its grid.
    It does not replace the Newtonian rows (the inverse-dynamics check at the samples stays exact) and it
    loosens as O(h^2) with finer grids (a resolved motion never touches it)."""

    kind: str = field(default="com_consistency", init=False, repr=False)


@dataclass(frozen=True)
class MidpointDynamics(_GridGuard):
    """The Newtonian rows of the unactuated dofs also hold, to within ``tol``, at the middle of every
    interval: q_{i+1/2} = (q_i + q_{i+1}) / 2 (quaternions normalized), q' = (q_{i+1} - q_i) / h, q'' and the
    forces the average of the two samples'. Forces in units of the figure's weight m |g|, torques of
    m |g| L (L: the farthest body centre of mass from the figure's, at the reference pose). Intervals whose
    four-sample stencil touches a contact phase are skipped (the acceleration jumps there).

    Why: the sample rows (what ``mj_inverse`` checks) are exact for the central differences, however
    violently q changes between samples; a motion that whips a limb between two samples satisfies them
    with momentum from nowhere. A staggered second discretization of the same equations disagrees with
    them by O(h^2) on a resolved motion and by O(1) on such a whip, so bounding it keeps the motion
    resolved by its grid -- linear and angular momentum alike (``spacetime validate``'s between-samples
    check, made a constraint). It loosens as the grid is refined."""

    kind: str = field(default="midpoint_dynamics", init=False, repr=False)


@dataclass(frozen=True)
class Periodic(Goal):
    """The state at the end equals the state at the start, relabelled and shifted:
    q(T) = R q(0) + s and q'(T) = R q'(0), velocities the first differences at the ends divided by their steps.

    ``exclude``: dofs whose value may drift (e.g. the root's forward slide; its velocity still repeats).
    ``swap``: pairs ``"left=right"`` exchanged between start and end, ``negate``: dofs whose sign flips
    (R: the permutation and signs; a half cycle of a mirrored gait). ``shift``: pairs ``"dof=offset"``, the
    dof's end value its (relabelled) start value plus the offset (s; e.g. the forward slide advancing by the
    distance walked, speed x duration). ``exclude_velocity``: dofs whose velocity is not repeated (e.g. a
    floating root's, when a foot held on the floor at both ends already fixes it: repeating it as well poses
    rows that the contacts imply to first order and contradict at second, which no solver can meet).
    """

    exclude: tuple[str, ...] = ()
    swap: tuple[str, ...] = ()
    negate: tuple[str, ...] = ()
    shift: tuple[str, ...] = ()
    exclude_velocity: tuple[str, ...] = ()
    kind: str = field(default="periodic", init=False, repr=False)


@dataclass(frozen=True)
class HeelStrike(Goal):
    """One step of a periodic single-stance gait, closed by a plastic heel strike and a left/right relabel.

    The figure is planar, pinned to the world at its stance foot (its root hinge), and ``body``/``point`` is
    the swing foot. At the end of the horizon the swing foot touches the floor (z = ``height``), at
    ``step_length`` ahead of the stance foot along x when given; there it strikes the floor plastically:
    with the stance foot released (the pinned figure extended by a free translation of its root, mass
    matrix M_e(q) and swing-foot Jacobian J_e(q), both derived from the model)

        M_e (v+ - v-) = J_e^T Lambda,   J_e v+ = 0,   Lambda_z >= 0 (the impulse pushes),

    and |Lambda_x| <= ``mu`` Lambda_z when ``mu`` > 0. Then the legs swap roles and the step repeats:
    q(0) = R q(T) + r and q'(0) = R q'+(T), where the relabel (R, r) puts every body where its mirror
    was (``mirror``: pairs ``"a=b"`` of body names; default: the bodies whose names differ by
    left/right or stance/swing), derived from the kinematic tree (``transcription.impact``). Velocities at
    the ends are the second-order one-sided differences of the samples."""

    body: str = ""
    point: tuple[float, float, float] = (0.0, 0.0, 0.0)
    step_length: float | None = None
    height: float = 0.0
    mirror: tuple[str, ...] = ()
    mu: float = 0.0
    kind: str = field(default="heel_strike", init=False, repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "point", tuple(float(x) for x in _tup(self.point)))
        object.__setattr__(self, "mirror", tuple(str(x) for x in _tup(self.mirror)))
        if self.step_length is not None:
            object.__setattr__(self, "step_length", float(self.step_length))


@dataclass(frozen=True)
class Contact(Goal):
    """A body point touches the floor (z = ``height``) during ``when``: a mechanical constraint.

    During the phase the point stays put (sticking contact) and the floor pushes on it with a multiplier
    force F (an extra unknown per sample) that never pulls (F_z >= 0) and stays in the friction cone
    F_x^2 + F_y^2 <= mu^2 F_z^2 (on fine steps posed as linear rows: docs/decisions/006-linear-friction-rows-on-fine-steps.md).
    Outside the phase F = 0 and the point stays above the floor.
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
class Collisions(Goal):
    """The figure's whole collision geometry, from its MJCF model: every collision geom (box, capsule, sphere,
    cylinder, ellipsoid, convex mesh) stays above the floor (``floor``; the world's upward plane, when the
    model has one), and the pairs of the figure's own geoms that MuJoCo would collide (contype / conaffinity,
    parent-child filtering, ``<exclude>``, ``<pair>``) do not interpenetrate (``bodies``), at least ``margin``
    metres apart, on every sample of ``when`` and, with ``between``, at the middle of every interval.

    A geom that a ``Contact`` holds on the floor may touch it there. Rows are named after the floor or the
    body pair and the geoms (``collisions: head/base (cylinder geom3, box geom0)``), so a violated or
    infeasible one says which. ``spacetime.transcription.collisions`` says how each shape is posed."""

    floor: bool = True
    bodies: bool = True
    margin: float = 0.0
    between: bool = True
    kind: str = field(default="collisions", init=False, repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "margin", float(self.margin))


@dataclass(frozen=True)
class MusclePower(Cost):
    """Witkin & Kass's muscle power: h * sum_i sum_j (tau_j q_j')^2, the squared mechanical power of every
    actuator (motor or muscle) along its joint, integrated over the samples that carry forces."""

    kind: str = field(default="muscle_power", init=False, repr=False)
