"""The ``spacetime`` command: solve scenes, check them, and (in later layers) look at and export motions."""

from __future__ import annotations

import sys
from contextlib import contextmanager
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
EXIT_UNDER_RESOLVED = 4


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
    samples: Optional[int] = typer.Option(None, help="Override the scene's number of samples: that many "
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
    quiet: bool = typer.Option(False, "--quiet", "-q", help="No progress display."),
) -> None:
    """Solve a scene and write OUT/motion.json, OUT/report.txt and OUT/plot.png.

    Exit codes: 0 optimal, 2 bad scene, 3 solved but not optimal (the best iterate is still written).
    """
    from .io.report import write_outputs
    from .io.scene import attach_scene
    from .solver import SolverOptions

    sc = _load(scene)
    problem = sc.problem
    raw = sc.raw
    try:
        if samples is not None or not refine:  # both drop the refinement; motion.json's scene says so
            raw = {**raw, "time": {k: v for k, v in raw.get("time", {}).items() if k != "refine"}}
            problem = problem.replaced(refine=())
        if samples is not None:
            problem = problem.with_samples(samples)
            raw["time"]["samples"] = samples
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
        if through is not None:
            from .solver.through import THROUGH_TYPES

            if through not in THROUGH_TYPES:
                raise SceneError("--through", " or ".join(THROUGH_TYPES), through)
            strategy["through"] = through
    except SceneError as exc:
        err.print(f"[bold red]error:[/] {exc}", highlight=False)
        raise typer.Exit(EXIT_SCENE) from None

    try:
        motion = _solve_with_progress(problem, opts, strategy, quiet)
    except (ValueError, SceneError) as exc:  # e.g. an --init motion of another character
        if isinstance(exc, SceneError) and exc.file is None:
            exc = exc.in_file(str(scene))
        err.print(f"[bold red]error:[/] {exc}", highlight=False)
        raise typer.Exit(EXIT_SCENE) from None
    attach_scene(motion, raw, scene)
    paths = write_outputs(motion, out_dir, title=str(scene))
    if not quiet:
        out.print(paths["report"].read_text(), highlight=False, markup=False)  # not built a second time
    out.print(f"wrote {paths['motion']}, {paths['report'].name}, {paths['plot'].name}", highlight=False)
    if not motion.ok:
        raise typer.Exit(EXIT_NOT_OPTIMAL)


def _solve_with_progress(problem, opts, strategy: dict, quiet: bool):
    from .solver import solve as run

    # keep_best: a failed solve still writes its least-violating iterate (costs a callback per iteration).
    if quiet:
        return run(problem, opts, keep_best=True, **strategy)
    from rich.live import Live
    from rich.text import Text

    from .solver import direct

    via = f"{opts.name}, or one KKT solve if it is an equality-constrained QP" if direct.applies(opts) else opts.name
    head = f"solving {problem.n} samples ({problem.basis.type} basis) with {via}"
    with Live(Text(head), console=err, refresh_per_second=12, transient=False) as live:
        def show(it):
            live.update(Text(f"{head}\n  iteration {it.iteration:4d}   objective {it.objective: .6e}   "
                             f"violation {it.violation:.2e}"))
        return run(problem, opts, on_iterate=show, keep_best=True, **strategy)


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
    grid = f"{p.samples} samples" + ("" if p.uniform else f" ({p.n} with the refined stretches, steps "
                                          f"{tr.steps.min():.3g}..{tr.steps.max():.3g} s)")
    out.print(f"  horizon    {horizon}, {grid}", highlight=False)
    out.print(f"  basis      q {p.basis.type}, forces {p.force_basis.type}", highlight=False)
    out.print(f"  terms      {', '.join(t.name for t in p.terms)}", highlight=False)
    out.print(f"  NLP        {tr.nw} unknowns, {len(nlp['lbg'])} constraints, solver {sc.solver.name}",
              highlight=False)


def _motion(path: Path):
    """A saved motion (OUT/ or OUT/motion.json), or exit 2 with the reason."""
    from .motion import Motion

    try:
        return Motion.load(path)
    except (OSError, ValueError, KeyError) as exc:
        err.print(f"[bold red]error:[/] {path}: not a readable motion ({exc})", highlight=False, soft_wrap=True)
        raise typer.Exit(EXIT_SCENE) from None


def _invoke(command, **given):
    """Call another command's function with its declared defaults for every option not given (so a new
    option of ``solve`` does not break ``view``)."""
    import inspect

    for name, p in inspect.signature(command).parameters.items():
        if name not in given:
            given[name] = getattr(p.default, "default", p.default)
    return command(**given)


