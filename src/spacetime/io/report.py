"""Human-readable results: ``report.txt`` and ``plot.svg`` (``io.plot``), worded from a Motion and the figures measured on it.

Every user-facing word about a solve is here: the status, the strategies' logs, the hints. The one figure
not in the motion, the grid-resolution guards, is measured by ``validation.guards`` and handed in (or read
on the motion when not given).
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path


from typing import TYPE_CHECKING

from ..motion import REPORT_TOL, Motion, spacings
from ..sections import ErrorControlLog
from ..hints import paragraph
from ..solve_log import chosen_of, of
from .plot import plot_motion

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


def previous_folder(out: str | Path) -> Path:
    """Where ``write_outputs`` keeps an optimal result that a failed solve would have replaced: ``OUT.previous``."""
    out = Path(out)
    return out.with_name(out.name + ".previous")


def _holds_optimal(out: Path) -> bool:
    try:
        return json.loads((out / "motion.json").read_text()).get("status") == "optimal"
    except (OSError, ValueError, AttributeError):
        return False


def write_outputs(motion: Motion, out: str | Path, title: str = "", staging: str | Path | None = None,
                  final: bool = True) -> dict[str, Path]:
    """Write motion.json, report.txt and plot.svg into the folder ``out`` as one unit.

    The files are built in a staging folder next to ``out`` (``staging``, from ``io.files.staging_folder``,
    or a new one) and swapped in (``io.files.swap_in``): a reader of ``out`` sees the earlier set of files or
    the new one, never a mix, also after a crash. Other files in ``out`` stay (carried over unchanged).
    A motion that is not optimal, or not ``final`` (an interrupted solve's best iterate so far, which may
    be optimal on a coarse grid of the strategy only), does not replace an optimal one: the earlier set is moved to
    ``OUT.previous`` (``previous_folder``, replacing what was there), returned as ``paths["previous"]``.
    Returns the paths of the three files in ``out`` (keys motion, report, plot).
    """
    from .files import real_folder, staging_folder, swap_in, write_atomic

    given, out = Path(out), real_folder(out)
    stage = Path(staging) if staging is not None else staging_folder(out)
    try:
        motion.save(stage / "motion.json")
        write_atomic(stage / "report.txt", report_text(motion, title))
        plot_motion(motion, stage / "plot.svg")
    except BaseException:
        shutil.rmtree(stage, ignore_errors=True)
        raise
    keep = out.is_dir() and not (motion.ok and final) and _holds_optimal(out)
    aside = previous_folder(out if given.is_symlink() else given)  # next to the folder, on its file system
    kept = swap_in(stage, out, aside if keep else None)  # a failure here loses no set
    paths = {"motion": given / "motion.json", "report": given / "report.txt", "plot": given / "plot.svg"}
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
