"""Human-readable results: ``report.txt`` and ``plot.png``. Reads a Motion only."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..motion import Motion
from .files import write_atomic_with

_STATUS_WORDS = {
    "optimal": "optimal: every constraint holds and the objective is at a local minimum",
    "infeasible": "infeasible: some constraints could not be met (see below)",
    "iteration_limit": "stopped at the iteration limit before converging",
    "error": "the solver failed",
}


def report_text(motion: Motion, title: str = "") -> str:
    s = motion.solver
    lines = [
        f"Spacetime report{': ' + title if title else ''}",
        "",
        f"status         {motion.status} ({_STATUS_WORDS.get(motion.status, motion.status)})",
        f"solver         {s.name} ({s.return_status}), {s.iterations} iterations",
        f"time           build {s.build_s * 1e3:.1f} ms, solve {s.wall_s * 1e3:.1f} ms",
        f"samples        {len(motion.times)} over {motion.duration:g} s (h = {motion.times[1] - motion.times[0]:.6g} s)",
        f"objective      {motion.objective:.10g}",
    ]
    for name, v in motion.objective_terms.items():
        lines.append(f"  {name:<20s} {v:.10g}")
    lines.append(f"max violation  {motion.max_violation:.3e}")
    if motion.violations:
        lines += ["", "violated terms (worst first):"]
        for term, vs in _by_term(motion).items():
            ts = [v.time for v in vs]
            span = f"t = {ts[0]:g}" if len(vs) == 1 else f"{len(vs)} times in [{min(ts):g}, {max(ts):g}] s"
            lines.append(f"  {term:<24s} worst {vs[0].value:.3e} at t = {vs[0].time:g}; {span}")
        lines.append("  (every (term, time) is listed in motion.json under 'violations')")
    active = motion.extra.get("active_bounds")
    if active:
        lines += ["", "bounds at or within 1% of their limit (often why a problem cannot be met):"]
        for term, a in active.items():
            lines.append(f"  {term:<24s} active at {a['active']} of {a['of']} times")
    hint = motion.extra.get("hint")
    if hint:
        lines += ["", f"next thing to try: {hint}"]
    return "\n".join(lines) + "\n"


def _by_term(motion: Motion) -> dict[str, list]:
    groups: dict[str, list] = {}
    for v in motion.violations:  # already worst first
        groups.setdefault(v.term, []).append(v)
    return groups


def _targets(scene: dict, kind: str) -> list[dict]:
    return [c for c in scene.get("constraint", []) if c.get("type") == kind]


def plot_motion(motion: Motion, path: str | Path) -> Path:
    """A figure a person reads at a glance: the path (for particles), the DOFs and the forces."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = motion.times
    is_particle = motion.scene.get("character", {}).get("type") == "particle"
    com = motion.extra.get("com")
    ncols = 3 if (is_particle or com is not None) else 2
    fig, axes = plt.subplots(1, ncols, figsize=(5.2 * ncols, 4.2), constrained_layout=True)
    ax_i = 0
    if is_particle:
        ax = axes[0]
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
            ax.add_patch(plt.Circle((c["center"][0], c["center"][j]), c["radius"], color="C7", alpha=0.35))
        F = motion.forces.get("jet")
        if F is not None:
            ok = ~np.isnan(F[:, 0])
            scale = 0.15 * (np.ptp(q[:, 0]) + np.ptp(q[:, j]) + 1e-9) / (np.nanmax(np.linalg.norm(F, axis=1)) + 1e-9)
            ax.quiver(q[ok][::stride, 0], q[ok][::stride, j], F[ok][::stride, 0], F[ok][::stride, j],
                      angles="xy", scale_units="xy", scale=1 / scale, color="C1", width=0.004, label="jet force")
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_xlabel(f"{motion.dofs[0]} (m)")
        ax.set_ylabel(f"{motion.dofs[j]} (m)")
        ax.set_title("path (side view)")
        ax.legend(loc="best", fontsize=8)
        ax_i = 1
    if com is not None and not is_particle:
        # Articulated figures: the height of the centre of mass, with the contact phases shaded, is where
        # anticipation (the crouch before take-off) and follow-through show.
        ax = axes[0]
        com = np.asarray(com, float)
        ax.plot(t, com[:, 2], "-", color="C0", lw=2, label="centre of mass height")
        for k, (name, ct) in enumerate((motion.extra.get("contacts") or {}).items()):
            F = np.asarray(ct["force"], float)
            on = np.nan_to_num(np.abs(F[:, 2])) > 1e-9
            if on.any():
                ax.fill_between(t, 0, 1, where=on, transform=ax.get_xaxis_transform(), color=f"C{k + 1}",
                                alpha=0.12, label=f"contact {name}")
        ax.set_xlabel("time (s)")
        ax.set_ylabel("m")
        ax.set_title("centre of mass")
        ax.legend(loc="best", fontsize=7)
        ax_i = 1
    ax = axes[ax_i]
    for k, name in enumerate(motion.dofs[:12]):
        ax.plot(t, motion.q[:, k], label=name)
    ax.set_xlabel("time (s)")
    ax.set_title("degrees of freedom")
    ax.legend(loc="best", fontsize=8, ncol=2)
    ax = axes[ax_i + 1]
    for name, F in motion.forces.items():
        comps = F.shape[1]
        for c in range(min(comps, 12)):
            ax.plot(t, F[:, c], label=f"{name}[{c}]" if comps > 1 else name)
        if comps > 1 and is_particle:
            ax.plot(t, np.linalg.norm(F, axis=1), "k--", lw=1, label=f"|{name}|")
    ax.set_xlabel("time (s)")
    ax.set_title("forces")
    ax.legend(loc="best", fontsize=8, ncol=2)
    fig.suptitle(f"{motion.status}: objective {motion.objective:.6g}, max violation {motion.max_violation:.1e}")
    out = write_atomic_with(path, lambda f: fig.savefig(f, format="png", dpi=110))
    plt.close(fig)
    return out


def write_outputs(motion: Motion, out: str | Path, title: str = "") -> dict[str, Path]:
    """Write motion.json, report.txt and plot.png into ``out`` (each atomically)."""
    from .files import write_atomic

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    paths = {"motion": motion.save(out / "motion.json"),
             "report": write_atomic(out / "report.txt", report_text(motion, title))}
    paths["plot"] = plot_motion(motion, out / "plot.png")
    return paths
