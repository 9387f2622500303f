"""The ``spacetime`` command: solve scenes, check them, and (in later layers) look at and export motions."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Optional

import typer
from rich.console import Console

from .errors import SceneError

app = typer.Typer(add_completion=False, no_args_is_help=True,
                  help="Spacetime: physically based motion by spacetime constraints optimization.")
err = Console(stderr=True)
out = Console()

EXIT_SCENE = 2
EXIT_NOT_OPTIMAL = 3


def _load(scene: Path):
    from .io.scene import load_scene

    try:
        return load_scene(scene)
    except SceneError as exc:
        err.print(f"[bold red]error:[/] {exc}", highlight=False, markup=True)
        raise typer.Exit(EXIT_SCENE) from None


@app.command()
def solve(
    scene: Path = typer.Argument(..., help="Scene file (TOML)."),
    out_dir: Path = typer.Option(Path("out"), "--out", "-o", help="Folder for motion.json, report.txt, plot.png."),
    solver: Optional[str] = typer.Option(None, help="ipopt or sqp (default: the scene's, else ipopt)."),
    samples: Optional[int] = typer.Option(None, help="Override the scene's number of samples."),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="No progress display."),
) -> None:
    """Solve a scene and write OUT/motion.json, OUT/report.txt and OUT/plot.png.

    Exit codes: 0 optimal, 2 bad scene, 3 solved but not optimal (the best iterate is still written).
    """
    from .io.report import report_text, write_outputs
    from .solver import CompiledProblem, SolverOptions

    sc = _load(scene)
    problem = sc.problem
    try:
        if samples is not None:
            problem = problem.with_samples(samples)
        opts = sc.solver
        if solver is not None:
            opts = SolverOptions(**{**opts.__dict__, "name": solver})
    except SceneError as exc:
        err.print(f"[bold red]error:[/] {exc}", highlight=False)
        raise typer.Exit(EXIT_SCENE) from None

    compiled = CompiledProblem(problem, opts, keep_best=True)
    motion = _solve_with_progress(compiled, quiet)
    motion.scene = sc.raw
    motion.extra["scene_file"] = str(Path(scene).resolve())
    if "model" in motion.extra:  # the MJCF file, relative to the scene file (the output contract)
        import os

        motion.extra["model"] = os.path.relpath(motion.extra["model"], Path(scene).resolve().parent)
    paths = write_outputs(motion, out_dir, title=str(scene))
    if not quiet:
        out.print(report_text(motion, str(scene)), highlight=False, markup=False)
    out.print(f"wrote {paths['motion']}, {paths['report'].name}, {paths['plot'].name}", highlight=False)
    if not motion.ok:
        raise typer.Exit(EXIT_NOT_OPTIMAL)


def _solve_with_progress(compiled, quiet: bool):
    if quiet:
        return compiled.solve()
    from rich.live import Live
    from rich.text import Text

    tr = compiled.tr
    head = (f"solving {tr.n} samples, {tr.nw} unknowns, {len(compiled._nlp['lbg'])} constraints "
            f"with {compiled.options.name} (built in {compiled.build_s * 1e3:.0f} ms)")
    with Live(Text(head), console=err, refresh_per_second=12, transient=False) as live:
        def show(it):
            live.update(Text(f"{head}\n  iteration {it.iteration:4d}   objective {it.objective: .6e}   "
                             f"violation {it.violation:.2e}"))
        return compiled.solve(on_iterate=show)


@app.command()
def check(scene: Path = typer.Argument(..., help="Scene file (TOML).")) -> None:
    """Validate a scene without solving it: exit 0 if it is well-formed, 2 with the reason otherwise."""
    from .transcription import transcribe

    sc = _load(scene)
    p = sc.problem
    tr = transcribe(p)
    nlp = tr.nlp()
    out.print(f"{scene}: ok", highlight=False)
    out.print(f"  character  {p.character.name} ({', '.join(p.character.dof_names)})", highlight=False)
    out.print(f"  horizon    {p.duration:g} s, {p.samples} samples", highlight=False)
    out.print(f"  terms      {', '.join(t.name for t in p.terms)}", highlight=False)
    out.print(f"  NLP        {tr.nw} unknowns, {len(nlp['lbg'])} constraints, solver {sc.solver.name}",
              highlight=False)


@app.command()
def validate(
    out_dir: Path = typer.Argument(..., help="A solve's output folder (or its motion.json)."),
    tol: float = typer.Option(1e-6, help="Largest acceptable relative gap to MuJoCo's inverse dynamics."),
) -> None:
    """Check a solved articulated motion with MuJoCo, independently of Spacetime's dynamics.

    mj_inverse at every sample against actuation + contact forces, the net force on unactuated dofs,
    and, for contact-free motions, a forward replay of the controls (mj_step). Exit 0 if the dynamics
    agree within TOL, 3 otherwise, 2 if the motion is not an articulated one.
    """
    from .motion import Motion
    from .validate import inverse_check, replay

    try:
        motion = Motion.load(out_dir)
    except (OSError, ValueError) as exc:
        err.print(f"[bold red]error:[/] {exc}", highlight=False)
        raise typer.Exit(EXIT_SCENE) from None
    if "model" not in motion.extra:
        err.print("[bold red]error:[/] not an articulated (mjcf) motion: nothing for MuJoCo to check", highlight=False)
        raise typer.Exit(EXIT_SCENE)
    r = inverse_check(motion)
    out.print(f"inverse dynamics  max |mj_inverse - applied| = {r.max_abs:.3e} (relative {r.max_rel:.3e}) "
              f"at t = {r.worst_time:g} s", highlight=False)
    out.print(f"unactuated dofs   max net force from nowhere = {r.max_unactuated:.3e}", highlight=False)
    if not motion.extra.get("contacts"):
        for k, label in ((1, "from t = h"), (0, "from t = 0")):
            rp = replay(motion, from_sample=k)
            out.print(f"forward replay {label}: max drift {rp.max_drift:.3e}, final state error "
                      f"{rp.final_error:.3e}, final velocity error {rp.final_velocity:.3e} "
                      f"(mj_step RK4, dt {rp.timestep:g} s)", highlight=False)
    ok = r.max_rel <= tol
    out.print("ok" if ok else "MISMATCH", highlight=False)
    if not ok:
        raise typer.Exit(EXIT_NOT_OPTIMAL)


def main() -> None:  # pragma: no cover - console entry point
    sys.exit(app())


if __name__ == "__main__":  # pragma: no cover
    main()
