"""``spacetime solve`` and ``spacetime check``: a scene solved to OUT as one set, or checked without solving."""

from __future__ import annotations

from contextlib import contextmanager
from pathlib import Path
from typing import Optional

import typer

from ..errors import SceneError
from .common import EXIT_INTERRUPTED, EXIT_NOT_OPTIMAL, _fail, _load, _refuse, app, err, out
from .progress import _Progress


@app.command()
def solve(
    scene: Path = typer.Argument(..., help="Scene file (TOML)."),
    out_dir: Path = typer.Option(Path("out"), "--out", "-o", help="Folder for motion.json, report.txt, plot.svg "
                                 "(written as one set; a failed solve keeps an earlier optimal set in OUT.previous)."),
    solver: Optional[str] = typer.Option(None, help="ipopt, sqp, fatrop or auto (default: the scene's, else ipopt)."),
    samples: Optional[int] = typer.Option(None, help="Override the scene's number of samples (at least 3): that many "
                                          "equally spaced (the scene's refined stretches are dropped)."),
    refine: bool = typer.Option(True, "--refine/--no-refine", help="Keep the scene's refined stretches of the "
                                "time grid ([time] refine), or solve on the base grid alone."),
    init: Optional[str] = typer.Option(None, "--init", help="Start from: linear (default), static, or a "
                                        "previous OUT/motion.json (resampled to this grid)."),
    continuation: Optional[str] = typer.Option(None, "--continuation", help="Coarse-to-fine: on, off or "
                                                "auto (default: the scene's, else auto)."),
    adaptive: Optional[bool] = typer.Option(None, "--adaptive/--no-adaptive", help="Wavelet basis: start "
                                            "coarse, add detail coefficients where needed."),
    through: Optional[str] = typer.Option(None, "--through", help="Also solve in a reduced basis first "
                                           "(bspline or wavelet: the wavelet's space, with phase knots), then on the "
                                           "samples from that motion, and keep the better result."),
    tolerance: Optional[str] = typer.Option(None, "--tolerance", help="Error control's local-error budget "
                                             "(rad; translations in m / figure length), or off: solve on the grid "
                                             "as posed (default: the scene's [time] tolerance, else 0.05 on "
                                             "articulated figures)."),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="No progress display and no report on stdout."),
) -> None:
    """Solve a scene and write OUT/motion.json, OUT/report.txt and OUT/plot.svg.

    Exit codes: 0 optimal, 2 bad scene, option or --out (nothing solved, nothing written), 3 solved but not
    optimal (the best iterate is still written), 130 interrupted (Ctrl-C: the best iterate so far is written).
    """
    from ..run import Overrides

    if samples is not None and samples < 3:
        raise _fail(f"--samples: expected a whole number of samples, at least 3, got {samples}")
    motion = _solve_to(scene, out_dir, Overrides(samples=samples, refine=refine, solver=solver, init=init,
                                                 continuation=continuation, adaptive=adaptive, through=through,
                                                 tolerance=_tolerance(tolerance)),
                       quiet)
    if not motion.ok:
        raise typer.Exit(EXIT_NOT_OPTIMAL)


def _tolerance(text: str | None) -> float | bool | None:
    """``--tolerance``: None (not given), False (off) or the number (checked by ``run.plan``)."""
    if text is None:
        return None
    if text.strip().lower() in ("off", "false", "no"):
        return False
    try:
        return float(text)
    except ValueError:
        raise _fail(f"--tolerance: expected a positive local-error budget (e.g. 0.05) or off, got {text!r}") from None


def _solve_to(scene: Path, out_dir: Path, overrides, quiet: bool):
    """``run_scene`` with the progress display, the result written to ``out_dir`` as one set (``solve``'s
    contract: OUT checked and a bad override refused before anything is solved, Ctrl-C keeps the best
    iterate); returns the Motion, or raises typer.Exit (2: bad scene, option or --out; 130: interrupted)."""
    from ..io.files import staging_folder
    from ..run import plan

    staging = None
    try:
        why = _out_error(out_dir)
        if why is not None:
            raise _fail(f"--out: {why}")
        sc = _load(scene)
        try:
            p = plan(sc, overrides)
        except SceneError as exc:
            raise _fail(str(exc)) from None
        try:
            staging = staging_folder(out_dir)  # proves OUT can be written before anything is solved
        except OSError as exc:
            raise _fail(f"--out: cannot write the folder {out_dir}: cannot create files in "
                        f"{out_dir.absolute().parent} ({exc.strerror or exc})") from None
        try:
            motion, interrupted = _solve_with_progress(p, quiet, str(scene))
        except (ValueError, SceneError) as exc:  # e.g. a scene the strategy asked for cannot take
            if isinstance(exc, SceneError) and exc.file is None:
                exc = exc.in_file(str(scene))
            raise _fail(str(exc)) from None
    except BaseException as exc:
        if staging is not None:
            import shutil

            shutil.rmtree(staging, ignore_errors=True)
        if isinstance(exc, KeyboardInterrupt):
            err.print(f"interrupted before an iterate to keep: nothing written ({out_dir} unchanged)",
                      highlight=False, markup=False, soft_wrap=True)
            raise typer.Exit(EXIT_INTERRUPTED) from None
        raise
    with _sigint_deferred() as late:  # a Ctrl-C now would only lose the result: the set is written first
        paths = _write(motion, out_dir, scene, staging, final=not interrupted)
    interrupted = interrupted or late.requested
    if not quiet:
        out.print(paths["report"].read_text(), highlight=False, markup=False, soft_wrap=True)  # not built twice
    out.print(f"wrote {paths['motion']}, {paths['report'].name}, {paths['plot'].name}", highlight=False,
              markup=False, soft_wrap=True)
    kept = paths.get("previous")
    if kept is not None:
        why = "was interrupted" if interrupted else f"is {motion.status}"
        out.print(f"kept the earlier optimal result in {kept} (this solve {why})", highlight=False,
                  markup=False, soft_wrap=True)
    if interrupted:
        n, scene_n = len(motion.times), p.problem.n
        grid = "" if n == scene_n else (f", on a coarse grid of the strategy: {n} samples where the scene has "
                                        f"{scene_n}, so not yet the scene's motion")
        err.print(f"interrupted: wrote the best iterate so far ({motion.status}{grid}, max violation "
                  f"{motion.max_violation:.2e}) to {out_dir}" + (f"; the earlier optimal result is in {kept}"
                                                                  if kept is not None else ""),
                  highlight=False, markup=False, soft_wrap=True)
        raise typer.Exit(EXIT_INTERRUPTED)
    return motion


