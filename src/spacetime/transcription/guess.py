"""Initial guesses: where the solver starts. Each returns a vector of unknowns for a Transcription.

    linear    straight lines between the root's position goals, the model's own forces (the default;
              for the particle: hover thrust, with which a straight line at constant speed obeys Newton)
    static    the same poses, with the forces that hold each pose still: u_i minimizes
              |r(q_i, q_i, q_i, u)|, the Newtonian residual at rest (exact when u enters linearly)
    motion    a previous Motion (or its motion.json), resampled to the new grid; a motion of another
              duration is stretched in time to fit the horizon
    arrays    user-given q [n, nq] (and optionally forces {name: [n, dim]}) on ``times`` or on the grid

``make_guess(tr, init)`` picks one from what ``init`` is (None, a name, a Motion, a path, a dict, an array).
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

import casadi as ca
import numpy as np

from ..terms.library import Position
from ..terms.timing import At
from .models import Step

if TYPE_CHECKING:
    from ..motion import Motion
    from .nlp import Transcription

GUESSES = ("linear", "static")


def root_targets(tr: "Transcription") -> list[tuple[float, np.ndarray]]:
    """(time, position) of the root's instant position goals: what the straight lines connect."""
    out = []
    for g in tr.problem.goals:
        if isinstance(g, Position) and g.body is None and isinstance(g.when, At):
            out.append((g.when.time(tr.problem.duration), np.asarray(g.value)))
    return out


def poses(tr: "Transcription") -> tuple[np.ndarray, np.ndarray | None]:
    """The default poses [n, nq] (and forces, when the model has its own): the model's guess for the
    problem (articulated figures: interpolated keyframes), else straight lines between position goals."""
    guess = tr.model.guess(tr.problem, tr.times)
    return guess if guess is not None else tr.model.default_guess(tr.times, root_targets(tr))


def linear(tr: "Transcription") -> np.ndarray:
    Q0, U0 = poses(tr)
    return tr.pack(Q0, tr.force_guess(Q0) if U0 is None else U0)


def balancing_forces(tr: "Transcription", Q: np.ndarray) -> np.ndarray:
    """Forces [n-2, nu] that hold each interior pose of ``Q`` [n, nq] at rest (least squares)."""
    nq, nu, m = tr.nq, tr.nu, tr.n - 2
    q, u = ca.SX.sym("q", nq), ca.SX.sym("u", nu)
    r = tr.model.stage_residual(Step.FIXED, tr.h)(q, q, q, u)
    nr = r.shape[0]  # residual rows: one per velocity coordinate (nv may differ from nq)
    F = ca.Function("rest", [q, u], [r, ca.jacobian(r, u)]).map(m)
    Qi = np.asarray(Q, float)[1:-1].T
    U = np.zeros((nu, m))
    for _ in range(3):  # Gauss-Newton: one step when the residual is linear in u
        R, J = (np.asarray(a) for a in F(Qi, U))
        J = J.reshape(nr, m, nu).transpose(1, 0, 2)  # per sample nr x nu
        for i in range(m):
            U[:, i] -= np.linalg.lstsq(J[i], R[:, i], rcond=None)[0]
    return U.T


def static(tr: "Transcription") -> np.ndarray:
    Q0, _ = poses(tr)
    return tr.pack(Q0, balancing_forces(tr, Q0))


def from_arrays(tr: "Transcription", q: np.ndarray, forces: dict[str, np.ndarray] | None = None,
                times: np.ndarray | None = None, duration: float | None = None,
                switches: np.ndarray | None = None) -> np.ndarray:
    """Unknowns from user arrays. ``q`` [len(times), nq]; ``forces`` {channel: [len(times), dim]}
    (NaN rows are ignored; missing channels come from the default guess). ``times`` defaults to an even
    spread over the horizon; times outside it are stretched onto it. ``switches``: free switch times to
    start from (the samples are read at the grid's times for them; default: the nominal grid's)."""
    q = np.asarray(q, float)
    if q.ndim != 2 or q.shape[1] != tr.nq:
        raise ValueError(f"initial q must be [samples, {tr.nq}] ({', '.join(tr.problem.character.dof_names)}), "
                         f"got shape {q.shape}")
    T = tr.problem.duration if duration is None else duration
    src = np.linspace(0.0, T, len(q)) if times is None else np.asarray(times, float)
    span = src[-1] - src[0]
    own = tr.times if switches is None else tr.grid.times_for(tr.problem.duration, switches)
    t_new = src[0] + (own / own[-1]) * span  # the old clock at each new sample
    Q = np.column_stack([np.interp(t_new, src, q[:, j]) for j in range(tr.nq)])
    _, U = tr.model.default_guess(tr.times, root_targets(tr))
    U = np.array(U, float)
    for name, cols in tr._channel_cols.items():
        if forces is None or name not in forces:
            continue
        F = np.asarray(forces[name], float)
        ok = ~np.isnan(F[:, 0])
        if ok.sum() < 1:
            continue
        for k, c in enumerate(cols):
            U[:, c] = np.interp(t_new[1:-1], src[ok], F[ok, k])
    extra = {} if switches is None else {"switches": switches}  # (only a grid with free switch times takes them)
    return tr.pack(Q, U, duration=span if tr.free_time else None, **extra)


