"""Compiling contacts (``Contact``, ``NoPenetration``): multiplier forces, held points, friction rows.

A contact phase's force is a multiplier (channel ``contact:NAME``, 3 components per interior sample): zero
outside the phase, pushing (F_z >= 0) inside it, F_y = 0 for planar figures. The floor must do no work: the
contact point's central-difference velocity, the one the dynamics use, is zero on every sample that
carries a force, so the point is held (on the floor, not sliding) from one sample before the phase to one
after it, and above the floor outside. On a scene's terrain (``spacetime.character.terrain``) "on the floor"
is the point's clearance above the terrain's profile, and the cone and the push are posed in the ground's
frame at the point (along the slope, y, along the normal); the force stays a world-frame multiplier. Points of one rigid body share its motion: once an earlier contact
holds a point of the same body, a 3D figure keeps only the row that stops the body turning about it and a
planar figure's sticking row is linearly dependent (``Formulation.redundant_sticking``). The friction cone
is linear or quadratic rows (``friction_rows``, ``Formulation.linear_cone``). In a reduced force basis the
force is held to push by its coefficients or by rows on the samples (``Formulation.reduced_push_*``).
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import scipy.sparse as sp

from ..character.terrain import terrain_of
from ..errors import SceneError
from ..terms.articulated import Contact, NoPenetration
from ..terms.timing import samples_in
from .articulated import _block, _char, _weak_block
from .compilers import register_goal_compiler
from .multibody import CONTACT_PREFIX
from .nlp import Transcription
from .rows import Rows as _Block


def _heights(tr: Transcription, body, point, idx) -> ca.MX:
    return tr.model.points(tr.Q[:, list(idx)], body, point)


def _clearance(tr: Transcription, P) -> ca.MX:
    """The points' (3 x k) clearance above the ground, a column: z on the model's floor, else the distance
    to the terrain's profile (``Terrain.clearance``)."""
    t = terrain_of(tr.problem.character)
    if t is None or t.kind == "flat":
        return ca.vec(P[2, :]) if t is None or t.base == 0 else ca.vec(P[2, :]) - t.base
    return ca.vec(t.clearance(P[0, :], P[2, :]))


def _ground_frame(tr: Transcription, F, P):
    """The forces F (3 x k, world) at the points P in the ground's frame (along its slope, y, along its
    normal), so the cone and the push are the terrain's; F itself on flat ground."""
    t = terrain_of(tr.problem.character)
    if t is None or t.kind == "flat":
        return F
    tan, nrm = t.frame(P[0, :])
    return ca.vertcat(ca.sum1(tan * F), F[1, :], ca.sum1(nrm * F))


def pushes_on_samples(tr: Transcription) -> bool:
    """Whether a reduced force basis holds F_z >= 0 by rows on the samples (``Formulation.reduced_push_*``)."""
    return not tr.basis_u.is_identity and tr.formulation.reduced_push(tr.basis_u.basis.type) == "samples"


def friction_rows(F, mu: float, planar: bool, linear: bool, facets: int = 8):
    """The friction cone of the forces F (3 x k, one column per sample) as rows that must be >= 0, sample by
    sample: ``linear``, mu F_z -+ F_x (planar) or the ``facets``-sided pyramid inscribed in the cone (3D,
    mu cos(pi / facets) F_z - n_k . (F_x, F_y) for the facet normals n_k); else mu^2 F_z^2 - F_x^2 - F_y^2."""
    if not linear:
        return (mu**2 * F[2, :] ** 2 - F[0, :] ** 2 - F[1, :] ** 2).T
    if planar:
        return ca.vec(ca.vertcat(mu * F[2, :] - F[0, :], mu * F[2, :] + F[0, :]))
    th = np.pi * (2 * np.arange(facets) + 1) / facets  # facet normals in the x-y plane
    N = ca.DM(np.column_stack([np.cos(th), np.sin(th)]))
    return ca.vec(mu * np.cos(np.pi / facets) * ca.repmat(F[2, :], facets, 1) - ca.mtimes(N, F[0:2, :]))


