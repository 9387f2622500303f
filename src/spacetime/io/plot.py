"""plot.svg: a motion at a glance, its path or centre of mass, DOFs, actuation and contact forces against time."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..motion import Motion
from .phases import contact_phases, is_contact_channel, merged_phases
from .svg import Figure, Panel

MAX_CURVES = 12  # per panel: more would be a tangle, not a plot


def _targets(scene: dict, kind: str) -> list[dict]:
    return [c for c in scene.get("constraint", []) if c.get("type") == kind]


def _shade(panel: Panel, phases) -> None:
    """The contact phases as bands, one colour (and one legend entry) per contact."""
    phases = merged_phases(phases)
    names = sorted({p[0] for p in phases})
    labelled = set()
    for name, t0, t1 in phases:
        panel.span(t0, t1, color=(names.index(name) + 4) % 10,
                   label=None if name in labelled else f"contact: {name}")
        labelled.add(name)


def _path_panel(motion: Motion) -> Panel:
    """A particle's path in its vertical plane, its targets, keep-out discs and the jet force as arrows."""
    q = motion.q
    j = 1 if q.shape[1] == 2 else 2  # the vertical axis
    p = Panel(title="path (side view)", xlabel=f"{motion.dofs[0]} (m)", ylabel=f"{motion.dofs[j]} (m)", equal=True)
    p.line(q[:, 0], q[:, j], color="C0", width=2, label="path")
    stride = max(1, len(motion.times) // 20)
    p.markers(q[::stride, 0], q[::stride, j], color="C0", size=2.5, opacity=0.6)
    for c in _targets(motion.scene, "position"):
        v = c["value"]
        p.markers([v[0]], [v[j]], color="C3", size=4, shape="s")
        if c.get("name"):
            p.text(v[0], v[j], c["name"])
    for c in _targets(motion.scene, "keep_out"):
        p.circle(c["center"][0], c["center"][j], c["radius"])
    F = motion.forces.get("jet")
    if F is not None:
        ok = ~np.isnan(F[:, 0])
        scale = 0.15 * (np.ptp(q[:, 0]) + np.ptp(q[:, j]) + 1e-9) / (np.nanmax(np.linalg.norm(F, axis=1)) + 1e-9)
        qs, Fs = q[ok][::stride], F[ok][::stride]
        p.arrows(qs[:, 0], qs[:, j], scale * Fs[:, 0], scale * Fs[:, j], color="C1", label="jet force")
    # Frame the path, not the obstacles: a huge keep-out disc (a ground) would shrink it to a dot.
    pad = 0.25 * max(np.ptp(q[:, 0]), np.ptp(q[:, j]), 1e-3)
    p.xlim = (q[:, 0].min() - pad, q[:, 0].max() + pad)
    p.ylim = (q[:, j].min() - pad, q[:, j].max() + pad)
    return p


def plot_motion(motion: Motion, path: str | Path) -> Path:
    """Write ``plot_svg(motion)`` to ``path`` (atomically); returns the path."""
    from .files import write_atomic

    return write_atomic(Path(path), plot_svg(motion))


def plot_svg(motion: Motion) -> str:
    """A figure a person reads at a glance, as SVG text (``io.svg``): the path (for particles) or the centre
    of mass height (for articulated figures, from ``articulated.com``), the DOFs, the actuation and the
    contact forces against time, contact phases shaded."""
    t = motion.times
    is_particle = motion.scene.get("character", {}).get("type") == "particle"
    contacts = motion.contacts
    art = motion.articulated
    phases = contact_phases(motion)
    panels: list[Panel] = [_path_panel(motion)] if is_particle else []
    com = None if is_particle or art is None or art.com is None else np.asarray(art.com, float)
    if com is not None:
        # The height of the centre of mass, with the contact phases shaded: where anticipation (the crouch
        # before take-off) and follow-through show.
        p = Panel(title="centre of mass", xlabel="time (s)", ylabel="m")
        _shade(p, phases)
        p.line(t, com[:, 2], color="C0", width=2, label="centre of mass height")
        panels.append(p)
    extra = "" if len(motion.dofs) <= MAX_CURVES else f" (first {MAX_CURVES} of {len(motion.dofs)})"
    p = Panel(title="degrees of freedom" + extra, xlabel="time (s)")
    _shade(p, phases)
    for k, name in enumerate(motion.dofs[:MAX_CURVES]):
        p.line(t, motion.q[:, k], color=k, label=name)
    panels.append(p)
    p = Panel(title="actuation", xlabel="time (s)")
    _shade(p, phases)
    drawn = 0
    for name, F in motion.forces.items():
        if is_contact_channel(name, contacts):
            continue
        comps = F.shape[1]
        for c in range(min(comps, MAX_CURVES)):
            p.line(t, F[:, c], color=drawn, label=f"{name}[{c}]" if comps > 1 else name)
            drawn += 1
        if comps > 1 and is_particle:
            p.line(t, np.linalg.norm(F, axis=1), color="black", width=1, dashed=True, label=f"|{name}|")
    if not drawn and art is not None and art.generalized_forces is not None:
        G = np.asarray(art.generalized_forces, float)
        for c in range(min(G.shape[1], MAX_CURVES)):
            p.line(t, G[:, c], color=c, label=motion.dofs[c] if c < len(motion.dofs) else f"tau[{c}]")
        p.title = "generalized forces"
    panels.append(p)
    if contacts:
        p = Panel(title="contact forces", xlabel="time (s)", ylabel="N")
        _shade(p, phases)
        for k, (name, c) in enumerate(contacts.items()):
            F = np.asarray(c.force, float)
            p.line(t, np.linalg.norm(F, axis=1), color=k, label=f"|{name}|")
            p.line(t, F[:, 2], color=k, width=1, dashed=True, label=f"{name} normal (z)")
        panels.append(p)
    title = f"{motion.status}: objective {motion.objective:.6g}, max violation {motion.max_violation:.1e}"
    return Figure(panels, title).svg()
