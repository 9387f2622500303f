"""The ``spacetime`` command: solve scenes, check them, and (in later layers) look at and export motions."""

from __future__ import annotations

import sys
from contextlib import contextmanager
from pathlib import Path
from typing import NoReturn, Optional

import typer
from rich.console import Console
from rich.markup import escape

from .errors import SceneError


def _literal_help(command) -> None:
    """Escape rich markup in a registered command's help and its parameters' help, so that text such as
    "[time] refine" is shown as written (rich would take "[time]" for a style tag and drop it)."""
    import inspect

    from typer.models import ParameterInfo

    if command.help is None and command.callback.__doc__:
        command.help = escape(inspect.getdoc(command.callback))
    for param in inspect.signature(command.callback).parameters.values():
        if isinstance(param.default, ParameterInfo) and isinstance(param.default.help, str):
            param.default.help = escape(param.default.help)


class _Typer(typer.Typer):
    """A Typer whose help texts are plain text (``_literal_help`` on every command as it is registered)."""

    def command(self, *args, **kwargs):
        register = super().command(*args, **kwargs)

        def decorator(f):
            result = register(f)
            _literal_help(self.registered_commands[-1])
            return result

        return decorator


app = _Typer(add_completion=False, no_args_is_help=True,
             help="Spacetime: physically based motion by spacetime constraints optimization.")
err = Console(stderr=True)
out = Console()

EXIT_SCENE = 2
EXIT_NOT_OPTIMAL = 3
EXIT_UNDER_RESOLVED = 4
EXIT_INTERRUPTED = 130  # 128 + SIGINT, as a shell reports a process that Ctrl-C stopped


DISTRIBUTIONS = ("spacetime-motion", "spacetime")  # the package's distribution name (pyproject.toml), and an older one


def package_version() -> str:
    """The installed distribution's version (importlib.metadata), else ``spacetime.__version__`` (a source
    tree that is not installed)."""
    from importlib.metadata import PackageNotFoundError, version

    for name in DISTRIBUTIONS:
        try:
            return version(name)
        except PackageNotFoundError:
            pass
    from . import __version__

    return __version__


def _version(value: bool) -> None:
    if value:
        out.print(f"spacetime {package_version()}", highlight=False, markup=False)
        raise typer.Exit()


@app.callback()
def _main(version: bool = typer.Option(False, "--version", callback=_version, is_eager=True,
                                       help="Print the version and exit.")) -> None:
    """Spacetime: physically based motion by spacetime constraints optimization."""


def _load(scene: Path):
    from .io.scene import load_scene

    try:
        return load_scene(scene)
    except SceneError as exc:
        _refuse(exc)


def _refuse(exc: Exception | str) -> NoReturn:
    """Print a bad input's error on one line (as given: no markup read from it) and exit 2."""
    from rich.markup import escape

    err.print(f"[bold red]error:[/] {escape(str(exc))}", highlight=False, soft_wrap=True)
    raise typer.Exit(EXIT_SCENE)


def _fail(message: str, code: int = EXIT_SCENE) -> typer.Exit:
    err.print(f"[bold red]error:[/] {escape(message)}", highlight=False, soft_wrap=True)
    return typer.Exit(code)