def _contact(tr: Transcription, goal: Contact) -> list[_Block]:
    c = _char(tr, goal)
    if goal.body not in c.body_names:
        raise SceneError(f"goal {goal.name!r}.body", f"one of the character's bodies: {', '.join(c.body_names)}",
                         goal.body)
    if not goal.mu >= 0:
        raise SceneError(f"goal {goal.name!r}.mu", "a friction coefficient >= 0", goal.mu)
    n = tr.n
    on = samples_in(goal.when, tr.times)
    on_set = set(on)
    off = [i for i in range(n) if i not in on_set]
    blocks: list[_Block] = []
    ch = CONTACT_PREFIX + goal.name
    # Multiplier forces: zero outside the phase, pushing (F_z >= 0) inside; planar figures get F_y = 0.
    inner = [i for i in range(1, n - 1)]
    if tr.basis_u.is_identity:
        ix = tr.force_unknowns(ch, inner)
        for r, i in enumerate(inner):
            if i in on_set:
                tr.lbx[ix[r, 2]] = 0.0
                if c.is_planar:
                    tr.lbx[ix[r, 1]] = tr.ubx[ix[r, 1]] = 0.0
            else:
                tr.lbx[ix[r]] = tr.ubx[ix[r]] = 0.0
            tr.x_term[ix[r]] = goal.name
    else:
        _reduced_contact_force(tr, goal, ch, np.array([i in on_set for i in inner]), c.is_planar)
    if on:
        # The floor must do no work: the contact point's central-difference velocity, the one the
        # dynamics use, is zero on every sample that carries a force. So the point is held (on the floor,
        # not sliding) from one sample before the phase to one sample after it.
        held = sorted(set(on) | {i - 1 for i in on if i > 0} | {i + 1 for i in on if i < n - 1})
        off = [i for i in off if i not in set(held)]
        fin = [i for i in on if 0 < i < n - 1]
        on = held
        P = _heights(tr, goal.body, goal.point, on)
        weak = tr.weak(goal)  # a reduced position basis: weak rows, as many as it has coefficients there
        if weak:
            # the same point held by other contacts too (a take-off and a landing): the basis must separate them
            same = [g for g in tr.problem.goals if isinstance(g, Contact) and g.body == goal.body
                    and np.allclose(g.point, goal.point) and not g.is_soft]
            if len(same) > 1:
                tr._weak_test(goal, sorted(set().union(*(_held(tr, g) for g in same))))
            z = P[2, :] if terrain_of(tr.problem.character) is None else _clearance(tr, P).T
            blocks.append(_weak_block(tr, goal, z - goal.height, on))
        else:
            blocks.append(_block(goal, _clearance(tr, P) - goal.height, 0.0, 0.0, tr.times[on], on))
        # Sticking: the point does not slide while it touches (consecutive samples of the phase).
        # Points of one rigid body share its motion: in 3D, once an earlier contact of the problem holds a
        # point of the same body, this one only needs the row that stops the body turning about it, and a
        # third point none; the full rows would be linearly dependent.
        pairs = [k for k in range(1, len(on)) if on[k] == on[k - 1] + 1]
        earlier = [g for g in tr.problem.goals if isinstance(g, Contact) and g.body == goal.body]
        earlier = earlier[: earlier.index(goal)]
        held_by = [(g, set(_held(tr, g))) for g in earlier]
        full, turn = [], []
        redundant = c.is_planar and tr.formulation.redundant_sticking
        for k in pairs:
            i, im = on[k], on[k - 1]
            firsts = [g for g, hs in held_by if i in hs and im in hs]
            if not firsts or (redundant and not weak):  # reduced bases: left out (the row count decides)
                full.append(k)
            elif c.is_planar:
                continue  # both points' height rows fix the body's pitch, the first one's row its x
            elif len(firsts) == 1:
                turn.append((k, firsts[0]))
        if full:
            ax = [0] if c.is_planar else [0, 1]  # a planar figure's y never moves: no empty rows
            D = P[ax, full] - P[ax, [k - 1 for k in full]]
            st = [on[k] for k in full]
            if weak:
                blocks.append(_weak_block(tr, goal, D, st, differences=True))
            else:
                blocks.append(_block(goal, ca.vec(D), 0.0, 0.0, tr.times[st], st))
        for other in {id(g): g for _, g in turn}.values():
            ks = [k for k, g in turn if g is other]
            Po = _heights(tr, other.body, other.point, [on[k - 1] for k in ks])
            dP = P[0:2, ks] - P[0:2, [k - 1 for k in ks]]
            e = P[0:2, [k - 1 for k in ks]] - Po[0:2, :]
            row = e[0, :] * dP[1, :] - e[1, :] * dP[0, :]  # no turning about the other point
            st = [on[k] for k in ks]
            if weak:
                blocks.append(_weak_block(tr, goal, row, st, differences=True))
            else:
                blocks.append(_block(goal, row.T, 0.0, 0.0, tr.times[st], st))
        if fin:
            F = tr.channel(ch, fin)
            fm = tr.formulation  # (linear_cone resolved on the grid's finest step)
            Fg = _ground_frame(tr, F, P[:, [on.index(i) for i in fin]])
            blocks.append(_block(goal, friction_rows(Fg, goal.mu, c.is_planar, fm.linear_cone, fm.cone_facets), 0.0,
                                 np.inf, tr.times[fin], fin))
            if not fm.linear_cone and Fg is not F:
                # the quadratic cone holds both nappes: the terrain's normal force must push (on flat ground
                # the bound F_z >= 0 says it)
                blocks.append(_block(goal, Fg[2, :].T, 0.0, np.inf, tr.times[fin], fin))
            if pushes_on_samples(tr) and not (fm.linear_cone and goal.mu > 0):
                # F_z >= 0 (``_reduced_contact_force``): the linear cone's rows imply it when mu > 0 (their sum
                # is a multiple of F_z), the quadratic cone's do not
                blocks.append(_block(goal, F[2, :].T, 0.0, np.inf, tr.times[fin], fin))
    if off:
        P = _heights(tr, goal.body, goal.point, off)
        blocks.append(_block(goal, _clearance(tr, P) - goal.height, 0.0, np.inf, tr.times[off], off))
    return blocks


