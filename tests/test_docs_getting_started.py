"""docs/getting-started.md runs as written: its shell and Python blocks, in order, in a scratch copy of the
repository's examples (the fast test on a 41-sample copy of the scene, the slow one on the scene as shipped)."""

from __future__ import annotations

import http.client
import os
import re
import shlex
import shutil
import signal
import subprocess
import sys
import tomllib

import pytest

from conftest import ROOT

DOC = ROOT / "docs" / "getting-started.md"
SCENE = "examples/luxo-jump.toml"


def blocks(kind: str) -> list[str]:
    return re.findall(rf"^```{kind}\n(.*?)^```", DOC.read_text(), re.M | re.S)


def commands() -> list[list[str]]:
    """Every `spacetime ...` line of the shell blocks, comments stripped, in order."""
    out = []
    for b in blocks("sh"):
        for line in b.splitlines():
            line = line.split("  #")[0].strip()
            if line.startswith("spacetime "):
                out.append(shlex.split(line)[1:])
    return out


def test_the_install_block_is_the_makefiles_and_the_extras_exist():
    install = blocks("sh")[0].split()
    assert install[:2] == ["make", "setup"] and "source" in install
    assert re.search(r"^setup:", (ROOT / "Makefile").read_text(), re.M)
    extras = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["optional-dependencies"]
    text = DOC.read_text()
    for spec in re.findall(r'pip install -e "\.\[([a-z,]+)\]"', text):
        assert set(spec.split(",")) <= set(extras), spec
    make = (ROOT / "Makefile").read_text()
    assert re.search(r"^EXTRAS := (.*)$", make, re.M).group(1) in text


def _workspace(tmp_path, cheap: bool):
    shutil.copytree(ROOT / "examples", tmp_path / "examples")
    if cheap:  # the same scene on a coarse grid as posed (no error control): seconds instead of half a minute
        p = tmp_path / SCENE
        text = p.read_text()
        assert "samples = 161" in text
        text = text.replace("samples = 161", "samples = 41\ntolerance = false")
        p.write_text("\n".join(line for line in text.splitlines() if not line.startswith("refine = ")))
    return tmp_path


def _env():
    return {**os.environ, "PYTHONPATH": str(ROOT / "src") + os.pathsep + os.environ.get("PYTHONPATH", "")}


def _run_view(args: list[str], cwd) -> None:
    """`spacetime view ... --no-browser` serves until Ctrl-C: read the address it prints, fetch the page,
    then send it SIGINT."""
    assert "--no-browser" in args
    # SIGINT as a terminal delivers it: a suite started in the background (``cmd &``) ignores SIGINT, and a
    # child would inherit that and never see the Ctrl-C this step is about
    p = subprocess.Popen([sys.executable, "-m", "spacetime.cli", *args], cwd=cwd, env=_env(),
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        line = p.stdout.readline()
        m = re.search(r"http://127\.0\.0\.1:(\d+)/", line)
        assert m, line + p.stderr.read()
        c = http.client.HTTPConnection("127.0.0.1", int(m.group(1)), timeout=30)
        c.request("GET", "/")
        r = c.getresponse()
        assert r.status == 200 and b"<html" in r.read().lower()
        p.send_signal(signal.SIGINT)
        assert p.wait(timeout=30) == 0
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()


def walk(cwd) -> dict[str, int]:
    """Run the page's commands in ``cwd``; return each command's exit code by its name."""
    from typer.testing import CliRunner

    from spacetime.cli import app

    codes: dict[str, int] = {}
    cmds = commands()
    assert [c[0] for c in cmds] == ["check", "solve", "validate", "view", "export"], cmds
    old = os.getcwd()
    os.chdir(cwd)
    try:
        for args in cmds:
            if args[0] == "view":
                _run_view(args, cwd)
                codes["view"] = 0
                continue
            r = CliRunner().invoke(app, args)
            codes[args[0]] = r.exit_code
            if args[0] != "validate":
                assert r.exit_code == 0, (args, r.output)
            else:
                # the page promises 0 (physical) or 4 (not, naming the check); 3 would be a broken solve
                assert r.exit_code in (0, 4) and ("FAILED" in r.output) == (r.exit_code == 4), r.output
        (py,) = blocks("python")
        exec(compile(py, str(DOC), "exec"), {})
    finally:
        os.chdir(old)
    return codes


def _check_outputs(cwd) -> None:
    from spacetime.motion import Motion

    out = cwd / "out"
    for f in ("motion.json", "report.txt", "plot.svg"):
        assert (out / "jump" / f).exists(), f
    assert (out / "jump.glb").read_bytes()[:4] == b"glTF"
    assert (out / "jump.bvh").read_text().startswith("HIERARCHY")
    a, b = Motion.load(out / "jump"), Motion.load(out / "jump-py.json")
    assert a.ok and b.ok and abs(a.objective - b.objective) <= 1e-6 * a.objective
    assert abs(a.q[-1, 0] - 0.5) < 1e-6                       # it jumped the 0.5 m the page says


def test_getting_started_runs_as_written_on_a_coarse_copy(tmp_path):
    cwd = _workspace(tmp_path, cheap=True)
    codes = walk(cwd)
    assert codes["validate"] == 4                             # 41 samples: not physical, as step 3 says
    _check_outputs(cwd)


@pytest.mark.slow
def test_getting_started_runs_as_written_on_the_shipped_scene(tmp_path):
    cwd = _workspace(tmp_path, cheap=False)
    codes = walk(cwd)
    assert codes["validate"] == 4                             # "The shipped jump exits 4 today" (step 4)
    _check_outputs(cwd)
