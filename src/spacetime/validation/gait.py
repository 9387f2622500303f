"""Periodic gaits: several steps in a row in MuJoCo, each closed by MuJoCo's own heel strike and the relabel.

A motion solved with a ``heel_strike`` goal is one step of a gait. Here MuJoCo walks it ``cycles`` times:
each step is the closed-loop replay of the plan (feedforward + the same time-varying LQR gains every step:
``periodic_gains``, the Riccati recursion carried through the strike to its periodic fixed point;
``replay.rollout``); at its end the simulated state goes through a plastic impact
posed with MuJoCo's quantities -- the figure's MJCF with two slides added on its root (the stance foot
released), ``mj_fullM`` and ``mj_jac`` of the swing foot there:

    [[M, -J^T], [J, 0]] [v+; Lambda] = [M v-; 0]

-- and through the relabel, measured with MuJoCo's kinematics (each body's angle in the plane is affine in
q; the pose that puts every body at its mirror's angle). The next step starts from there. A physical
periodic gait keeps every step's end near the plan's: the feedback stays small against the feedforward and
the relabelled state after each strike near the plan's start.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..character.mirror import mirror_permutation
from ..motion import Motion
from .common import controls, model_of, plan_velocities
from .replay import CLOSED_LOOP_MAX_CORRECTION, CLOSED_LOOP_MAX_ERROR, linearize, riccati, rollout

CYCLES = 5


@dataclass
class GaitReport:
    cycles: int
    step_errors: list[float] = field(default_factory=list)   # |x_after strike - x_plan(0)| per step (q and v)
    final_errors: list[float] = field(default_factory=list)  # |q_sim(T) - q_plan(T)| per step
    impulses: list[float] = field(default_factory=list)      # the strike's vertical impulse per step (N s)
    correction_rms: float = 0.0                               # feedback RMS over every step
    feedforward_rms: float = 0.0

    @property
    def correction_ratio(self) -> float:
        return self.correction_rms / max(self.feedforward_rms, 1e-12)

    @property
    def ok(self) -> bool:
        return (self.correction_ratio <= CLOSED_LOOP_MAX_CORRECTION
                and max(self.final_errors) <= CLOSED_LOOP_MAX_ERROR and min(self.impulses) > 0)


def heel_strike_of(motion: Motion) -> dict | None:
    """The scene's ``heel_strike`` goal (its table), or None."""
    scene = motion.scene if isinstance(motion.scene, dict) else {}
    for g in scene.get("constraint", []) or []:
        if isinstance(g, dict) and g.get("type") == "heel_strike" and g.get("weight") is None:
            return g
    return None


def _released(motion: Motion):
    """The figure's MJCF with two slides (x, z) added on its root body after its joints (the stance foot
    released; any coordinates of the free root give the same impact), and where the released model keeps
    the figure's own velocity and position coordinates."""
    import mujoco

    spec = mujoco.MjSpec.from_file(str(motion.model_path()))
    for tendon in list(spec.tendons) if (motion.scene.get("character", {}) or {}).get("strip") else []:
        spec.delete(tendon)
    root = spec.worldbody.first_body()
    for name, axis in (("__released_x", [1.0, 0.0, 0.0]), ("__released_z", [0.0, 0.0, 1.0])):
        root.add_joint(name=name, type=mujoco.mjtJoint.mjJNT_SLIDE, axis=axis)
    me = spec.compile()
    own = [k for k in range(me.njnt)   # the figure's joints, in their order (the slides follow the root's)
           if mujoco.mj_id2name(me, mujoco.mjtObj.mjOBJ_JOINT, k) not in ("__released_x", "__released_z")]
    dof, qadr = np.array([me.jnt_dofadr[k] for k in own]), np.array([me.jnt_qposadr[k] for k in own])
    return me, dof, qadr


def strike(me, dof: np.ndarray, qadr: np.ndarray, q: np.ndarray, v: np.ndarray, body: str,
           point) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """MuJoCo's plastic impact of ``body``/``point`` with the floor, the root released: (v+ of the pinned
    figure's dofs, Lambda along world x and z, the released root's slide velocities after: along its axes
    as its hinge turns them)."""
    import mujoco

    d = mujoco.MjData(me)
    d.qpos[qadr] = q
    mujoco.mj_forward(me, d)
    M = np.zeros((me.nv, me.nv))
    mujoco.mj_fullM(me, d, M)
    b = mujoco.mj_name2id(me, mujoco.mjtObj.mjOBJ_BODY, body)
    p = d.xpos[b] + d.xmat[b].reshape(3, 3) @ np.asarray(point, float)
    jp = np.zeros((3, me.nv))
    mujoco.mj_jac(me, d, jp, None, p, b)
    J = jp[[0, 2]]
    vm = np.zeros(me.nv)
    vm[dof] = v
    K = np.block([[M, -J.T], [J, np.zeros((2, 2))]])
    x = np.linalg.solve(K, np.r_[M @ vm, 0.0, 0.0])
    vp, lam = x[:me.nv], x[me.nv:]
    rest = np.setdiff1d(np.arange(me.nv), dof)
    return vp[dof], lam, vp[rest]