@contextmanager
def _cannot():
    """Turn an unreadable model or an unwritable file into one line and exit code 2, not a traceback."""
    try:
        yield
    except (ValueError, OSError) as exc:
        err.print(f"[bold red]error:[/] {exc}", highlight=False, soft_wrap=True)
        raise typer.Exit(EXIT_SCENE) from None


@app.command()
def export(
    motion_dir: Path = typer.Argument(..., help="A solve's output folder (or its motion.json)."),
    gltf: Optional[Path] = typer.Option(None, "--gltf", help="Write a binary glTF (.glb): bodies, geometry, animation."),
    bvh: Optional[Path] = typer.Option(None, "--bvh", help="Write a BVH skeleton and motion."),
    bvh_units: str = typer.Option("m", "--bvh-units", help="BVH lengths in m (default) or cm."),
    bvh_fps: Optional[float] = typer.Option(None, "--bvh-fps", help="BVH frames per second (default: one frame "
                                            "per sample; a non-uniform grid: at its smallest step)."),
) -> None:
    """Export a solved motion for Blender, game engines and mocap tools (y-up, metres, seconds)."""
    m = _motion(motion_dir)
    if gltf is None and bvh is None:
        err.print("[bold red]error:[/] nothing to export: give --gltf FILE.glb and/or --bvh FILE.bvh")
        raise typer.Exit(EXIT_SCENE)
    if bvh_units not in ("m", "cm"):
        err.print(f"[bold red]error:[/] --bvh-units: expected m or cm, got {bvh_units!r}", highlight=False)
        raise typer.Exit(EXIT_SCENE)
    if bvh_fps is not None and not bvh_fps > 0:
        err.print(f"[bold red]error:[/] --bvh-fps: expected a number > 0, got {bvh_fps!r}", highlight=False)
        raise typer.Exit(EXIT_SCENE)
    with _cannot():
        if gltf is not None:
            from .export.gltf import write_glb

            out.print(f"wrote {write_glb(m, gltf)}", highlight=False)
        if bvh is not None:
            from .export.bvh import write_bvh

            out.print(f"wrote {write_bvh(m, bvh, units=bvh_units, fps=bvh_fps)}", highlight=False)


@app.command()
def render(
    motion_dir: Path = typer.Argument(..., help="A solve's output folder (or its motion.json)."),
    mp4: Optional[Path] = typer.Option(None, "--mp4", help="Write an H.264 video."),
    gif: Optional[Path] = typer.Option(None, "--gif", help="Write an animated GIF."),
    strip: Optional[Path] = typer.Option(None, "--strip", help="Write a PNG row of frames at even times."),
    fps: float = typer.Option(30.0, help="Frames per second of the video."),
    size: str = typer.Option("960x540", help="Video size WIDTHxHEIGHT in pixels."),
    frames: int = typer.Option(6, help="Pictures in the --strip."),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="No progress bar."),
) -> None:
    """Render a solved motion headless: a video (MP4 / GIF) and/or a frame strip (PNG)."""
    m = _motion(motion_dir)
    if mp4 is None and gif is None and strip is None:
        err.print("[bold red]error:[/] nothing to render: give --mp4, --gif and/or --strip FILE")
        raise typer.Exit(EXIT_SCENE)
    try:
        w, h = (int(x) for x in size.lower().split("x"))
        assert w >= 16 and h >= 16 and fps > 0 and frames >= 1
    except (ValueError, AssertionError):
        err.print(f"[bold red]error:[/] --size WIDTHxHEIGHT (>= 16), --fps > 0, --frames >= 1; got {size!r}",
                  highlight=False)
        raise typer.Exit(EXIT_SCENE) from None
    with _cannot():
        _render(m, mp4, gif, strip, fps, w, h, frames, quiet)


def _render(m, mp4, gif, strip, fps, w, h, frames, quiet) -> None:
    from .export.render import write_strip, write_video

    for path in (p for p in (mp4, gif) if p is not None):
        if quiet:
            write_video(m, path, fps=fps, width=w, height=h)
        else:
            from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeRemainingColumn

            with Progress("[progress.description]{task.description}", BarColumn(), MofNCompleteColumn(),
                          TimeRemainingColumn(), console=err) as bar:
                task = bar.add_task(f"rendering {path.name}", total=None)
                write_video(m, path, fps=fps, width=w, height=h,
                            on_frame=lambda i, n: bar.update(task, completed=i, total=n))
        out.print(f"wrote {path}", highlight=False)
    if strip is not None:
        out.print(f"wrote {write_strip(m, strip, frames=frames)}", highlight=False)


