"""Compiling the actuators' terms of articulated figures into rows and bounds: torque bounds (motors by
gear x ctrlrange or forcerange, muscles by their target range and force range), motor limits (joint speed
over every interval, the torque-speed line, mechanical power) and the floor-force limit (the total normal
contact force at most a multiple of the weight)."""

from __future__ import annotations

import casadi as ca
import numpy as np

from ..character.multibody import MUSCLE_CHANNEL
from ..errors import SceneError
from ..terms.articulated import FloorForce, Motor, TorqueBound
from ..terms.timing import samples_in
from .articulated import _block, _char
from .compilers import register_goal_compiler
from .multibody import CONTACT_PREFIX, MultibodyModel
from .nlp import Transcription
from .rows import Rows as _Block


def _torque_bound(tr: Transcription, goal: TorqueBound) -> list[_Block]:
    c = _char(tr, goal)
    motors = {a.name: a for a in c.motors}
    muscles = {a.name: a for a in c.muscles}
    for nm in goal.actuators:
        if nm not in motors and nm not in muscles:
            raise SceneError(f"goal {goal.name!r}.actuators",
                             f"actuators of the character: {', '.join(a.name for a in c.actuators)}", nm)
    names = list(goal.actuators) or [a.name for a in c.motors] + [
        a.name for a in c.muscles if a.ctrlrange is not None or a.forcerange is not None]
    idx = samples_in(goal.when, tr.times, 1, tr.n - 2)
    blocks = []
    for nm in names:
        if nm in muscles:
            blocks += _muscle_bound(tr, goal, muscles[nm], idx)
            continue
        rng = (-goal.max, goal.max) if goal.max is not None else motors[nm].torque_range()
        if rng is None:
            if goal.actuators:
                raise SceneError(f"goal {goal.name!r}.actuators", "motors with a ctrlrange (or give max)", nm)
            continue
        if not idx:
            continue
        if goal.is_soft or not tr.basis_u.is_identity:  # reduced force basis: a row on each sample value
            blocks.append(_block(goal, ca.vec(tr.channel(nm, idx)), rng[0], rng[1], tr.times[idx], idx))
        else:
            ix = tr.force_unknowns(nm, idx)
            tr.lbx[ix] = np.maximum(tr.lbx[ix], rng[0])
            tr.ubx[ix] = np.minimum(tr.ubx[ix], rng[1])
            tr.x_term[ix] = goal.name
    return blocks


def _muscle_bound(tr: Transcription, goal: TorqueBound, act, idx: list[int]) -> list[_Block]:
    """A muscle's MJCF ranges, as MuJoCo clamps them: its target within ctrlrange (bounds, or rows in a
    reduced force basis) and its force kp (target - gear q) - kv gear q' within forcerange (rows)."""
    key = f"goal {goal.name!r}.actuators"
    if goal.max is not None:
        raise SceneError(f"goal {goal.name!r}.max", "no max for a muscle (its MJCF forcerange bounds it)", goal.max)
    if act.ctrlrange is None and act.forcerange is None:
        raise SceneError(key, "muscles with a ctrlrange or forcerange in the MJCF file", act.name)
    if not idx:
        return []
    c = _char(tr, goal)
    k = [a.name for a in c.muscles].index(act.name)
    blocks = []
    if act.ctrlrange is not None:
        lo, hi = act.ctrlrange
        if goal.is_soft or not tr.basis_u.is_identity:
            blocks.append(_block(goal, ca.vec(tr.channel(MUSCLE_CHANNEL, idx)[k, :]), lo, hi, tr.times[idx], idx))
        else:
            ix = tr.force_unknowns(MUSCLE_CHANNEL, idx)[:, k]
            tr.lbx[ix] = np.maximum(tr.lbx[ix], lo)
            tr.ubx[ix] = np.minimum(tr.ubx[ix], hi)
            tr.x_term[ix] = goal.name
    if act.forcerange is not None:
        _, force, _ = _actuator_samples(tr, [act], idx)
        blocks.append(_block(goal, ca.vec(force[0, :]), act.forcerange[0], act.forcerange[1], tr.times[idx], idx))
    return blocks


def _actuator_samples(tr: Transcription, acts: list, idx: list[int]) -> tuple[ca.MX, ca.MX, ca.MX]:
    """For ``acts`` on the force-carrying samples ``idx``: the central velocity q' of each one's joint, its
    own force (a motor's channel value, a muscle's kp (target - gear q) - kv gear q') and its generalized
    force along the joint (gear x force for a muscle), each (len(acts) x len(idx))."""
    model: MultibodyModel = tr.model
    c = model.character
    qm, q, qp = (ca.SX.sym(s, c.nq) for s in ("qm", "q", "qp"))
    u = ca.SX.sym("u", model.nu)
    hm, hp = ca.SX.sym("hm"), ca.SX.sym("hp")
    v, _ = model.differences_on(tr.grid, qm, q, qp, hm, hp)
    motors = [a.name for a in c.motors]
    muscles = [a.name for a in c.muscles]
    vel, force, gen = [], [], []
    for a in acts:
        j = c.joints[a.joint]
        vel.append(v[j.dadr])
        if a.kind == "motor":
            f = u[motors.index(a.name)]
            force.append(f)
            gen.append(f)
        else:
            f = a.kp * (u[len(motors) + muscles.index(a.name)] - a.gear * q[j.qadr]) - a.kv * a.gear * v[j.dadr]
            force.append(f)
            gen.append(a.gear * f)
    fn = ca.Function("actuators", [qm, q, qp, u, hm, hp], [ca.vertcat(*vel), ca.vertcat(*force), ca.vertcat(*gen)])
    Hm, Hp = tr.step_rows(idx)
    return fn.map(len(idx))(tr.Q[:, [i - 1 for i in idx]], tr.Q[:, idx], tr.Q[:, [i + 1 for i in idx]],
                            tr.U[:, [i - 1 for i in idx]], Hm, Hp)


