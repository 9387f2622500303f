"""Articulated figures loaded from MuJoCo MJCF files (plain data: reads the compiled MjModel, no CasADi).

A ``Multibody`` is a tree of rigid bodies connected by hinge, slide, ball and free joints. Its generalized
coordinates are MuJoCo's ``qpos`` (``nq``, quaternions w x y z for ball and free joints) and its velocities
MuJoCo's ``qvel`` (``nv``; angular velocities of ball and free joints in the body's own frame, linear
velocity of a free joint in the world frame). Everything the dynamics need -- masses, centres of mass,
inertias, joint axes, anchors, ranges, damping, armature, stiffness, actuator gears and control ranges --
is read from the *compiled* ``MjModel`` (so MJCF defaults, ``inertiafromgeom`` and friends are MuJoCo's).

MJCF features we do not model yet (tendons, equality constraints, fluid forces, friction loss,
gravity compensation, mocap bodies, actuators other than joint motors and position servos, ...) raise a
``SceneError`` naming the element, never silently ignored.

Actuators come in two kinds:
- ``motor`` (MJCF ``<motor>``): a torque motor. Its force channel, named after the actuator, is the
  generalized force it applies (gear * ctrl), bounded by gear * ctrlrange.
- ``muscle`` (MJCF ``<position kp kv>``): the seed's muscle, a spring towards a target,
  f = gear * (kp (target - gear q) - kv gear q'). All muscle targets form one force channel,
  ``muscle_targets``, which is the unknown trajectory.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

import numpy as np

from ..errors import SceneError
from .base import Character, ForceChannel

JOINT_TYPES = {0: "free", 1: "ball", 2: "slide", 3: "hinge"}
NQ_OF = {"free": 7, "ball": 4, "slide": 1, "hinge": 1}
NV_OF = {"free": 6, "ball": 3, "slide": 1, "hinge": 1}
MUSCLE_CHANNEL = "muscle_targets"


@dataclass(frozen=True)
class Joint:
    name: str
    type: str                       # hinge | slide | ball | free
    body: int                       # index into Multibody.bodies
    axis: tuple[float, float, float]
    pos: tuple[float, float, float]  # anchor in the body frame
    qadr: int
    dadr: int
    qpos0: tuple[float, ...]        # reference configuration (MJCF ``ref``): hinge angle = qpos - qpos0
    range: tuple[float, float] | None
    damping: tuple[float, ...]      # per dof
    armature: tuple[float, ...]     # per dof
    stiffness: float
    springref: tuple[float, ...]

    @property
    def nq(self) -> int:
        return NQ_OF[self.type]

    @property
    def nv(self) -> int:
        return NV_OF[self.type]


@dataclass(frozen=True)
class Body:
    name: str
    parent: int                     # index into Multibody.bodies, -1 for the world
    pos: tuple[float, float, float]  # frame in the parent frame (MJCF pos / quat)
    quat: tuple[float, float, float, float]
    mass: float
    com: tuple[float, float, float]  # centre of mass in the body frame
    inertia: tuple[float, float, float]  # principal moments about the COM
    iquat: tuple[float, float, float, float]  # principal axes in the body frame
    joints: tuple[int, ...]

    def mass_moments(self) -> np.ndarray:
        """The 4x4 mass-moment matrix M = integral of [x;1][x;1]^T dm in the body frame (Witkin & Kass)."""
        R = quat_to_matrix(np.asarray(self.iquat))
        D = np.diag(self.inertia)
        # Second moment about the COM from the inertia tensor: S = tr(I)/2 Id - I.
        S = R @ (0.5 * np.trace(D) * np.eye(3) - D) @ R.T
        c = np.asarray(self.com)
        M = np.zeros((4, 4))
        M[:3, :3] = S + self.mass * np.outer(c, c)
        M[:3, 3] = M[3, :3] = self.mass * c
        M[3, 3] = self.mass
        return M


@dataclass(frozen=True)
class Actuator:
    name: str
    kind: str                       # motor | muscle
    joint: int                      # index into Multibody.joints
    gear: float
    ctrlrange: tuple[float, float] | None
    forcerange: tuple[float, float] | None
    kp: float = 0.0
    kv: float = 0.0

    def torque_range(self) -> tuple[float, float] | None:
        """Bounds on the generalized force a motor applies: gear * (ctrlrange clipped to forcerange)."""
        lo, hi = -np.inf, np.inf
        if self.ctrlrange is not None:
            lo, hi = self.ctrlrange
        if self.forcerange is not None:
            lo, hi = max(lo, self.forcerange[0]), min(hi, self.forcerange[1])
        if not (np.isfinite(lo) or np.isfinite(hi)):
            return None
        a, b = self.gear * lo, self.gear * hi
        return (min(a, b), max(a, b))

    def generalized_range(self) -> tuple[float, float] | None:
        """Bounds on the generalized force along the joint: a motor's ``torque_range``; a muscle's
        gear x forcerange (its force is clamped to forcerange, then geared), None without one."""
        if self.kind == "motor":
            return self.torque_range()
        if self.forcerange is None:
            return None
        a, b = self.gear * self.forcerange[0], self.gear * self.forcerange[1]
        return (min(a, b), max(a, b))


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    w, x, y, z = np.asarray(q, float) / np.linalg.norm(q)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def _name(model, objtype, i: int, fallback: str) -> str:
    import mujoco

    nm = mujoco.mj_id2name(model, objtype, i)
    return nm if nm else fallback


def actuator_name(model, a: int) -> str:
    """The name actuator ``a`` of a compiled MuJoCo model goes by in a Motion's ``forces``: the MJCF's, or
    ``actuator<a>`` when it has none. Every reader of a motion's actuation maps actuators by this."""
    import mujoco

    return _name(model, mujoco.mjtObj.mjOBJ_ACTUATOR, a, f"actuator{a}")


