"""The discrete work-energy balance on the samples."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..motion import Motion, spacings
from .common import central, model_of


@dataclass
class EnergyReport:
    """Discrete work-energy balance on the samples: E_k - E_1 against the work of actuators, contact forces
    and damping (trapezoid rule over each interval), with velocities by central differences. A motion that
    obeys its dynamics balances to O(h^2); what does not balance is energy from nowhere."""
    worst_step: float              # worst |dE - dW| over one interval (J)
    worst_time: float              # where (the interval's end sample)
    net: float                     # E_{n-2} - E_1 - W over the whole motion (J)
    scale: float                   # the largest |E_k - E_1| (J), for a relative reading
    per_step: np.ndarray | None = None  # [n-3] dE - dW over each interval [t_k, t_{k+1}], k = 1 .. n-3 (J)
    weight_length: float = 0.0     # m g L of the figure (J): the energy scale of lifting it by its own size

    @property
    def total(self) -> float:
        """Sum over the intervals of |dE - dW| (J): the energy from nowhere, however it is spread."""
        return float(np.abs(self.per_step).sum()) if self.per_step is not None else self.worst_step

    @property
    def relative(self) -> float:
        """``total`` over the motion's energy scale, max(energy span, m g L)."""
        return self.total / max(self.scale, self.weight_length, 1e-12)


def energy_balance(motion: Motion, m=None) -> EnergyReport:
    import mujoco

    m = model_of(motion) if m is None else m
    m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT) | int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
    m.opt.enableflags |= int(mujoco.mjtEnableBit.mjENBL_ENERGY)
    d = mujoco.MjData(m)
    Q = np.asarray(motion.q, float)
    t = np.asarray(motion.times, float)
    n = len(t)
    dt = spacings(t)
    G = np.nan_to_num(motion.generalized_forces(m.nv))
    contacts = [(np.nan_to_num(np.asarray(ct.force, float)), np.asarray(ct.point, float))
                for ct in motion.contacts.values()]
    E, P = np.zeros(n), np.zeros(n)          # energy and power at the samples (velocities: ``central``)
    a, b = np.zeros(m.nv), np.zeros(m.nv)
    for k in range(1, n - 1):
        mujoco.mj_differentiatePos(m, a, 1.0, Q[k - 1], Q[k])
        mujoco.mj_differentiatePos(m, b, 1.0, Q[k], Q[k + 1])
        d.qpos[:], d.qvel[:] = Q[k], central(a, b, dt[k - 1], dt[k])[0]
        mujoco.mj_forward(m, d)
        E[k] = float(d.energy.sum())
        w = (G[k] + d.qfrc_damper) @ d.qvel
        for F, p in contacts:
            w += F[k] @ central(p[k] - p[k - 1], p[k + 1] - p[k], dt[k - 1], dt[k])[0]
        P[k] = w
    from .intervals import figure_length

    mgl = float(mujoco.mj_getTotalmass(m)) * float(np.linalg.norm(m.opt.gravity)) * figure_length(m, Q)
    if n < 4:
        return EnergyReport(0.0, float("nan"), 0.0, 0.0, np.zeros(0), mgl)
    # the work over [t_k, t_{k+1}] by the trapezoid rule
    step = (E[2:n - 1] - E[1:n - 2]) - 0.5 * dt[1:n - 2] * (P[2:n - 1] + P[1:n - 2])
    k = int(np.argmax(np.abs(step)))
    return EnergyReport(float(abs(step[k])), float(t[k + 2]), float(step.sum()),
                        float(np.max(np.abs(E[1:n - 1] - E[1]))), step, mgl)
