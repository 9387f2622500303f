"""Build hook: a built wheel carries the viewer's three.js files and the examples, so it works without npm.

The metadata lives in pyproject.toml; this file only adds a ``build_py`` step. For a wheel (not an editable
install) it copies

- the three.js files the viewer serves (``THREE_FILES`` in src/spacetime/viewer/server.py, read from there,
  not repeated here), with three's LICENSE and package.json, from npm's ``node_modules/three`` (installed by
  ``npm ci``, pinned by package-lock.json; or ``$SPACETIME_THREE``) into ``spacetime/viewer/three/``;
- ``examples/*.toml`` and the MJCF files they use into ``spacetime/examples/``.

Nothing is written into the source tree. Editable installs skip the step and keep finding node_modules and
examples/ in the checkout. The build fails, naming what is missing, if three is not installed, is not the
version package-lock.json pins, or an example's ``model`` file is not among the examples.
"""

from __future__ import annotations

import ast
import json
import os
import shutil
import tomllib
from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py

ROOT = Path(__file__).resolve().parent
SERVER = ROOT / "src" / "spacetime" / "viewer" / "server.py"
EXAMPLES = ROOT / "examples"
THREE_EXTRA = ("LICENSE", "package.json")   # three's licence notice and version, next to its files
THREE_DEST = "spacetime/viewer/three"         # where spacetime.viewer.server looks (BUNDLED_THREE)
EXAMPLES_DEST = "spacetime/examples"          # where spacetime.resources looks (BUNDLED_EXAMPLES)


def three_files() -> dict[str, str]:
    """The viewer's ``THREE_FILES`` (URL -> path inside the three package), read from server.py's source."""
    for node in ast.parse(SERVER.read_text()).body:
        targets = node.targets if isinstance(node, ast.Assign) else [node.target] if isinstance(node, ast.AnnAssign) else []
        if any(isinstance(t, ast.Name) and t.id == "THREE_FILES" for t in targets):
            return ast.literal_eval(node.value)
    raise RuntimeError(f"{SERVER}: no THREE_FILES table")


def three_source() -> Path:
    """npm's three package: $SPACETIME_THREE, else node_modules/three; checked against package-lock.json."""
    src = Path(os.environ["SPACETIME_THREE"]) if os.environ.get("SPACETIME_THREE") else ROOT / "node_modules" / "three"
    missing = [rel for rel in (*three_files().values(), *THREE_EXTRA) if not (src / rel).is_file()]
    if missing:
        raise RuntimeError(f"three.js for the viewer is missing from {src} ({', '.join(missing)}): run `npm ci` "
                           "(or `make setup`) before building, or point SPACETIME_THREE at a three package folder")
    lock = ROOT / "package-lock.json"
    if lock.is_file():
        pinned = json.loads(lock.read_text())["packages"]["node_modules/three"]["version"]
        have = json.loads((src / "package.json").read_text())["version"]
        if have != pinned:
            raise RuntimeError(f"{src} holds three {have}, package-lock.json pins {pinned}: run `npm ci`")
    return src


def example_files() -> list[Path]:
    """examples/*.toml and *.xml; every scene's ``character.model`` must be one of them."""
    files = sorted(p for p in EXAMPLES.iterdir() if p.suffix in (".toml", ".xml") and p.is_file())
    names = {p.name for p in files}
    for p in files:
        if p.suffix == ".toml":
            model = tomllib.loads(p.read_text()).get("character", {}).get("model")
            if model is not None and model not in names:
                raise RuntimeError(f"{p}: character.model = {model!r} is not a file in {EXAMPLES}")
    return files


class build_py_with_assets(build_py):  # noqa: N801 - setuptools command naming
    def run(self) -> None:
        super().run()
        if getattr(self, "editable_mode", False):
            return
        three, dest = three_source(), Path(self.build_lib) / THREE_DEST
        if dest.exists():
            shutil.rmtree(dest)
        for rel in (*three_files().values(), *THREE_EXTRA):
            (dest / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(three / rel, dest / rel)
        ex = Path(self.build_lib) / EXAMPLES_DEST
        if ex.exists():
            shutil.rmtree(ex)   # no stale examples from an earlier build in the same build/ folder
        ex.mkdir(parents=True)
        for f in example_files():
            shutil.copyfile(f, ex / f.name)


if __name__ == "__main__":   # as build backends run it; tests import the helpers above
    setup(cmdclass={"build_py": build_py_with_assets})
