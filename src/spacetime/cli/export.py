"""``spacetime export`` and ``spacetime render``: a solved motion as glTF / BVH files, a video or a frame strip."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer
from rich.markup import escape

from .common import EXIT_SCENE, _cannot, _motion, app, err, out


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
        err.print("[bold red]error:[/] " + escape(f"--bvh-units: expected m or cm, got {bvh_units!r}"), highlight=False)
        raise typer.Exit(EXIT_SCENE)
    if bvh_fps is not None and not bvh_fps > 0:
        err.print("[bold red]error:[/] " + escape(f"--bvh-fps: expected a number > 0, got {bvh_fps!r}"), highlight=False)
        raise typer.Exit(EXIT_SCENE)
    with _cannot():
        if gltf is not None:
            from ..export.gltf import write_glb

            out.print(f"wrote {write_glb(m, gltf)}", highlight=False, markup=False)
        if bvh is not None:
            from ..export.bvh import write_bvh

            out.print(f"wrote {write_bvh(m, bvh, units=bvh_units, fps=bvh_fps)}", highlight=False, markup=False)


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
        err.print("[bold red]error:[/] " + escape(f"--size WIDTHxHEIGHT (>= 16), --fps > 0, --frames >= 1; got {size!r}"),
                  highlight=False)
        raise typer.Exit(EXIT_SCENE) from None
    with _cannot():
        _render(m, mp4, gif, strip, fps, w, h, frames, quiet)


def _render(m, mp4, gif, strip, fps, w, h, frames, quiet) -> None:
    from ..export.render import write_strip, write_video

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
        out.print(f"wrote {path}", highlight=False, markup=False)
    if strip is not None:
        out.print(f"wrote {write_strip(m, strip, frames=frames)}", highlight=False, markup=False)