def _reduced_contact_force(tr: Transcription, goal: Contact, ch: str, on: np.ndarray, planar: bool) -> None:
    """A contact force in a reduced force basis (bspline, wavelet: nonnegative functions): a function may
    carry force only if it vanishes on every sample outside the phase (else its coefficients are 0);
    planar figures: F_y = 0. That it pushes is c_z >= 0 (bspline) or a row F_z >= 0 on every sample of the
    phase (wavelet, in ``_contact``): ``Formulation.reduced_push_*``. ``on``: which interior samples are in the phase."""
    B = sp.csc_matrix(tr.basis_u.matrix)
    ix = tr.u_idx[:, tr._channel_cols[ch]]  # [coefficients, 3]
    bounded = not pushes_on_samples(tr)
    for j in range(B.shape[1]):
        rows = B.indices[B.indptr[j]:B.indptr[j + 1]][B.data[B.indptr[j]:B.indptr[j + 1]] != 0]
        if len(rows) and on[rows].all():
            if bounded:
                tr.lbx[ix[j, 2]] = 0.0
            if planar:
                tr.lbx[ix[j, 1]] = tr.ubx[ix[j, 1]] = 0.0
        else:
            tr.lbx[ix[j]] = tr.ubx[ix[j]] = 0.0
        tr.x_term[ix[j]] = goal.name


def _held(tr: Transcription, goal: Contact) -> list[int]:
    """Samples on which a contact holds its point: the phase, one sample either side."""
    on = samples_in(goal.when, tr.times)
    n = tr.n
    return sorted(set(on) | {i - 1 for i in on if i > 0} | {i + 1 for i in on if i < n - 1}) if on else []


def _no_penetration(tr: Transcription, goal: NoPenetration) -> list[_Block]:
    c = _char(tr, goal)
    if goal.body not in c.body_names:
        raise SceneError(f"goal {goal.name!r}.body", f"one of the character's bodies: {', '.join(c.body_names)}",
                         goal.body)
    idx = samples_in(goal.when, tr.times)
    if not idx:
        return []
    P = _heights(tr, goal.body, goal.point, idx)
    return [_block(goal, _clearance(tr, P) - goal.height, 0.0, np.inf, tr.times[idx], idx)]


register_goal_compiler(Contact, _contact)
register_goal_compiler(NoPenetration, _no_penetration)