@contextmanager
def _sigint_deferred():
    """Hold Ctrl-C for the length of the block: it sets ``requested`` on what is yielded instead of raising."""
    import signal
    import types

    state = types.SimpleNamespace(requested=False)

    def note(signum, frame):
        state.requested = True

    try:
        old = signal.signal(signal.SIGINT, note)
    except ValueError:  # not the main thread
        old = None
    try:
        yield state
    finally:
        if old is not None:
            signal.signal(signal.SIGINT, old)


def _out_error(out_dir: Path) -> str | None:
    """Why ``--out`` cannot be a folder, seen without writing anything (None: it may be)."""
    from ..io.files import cannot_swap

    if out_dir.exists():
        return cannot_swap(out_dir) if out_dir.is_dir() else \
            f"expected a folder (new or a solve's), got the file {out_dir}"
    for above in out_dir.parents:
        if above.exists():
            return None if above.is_dir() else f"cannot make the folder {out_dir}: {above} is a file"
    return None


def _write(motion, out_dir: Path, scene: Path, staging: Path, final: bool = True) -> dict:
    """write_outputs, with an unwritable folder as one line and exit 2 (the solve's result is then lost:
    OUT was checked before solving, so this is a disk that filled or a folder removed meanwhile)."""
    from ..io.report import write_outputs

    try:
        return write_outputs(motion, out_dir, title=str(scene), staging=staging, final=final)
    except OSError as exc:
        raise _fail(f"--out: could not write {out_dir} ({exc})") from None


def _solve_with_progress(p, quiet: bool, title: str = ""):
    """``run_scene`` of the plan ``p`` with the progress display; returns (motion, interrupted)."""
    from ..run import run_scene

    problem, opts, strategy = p.problem, p.solver, p.strategy
    mode = "quiet" if quiet else "live" if err.is_terminal else "lines"
    basis = problem.basis.type
    head = (f"solving {title + ': ' if title else ''}{problem.n} samples ({basis} basis) with {opts.name}"
            + ("".join(f", {k} {v}" for k, v in strategy.items() if k in ("through", "adaptive") and v)))
    # keep_best: a failed solve still writes its least-violating iterate (costs a callback per iteration).
    with _Progress(head, mode) as progress:
        motion = run_scene(p, on_iterate=progress, keep_best=True)
    return motion, progress.interrupted


@app.command()
def check(scene: Path = typer.Argument(..., help="Scene file (TOML).")) -> None:
    """Validate a scene without solving it: exit 0 if it is well-formed, 2 with the reason otherwise."""
    from ..transcription import transcribe

    sc = _load(scene)
    p = sc.problem
    try:
        tr = transcribe(p)
        nlp = tr.nlp()
    except SceneError as exc:  # a term the character cannot take (found while compiling it)
        _refuse(exc if exc.file else exc.in_file(str(scene)))
    out.print(f"{scene}: ok", highlight=False, markup=False)
    out.print(f"  character  {p.character.name} ({', '.join(p.character.dof_names)})", highlight=False,
              markup=False)
    horizon = (f"free in [{p.duration_bounds[0]:g}, {p.duration_bounds[1]:g}] s (guess {p.duration:g} s)"
               if p.free_time else f"{p.duration:g} s")
    grid = f"{p.samples} samples" + ("" if p.uniform else f" ({p.n} with the refined stretches, steps "
                                          f"{tr.steps.min():.3g}..{tr.steps.max():.3g} s)")
    out.print(f"  horizon    {horizon}, {grid}", highlight=False, markup=False)
    out.print(f"  basis      q {p.basis.type}, forces {p.force_basis.type}", highlight=False, markup=False)
    out.print(f"  terms      {', '.join(t.name for t in p.terms)}", highlight=False, markup=False)
    out.print(f"  NLP        {tr.nw} unknowns, {len(nlp['lbg'])} constraints, solver {sc.solver.name}",
              highlight=False, markup=False)
    from ..solver.error_control import budget

    tol = budget(p, sc.strategy.get("tolerance"))
    out.print("  refine     " + (f"by error control, to a local-error budget of {tol:g} (where MuJoCo's "
                                 "one-interval replays err)" if tol is not None else "no error control: the grid as posed"),
              highlight=False, markup=False)