@app.command()
def view(
    sources: list[Path] = typer.Argument(..., help="Solve output folders (or motion.json files), or a scene "
                                                   "(.toml) to solve first. Two motions are shown side by side."),
    port: int = typer.Option(0, "--port", help="Port on 127.0.0.1 (default: a free one)."),
    out_dir: Path = typer.Option(Path("out"), "--out", "-o", help="Where a scene given here is solved to."),
    browser: bool = typer.Option(True, "--browser/--no-browser", help="Open a browser (only with a display)."),
) -> None:
    """Serve a page on 127.0.0.1 that shows a motion: character, timeline, ghosts, targets, forces, plots."""
    from .viewer import ViewerError, ViewerServer, has_display

    motions = []
    for src in sources:
        if src.suffix == ".toml":
            dest = out_dir / src.stem if len(sources) > 1 or out_dir == Path("out") else out_dir
            code = 0
            try:
                _invoke(solve, scene=src, out_dir=dest, quiet=True)
            except typer.Exit as exc:
                code = exc.exit_code
                if code not in (0, EXIT_NOT_OPTIMAL):
                    raise
            src = dest
        motions.append((src.stem if src.suffix == ".json" else src.name, _motion(src)))
    try:
        server = ViewerServer(motions, port=port, quiet=True)
    except (ViewerError, ValueError) as exc:
        err.print(f"[bold red]error:[/] {exc}", highlight=False, soft_wrap=True)
        raise typer.Exit(1) from None
    except OSError as exc:
        err.print(f"[bold red]error:[/] cannot listen on 127.0.0.1:{port} ({exc})", highlight=False)
        raise typer.Exit(1) from None
    out.print(f"Spacetime viewer at {server.url}  (Ctrl-C to stop)", highlight=False, soft_wrap=True)
    sys.stdout.flush()
    if browser and has_display():
        import webbrowser

        webbrowser.open(server.url)
    try:
        server.serve_forever()
    except KeyboardInterrupt:
        pass
    finally:
        server.close()


def _weak_newton_basis(motion) -> str | None:
    """The forces' basis of a motion whose Newtonian rows were weak (bspline, wavelet forces), else None."""
    forces = ((motion.extra.get("basis") or {}).get("forces") or {}).get("type")
    return None if forces in (None, "samples", "derived") else forces


def _finer_samples_hint(motion) -> str:
    """What to solve with for a finer grid: twice the intervals (uniform), or with a refined grid twice the
    base grid's intervals and the same refinement, which ``--samples`` cannot say (it drops it)."""
    time = (getattr(motion, "scene", None) or {}).get("time") or {}
    if time.get("refine") and isinstance(time.get("samples"), int):
        return (f"samples = {2 * (time['samples'] - 1) + 1} in the scene's [time], or a larger refine factor "
                f"where the motion is fast")
    return f"--samples {2 * (len(motion.times) - 1) + 1}"


