"""Human-readable results: ``report.txt`` and ``plot.png``, worded from a Motion and the figures measured on it.

Every user-facing word about a solve is here: the status, the strategies' logs, the hints. The one figure
not in the motion, the grid-resolution guards, is measured by ``validation.guards`` and handed in (or read
on the motion when not given).
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np

from typing import TYPE_CHECKING

from ..motion import REPORT_TOL, Motion, spacings
from ..sections import ErrorControlLog
from ..hints import paragraph
from ..solve_log import chosen_of, of
from .files import write_atomic_with

if TYPE_CHECKING:
    from ..validation.guards import GuardReading

_STATUS_WORDS = {
    "optimal": "optimal: every constraint holds to the solver's tolerance and the objective is at a local minimum",
    "infeasible": "infeasible: some constraints could not be met (see below)",
    "iteration_limit": "stopped at the iteration limit before converging",
    "error": "the solver failed",
}


def report_text(motion: Motion, title: str = "", guards: "list[GuardReading] | None" = None) -> str:
    """report.txt: the status, solver, grid, cost, the strategies' logs, violations, the guards' readings
    (``guards``; measured on the motion when None) and the next thing to try."""
    s = motion.solver
    lines = [
        f"Spacetime report{': ' + title if title else ''}",
        "",
        f"status         {motion.status} ({_STATUS_WORDS.get(motion.status, motion.status)})",
        f"solver         {s.name} ({s.return_status}), {s.iterations} iterations",
        f"time           build {s.build_s * 1e3:.1f} ms, solve {s.wall_s * 1e3:.1f} ms",
        f"samples        {len(motion.times)} over {motion.duration:g} s ({_steps_text(motion)})",
        f"objective      {motion.objective:.10g}",
    ]
    b = motion.basis
    if b:
        used = b.get("unknowns_used", b.get("unknowns"))
        lines.append(f"basis          q {b['q']['type']}, forces {b['forces']['type']}: {used} of {b['unknowns']} "
                     f"unknowns used ({b['coefficients']['q']} position, {b['coefficients']['forces']} force "
                     f"coefficients)")
        for note in b.get("capped", []):
            lines.append(f"               {note}")
        if "pointwise_newton_residual" in b:
            lines.append(f"               weak Newton: pointwise residual up to {b['pointwise_newton_residual']:.3g}")
    if motion.free_duration is not None:
        lines.append(f"duration       {motion.free_duration:.6g} s (free)")
    for sw in motion.switch_times or []:
        lines.append(f"switch time    {sw['time']:.6g} s in [{sw['min']:g}, {sw['max']:g}] "
                     f"({', '.join(sw['contacts'])})")
    lines += solve_log_lines(motion)
    if motion.error_control is not None:
        lines.extend(_error_control_lines(motion.error_control))
    for name, v in motion.objective_terms.items():
        lines.append(f"  {name:<20s} {v:.10g}")
    lines.append(f"max violation  {motion.max_violation:.3e}")
    if motion.violations:
        # an optimal solve can list some: IPOPT's tolerance is on its scaled rows, the list is on the scene's
        lines += ["", "violated terms (worst first):" if not motion.ok else
                  f"terms off by more than {REPORT_TOL:g} in the scene's units, within the solver's scaled tolerance "
                  "(worst first):"]
        for term, vs in _by_term(motion).items():
            ts = [v.time for v in vs]
            span = f"t = {ts[0]:g}" if len(vs) == 1 else f"{len(vs)} times in [{min(ts):g}, {max(ts):g}] s"
            lines.append(f"  {term:<24s} worst {vs[0].value:.3e} at t = {vs[0].time:g}; {span}")
        lines.append("  (every (term, time) is listed in motion.json under 'violations')")
    lines += guard_lines(guards) if guards is not None else resolution_guards(motion)
    active = motion.active_bounds
    if active:
        lines += ["", "bounds at or within 1% of their limit (often why a problem cannot be met):"]
        for term, a in active.items():
            lines.append(f"  {term:<24s} active at {a['active']} of {a['of']} times")
    hint = hint_text(motion)
    if hint:
        lines += ["", f"next thing to try: {hint}"]
    return "\n".join(lines) + "\n"


def hint_text(motion: Motion) -> str:
    """The motion's hints in words (``spacetime.hints``), else the words a file without hint data carries."""
    if motion.hints:
        try:
            return paragraph(motion.hints)
        except (KeyError, TypeError, ValueError):  # (a hint kind this version does not know: its stored words)
            pass
    return motion.hint or ""