@dataclass
class Multibody(Character):
    """An articulated figure from an MJCF file.

    ``dynamics`` chooses how the transcription writes the Newtonian constraint: ``"lagrange"`` (the seed's
    tr(dW/dq M W''^T) form, the default) or ``"newton_euler"`` (the recursive algorithm, the same forces,
    checked against the first and mj_inverse). ``discretization`` chooses how the samples enter it:
    ``"central"`` (default: central differences for q' and q'') or ``"variational"`` (discrete
    Euler-Lagrange equations of the midpoint discrete Lagrangian; hinge and slide joints only). ``strip`` names MJCF sections to delete before compiling (only ``"tendon"`` is allowed): a way to
    load a model that uses a feature we do not model, on purpose and visibly (the tests do it for
    gymnasium's humanoid, whose two fixed tendons only carry range limits).
    """

    path: str | Path
    strip: Sequence[str] = ()
    name: str = ""
    dynamics: str = "lagrange"  # or "newton_euler": the same forces by the recursive algorithm (faster)
    discretization: str = "central"  # or "variational": discrete Euler-Lagrange rows (no quaternions)
    bodies: list[Body] = field(init=False)
    joints: list[Joint] = field(init=False)
    actuators: list[Actuator] = field(init=False)
    gravity: tuple[float, float, float] = field(init=False)
    timestep: float = field(init=False)

    def __post_init__(self) -> None:
        if self.dynamics not in ("lagrange", "newton_euler"):
            raise SceneError("character.dynamics", "'lagrange' (the seed's) or 'newton_euler'", self.dynamics)
        self.path = Path(self.path)
        if not self.name:
            self.name = self.path.stem
        self._model = compile_mjcf(self.path, tuple(self.strip))
        _check_supported(self._model, str(self.path))
        self._read(self._model)
        if self.discretization not in ("central", "variational"):
            raise SceneError("character.discretization", "'central' (default) or 'variational'",
                             self.discretization)
        if self.discretization == "variational":
            quat = [j.name for j in self.joints if j.type in ("ball", "free")]
            if quat:
                raise SceneError("character.discretization",
                                 "'central' for a figure with ball/free joints (the variational rows are "
                                 f"written for hinge and slide joints only; this one has {', '.join(quat)})",
                                 self.discretization)

    # -- reading the compiled model -------------------------------------------------------------------------
    def _read(self, m) -> None:
        import mujoco

        OB, OJ = mujoco.mjtObj.mjOBJ_BODY, mujoco.mjtObj.mjOBJ_JOINT
        self.gravity = tuple(float(v) for v in m.opt.gravity)
        if m.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_GRAVITY:
            self.gravity = (0.0, 0.0, 0.0)
        self.timestep = float(m.opt.timestep)
        bodies: list[Body] = []
        joints: list[Joint] = []
        for b in range(1, m.nbody):
            jnts = tuple(range(m.body_jntadr[b], m.body_jntadr[b] + m.body_jntnum[b])) if m.body_jntnum[b] else ()
            bodies.append(Body(
                name=_name(m, OB, b, f"body{b}"), parent=int(m.body_parentid[b]) - 1,
                pos=tuple(m.body_pos[b]), quat=tuple(m.body_quat[b]), mass=float(m.body_mass[b]),
                com=tuple(m.body_ipos[b]), inertia=tuple(m.body_inertia[b]), iquat=tuple(m.body_iquat[b]),
                joints=jnts))
        for j in range(m.njnt):
            t = JOINT_TYPES[int(m.jnt_type[j])]
            qa, da = int(m.jnt_qposadr[j]), int(m.jnt_dofadr[j])
            nq, nv = NQ_OF[t], NV_OF[t]
            joints.append(Joint(
                name=_name(m, OJ, j, f"joint{j}"), type=t, body=int(m.jnt_bodyid[j]) - 1,
                axis=tuple(m.jnt_axis[j]), pos=tuple(m.jnt_pos[j]), qadr=qa, dadr=da,
                qpos0=tuple(m.qpos0[qa:qa + nq]),
                range=(float(m.jnt_range[j, 0]), float(m.jnt_range[j, 1])) if m.jnt_limited[j] else None,
                damping=tuple(m.dof_damping[da:da + nv]), armature=tuple(m.dof_armature[da:da + nv]),
                stiffness=float(m.jnt_stiffness[j]), springref=tuple(m.qpos_spring[qa:qa + nq])))
        acts: list[Actuator] = []
        for a in range(m.nu):
            nm = actuator_name(m, a)
            j = int(m.actuator_trnid[a, 0])
            kind = "muscle" if int(m.actuator_biastype[a]) == 1 else "motor"
            acts.append(Actuator(
                name=nm, kind=kind, joint=j, gear=float(m.actuator_gear[a, 0]),
                ctrlrange=tuple(m.actuator_ctrlrange[a]) if m.actuator_ctrllimited[a] else None,
                forcerange=tuple(m.actuator_forcerange[a]) if m.actuator_forcelimited[a] else None,
                kp=float(m.actuator_gainprm[a, 0]) if kind == "muscle" else 0.0,
                kv=float(-m.actuator_biasprm[a, 2]) if kind == "muscle" else 0.0))
        self.bodies, self.joints, self.actuators = bodies, joints, acts
        for a in acts:
            if joints[a.joint].type not in ("hinge", "slide"):
                raise SceneError(f"actuator {a.name!r}", "an actuator on a hinge or slide joint",
                                 f"a {joints[a.joint].type} joint", file=str(self.path))

    # -- Character ------------------------------------------------------------------------------------------
    @property
    def mj_model(self):
        """The compiled MuJoCo model (for validation and replay; the dynamics do not use it)."""
        return self._model

    @property
    def dof_names(self) -> list[str]:
        out: list[str] = []
        for j in self.joints:
            if j.type == "free":
                out += [f"{j.name}:{c}" for c in ("x", "y", "z", "qw", "qx", "qy", "qz")]
            elif j.type == "ball":
                out += [f"{j.name}:{c}" for c in ("qw", "qx", "qy", "qz")]
            else:
                out.append(j.name)
        return out

    @property
    def velocity_names(self) -> list[str]:
        """MuJoCo's dof order (qvel): one name per velocity component."""
        out: list[str] = []
        for j in self.joints:
            if j.type == "free":
                out += [f"{j.name}:{c}" for c in ("vx", "vy", "vz", "wx", "wy", "wz")]
            elif j.type == "ball":
                out += [f"{j.name}:{c}" for c in ("wx", "wy", "wz")]
            else:
                out.append(j.name)
        return out

    @property
    def nv(self) -> int:
        return len(self.velocity_names)

    @property
    def motors(self) -> list[Actuator]:
        return [a for a in self.actuators if a.kind == "motor"]

    @property
    def muscles(self) -> list[Actuator]:
        return [a for a in self.actuators if a.kind == "muscle"]

    @property
    def force_channels(self) -> list[ForceChannel]:
        chans = [ForceChannel(a.name, 1, (a.name,)) for a in self.motors]
        if self.muscles:
            chans.append(ForceChannel(MUSCLE_CHANNEL, len(self.muscles), tuple(a.name for a in self.muscles)))
        return chans

    @property
    def body_names(self) -> list[str]:
        return [b.name for b in self.bodies]

    def body_index(self, name: str | None) -> int:
        if name is None:
            return 0
        return self.body_names.index(name)

    def joint(self, name: str) -> Joint:
        for j in self.joints:
            if j.name == name:
                return j
        raise KeyError(name)

    def dof_index(self, name: str) -> int:
        """Index into q (qpos) of a dof named as in ``dof_names``."""
        return self.dof_names.index(name)

    @property
    def qpos0(self) -> np.ndarray:
        return np.array(self._model.qpos0, float)

    @property
    def rest_pose(self) -> np.ndarray:
        """Where the default guess stands the figure: the qpos of the MJCF's first keyframe
        (``<keyframe><key qpos=...>``, e.g. a legged figure standing on its feet), else ``qpos0``."""
        m = self._model
        return np.array(m.key_qpos[0] if m.nkey else m.qpos0, float)

    @property
    def is_planar(self) -> bool:
        """True when nothing can move out of the x-z plane (slides in x/z, hinges about y)."""
        for j in self.joints:
            a = np.asarray(j.axis)
            if j.type in ("ball", "free"):
                return False
            if j.type == "slide" and abs(a[1]) > 1e-12:
                return False
            if j.type == "hinge" and (abs(a[0]) > 1e-12 or abs(a[2]) > 1e-12):
                return False
        return all(abs(b.pos[1]) < 1e-12 for b in self.bodies) and self._frames_upright()

    def _frames_upright(self) -> bool:
        for b in self.bodies:
            q = np.asarray(b.quat)
            if abs(q[1]) > 1e-12 or abs(q[3]) > 1e-12:
                return False
        return True

    def describe(self) -> dict:
        d = {"type": "mjcf", "model": str(self.path)}
        if self.strip:
            d["strip"] = list(self.strip)
        if self.dynamics != "lagrange":
            d["dynamics"] = self.dynamics
        if self.discretization != "central":
            d["discretization"] = self.discretization
        return d