@app.command()
def validate(
    out_dir: Path = typer.Argument(..., help="A solve's output folder (or its motion.json)."),
    tol: float = typer.Option(1e-6, help="Largest acceptable relative gap to MuJoCo's inverse dynamics."),
) -> None:
    """Check a solved articulated motion with MuJoCo, independently of Spacetime's dynamics.

    mj_inverse at every sample against actuation + contact forces, the net force on unactuated dofs,
    and, for contact-free motions, forward replays of the controls (mj_step): open loop (judged only when
    MuJoCo's linearization along the plan amplifies errors by at most 100), and closed loop with time-varying
    LQR feedback around the plan (feedback RMS at most 0.1 x feedforward, final error at most 0.05; exit 4
    otherwise); for motions with contacts, the closed-loop replay of every flight phase (exit 4 when MuJoCo
    cannot fly it: feedback above 1 x feedforward or drift above 0.5). Then, between the samples:
    a cubic spline through q in flight and mj_inverse at the interval midpoints, the net force the root
    would need there (a motion exploiting the coarse grid needs a lot), and the COM acceleration vs gravity.
    Exit 0 if the dynamics agree within TOL, 3 otherwise, 2 if the motion is not an articulated one. An
    under-resolved flight (root force above 0.1 x weight between samples) is a warning only; above
    10 x weight, with the dynamics otherwise in agreement, the exit code is 4. Last, MuJoCo's collision
    detection at every sample and 3 points inside every interval: exit 4 when two geoms MuJoCo would collide
    (the floor included) interpenetrate by more than 1 mm (the bodies and the time are named).
    """
    from .motion import Motion
    from .validate import (CLOSED_LOOP_MAX_CORRECTION, CLOSED_LOOP_MAX_ERROR, FLIGHT_FAIL, FLIGHT_WARN,
                           OPEN_LOOP_ILL_CONDITIONED, closed_loop, energy_balance, flight_check, flight_replays,
                           inverse_check, replay)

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
    weak = _weak_newton_basis(motion)
    if weak:
        pw = (motion.extra.get("basis") or {}).get("pointwise_newton_residual")
        out.print(f"                  the forces are in the {weak} basis: the solve held Newton's laws on average "
                  f"over its functions, not at every sample"
                  + (f" (pointwise residual up to {pw:.3g})" if pw is not None else "")
                  + "; a motion that holds them at every sample needs its forces on the samples (and, on a "
                  "figure with DOFs no force drives, its DOFs too: the samples basis)",
                  highlight=False, markup=False)
    physical_ok = True
    if not motion.extra.get("contacts"):
        cl = closed_loop(motion)
        for k, label in ((1, "from t = h"), (0, "from t = 0")):
            rp = replay(motion, from_sample=k)      # the last one (from t = 0, to T) is the one judged
            out.print(f"open-loop replay {label}: max drift {rp.max_drift:.3e}, final state error "
                      f"{rp.final_error:.3e}, final velocity error {rp.final_velocity:.3e} "
                      f"(mj_step RK4, dt {rp.timestep:g} s)", highlight=False)
        ill = cl.amplification > OPEN_LOOP_ILL_CONDITIONED
        if ill:
            out.print(f"open-loop replay: not a verdict -- the motion amplifies state errors by |Phi(T,0)| = "
                      f"{cl.amplification:.3g} (MuJoCo's linearization along the plan), so discretization error "
                      f"alone moves the open-loop end", highlight=False)
        else:
            physical_ok = rp.final_error <= CLOSED_LOOP_MAX_ERROR
            out.print(f"open-loop replay: {'ok' if physical_ok else 'FAILED'} (|Phi(T,0)| = {cl.amplification:.3g}, "
                      f"final error {rp.final_error:.3g} vs {CLOSED_LOOP_MAX_ERROR:g})", highlight=False)
        out.print(f"closed-loop replay (feedforward + time-varying LQR from mjd_transitionFD): final state error "
                  f"{cl.final_error:.3e}, final velocity error {cl.final_velocity:.3e}, max drift {cl.max_drift:.3e}; "
                  f"feedback RMS {cl.correction_ratio:.3g} x feedforward RMS (max {cl.correction_max:.3g} vs "
                  f"{cl.feedforward_max:.3g})", highlight=False)
        out.print(f"closed-loop replay: {'ok' if cl.ok else 'FAILED'} (rules: feedback RMS <= "
                  f"{CLOSED_LOOP_MAX_CORRECTION:g} x feedforward, final error <= {CLOSED_LOOP_MAX_ERROR:g})",
                  highlight=False)
        physical_ok = physical_ok and cl.ok
    else:
        for fr in flight_replays(motion):
            c = fr.report
            out.print(f"flight replay     t = {motion.times[fr.first]:.4g}..{motion.times[fr.last]:.4g} s (MuJoCo, contacts "
                      f"off, feedforward + TVLQR): max drift {c.max_drift:.3g}, final state error {c.final_error:.3g}, "
                      f"feedback RMS {c.correction_ratio:.3g} x feedforward; open-loop |Phi| {c.amplification:.3g}: "
                      + {"ok": "ok", "under-resolved": "under-resolved (warning)",
                         "unphysical": "ERROR: MuJoCo cannot fly this flight"}[fr.verdict], highlight=False)
            physical_ok = physical_ok and fr.verdict != "unphysical"
    en = energy_balance(motion)
    out.print(f"work-energy       worst |dE - dW| over one interval {en.worst_step:.3g} J at t = {en.worst_time:.4g} s "
              f"(energies span {en.scale:.3g} J), net {en.net:.3g} J", highlight=False)
    fl = flight_check(motion)
    if fl.intervals:
        out.print(f"between samples   root force at flight midpoints up to {fl.max_force:.3g} N "
                  f"({fl.max_force / fl.weight:.3g} x weight {fl.weight:.3g} N), torque up to {fl.max_torque:.3g} N m; "
                  f"worst {fl.max_rel:.3g} x weight at t = {fl.worst_time:.4g} s; "
                  f"{fl.flagged} of {fl.intervals} intervals above {FLIGHT_WARN:g} x weight", highlight=False)
        spans = fl.flagged_spans()
        if spans:
            out.print("                  flagged at t = " + ", ".join(f"{a:.4g}" if a == b else f"{a:.4g}..{b:.4g}"
                                                            for a, b in spans) + " s", highlight=False)
    if fl.com_samples:
        out.print(f"COM in flight     |COM second difference - g| up to {fl.com_error:.3g} m/s^2 "
                  f"({fl.com_error / fl.gravity:.3g} g) "
                  f"at t = {fl.com_worst_time:.4g} s", highlight=False)
    if not fl.intervals:
        out.print("between samples   no flight interval (contact throughout, or too few samples): not checked",
                  highlight=False)
    elif fl.verdict == "ok":
        out.print(f"between samples: ok (root force below {FLIGHT_WARN:g} x weight in flight)", highlight=False)
    else:
        out.print(f"between samples: root force up to {fl.max_force:.3g} N ({fl.max_force / fl.weight:.3g} x weight; "
                  f"worst of force and torque {fl.max_rel:.3g} x weight) in flight -- "
                  + (f"the {weak} basis is too coarse for the motion (more functions, or forces on the samples)"
                     if weak else f"the motion is under-resolved; solve with more samples "
                                  f"(e.g. {_finer_samples_hint(motion)})")
                  + (f" (ERROR: above {FLIGHT_FAIL:g} x weight)" if fl.verdict == "unphysical" else " (warning)"),
                  highlight=False, markup=False)
    from .validation.collisions import collision_check

    col = collision_check(motion)
    out.print(col.summary(), highlight=False)
    ok = r.max_rel <= tol
    if not ok:
        out.print("MISMATCH", highlight=False)
    elif not col.ok:
        w = col.penetrations[0]
        out.print(f"FAILED: {w.body1} and {w.body2} interpenetrate by {w.depth * 1e3:.3g} mm at t = {w.time:.4g} s "
                  "(MuJoCo's collision detection, above)", highlight=False)
    elif not physical_ok:
        out.print("FAILED: MuJoCo's inverse dynamics agrees at the samples, but its forward simulation does not "
                  "reproduce the motion from its actuation (replay above)", highlight=False)
    elif fl.verdict == "unphysical":
        out.print("FAILED: unphysical between the samples (above)", highlight=False)
    else:
        out.print("ok", highlight=False)
    if not ok:
        raise typer.Exit(EXIT_NOT_OPTIMAL)
    if fl.verdict == "unphysical" or not physical_ok or not col.ok:
        raise typer.Exit(EXIT_UNDER_RESOLVED)