def solve_log_lines(motion: Motion) -> list[str]:
    """The report's words for ``motion.solve_log`` (``spacetime.solve_log``): one line per strategy that ran
    several solves, each solve with its grid, cost, iterations and status."""
    log, lines = motion.solve_log, []
    c = of(log, "continuation")
    if c:
        lines.append("continuation   " + " -> ".join(f"{s.samples} samples/{s.unknowns} unknowns "
                                                     f"({s.iterations} it, {s.status})" for s in c))
    ms = of(log, "multistart")
    if ms:
        chosen = chosen_of(log, "multistart")
        lines.append(f"multistart     chose '{chosen.label if chosen else None}' of " + ", ".join(
            f"{s.label}@{s.samples}: {s.cost:.6g} ({s.iterations} it, {s.status}"
            + (f"; {s.note})" if s.note else ")") for s in ms))
    th = of(log, "through")
    if th:
        plain = [s for s in log if s.strategy not in ("through", "error_control") and s.chosen]
        line = "through        " + " -> ".join(f"{(s.basis or {}).get('type')} {s.cost:.6g} ({s.iterations} it, {s.status})" for s in th)
        if plain:
            line += (f"; without it {plain[-1].cost:.6g} ({plain[-1].status}): kept "
                     + ("this route" if th[-1].chosen else "the solve without it"))
        lines.append(line)
    a = of(log, "adaptive")
    b = motion.basis or {}
    if a and "coefficients_used" in b:
        lines.append(f"adaptive       {len(a)} rounds, {b['coefficients_used']['q']} of {b['coefficients']['q']} "
                     "position coefficients used")
    return lines


def _steps_text(motion: Motion) -> str:
    """'h = 0.025 s', or on a non-uniform grid 'h = 0.0025 .. 0.025 s, non-uniform'."""
    dt = spacings(motion.times)
    if len(dt) == 0:
        return "one sample"
    if motion.uniform:
        return f"h = {dt[0]:.6g} s"
    return f"h = {dt.min():.6g} .. {dt.max():.6g} s, non-uniform"


def guard_lines(readings: "list[GuardReading]") -> list[str]:
    """Report lines for the grid-resolution guards' readings (``validation.guards``): how close the motion
    comes to each guard and on how many samples it presses against it. An active guard means the grid shapes
    the motion: the optimum would change with more samples."""
    out = []
    for g in readings:
        state = (f"ACTIVE at {g.active} of {g.of} samples: the grid shapes the motion (more samples would change "
                 f"it)") if g.active else "inactive"
        of = f"{g.limit_min:g}" if g.limit_min == g.limit_max else f"{g.limit_min:g} .. {g.limit_max:g}"
        out.append(f"guard          {g.name} ({g.type}): worst {g.worst:.3g} of {of} {g.unit}, {state}")
    return out


def resolution_guards(motion: Motion, rel: float = 1e-2) -> list[str]:
    """The guard lines of ``motion`` (``guard_lines`` of ``validation.guards.guard_readings``)."""
    from ..validation.guards import guard_readings

    return guard_lines(guard_readings(motion, rel))


def _by_term(motion: Motion) -> dict[str, list]:
    groups: dict[str, list] = {}
    for v in motion.violations:  # already worst first
        groups.setdefault(v.term, []).append(v)
    return groups


def _targets(scene: dict, kind: str) -> list[dict]:
    return [c for c in scene.get("constraint", []) if c.get("type") == kind]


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


def _shade(ax, phases) -> None:
    phases = merged_phases(phases)
    names = sorted({p[0] for p in phases})
    labelled = set()
    for name, t0, t1 in phases:
        k = names.index(name)
        ax.axvspan(t0, t1, color=f"C{(k + 4) % 10}", alpha=0.2, lw=0,
                   label=None if name in labelled else f"contact: {name}")
        labelled.add(name)


def _legend_below(ax) -> None:
    """Legends under their panel, so they never hide a curve."""
    if ax.get_legend_handles_labels()[0]:
        ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.14), fontsize=7, ncol=3, frameon=False)


