"""A motion's contact phases as people are shown them: from the scene's ``during``, else from its forces."""

from __future__ import annotations

import numpy as np

from ..motion import Motion


def is_contact_channel(name: str, contacts: dict) -> bool:
    """Whether force channel ``name`` is a contact's force (``contact:<name>`` or ``<name>`` of a contact),
    which the plots show with the contacts, not with the actuation."""
    return name in contacts or (name.startswith("contact:") and name[len("contact:"):] in contacts)


def switches_found(motion: Motion) -> dict[tuple[float, float], float]:
    """The free switch times a motion found, by range: {(min, max): time} (``Motion.switch_times``)."""
    return {(float(s["min"]), float(s["max"])): float(s["time"]) for s in motion.switch_times or []}


def _end(e, found: dict | None) -> float:
    """An end of a phase: a time, or a free switch time {min, max, guess} at the time found for its range
    (``found``), else at its guess, else at the middle of its range."""
    if isinstance(e, dict):
        key = (float(e["min"]), float(e["max"]))
        if found and key in found:
            return found[key]
        return float(e["guess"]) if "guess" in e else 0.5 * (key[0] + key[1])
    return float(e)


def during_intervals(c: dict, found: dict | None = None) -> list[tuple[float, float]] | None:
    """The intervals of a scene term's ``during``: [t0, t1] or several phases [[t0, t1], ...]; None without.
    A free switch time ({min, max, guess}) is read at the time ``found`` for it (``switches_found``)."""
    d = c.get("during")
    if isinstance(d, list) and d and all(isinstance(x, list) and len(x) == 2 for x in d):
        return [(_end(a, found), _end(b, found)) for a, b in d]
    if isinstance(d, list) and len(d) == 2:
        return [(_end(d[0], found), _end(d[1], found))]
    return None


def contact_phases(motion: Motion) -> list[tuple[str, float, float]]:
    """(name, t0, t1) of each contact phase: the scene's contact constraints' ``during`` when it has any,
    else the intervals where a contact of ``motion.contacts`` carries force."""
    phases = []
    found = switches_found(motion)
    for i, c in enumerate(motion.scene.get("constraint", [])):
        if "contact" in str(c.get("type", "")):
            name = c.get("name", c.get("body", f"contact {i}"))
            phases += [(name, t0, t1) for t0, t1 in during_intervals(c, found) or []]
    if phases:
        return phases
    t = motion.times
    for name, c in motion.contacts.items():
        f = np.linalg.norm(np.nan_to_num(np.asarray(c.force, float)), axis=-1)
        if f.size != len(t) or not np.any(f > 0):
            continue
        on = f > 1e-6 * f.max()
        edges = np.flatnonzero(np.diff(np.concatenate([[0], on.astype(int), [0]])))
        for a, b in zip(edges[::2], edges[1::2]):
            phases.append((name, float(t[a]), float(t[b - 1])))
    return phases


def merged_phases(phases: list[tuple[str, float, float]]) -> list[tuple[str, float, float]]:
    """Phases over the same interval as one (two edges of a foot on the ground are one stance)."""
    spans: dict[tuple[float, float], list[str]] = {}
    for name, t0, t1 in phases:
        spans.setdefault((t0, t1), []).append(name)
    return [(", ".join(names), t0, t1) for (t0, t1), names in spans.items()]