def periodic_gains(m, t: np.ndarray, Q: np.ndarray, V: np.ndarray, C: np.ndarray, step_map,
                   iterations: int = 50) -> list[np.ndarray]:
    """TVLQR gains for the step repeated through ``step_map`` (the strike and relabel): the Riccati
    recursion of ``replay.riccati`` whose terminal cost-to-go is the start's carried back through the step
    map's Jacobian D (P_T = D^T P_0 D), iterated to its periodic fixed point (hinge figures: q and v in
    the plain coordinates)."""
    As, Bs, _ = linearize(m, t, Q, V, C)
    x = np.r_[Q[-1], V[-1]]
    eps = 1e-6
    D = np.column_stack([(step_map(x + eps * e) - step_map(x - eps * e)) / (2 * eps) for e in np.eye(len(x))])
    K, P0 = riccati(As, Bs, C)
    PT = None
    for _ in range(iterations):
        new = D.T @ P0 @ D
        if PT is not None and np.linalg.norm(new - PT) <= 1e-9 * np.linalg.norm(new):
            break
        PT = new
        K, P0 = riccati(As, Bs, C, terminal=PT)
    return K


def gait_cycles(motion: Motion, cycles: int = CYCLES, timestep: float = 1e-4) -> GaitReport | None:
    """Walk the motion's step ``cycles`` times in MuJoCo through its heel strike (module docstring);
    None for a motion without a hard ``heel_strike`` goal."""
    import mujoco

    hs = heel_strike_of(motion)
    if hs is None:
        return None
    m = model_of(motion)
    m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT) | int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT)
    t, Q = np.asarray(motion.times, float), np.asarray(motion.q, float)
    C = controls(motion, m)
    V = plan_velocities(m, Q, t)
    names = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, b) or f"body{b}" for b in range(1, m.nbody)]
    R, r = relabel_measured(m, mirror_permutation(names, tuple(hs.get("mirror", ()) or ()), "mirror"))
    me, dof, qadr = _released(motion)
    body, point = hs["body"], hs.get("point", (0.0, 0.0, 0.0))

    def step_map(x: np.ndarray) -> np.ndarray:     # the state at T -> the next step's state at 0
        v_plus = strike(me, dof, qadr, x[:m.nq], x[m.nq:], body, point)[0]
        return np.r_[R @ x[:m.nq] + r, R @ v_plus]

    K = periodic_gains(m, t, Q, V, C, step_map)
    rep = GaitReport(cycles)
    q, v = Q[0].copy(), V[0].copy()
    fb, ff = [], []
    for _ in range(cycles):
        ro = rollout(m, t, Q, V, C, K, q, v, timestep)
        fb.append(ro.feedback)
        ff.append(ro.feedforward)
        rep.final_errors.append(float(np.linalg.norm(ro.final_dq)))
        v_plus, lam, _ = strike(me, dof, qadr, ro.qpos, ro.qvel, body, point)
        rep.impulses.append(float(lam[1]))
        q, v = R @ ro.qpos + r, R @ v_plus
        rep.step_errors.append(float(np.linalg.norm(np.r_[q - Q[0], v - V[0]])))
    fb, ff = np.concatenate(fb), np.concatenate(ff)
    rep.correction_rms, rep.feedforward_rms = float(np.sqrt(np.mean(fb**2))), float(np.sqrt(np.mean(ff**2)))
    return rep


def _body_angles(m, q: np.ndarray) -> np.ndarray:
    """Every body's angle about +y in the plane (MuJoCo's kinematics)."""
    import mujoco

    d = mujoco.MjData(m)
    d.qpos[:] = q
    mujoco.mj_kinematics(m, d)
    R = d.xmat[1:].reshape(-1, 3, 3)
    return np.arctan2(R[:, 0, 2], R[:, 0, 0])


def relabel_measured(m, perm: list[int]) -> tuple[np.ndarray, np.ndarray]:
    """(R, r) with theta(R q + r) = P theta(q): the body angles are affine in q for a planar hinge chain,
    so A and theta_0 come from MuJoCo's kinematics at q_0 and q_0 + e_k."""
    q0 = np.array(m.qpos0, float)
    th0 = _body_angles(m, q0)
    A = np.column_stack([_body_angles(m, q0 + np.eye(m.nq)[k]) - th0 for k in range(m.nq)])
    A = np.round(A, 9)  # +-1 and 0 for a chain of hinges about one axis
    P = np.eye(len(perm))[perm]
    Ainv = np.linalg.inv(A)
    R = Ainv @ P @ A
    return R, q0 + Ainv @ (P @ th0 - th0) - R @ q0
