"""The ``spacetime`` command's common parts: the Typer app, its consoles, exit codes and error lines."""

from __future__ import annotations

from contextlib import contextmanager
from pathlib import Path
from typing import NoReturn

import typer
from rich.console import Console
from rich.markup import escape

from ..errors import SceneError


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
    from .. import __version__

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
    from ..io.scene import load_scene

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


def _motion(path: Path):
    """A saved motion (OUT/ or OUT/motion.json), or exit 2 with the reason."""
    from ..motion import Motion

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
        err.print(f"[bold red]error:[/] {escape(str(exc))}", highlight=False, soft_wrap=True)
        raise typer.Exit(EXIT_SCENE) from None