def _motor(tr: Transcription, goal: Motor) -> list[_Block]:
    c = _char(tr, goal)
    key = f"goal {goal.name!r}"
    byname = {a.name: a for a in c.actuators}
    for nm in goal.actuators:
        if nm not in byname:
            raise SceneError(f"{key}.actuators", f"actuators of the character: {', '.join(byname) or '(none)'}", nm)
    acts = [byname[nm] for nm in goal.actuators] or list(c.actuators)
    if not acts:
        raise SceneError(f"{key}.actuators", "a character with actuators", "none in its MJCF file")
    for k in ("max_speed", "max_power", "max_torque"):
        v = getattr(goal, k)
        if v is not None and not v > 0:
            raise SceneError(f"{key}.{k}", "a positive number", v)
    if goal.max_speed is None and goal.max_power is None:
        raise SceneError(key, "at least one of max_speed, max_power", None)
    if goal.torque_speed and goal.max_speed is None:
        raise SceneError(f"{key}.torque_speed", "max_speed too (the speed at which the torque reaches zero)", True)
    ranges = []
    if goal.torque_speed:
        for a in acts:
            rng = (-goal.max_torque, goal.max_torque) if goal.max_torque is not None else a.generalized_range()
            if rng is None:
                raise SceneError(f"{key}.max_torque", f"a number (actuator {a.name!r} has no ctrlrange or forcerange "
                                 "in its MJCF file)", None)
            if not rng[0] <= 0 <= rng[1]:
                raise SceneError(f"{key}.actuators", "actuators whose force range contains zero", a.name)
            ranges.append(rng)
    blocks = []
    inside = set(samples_in(goal.when, tr.times))
    if goal.max_speed is not None:
        ivs = [i for i in range(1, tr.n) if i in inside and i - 1 in inside]    # intervals [i-1, i]
        if ivs:
            dofs = [c.joints[a.joint].qadr for a in acts]
            D = tr.Q[dofs, ivs] - tr.Q[dofs, [i - 1 for i in ivs]]
            if tr.free_time:  # every step is the unknown h
                speed = D / tr.hs
            elif tr.grid.H is not None:  # free switch times: the steps are symbolic
                speed = tr.grid.divided(D, [i - 1 for i in ivs])
            else:
                steps = np.diff(np.asarray(tr.times, float))[[i - 1 for i in ivs]]
                speed = D * ca.DM(np.tile(1.0 / steps, (len(dofs), 1)))
            blocks.append(_block(goal, ca.vec(speed), -goal.max_speed, goal.max_speed, tr.times[ivs], ivs))
    idx = [i for i in range(1, tr.n - 1) if i in inside]
    if not idx or not (goal.torque_speed or goal.max_power is not None):
        return blocks
    V, _, T = _actuator_samples(tr, acts, idx)
    if goal.torque_speed:
        w = goal.max_speed
        lo = np.array([r[0] for r in ranges])[:, None] * np.ones((1, len(idx)))
        hi = np.array([r[1] for r in ranges])[:, None] * np.ones((1, len(idx)))
        for s in (1.0, -1.0):   # tau + s (hi / w) q' <= hi and tau - s (|lo| / w) q' >= lo
            blocks.append(_block(goal, ca.vec(T + s * ca.DM(hi / w) * V), -np.inf, hi.ravel(order="F"),
                                 tr.times[idx], idx))
            blocks.append(_block(goal, ca.vec(T - s * ca.DM(-lo / w) * V), lo.ravel(order="F"), np.inf,
                                 tr.times[idx], idx))
    if goal.max_power is not None:
        blocks.append(_block(goal, ca.vec(T * V), -goal.max_power, goal.max_power, tr.times[idx], idx))
    return blocks


def _floor_force(tr: Transcription, goal: FloorForce) -> list[_Block]:
    c = _char(tr, goal)
    key = f"goal {goal.name!r}"
    if not goal.max_weights > 0:
        raise SceneError(f"{key}.max_weights", "a positive number (the floor's force in weights)", goal.max_weights)
    names = [k.name for k in tr.model.contacts]
    for nm in goal.contacts:
        if nm not in names:
            raise SceneError(f"{key}.contacts", f"names of the scene's contacts: {', '.join(names) or '(none)'}", nm)
    names = list(goal.contacts) or names
    idx = samples_in(goal.when, tr.times, 1, tr.n - 2)
    if not names or not idx:
        return []
    weight = sum(b.mass for b in c.bodies) * float(np.linalg.norm(c.gravity))
    Fz = sum(tr.channel(CONTACT_PREFIX + nm, idx)[2, :] for nm in names)
    return [_block(goal, ca.vec(Fz), -np.inf, goal.max_weights * weight, tr.times[idx], idx)]


for _cls, _fn in ((TorqueBound, _torque_bound), (Motor, _motor), (FloorForce, _floor_force)):
    register_goal_compiler(_cls, _fn)
