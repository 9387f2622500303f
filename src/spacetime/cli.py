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
    init: Optional[str] = typer.Option(None, "--init", help="Start from: linear (default), static, or a "
                                        "previous OUT/motion.json (resampled to this grid)."),
    continuation: Optional[str] = typer.Option(None, "--continuation", help="Coarse-to-fine: on, off or "
                                                "auto (default: the scene's, else auto)."),
    adaptive: Optional[bool] = typer.Option(None, "--adaptive/--no-adaptive", help="Wavelet basis: start "
                                            "coarse, add detail coefficients where needed."),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="No progress display."),
) -> None:
    """Solve a scene and write OUT/motion.json, OUT/report.txt and OUT/plot.png.

    Exit codes: 0 optimal, 2 bad scene, 3 solved but not optimal (the best iterate is still written).
    """
    from .io.report import report_text, write_outputs
    from .solver import SolverOptions

    sc = _load(scene)
    problem = sc.problem
    try:
        if samples is not None:
            problem = problem.with_samples(samples)
        opts = sc.solver
        if solver is not None:
            opts = SolverOptions(**{**opts.__dict__, "name": solver})
        strategy = dict(sc.strategy)
        if init is not None:
            if init not in ("linear", "static") and not Path(init).exists():
                raise SceneError("--init", "linear, static or an existing motion.json (or its folder)", init)
            strategy["init"] = init
        if continuation is not None:
            if continuation not in ("on", "off", "auto"):
                raise SceneError("--continuation", "on, off or auto", continuation)
            strategy["continuation"] = {"on": True, "off": False, "auto": "auto"}[continuation]
        if adaptive is not None:
            strategy["adaptive"] = adaptive
    except SceneError as exc:
        err.print(f"[bold red]error:[/] {exc}", highlight=False)
        raise typer.Exit(EXIT_SCENE) from None

    try:
        motion = _solve_with_progress(problem, opts, strategy, quiet)
    except ValueError as exc:  # e.g. an --init motion of another character
        err.print(f"[bold red]error:[/] {exc}", highlight=False)
        raise typer.Exit(EXIT_SCENE) from None
    motion.scene = sc.raw
    motion.extra["scene_file"] = str(Path(scene).resolve())
    paths = write_outputs(motion, out_dir, title=str(scene))
    if not quiet:
        out.print(report_text(motion, str(scene)), highlight=False, markup=False)
    out.print(f"wrote {paths['motion']}, {paths['report'].name}, {paths['plot'].name}", highlight=False)
    if not motion.ok:
        raise typer.Exit(EXIT_NOT_OPTIMAL)


def _solve_with_progress(problem, opts, strategy: dict, quiet: bool):
    from .solver import solve as run

    if quiet:
        return run(problem, opts, **strategy)
    from rich.live import Live
    from rich.text import Text

    head = (f"solving {problem.samples} samples ({problem.basis.type} basis) with {opts.name}")
    with Live(Text(head), console=err, refresh_per_second=12, transient=False) as live:
        def show(it):
            live.update(Text(f"{head}\n  iteration {it.iteration:4d}   objective {it.objective: .6e}   "
                             f"violation {it.violation:.2e}"))
        return run(problem, opts, on_iterate=show, **strategy)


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
    horizon = (f"free in [{p.duration_bounds[0]:g}, {p.duration_bounds[1]:g}] s (guess {p.duration:g} s)"
               if p.free_time else f"{p.duration:g} s")
    out.print(f"  horizon    {horizon}, {p.samples} samples", highlight=False)
    out.print(f"  basis      q {p.basis.type}, forces {p.force_basis.type}", highlight=False)
    out.print(f"  terms      {', '.join(t.name for t in p.terms)}", highlight=False)
    out.print(f"  NLP        {tr.nw} unknowns, {len(nlp['lbg'])} constraints, solver {sc.solver.name}",
              highlight=False)


def main() -> None:  # pragma: no cover - console entry point
    sys.exit(app())


if __name__ == "__main__":  # pragma: no cover
    main()
