"""Packaging: a built wheel carries three.js and the examples, and works with no checkout and no npm.

The fast tests check the pieces in place (the examples command, where the viewer looks for three.js, that the
build hook copies what the viewer serves); the slow one builds the wheel, installs it in a fresh venv and
runs the commands a new user would (examples, solve, view) in a folder with no node_modules.
"""

import importlib.util
import json
import os
import re
import shutil
import subprocess
import sys
import sysconfig
import time
import tomllib
import urllib.request
import zipfile
from importlib.metadata import version
from pathlib import Path

import pytest
from typer.testing import CliRunner

from conftest import EXAMPLES, ROOT
from spacetime import resources
from spacetime.cli import app
from spacetime.viewer import server
from spacetime.viewer.server import THREE_FILES, build_routes, find_three

SHIPPED = sorted(p.name for p in EXAMPLES.iterdir() if p.suffix in (".toml", ".xml"))


def _setup_module():
    """setup.py as a module (its setup() call runs only as __main__, as build backends run it)."""
    spec = importlib.util.spec_from_file_location("spacetime_setup", ROOT / "setup.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _fake_three(d: Path) -> Path:
    for rel in THREE_FILES.values():
        (d / rel).parent.mkdir(parents=True, exist_ok=True)
        (d / rel).write_text(f"// fake {rel}\n")
    return d


# -- fast --------------------------------------------------------------------------------------------------

def test_examples_command_copies_every_scene_with_its_models(tmp_path):
    from spacetime.io.scene import load_scene

    dest = tmp_path / "ex" / "nested"
    r = CliRunner().invoke(app, ["examples", str(dest)])
    assert r.exit_code == 0, r.output
    assert sorted(p.name for p in dest.iterdir()) == SHIPPED
    for scene in dest.glob("*.toml"):
        model = tomllib.loads(scene.read_text()).get("character", {}).get("model")
        assert model is None or (dest / model).is_file(), (scene.name, model)
        load_scene(scene)   # and it loads from the copy (MJCF paths resolve next to it)
    assert "particle.toml" in r.output


def test_examples_command_refuses_to_overwrite_without_force(tmp_path):
    dest = tmp_path / "ex"
    dest.mkdir()
    (dest / "particle.toml").write_text("mine\n")
    (dest / "notes.txt").write_text("unrelated\n")
    r = CliRunner().invoke(app, ["examples", str(dest)])
    assert r.exit_code == 2
    assert "particle.toml" in r.output and "--force" in r.output and "Traceback" not in r.output
    assert sorted(p.name for p in dest.iterdir()) == ["notes.txt", "particle.toml"]   # nothing written
    assert (dest / "particle.toml").read_text() == "mine\n"

    r = CliRunner().invoke(app, ["examples", str(dest), "--force"])
    assert r.exit_code == 0, r.output
    assert (dest / "particle.toml").read_bytes() == (EXAMPLES / "particle.toml").read_bytes()
    assert (dest / "notes.txt").read_text() == "unrelated\n"


def test_examples_command_refuses_a_file_as_destination(tmp_path):
    f = tmp_path / "file"
    f.write_text("x")
    r = CliRunner().invoke(app, ["examples", str(f)])
    assert r.exit_code == 2 and "is a file" in r.output and f.read_text() == "x"


def test_examples_are_found_in_the_package_first(tmp_path, monkeypatch):
    assert resources.examples_dir() in (resources.BUNDLED_EXAMPLES, EXAMPLES)
    bundled = tmp_path / "examples"
    bundled.mkdir()
    (bundled / "only.toml").write_text("")
    monkeypatch.setattr(resources, "BUNDLED_EXAMPLES", bundled)
    assert resources.examples_dir() == bundled
    assert [p.name for p in resources.example_files()] == ["only.toml"]


def test_viewer_finds_three_inside_the_package(tmp_path, monkeypatch):
    bundled = _fake_three(tmp_path / "pkg" / "three")
    monkeypatch.setattr(server, "BUNDLED_THREE", bundled)
    monkeypatch.delenv("SPACETIME_THREE", raising=False)
    monkeypatch.chdir(tmp_path)
    assert find_three() == bundled           # before any node_modules above the package or the cwd
    routes = build_routes([])
    for url, rel in THREE_FILES.items():
        assert routes.get(f"/vendor/three/{url}")[0] == (bundled / rel).read_bytes()
    other = _fake_three(tmp_path / "env" / "three")
    monkeypatch.setenv("SPACETIME_THREE", str(other))
    assert find_three() == other             # the environment variable still decides first


def test_viewer_without_three_says_how_to_get_it(tmp_path, monkeypatch):
    pkg = tmp_path / "site" / "spacetime" / "viewer"    # as if installed here, with no copy and no node_modules
    monkeypatch.setattr(server, "__file__", str(pkg / "server.py"))
    monkeypatch.setattr(server, "BUNDLED_THREE", pkg / "three")
    monkeypatch.setenv("SPACETIME_THREE", str(tmp_path / "nothing"))
    monkeypatch.chdir(tmp_path)
    if any((p / "node_modules" / "three").exists() for p in tmp_path.parents):
        pytest.skip(f"a node_modules/three above {tmp_path}")
    with pytest.raises(server.ViewerError, match="SPACETIME_THREE=.*npm ci"):
        find_three()


def test_build_hook_copies_what_the_viewer_serves_to_where_it_looks():
    setup = _setup_module()
    assert setup.three_files() == THREE_FILES
    src = ROOT / "src"
    assert server.BUNDLED_THREE.relative_to(src).as_posix() == setup.THREE_DEST
    assert resources.BUNDLED_EXAMPLES.relative_to(src).as_posix() == setup.EXAMPLES_DEST
    assert [p.name for p in setup.example_files()] == SHIPPED
    # the sdist carries those three.js files too, so a wheel built from it needs no npm
    manifest = (ROOT / "MANIFEST.in").read_text().split()
    for rel in (*THREE_FILES.values(), *setup.THREE_EXTRA):
        assert f"node_modules/three/{rel}" in manifest, rel


def test_metadata_names_a_free_distribution_and_the_licence():
    meta = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    assert meta["name"] != "spacetime"        # taken on PyPI by another project
    assert meta["scripts"] == {"spacetime": "spacetime.cli:app"}
    assert meta["license"] == "MIT" and (ROOT / "LICENSE").read_text().startswith("MIT License")
    assert f"pip install {meta['name']}" in (ROOT / "README.md").read_text()
    assert len({u.split("/")[3] for u in meta["urls"].values()}) == 1   # one repository everywhere


# -- slow: build, install, use ------------------------------------------------------------------------------

def _wait_for_url(proc: subprocess.Popen, timeout: float) -> str:
    deadline = time.monotonic() + timeout
    line = ""
    while "http://" not in line:
        assert time.monotonic() < deadline, "the viewer printed no address"
        line = proc.stdout.readline()
        assert line or proc.poll() is None, proc.stderr.read()
    return re.search(r"http://127\.0\.0\.1:\d+/", line).group(0)


@pytest.mark.slow
def test_wheel_installs_and_runs_without_checkout_or_npm(tmp_path):
    three = ROOT / "node_modules" / "three"
    if not (three / THREE_FILES["three.module.js"]).is_file():
        pytest.skip("node_modules/three is missing: `make setup` runs `npm ci`")
    # build from a copy of the sources, so no build/ or egg-info lands in the checkout
    src = tmp_path / "src"
    shutil.copytree(ROOT, src, ignore=shutil.ignore_patterns(
        ".git", ".venv", "node_modules", "out", "build", "dist", "*.egg-info", "__pycache__", ".pytest_cache"))
    (src / "node_modules").mkdir()
    (src / "node_modules" / "three").symlink_to(three.resolve())
    wheels = tmp_path / "wheels"
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "SPACETIME_THREE", "PYTHONHOME")}
    env.update(DISPLAY="", WAYLAND_DISPLAY="")
    # pip fetches the build backend pyproject.toml asks for, unless this venv already has it
    offline = ["--no-build-isolation"] if int(version("setuptools").split(".")[0]) >= 77 else []
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", *offline, "-w", str(wheels), str(src)],
                   check=True, env=env, cwd=tmp_path, timeout=600)
    (wheel,) = wheels.glob("*.whl")
    names = set(zipfile.ZipFile(wheel).namelist())
    assert {f"spacetime/viewer/three/{rel}" for rel in THREE_FILES.values()} <= names
    assert {f"spacetime/examples/{n}" for n in SHIPPED} <= names

    # a fresh venv that borrows this one's dependencies, but not its (editable) spacetime: a .pth line puts
    # site-packages on sys.path without running the .pth files there (the editable install's among them)
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True, timeout=120)
    py = venv / "bin" / "python"
    purelib = Path(subprocess.run([py, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                                  capture_output=True, text=True, check=True, env=env).stdout.strip())
    deps = {sysconfig.get_paths()["purelib"], sysconfig.get_paths()["platlib"]}
    (purelib / "zz_borrowed_deps.pth").write_text("".join(f"{d}\n" for d in sorted(deps)))
    subprocess.run([py, "-m", "pip", "install", "-q", "--no-deps", "--no-index", "--ignore-installed", str(wheel)],
                   check=True, env=env, cwd=tmp_path, timeout=300)

    work = tmp_path / "user"   # no node_modules here or above
    work.mkdir()
    r = subprocess.run([py, "-c", "import json, spacetime, spacetime.resources as r, spacetime.viewer.server as s; "
                        "print(json.dumps([spacetime.__file__, str(s.find_three()), str(r.examples_dir())]))"],
                       capture_output=True, text=True, env=env, cwd=work, timeout=120)
    assert r.returncode == 0, r.stderr
    init, found_three, found_examples = json.loads(r.stdout)
    assert Path(init).is_relative_to(purelib), init           # the wheel's spacetime, not the checkout's
    assert Path(found_three) == purelib / "spacetime" / "viewer" / "three"
    assert Path(found_examples) == purelib / "spacetime" / "examples"

    exe = str(venv / "bin" / "spacetime")
    r = subprocess.run([exe, "examples", "ex"], capture_output=True, text=True, env=env, cwd=work, timeout=120)
    assert r.returncode == 0, r.stderr
    assert sorted(p.name for p in (work / "ex").iterdir()) == SHIPPED
    r = subprocess.run([exe, "solve", "ex/particle.toml", "--out", "out/particle", "--quiet"],
                       capture_output=True, text=True, env=env, cwd=work, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    assert json.loads((work / "out" / "particle" / "motion.json").read_text())["status"] == "optimal"
    r = subprocess.run([exe, "check", "ex/luxo-jump.toml"], capture_output=True, text=True, env=env, cwd=work,
                       timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr   # its model = "luxo.xml" resolves in the copy

    proc = subprocess.Popen([exe, "view", "out/particle", "--no-browser", "--port", "0"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env, cwd=work)
    try:
        url = _wait_for_url(proc, timeout=120)

        def get(path: str) -> bytes:
            with urllib.request.urlopen(url + path.lstrip("/"), timeout=10) as resp:
                assert resp.status == 200
                return resp.read()

        assert b'type="importmap"' in get("/")
        for u, rel in THREE_FILES.items():
            assert get(f"/vendor/three/{u}") == (three / rel).read_bytes(), u   # npm's pinned files
        assert json.loads(get("/api/motion/0.json"))["status"] == "optimal"
    finally:
        proc.terminate()
        proc.wait(timeout=10)