@app.command()
def sweep(
    scene: Path = typer.Argument(..., help="Scene file (TOML)."),
    vary: list[str] = typer.Option(..., "--vary", "-v", help="KEY=VALUES, repeatable: lo:hi:n, a,b,c or a JSON "
                                   "array; KEY like time.duration or constraint[NAME].value[0]."),
    out_dir: Path = typer.Option(Path("out/sweep"), "--out", "-o", help="Folder for NNNN/ per variant, sweep.json, sweep.csv."),
    workers: Optional[int] = typer.Option(None, help="Parallel solves (default: the machine's cores)."),
    backend: str = typer.Option("process", help="process (local pool), ray (the sweep extra; RAY_ADDRESS or a local Ray) or serial."),
    warm: bool = typer.Option(True, "--warm/--cold", help="Start each variant from its neighbour's optimum."),
    plots: bool = typer.Option(False, "--plots/--no-plots", help="Also write plot.png per variant (about 0.5 s each)."),
    resume: bool = typer.Option(False, "--resume", help="Keep the variants OUT/sweep.json already lists as optimal."),
    repair: bool = typer.Option(True, "--repair/--no-repair", help="Once every chain is done, re-solve each chain's "
                                "first variant from the chain before it, and on while that lands lower."),
    audit: bool = typer.Option(True, "--audit/--no-audit", help="Once the chains are done, re-solve the variants whose "
                               "cost is out of line with their neighbours' (from the neighbours and from scratch) "
                               "and a sample from scratch; keep the best."),
    cold_check: Optional[float] = typer.Option(None, "--cold-check", help="The audit solves at least this fraction "
                                               "of the variants from scratch too (default sweep.COLD_CHECK, 1/8; "
                                               "1: every one, the strict guarantee)."),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="No progress display."),
) -> None:
    """Solve every variant of a scene (the product of the --vary values), in parallel.

    Every variant is checked before anything is solved. Exit codes: 0 every variant optimal, 2 bad scene or
    --vary, 3 some variant not optimal (its best iterate and report are still written).
    """
    from rich.markup import escape

    from . import sweep as sw

    try:
        table = dict(sw.parse_vary(v) for v in vary)
        total = 1
        for v in table.values():
            total *= len(v)

        def show(row, done, n):
            if not quiet:
                tag = "ok" if row.get("ok") else row.get("status", "?")
                cost = f"{row['cost']:.6g}" if "cost" in row else row.get("error", "")
                warm_tag = ", kept from the earlier run" if row.get("resumed") else \
                    f", {row.get('start', 'repaired')}, was {row['cost_before']:.6g}" if row.get("repaired") and row.get("cost_before") is not None else \
                    f", {row.get('start', 'repaired')}" if row.get("repaired") else \
                    f", {row.get('start', 'warm')}" if row.get("warm") and not row.get("retried_cold") else ""
                err.print(escape(f"[{done}/{n}] variant {row['index']}: {tag} {cost} ({row['wall_s']:.2f} s{warm_tag})"),
                          highlight=False)

        res = sw.run(scene, table, out_dir, workers=workers, backend=backend, warm=warm, plots=plots,
                     resume=resume, repair=repair, audit=audit, progress=show,
                     **({} if cold_check is None else {"cold_check": cold_check}))
    except SceneError as exc:
        err.print(f"[bold red]error:[/] {escape(str(exc))}", highlight=False)
        raise typer.Exit(EXIT_SCENE) from None
    n_ok = sum(bool(r.get("ok")) for r in res.rows)
    out.print(f"{n_ok} of {len(res.rows)} variants optimal in {res.wall_s:.1f} s; wrote {res.out / 'sweep.json'}, "
              f"sweep.csv and {len(res.rows)} folders", highlight=False)
    if n_ok < len(res.rows):
        raise typer.Exit(EXIT_NOT_OPTIMAL)


