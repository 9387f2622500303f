"""``spacetime view`` and ``spacetime edit``: the viewer's and the editor's pages, served on 127.0.0.1."""

from __future__ import annotations

import sys
from typing import Optional
from pathlib import Path

import typer
from rich.markup import escape

from ..errors import SceneError
from .common import _load, _motion, _refuse, app, err, out
from .solve import _solve_to


@app.command()
def view(
    sources: list[Path] = typer.Argument(..., help="Solve output folders (or motion.json files), or a scene "
                                                   "(.toml) to solve first. Two motions are shown side by side."),
    port: int = typer.Option(0, "--port", help="Port on 127.0.0.1 (default: a free one)."),
    out_dir: Path = typer.Option(Path("out"), "--out", "-o", help="Where a scene given here is solved to."),
    browser: bool = typer.Option(True, "--browser/--no-browser", help="Open a browser (only with a display)."),
) -> None:
    """Serve a page on 127.0.0.1 that shows a motion: character, timeline, ghosts, targets, forces, plots."""
    from ..viewer import ViewerServer

    motions = []
    for src in sources:
        if src.suffix == ".toml":
            dest = out_dir / src.stem if len(sources) > 1 or out_dir == Path("out") else out_dir
            from ..run import Overrides

            _solve_to(src, dest, Overrides(), quiet=True)  # a motion that is not optimal is shown too
            src = dest
        motions.append((src.stem if src.suffix == ".json" else src.name, _motion(src)))
    _serve(lambda: ViewerServer(motions, port=port, quiet=True), port, browser, "viewer", "")


def _serve(make, port: int, browser: bool, what: str, note: str) -> None:
    """Start a page server (``make()``), print its address, open a browser where there is a display, and
    serve until Ctrl-C. A server that cannot start is one line and exit 1."""
    from ..viewer import ViewerError, has_display

    try:
        server = make()
    except (ViewerError, ValueError) as exc:
        err.print(f"[bold red]error:[/] {escape(str(exc))}", highlight=False, soft_wrap=True)
        raise typer.Exit(1) from None
    except OSError as exc:
        err.print("[bold red]error:[/] " + escape(f"cannot listen on 127.0.0.1:{port} ({exc})"), highlight=False)
        raise typer.Exit(1) from None
    out.print(f"Spacetime {what} at {server.url}  ({note}Ctrl-C to stop)", highlight=False, soft_wrap=True,
              markup=False)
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
    preview: Optional[int] = typer.Option(None, "--preview", metavar="N",
                                          help="Also solve each edit on N equal steps, shown at once while the "
                                               "full grid re-solves (e.g. 41 for a jump)."),
) -> None:
    """Serve a page on 127.0.0.1 to edit a motion: drag a goal's handle, the motion re-solves as you watch;
    "save" writes SCENE-edited.toml next to the scene (docs/editing.md)."""
    from ..editor import Editor
    from ..viewer.editing import EditServer

    if preview is not None and preview < 3:
        _refuse(SceneError("--preview", "a whole number of samples, at least 3", preview))
    sc = _load(scene)
    try:
        editor = Editor(sc, preview_samples=preview)
    except SceneError as exc:
        _refuse(exc if exc.file else exc.in_file(str(scene)))
    _serve(lambda: EditServer(editor, port=port, scene_path=scene), port, browser, "editor",
           f"{editor.motion.status}; ")