# -- compiling and checking ---------------------------------------------------------------------------------
def compile_mjcf(path: Path, strip: tuple[str, ...] = ()):
    """The compiled MjModel of an MJCF/URDF file, with the stripped element kinds deleted first."""
    import mujoco

    if not path.exists():
        raise SceneError("character.model", "an existing MJCF file", str(path))
    for s in strip:
        if s != "tendon":
            raise SceneError("character.strip", "only 'tendon' may be stripped", s, file=str(path))
    try:
        if strip:
            spec = mujoco.MjSpec.from_file(str(path))
            for t in list(spec.tendons):
                spec.delete(t)
            return spec.compile()
        return mujoco.MjModel.from_xml_path(str(path))
    except (ValueError, Exception) as exc:  # MuJoCo's parse/compile errors carry the element and line
        if isinstance(exc, SceneError):
            raise
        raise SceneError("character.model", f"an MJCF file MuJoCo can compile ({exc})".replace("\n", " "), None,
                         file=str(path)) from None


def _check_supported(m, file: str) -> None:
    """Refuse, by name, every MJCF feature whose physics we do not model."""
    import mujoco

    def bad(key: str, what: str, got: object = None):
        raise SceneError(key, what, got, file=file)

    OT, OE, OB, OJ = (mujoco.mjtObj.mjOBJ_TENDON, mujoco.mjtObj.mjOBJ_EQUALITY, mujoco.mjtObj.mjOBJ_BODY,
                      mujoco.mjtObj.mjOBJ_JOINT)
    if m.ntendon:
        bad(f"tendon {_name(m, OT, 0, 'tendon0')!r}", "no <tendon> elements (tendons are not modelled yet)",
            f"{m.ntendon} tendon(s)")
    if m.neq:
        bad(f"equality {_name(m, OE, 0, 'equality0')!r}",
            "no <equality> constraints (not modelled yet; use contact terms)", f"{m.neq} constraint(s)")
    if getattr(m, "nflex", 0):
        bad("flex", "no flexible bodies (not modelled)", m.nflex)
    if m.opt.density != 0 or m.opt.viscosity != 0 or np.any(m.opt.wind != 0):
        bad("option.density/viscosity/wind", "no fluid forces (not modelled)",
            [m.opt.density, m.opt.viscosity])
    for b in range(1, m.nbody):
        nm = _name(m, OB, b, f"body{b}")
        if m.body_mocapid[b] >= 0:
            bad(f"body {nm!r}", "no mocap bodies (not modelled)", "mocap")
        if m.body_gravcomp[b] != 0:
            bad(f"body {nm!r}.gravcomp", "no gravity compensation (not modelled)", float(m.body_gravcomp[b]))
    for j in range(m.njnt):
        nm = _name(m, OJ, j, f"joint{j}")
        t = int(m.jnt_type[j])
        if t not in JOINT_TYPES:
            bad(f"joint {nm!r}.type", "hinge, slide, ball or free", t)
        da = m.jnt_dofadr[j]
        if np.any(m.dof_frictionloss[da:da + NV_OF[JOINT_TYPES[t]]] != 0):
            bad(f"joint {nm!r}.frictionloss", "0 (dry friction is not modelled)", float(m.dof_frictionloss[da]))
        if JOINT_TYPES[t] in ("ball", "free") and m.jnt_stiffness[j] != 0:
            bad(f"joint {nm!r}.stiffness", "0 on ball and free joints (not modelled)", float(m.jnt_stiffness[j]))
        if JOINT_TYPES[t] == "free" and m.body_parentid[m.jnt_bodyid[j]] != 0:
            bad(f"joint {nm!r}", "a free joint only on a body whose parent is the world", "a nested free joint")
    for a in range(m.nu):
        nm = actuator_name(m, a)
        key = f"actuator {nm!r}"
        if int(m.actuator_trntype[a]) != int(mujoco.mjtTrn.mjTRN_JOINT):
            bad(f"{key}.transmission", "a joint transmission (joint=...)", "tendon/site/body transmission")
        if int(m.actuator_dyntype[a]) != 0:
            bad(f"{key}.dyntype", "no activation dynamics (<motor> or <position>)", int(m.actuator_dyntype[a]))
        gt, bt = int(m.actuator_gaintype[a]), int(m.actuator_biastype[a])
        gp, bp = m.actuator_gainprm[a], m.actuator_biasprm[a]
        motor = gt == 0 and bt == 0 and gp[0] == 1 and not np.any(gp[1:]) and not np.any(bp)
        servo = (gt == 0 and bt == 1 and np.isclose(bp[1], -gp[0]) and bp[0] == 0 and not np.any(gp[1:])
                 and not np.any(bp[3:]))
        if not (motor or servo):
            bad(key, "a <motor> (torque) or a <position kp kv> (muscle) actuator", "another actuator kind")
        if np.any(m.actuator_gear[a, 1:] != 0):
            bad(f"{key}.gear", "one gear number for a joint actuator", list(m.actuator_gear[a]))