def main() -> None:  # pragma: no cover - console entry point
    sys.exit(app())


@app.command()
def examples(
    dest: Path = typer.Argument(..., metavar="DIR", help="Folder to copy the examples into (created if missing)."),
    force: bool = typer.Option(False, "--force", help="Overwrite files of the same name already in DIR."),
) -> None:
    """Copy the bundled example scenes (*.toml) and the MJCF models they use (*.xml) into DIR.

    Files already in DIR with an example's name are left alone (exit 2, nothing copied) unless --force."""
    import shutil

    from .resources import example_files

    try:
        files = example_files()
    except FileNotFoundError as exc:
        err.print(f"[bold red]error:[/] {exc}", highlight=False, soft_wrap=True)
        raise typer.Exit(1) from None
    if dest.exists() and not dest.is_dir():
        err.print(f"[bold red]error:[/] DIR {dest} is a file, expected a folder", highlight=False, soft_wrap=True)
        raise typer.Exit(EXIT_SCENE)
    clash = [dest / f.name for f in files if (dest / f.name).exists()]
    if clash and not force:
        names = ", ".join(str(p) for p in clash[:3]) + (f" and {len(clash) - 3} more" if len(clash) > 3 else "")
        err.print(f"[bold red]error:[/] {names} already exist{'s' if len(clash) == 1 else ''}; nothing copied "
                  "(--force to overwrite)", highlight=False, soft_wrap=True)
        raise typer.Exit(EXIT_SCENE)
    if any(p.is_dir() for p in clash):
        bad = next(p for p in clash if p.is_dir())
        err.print(f"[bold red]error:[/] {bad} is a folder, expected a file to overwrite; nothing copied",
                  highlight=False, soft_wrap=True)
        raise typer.Exit(EXIT_SCENE)
    dest.mkdir(parents=True, exist_ok=True)
    for f in files:
        shutil.copyfile(f, dest / f.name)
    scenes = sum(f.suffix == ".toml" for f in files)
    out.print(f"copied {scenes} scenes and {len(files) - scenes} MJCF models to {dest}; try "
              f"`spacetime solve {dest / 'particle.toml'} --out out/particle`", highlight=False, soft_wrap=True)

if __name__ == "__main__":  # pragma: no cover
    main()