@app.command()
def solve(
    scene: Path = typer.Argument(..., help="Scene file (TOML)."),
    out_dir: Path = typer.Option(Path("out"), "--out", "-o", help="Folder for motion.json, report.txt, plot.png "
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
    quiet: bool = typer.Option(False, "--quiet", "-q", help="No progress display and no report on stdout."),
) -> None:
    """Solve a scene and write OUT/motion.json, OUT/report.txt and OUT/plot.png.

    Exit codes: 0 optimal, 2 bad scene, option or --out (nothing solved, nothing written), 3 solved but not
    optimal (the best iterate is still written), 130 interrupted (Ctrl-C: the best iterate so far is written).
    """
    from .run import Overrides

    if samples is not None and samples < 3:
        raise _fail(f"--samples: expected a whole number of samples, at least 3, got {samples}")
    motion = _solve_to(scene, out_dir, Overrides(samples=samples, refine=refine, solver=solver, init=init,
                                                 continuation=continuation, adaptive=adaptive, through=through),
                       quiet)
    if not motion.ok:
        raise typer.Exit(EXIT_NOT_OPTIMAL)


def _solve_to(scene: Path, out_dir: Path, overrides, quiet: bool):
    """``run_scene`` with the progress display, the result written to ``out_dir`` as one set (``solve``'s
    contract: OUT checked and a bad override refused before anything is solved, Ctrl-C keeps the best
    iterate); returns the Motion, or raises typer.Exit (2: bad scene, option or --out; 130: interrupted)."""
    from .io.files import staging_folder
    from .run import plan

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
        paths = _write(motion, out_dir, scene, staging)
    interrupted = interrupted or late.requested
    if not quiet:
        out.print(paths["report"].read_text(), highlight=False, markup=False, soft_wrap=True)  # not built twice
    out.print(f"wrote {paths['motion']}, {paths['report'].name}, {paths['plot'].name}", highlight=False,
              markup=False, soft_wrap=True)
    kept = paths.get("previous")
    if kept is not None:
        out.print(f"kept the earlier optimal result in {kept} (this solve is {motion.status})", highlight=False,
                  markup=False, soft_wrap=True)
    if interrupted:
        err.print(f"interrupted: wrote the best iterate so far ({motion.status}, max violation "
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
    from .io.files import cannot_swap

    if out_dir.exists():
        return cannot_swap(out_dir) if out_dir.is_dir() else \
            f"expected a folder (new or a solve's), got the file {out_dir}"
    for above in out_dir.parents:
        if above.exists():
            return None if above.is_dir() else f"cannot make the folder {out_dir}: {above} is a file"
    return None


def _write(motion, out_dir: Path, scene: Path, staging: Path) -> dict:
    """write_outputs, with an unwritable folder as one line and exit 2 (the solve's result is then lost:
    OUT was checked before solving, so this is a disk that filled or a folder removed meanwhile)."""
    from .io.report import write_outputs

    try:
        return write_outputs(motion, out_dir, title=str(scene), staging=staging)
    except OSError as exc:
        raise _fail(f"--out: could not write {out_dir} ({exc})") from None


HEARTBEAT_S = 10.0  # without a terminal, a progress line at least this often


class _Progress:
    """What ``solve`` shows while it works, and its Ctrl-C.

    On a terminal: a rich Live display (the stage being solved, the current iteration). Otherwise (piped,
    CI, nohup): plain lines on stderr, one per solve of the strategy (its grid, basis and solver) and one
    at least every ``heartbeat`` seconds. Ctrl-C before the first iteration, or a second Ctrl-C, raises
    KeyboardInterrupt (nothing to keep); a first one after it makes the next iteration tell the solver to
    stop (``False``), and the strategy returns its best iterate so far.
    """

    def __init__(self, head: str, mode: str, heartbeat: float = HEARTBEAT_S, stream=None):
        import threading
        import time

        self.head, self.mode, self.heartbeat = head, mode, heartbeat  # mode: live, lines or quiet
        self.stream = stream if stream is not None else sys.stderr
        self.clock = time.monotonic
        self.t0 = self.last_line = self.clock()
        self.stage = "setting up"
        self.n_solves = 0
        self.iterate = None
        self.seen_iterate = False
        self.interrupted = False
        self.live = None
        self._lock = threading.Lock()
        self._done = threading.Event()
        self._thread = None

    # the solver's hooks
    def __call__(self, it):
        self.iterate, self.seen_iterate = it, True
        if self.interrupted:
            return False
        if self.live is not None:
            from rich.text import Text

            self.live.update(Text(f"{self.head}\n  {self.stage}\n  iteration {it.iteration:4d}   objective "
                                  f"{it.objective: .6e}   violation {it.violation:.2e}"))
        return None

    def on_solve(self, cp) -> None:
        self.n_solves += 1
        self.iterate = None
        self.stage = f"solve {self.n_solves}: {_stage_text(cp)}"
        if self.live is not None:
            from rich.text import Text

            self.live.update(Text(f"{self.head}\n  {self.stage}"))
        elif self.mode == "lines":
            self._line(f"  {self.stage}")

    # the display
    def _line(self, text: str) -> None:
        with self._lock:
            self.stream.write(text + "\n")
            self.stream.flush()
            self.last_line = self.clock()

    def _beat(self) -> None:
        while not self._done.wait(min(1.0, self.heartbeat)):
            if self.clock() - self.last_line >= self.heartbeat:
                it = self.iterate
                now = (f"iteration {it.iteration}, objective {it.objective:.6e}, violation {it.violation:.2e}"
                       if it is not None else "preparing the solve" if self.n_solves else "setting up")
                self._line(f"  {self.clock() - self.t0:.0f} s: "
                           + (f"solve {self.n_solves}, " if self.n_solves else "") + now)

    def _sigint(self, signum, frame) -> None:
        again, self.interrupted = self.interrupted, True  # set even when the raise below is swallowed
        if again or not self.seen_iterate:  # (CasADi catches it inside a solver and returns: the next
            raise KeyboardInterrupt          # iterate then stops the strategy)
        if self.mode == "lines":
            self._line("  interrupted: stopping at the next iteration, keeping the best iterate so far "
                       "(Ctrl-C again: stop now, write nothing)")
        elif self.live is not None:
            self.live.console.print("interrupted: stopping at the next iteration, keeping the best iterate so far "
                                    "(Ctrl-C again: stop now, write nothing)", highlight=False, markup=False)

    def __enter__(self):
        import signal
        import threading

        try:
            self._old_sigint = signal.signal(signal.SIGINT, self._sigint)
        except ValueError:  # not the main thread: Ctrl-C stays Python's
            self._old_sigint = None
        if self.mode == "live":
            from rich.live import Live
            from rich.text import Text

            self.live = Live(Text(self.head), console=err, refresh_per_second=12, transient=False)
            self.live.__enter__()
        elif self.mode == "lines":
            self._line(self.head)
            self._thread = threading.Thread(target=self._beat, daemon=True)
            self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        import signal

        self._done.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)  # its last line before ours
        if self.live is not None:
            self.live.__exit__(*exc)
            self.live = None
        elif self.mode == "lines" and exc[0] is None:
            it = self.iterate
            self._line(f"  {'stopped' if self.interrupted else 'done'} after {self.clock() - self.t0:.1f} s"
                       + ("" if it is None else
                       f" (last iteration {it.iteration}, violation {it.violation:.2e})"))
        if self._old_sigint is not None:
            signal.signal(signal.SIGINT, self._old_sigint)


def _stage_text(cp) -> str:
    """One solve of a strategy: its grid, basis, size and how it is solved (the KKT path only when this
    problem takes it)."""
    p = cp.problem
    basis = p.basis.type + ("" if p.force_basis.type == p.basis.type else f", forces {p.force_basis.type}")
    if getattr(cp, "direct", None) is not None:
        how = f"one KKT solve (an equality-constrained QP), else {cp.options.name}"
    elif getattr(cp, "fatrop", None) is not None:
        how = "fatrop"
    else:
        how = cp.options.name
    return f"{cp.tr.n} samples, {basis} basis, {cp.tr.nw} unknowns: {how} (set up in {cp.build_s:.2f} s)"


def _solve_with_progress(p, quiet: bool, title: str = ""):
    """``run_scene`` of the plan ``p`` with the progress display; returns (motion, interrupted)."""
    from .run import run_scene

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
    from .transcription import transcribe

    sc = _load(scene)
    p = sc.problem
    try:
        tr = transcribe(p)
        nlp = tr.nlp()
    except SceneError as exc:  # a term the character cannot take (found while compiling it)
        _refuse(exc if exc.file else exc.in_file(str(scene)))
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
    except SceneError as exc:  # a MotionError: the file, the key and what was expected
        _refuse(f"not a readable motion: {exc}")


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
    from .viewer import ViewerServer

    motions = []
    for src in sources:
        if src.suffix == ".toml":
            dest = out_dir / src.stem if len(sources) > 1 or out_dir == Path("out") else out_dir
            from .run import Overrides

            _solve_to(src, dest, Overrides(), quiet=True)  # a motion that is not optimal is shown too
            src = dest
        motions.append((src.stem if src.suffix == ".json" else src.name, _motion(src)))
    _serve(lambda: ViewerServer(motions, port=port, quiet=True), port, browser, "viewer", "")


def _serve(make, port: int, browser: bool, what: str, note: str) -> None:
    """Start a page server (``make()``), print its address, open a browser where there is a display, and
    serve until Ctrl-C. A server that cannot start is one line and exit 1."""
    from .viewer import ViewerError, has_display

    try:
        server = make()
    except (ViewerError, ValueError) as exc:
        err.print(f"[bold red]error:[/] {exc}", highlight=False, soft_wrap=True)
        raise typer.Exit(1) from None
    except OSError as exc:
        err.print(f"[bold red]error:[/] cannot listen on 127.0.0.1:{port} ({exc})", highlight=False)
        raise typer.Exit(1) from None
    out.print(f"Spacetime {what} at {server.url}  ({note}Ctrl-C to stop)", highlight=False, soft_wrap=True)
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


@app.command()
def edit(
    scene: Path = typer.Argument(..., help="Scene file (TOML) to solve and edit."),
    port: int = typer.Option(0, "--port", help="Port on 127.0.0.1 (default: a free one)."),
    browser: bool = typer.Option(True, "--browser/--no-browser", help="Open a browser (only with a display)."),
) -> None:
    """Serve a page on 127.0.0.1 to edit a motion: drag a goal's handle, the motion re-solves as you watch;
    "save" writes SCENE-edited.toml next to the scene (docs/editing.md)."""
    from .editor import Editor
    from .viewer.editing import EditServer

    sc = _load(scene)
    try:
        editor = Editor(sc)
    except SceneError as exc:
        _refuse(exc if exc.file else exc.in_file(str(scene)))
    _serve(lambda: EditServer(editor, port=port, scene_path=scene), port, browser, "editor",
           f"{editor.motion.status}; ")


@app.command()
def validate(
    out_dir: Path = typer.Argument(..., help="A solve's output folder (or its motion.json)."),
    tol: float = typer.Option(1e-6, help="Largest acceptable relative gap to MuJoCo's inverse dynamics."),
) -> None:
    """Check a solved articulated motion with MuJoCo, independently of Spacetime's dynamics.

    mj_inverse at every sample against actuation + contact forces, the net force on unactuated dofs;
    one-interval replays in every phase (MuJoCo integrates each interval from the plan's state with the
    plan's actuation and contact forces: local errors summed over the motion at most the scene's [time]
    tolerance, default 0.05 rad, translations in units of the figure's length); for contact-free motions,
    forward replays of the controls (open loop, judged when MuJoCo's linearization amplifies errors by at
    most 100, against the local errors so amplified; closed loop with time-varying LQR feedback, feedback
    RMS at most 0.1 x feedforward, final error at most 0.05); for motions with contacts, the closed-loop
    replay of every flight phase; the work-energy balance against the motion's energy scale; between the
    samples in flight, the net force a spline through q needs on the root, and the COM against gravity;
    MuJoCo's collision detection at every sample and 3 points inside every interval (penetration deeper
    than 1 mm between geoms MuJoCo would collide, the floor included, is a failure naming the bodies and time).
    The verdict is ``spacetime.validation.judge``'s. Exit 0 if physical, 3 if the dynamics disagree at the
    samples beyond TOL, 4 if they agree but the motion is not physical across or between the samples
    (docs/articulated.md, "Validation"), 2 if the motion is not an articulated one.
    """
    from .validation import judge

    verdict = judge(_motion(out_dir), tol=tol)
    if verdict.refusal is not None:
        err.print(f"[bold red]error:[/] {escape(verdict.refusal)}", highlight=False)
    for line in verdict.lines():
        out.print(line, highlight=False, markup=False)
    if verdict.exit_code:
        raise typer.Exit(verdict.exit_code)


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