def plot_motion(motion: Motion, path: str | Path) -> Path:
    """A figure a person reads at a glance: the path (for particles) or the centre of mass height (for
    articulated figures, from ``articulated.com``), the DOFs, the actuation and the contact forces against
    time, contact phases shaded."""
    # The object API on the Agg canvas, not pyplot: no GUI backend is looked for, and pyplot's import is
    # a good part of a small solve's wall time.
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.patches import Circle

    t = motion.times
    is_particle = motion.scene.get("character", {}).get("type") == "particle"
    contacts = motion.contacts
    art = motion.articulated
    gen = art.generalized_forces if art is not None else None
    actuation = {k: v for k, v in motion.forces.items() if not is_contact_channel(k, contacts)}
    phases = contact_phases(motion)
    com = art.com if art is not None else None
    com = None if is_particle or com is None else np.asarray(com, float)
    panels = (["path"] if is_particle else []) + (["com"] if com is not None else []) + ["dofs", "actuation"] \
        + (["contacts"] if contacts else [])
    ncols = len(panels)
    width, height = 5.2 * ncols, 4.8
    fig = Figure(figsize=(width, height))
    FigureCanvasAgg(fig)
    # Fixed margins in inches (labels left, titles on top, the legends below), not a layout engine: the
    # constrained layout drew the figure twice, half of the plot's time.
    panel = (width - 1.0 - 0.85 * (ncols - 1)) / ncols
    fig.subplots_adjust(left=0.8 / width, right=1 - 0.2 / width, bottom=1.3 / height, top=1 - 0.6 / height,
                        wspace=0.85 / panel)
    axes = fig.subplots(1, ncols, squeeze=False)
    axes = dict(zip(panels, axes[0]))
    if is_particle:
        ax = axes["path"]
        q = motion.q
        j = 1 if q.shape[1] == 2 else 2  # the vertical axis
        ax.plot(q[:, 0], q[:, j], "-", color="C0", lw=2, label="path")
        stride = max(1, len(t) // 20)
        ax.plot(q[::stride, 0], q[::stride, j], "o", ms=3, color="C0", alpha=0.6)
        for c in _targets(motion.scene, "position"):
            v = c["value"]
            ax.plot(v[0], v[j], "s", color="C3", ms=8)
            ax.annotate(c.get("name", ""), (v[0], v[j]), textcoords="offset points", xytext=(5, 5), fontsize=8)
        for c in _targets(motion.scene, "keep_out"):
            ax.add_patch(Circle((c["center"][0], c["center"][j]), c["radius"], color="C7", alpha=0.35))
        F = motion.forces.get("jet")
        if F is not None:
            ok = ~np.isnan(F[:, 0])
            scale = 0.15 * (np.ptp(q[:, 0]) + np.ptp(q[:, j]) + 1e-9) / (np.nanmax(np.linalg.norm(F, axis=1)) + 1e-9)
            ax.quiver(q[ok][::stride, 0], q[ok][::stride, j], F[ok][::stride, 0], F[ok][::stride, j],
                      angles="xy", scale_units="xy", scale=1 / scale, color="C1", width=0.004, label="jet force")
        # Frame the path, not the obstacles: a huge keep-out disc (a ground) would shrink it to a dot.
        pad = 0.25 * max(np.ptp(q[:, 0]), np.ptp(q[:, j]), 1e-3)
        ax.set_xlim(q[:, 0].min() - pad, q[:, 0].max() + pad)
        ax.set_ylim(q[:, j].min() - pad, q[:, j].max() + pad)
        ax.set_aspect("equal", adjustable="box")
        ax.set_xlabel(f"{motion.dofs[0]} (m)")
        ax.set_ylabel(f"{motion.dofs[j]} (m)")
        ax.set_title("path (side view)")
        ax.legend(loc="best", fontsize=8)
    if com is not None:
        # Articulated figures: the height of the centre of mass, with the contact phases shaded, is where
        # anticipation (the crouch before take-off) and follow-through show.
        ax = axes["com"]
        _shade(ax, phases)
        ax.plot(t, com[:, 2], "-", color="C0", lw=2, label="centre of mass height")
        ax.set_xlabel("time (s)")
        ax.set_ylabel("m")
        ax.set_title("centre of mass")
        _legend_below(ax)
    ax = axes["dofs"]
    _shade(ax, phases)
    for k, name in enumerate(motion.dofs[:12]):
        ax.plot(t, motion.q[:, k], label=name)
    ax.set_xlabel("time (s)")
    ax.set_title("degrees of freedom" + ("" if len(motion.dofs) <= 12 else f" (first 12 of {len(motion.dofs)})"))
    _legend_below(ax)
    ax = axes["actuation"]
    _shade(ax, phases)
    drawn = 0
    for name, F in actuation.items():
        comps = F.shape[1]
        for c in range(min(comps, 12)):
            ax.plot(t, F[:, c], label=f"{name}[{c}]" if comps > 1 else name)
            drawn += 1
        if comps > 1 and is_particle:
            ax.plot(t, np.linalg.norm(F, axis=1), "k--", lw=1, label=f"|{name}|")
    if not drawn and gen is not None:
        G = np.asarray(gen, float)
        for c in range(min(G.shape[1], 12)):
            ax.plot(t, G[:, c], label=motion.dofs[c] if c < len(motion.dofs) else f"tau[{c}]")
        ax.set_title("generalized forces")
    else:
        ax.set_title("actuation")
    ax.set_xlabel("time (s)")
    _legend_below(ax)
    if contacts:
        ax = axes["contacts"]
        _shade(ax, phases)
        for k, (name, c) in enumerate(contacts.items()):
            F = np.asarray(c.force, float)
            ax.plot(t, np.linalg.norm(F, axis=1), color=f"C{k}", label=f"|{name}|")
            ax.plot(t, F[:, 2], "--", color=f"C{k}", lw=1, label=f"{name} normal (z)")
        ax.set_xlabel("time (s)")
        ax.set_ylabel("N")
        ax.set_title("contact forces")
        _legend_below(ax)
    fig.suptitle(f"{motion.status}: objective {motion.objective:.6g}, max violation {motion.max_violation:.1e}")
    return write_atomic_with(path, lambda f: fig.savefig(f, format="png", dpi=110))


def previous_folder(out: str | Path) -> Path:
    """Where ``write_outputs`` keeps an optimal result that a failed solve would have replaced: ``OUT.previous``."""
    out = Path(out)
    return out.with_name(out.name + ".previous")


def _holds_optimal(out: Path) -> bool:
    try:
        return json.loads((out / "motion.json").read_text()).get("status") == "optimal"
    except (OSError, ValueError, AttributeError):
        return False


def write_outputs(motion: Motion, out: str | Path, title: str = "", staging: str | Path | None = None) -> dict[str, Path]:
    """Write motion.json, report.txt and plot.png into the folder ``out`` as one unit.

    The files are built in a staging folder next to ``out`` (``staging``, from ``io.files.staging_folder``,
    or a new one) and swapped in (``io.files.swap_in``): a reader of ``out`` sees the earlier set of files or
    the new one, never a mix, also after a crash. Other files in ``out`` stay (carried over unchanged).
    A motion that is not optimal does not replace an optimal one: the earlier set is moved to
    ``OUT.previous`` (``previous_folder``, replacing what was there), returned as ``paths["previous"]``.
    Returns the paths of the three files in ``out`` (keys motion, report, plot).
    """
    from .files import real_folder, staging_folder, swap_in, write_atomic

    given, out = Path(out), real_folder(out)
    stage = Path(staging) if staging is not None else staging_folder(out)
    try:
        motion.save(stage / "motion.json")
        write_atomic(stage / "report.txt", report_text(motion, title))
        plot_motion(motion, stage / "plot.png")
    except BaseException:
        shutil.rmtree(stage, ignore_errors=True)
        raise
    keep = out.is_dir() and not motion.ok and _holds_optimal(out)
    aside = previous_folder(out if given.is_symlink() else given)  # next to the folder, on its file system
    kept = swap_in(stage, out, aside if keep else None)  # a failure here loses no set
    paths = {"motion": given / "motion.json", "report": given / "report.txt", "plot": given / "plot.png"}
    if kept is not None:
        paths["previous"] = kept
    return paths


def _error_control_lines(ec: ErrorControlLog) -> list[str]:
    """The report's words for the error control's log (``motion.error_control``, ``solver.error_control``):
    how it ended, the rounds, the final grid and the worst interval."""
    last = [r for r in ec.rounds if "worst" in r][-1]
    w = last["worst"]
    g = ec.grid
    out = [f"error control  tolerance {ec.tolerance:g} (one-interval local errors summed, rad; translations in "
           f"m / L): " + ("met" if ec.met else "NOT met -- " + ec.ended)
           + f" after {len(ec.rounds) - 1} refinement(s), {ec.seconds:.1f} s",
           "               rounds " + " -> ".join(
               f"{r['samples']} samples" + (f" sum {r['error_sum']:.3g}" if "error_sum" in r else "")
               + f" ({r['status']}, {r['objective']:.6g})" for r in ec.rounds),
           f"               final grid: {g['n']} samples, base {g['samples']}, refined "
           + (", ".join(f"[{r['during'][0]:.4g}, {r['during'][1]:.4g}] x{r['factor']}" for r in g["refine"])
              if g["refine"] else "nowhere"),
           f"               worst interval t = {w['t0']:.4g}..{w['t1']:.4g} s ({'stance' if w['contact'] else 'free'}, "
           f"step {w['step'] * 1e3:.3g} ms): {w['error']:.3g} on {w['dof']}"]
    return out