def motion_switches(tr: "Transcription", motion: "Motion") -> np.ndarray | None:
    """The switch times of ``motion`` for ``tr``'s free switches (matched by range, clipped into it): the
    times it found (``Motion.switch_times``); None when ``tr`` has none or the motion found none of them."""
    if not tr.switching:
        return None
    found = {(s["min"], s["max"]): s["time"] for s in motion.switch_times or []}
    out = []
    for sw in tr.grid.switches:
        if sw.key not in found:
            return None
        out.append(min(max(found[sw.key], sw.min), sw.max))
    return np.array(out)


def from_motion(tr: "Transcription", motion: "Motion") -> np.ndarray:
    if list(motion.dofs) != list(tr.problem.character.dof_names):
        raise ValueError(f"the initial motion moves {motion.dofs}, but the character has "
                         f"{tr.problem.character.dof_names}")
    return from_arrays(tr, motion.q, motion.forces, motion.times, switches=motion_switches(tr, motion))


def make_guess(tr: "Transcription", init: Any = None) -> np.ndarray:
    """The vector of unknowns to start from. ``init``: None or "linear" (default), "static", a Motion,
    a path to a motion.json (or its folder), {"q": ..., "forces": ..., "times": ...}, or a full vector."""
    from ..motion import Motion

    if init is None or (isinstance(init, str) and init == "linear"):
        return linear(tr)
    if isinstance(init, str) and init == "static":
        return static(tr)
    if isinstance(init, Motion):
        return from_motion(tr, init)
    if isinstance(init, (str, Path)):
        return from_motion(tr, Motion.load(init))
    if isinstance(init, dict):
        return from_arrays(tr, init["q"], init.get("forces"), init.get("times"))
    x = np.asarray(init, float).ravel()
    if x.shape != (tr.nw,):
        raise ValueError(f"an initial vector of unknowns must have {tr.nw} entries, got {x.size}")
    return x


def force_guess(tr: "Transcription", Q: np.ndarray) -> np.ndarray:
    """Forces that best explain the positions Q: per sample, the (lightly regularized) least-squares
    solution of the Newtonian residual, which is linear in the forces, over the unknowns not fixed
    by bounds. With these, a guess is as close to obeying Newton as its positions allow."""
    n, nu = tr.n, tr.nu
    if n < 3 or nu == 0 or tr.basis_u.is_derived:  # derived forces are no unknowns: nothing to guess
        return np.zeros((max(n - 2, 0), nu))
    u = ca.SX.sym("u", nu)
    qs = [ca.SX.sym(k, tr.nq) for k in ("qm", "q", "qp")]
    if tr.uniform:
        r = tr.model.stage_residual(Step.FIXED, tr.h)(*qs, u)
        lin = ca.Function("lin", qs, [ca.substitute(r, u, ca.DM.zeros(nu)), ca.jacobian(r, u)]).map(n - 2)
        R0, J = lin(Q[:-2].T, Q[1:-1].T, Q[2:].T)
    else:
        hs = [ca.SX.sym("hm"), ca.SX.sym("hp")]
        r = tr.model.stage_residual(Step.STEPS)(*qs, u, *hs)
        lin = ca.Function("lin", qs + hs, [ca.substitute(r, u, ca.DM.zeros(nu)), ca.jacobian(r, u)]).map(n - 2)
        hm, hp = tr.interior_steps()
        R0, J = lin(Q[:-2].T, Q[1:-1].T, Q[2:].T, hm[None, :], hp[None, :])
    R0, J = np.asarray(R0), np.asarray(J)
    nr = R0.shape[0]
    U = np.zeros((n - 2, nu))
    sampled = tr.basis_u.is_identity  # else the bounds are on coefficients, not on these samples
    for i in range(n - 2):
        if sampled:
            lo, hi = tr.lbx[tr.u_idx[i]], tr.ubx[tr.u_idx[i]]
        else:
            lo, hi = np.full(nu, -np.inf), np.full(nu, np.inf)
        free = lo < hi
        A = J[:, i * nu:(i + 1) * nu][:, free]
        if A.size:
            scale = max(1.0, float(np.abs(A).max()))
            sol = np.linalg.lstsq(np.vstack([A, 1e-6 * scale * np.eye(A.shape[1])]),
                                  np.concatenate([-R0[:, i], np.zeros(A.shape[1])]), rcond=None)[0]
            U[i, free] = sol
        U[i] = np.clip(U[i], lo, hi)
    return U
