"""What the motion asks of its actuators and of the floor, read by MuJoCo, against the MJCF's ranges and the
scene's motor and floor-force limits."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..motion import Motion
from .common import _differences, controls, model_of

#: A limit counts as exceeded when the motion passes it by more than this fraction (solver tolerances are
#: far below it; a limit that was never imposed is passed by much more).
LIMIT_SLACK = 1e-3


@dataclass
class ActuatorReport:
    """Peaks over the interior samples: per actuator the joint speed |q'| (MuJoCo's differences of the
    samples, the transcription's central ones), the generalized force MuJoCo applies for the planned ctrl
    (``qfrc_actuator``, so clamped by ctrlrange and forcerange as MuJoCo clamps) and the power |tau q'|;
    the worst ctrl outside its ctrlrange; the total normal force of the contacts in weights. ``exceeded``
    lists the limits (the MJCF's ctrlrange, the scene's ``motor`` and ``floor_force``) the motion passes."""
    speed: dict[str, float]
    power: dict[str, float]
    ctrl_excess: dict[str, float]     # how far the planned ctrl leaves its ctrlrange (0 inside)
    floor_weights: float | None       # peak total normal contact force / (m |g|); None without contacts
    exceeded: list[str] = field(default_factory=list)


def _scene_terms(motion: Motion, kind: str) -> list[dict]:
    scene = motion.scene if isinstance(motion.scene, dict) else {}
    return [t for t in scene.get("constraint", []) or [] if isinstance(t, dict) and t.get("type") == kind
            and "weight" not in t]


def actuator_check(motion: Motion, m=None) -> ActuatorReport:
    import mujoco

    from ..character.multibody import actuator_name

    m = model_of(motion) if m is None else m
    Q = np.asarray(motion.q, float)
    t = np.asarray(motion.times, float)
    V, _ = _differences(m, Q, t)
    C = controls(motion, m)[1:-1]
    d = mujoco.MjData(m)
    names = [actuator_name(m, a) for a in range(m.nu)]
    speed, power, excess = {nm: 0.0 for nm in names}, {nm: 0.0 for nm in names}, {nm: 0.0 for nm in names}
    dof = [int(m.jnt_dofadr[m.actuator_trnid[a, 0]]) for a in range(m.nu)]
    for i in range(Q.shape[0] - 2):
        d.qpos[:], d.qvel[:], d.ctrl[:] = Q[i + 1], V[i], C[i]
        mujoco.mj_fwdPosition(m, d)
        mujoco.mj_fwdVelocity(m, d)
        mujoco.mj_fwdActuation(m, d)
        for a, nm in enumerate(names):
            w = abs(V[i, dof[a]])
            speed[nm] = max(speed[nm], w)
            power[nm] = max(power[nm], abs(d.actuator_force[a] * m.actuator_gear[a, 0]) * w)
            if m.actuator_ctrllimited[a]:
                lo, hi = m.actuator_ctrlrange[a]
                excess[nm] = max(excess[nm], lo - C[i, a], C[i, a] - hi)
    floor = None
    contacts = motion.extra.get("contacts") or {}
    if contacts:
        weight = float(np.sum(m.body_mass) * np.linalg.norm(m.opt.gravity))
        Fz = sum(np.nan_to_num(np.asarray(ct["force"], float)[:, 2]) for ct in contacts.values())
        floor = float(np.max(Fz)) / weight
    rep = ActuatorReport(speed, power, excess, floor)
    for nm in names:
        lo, hi = m.actuator_ctrlrange[names.index(nm)]
        if excess[nm] > LIMIT_SLACK * max(abs(lo), abs(hi), 1e-9):
            rep.exceeded.append(f"{nm}: ctrl {excess[nm]:.3g} outside its ctrlrange")
    for term in _scene_terms(motion, "motor"):
        for nm in term.get("actuators") or names:
            for key, got, what in (("max_speed", speed, "rad/s"), ("max_power", power, "W")):
                lim = term.get(key)
                if isinstance(lim, (int, float)) and nm in got and got[nm] > lim * (1 + LIMIT_SLACK):
                    rep.exceeded.append(f"{nm}: {key.replace('max_', '')} {got[nm]:.3g} {what} > {key} {lim:g}")
    for term in _scene_terms(motion, "floor_force"):
        lim = term.get("max_weights", 4.0)
        if floor is not None and not term.get("contacts") and floor > lim * (1 + LIMIT_SLACK):
            rep.exceeded.append(f"floor force {floor:.3g} x weight > max_weights {lim:g}")
    return rep
