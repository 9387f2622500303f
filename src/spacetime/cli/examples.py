"""``spacetime examples``: the bundled example scenes and their MJCF models, copied into a folder."""

from __future__ import annotations

from pathlib import Path

import typer
from rich.markup import escape

from .common import EXIT_SCENE, app, err, out


@app.command()
def examples(
    dest: Path = typer.Argument(..., metavar="DIR", help="Folder to copy the examples into (created if missing)."),
    force: bool = typer.Option(False, "--force", help="Overwrite files of the same name already in DIR."),
) -> None:
    """Copy the bundled example scenes (*.toml) and the MJCF models they use (*.xml) into DIR.

    Files already in DIR with an example's name are left alone (exit 2, nothing copied) unless --force."""
    import shutil

    from ..resources import example_files

    try:
        files = example_files()
    except FileNotFoundError as exc:
        err.print(f"[bold red]error:[/] {escape(str(exc))}", highlight=False, soft_wrap=True)
        raise typer.Exit(1) from None
    if dest.exists() and not dest.is_dir():
        err.print("[bold red]error:[/] " + escape(f"DIR {dest} is a file, expected a folder"), highlight=False,
                  soft_wrap=True)
        raise typer.Exit(EXIT_SCENE)
    clash = [dest / f.name for f in files if (dest / f.name).exists()]
    if clash and not force:
        names = ", ".join(str(p) for p in clash[:3]) + (f" and {len(clash) - 3} more" if len(clash) > 3 else "")
        err.print("[bold red]error:[/] " + escape(f"{names} already exist{'s' if len(clash) == 1 else ''}; nothing "
                                                  "copied (--force to overwrite)"), highlight=False, soft_wrap=True)
        raise typer.Exit(EXIT_SCENE)
    if any(p.is_dir() for p in clash):
        bad = next(p for p in clash if p.is_dir())
        err.print("[bold red]error:[/] " + escape(f"{bad} is a folder, expected a file to overwrite; nothing copied"),
                  highlight=False, soft_wrap=True)
        raise typer.Exit(EXIT_SCENE)
    dest.mkdir(parents=True, exist_ok=True)
    for f in files:
        shutil.copyfile(f, dest / f.name)
    scenes = sum(f.suffix == ".toml" for f in files)
    out.print(f"copied {scenes} scenes and {len(files) - scenes} MJCF models to {dest}; try "
              f"`spacetime solve {dest / 'particle.toml'} --out out/particle`", highlight=False, soft_wrap=True,
              markup=False)

