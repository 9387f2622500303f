"""The viewer's server: serves its own assets and the given motions, nothing else, read-only, on 127.0.0.1."""

import ast
import http.client
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from conftest import ROOT
from spacetime.export.frames import axes_of
from spacetime.viewer.data import view_data
from spacetime.viewer.server import ViewerServer


@pytest.fixture
def server(arm, fake_three):
    m, _ = arm
    with ViewerServer([("arm", m)], three=fake_three) as s:
        yield s


def _get(server, path, method="GET"):
    c = http.client.HTTPConnection("127.0.0.1", server.port, timeout=10)
    c.putrequest(method, path, skip_host=False, skip_accept_encoding=True)  # path sent exactly as given
    c.endheaders()
    r = c.getresponse()
    body = r.read()
    c.close()
    return r.status, body


def test_binds_loopback_only(server):
    assert server.httpd.server_address[0] == "127.0.0.1"
    assert server.url.startswith("http://127.0.0.1:")


def test_serves_page_assets_and_motion(server):
    for path in ("/", "/static/viewer.js", "/static/plots.js", "/static/style.css",
                 "/vendor/three/three.module.js", "/vendor/three/addons/controls/OrbitControls.js"):
        status, _ = _get(server, path)
        assert status == 200, path
    status, body = _get(server, "/api/motions.json")
    assert status == 200 and json.loads(body) == [{"id": 0, "label": "arm"}]
    status, body = _get(server, "/api/motion/0.json")
    assert status == 200 and json.loads(body)["kind"] == "mjcf"


SECRET = "/etc/passwd"
TRAVERSALS = [
    "/../pyproject.toml", "/static/../../pyproject.toml", "/static/../viewer.js/../../../../etc/passwd",
    "/static/%2e%2e/%2e%2e/pyproject.toml", "/static/%2E%2E%2F%2E%2E%2Fpyproject.toml",
    "/%2e%2e/%2e%2e/%2e%2e/etc/passwd", "/vendor/three/../../package.json", "/vendor/three/%2e%2e/package.json",
    "/vendor/three/build/three.cjs", "/vendor/three/../three/package.json", SECRET, "//etc/passwd",
    "/static//etc/passwd", "/static/..%2f..%2fpyproject.toml", "/static/%252e%252e/pyproject.toml",
    "/api/motion/1.json", "/api/motion/-1.json", "/api/motion/../0.json", "/motion.json",
    "/static/", "/static", "/vendor/", "\\..\\pyproject.toml", "/static/..\\..\\pyproject.toml",
    "http://127.0.0.1/etc/passwd", "/static/viewer.js%00.png",
]


@pytest.mark.parametrize("path", TRAVERSALS)
def test_nothing_outside_is_reachable(server, path):
    status, body = _get(server, path)
    assert status == 404, (path, status)
    assert b"root:" not in body and b"[project]" not in body


def test_absolute_file_paths_are_not_files(server, arm):
    _, out = arm
    for p in (str(out / "motion.json"), str(ROOT / "pyproject.toml"), str(Path(__file__).resolve())):
        assert _get(server, p)[0] == 404


@pytest.mark.parametrize("method", ["POST", "PUT", "DELETE", "PATCH"])
def test_read_only(server, method):
    status, _ = _get(server, "/api/motion/0.json", method)
    assert status == 405


def test_view_data_y_up(arm):
    m, _ = arm
    d = view_data(m, "arm")
    p = np.array(d["bodies"]["base"]["position"])
    np.testing.assert_allclose(p, axes_of(m).point(m.bodies["base"]["position"]), atol=1e-6)
    assert d["gravity"] == [0.0, -9.81, 0.0]          # down is -y in three.js
    assert d["floor"] == 0.0
    (point,) = [t for t in d["targets"] if t["kind"] == "point"]
    assert point["t0"] == point["t1"] == 0.5
    assert d["phases"] == [{"name": "hand down", "t0": 0.7, "t1": 1.0}]
    assert set(d["contacts"]) == {"hand down"}
    (contact,) = [t for t in d["targets"] if t["kind"] == "contact"]
    assert (contact["t0"], contact["t1"], contact["track"]) == (0.7, 1.0, "hand down")
    json.dumps(d, allow_nan=False)


def test_view_data_particle(particle):
    m, _ = particle
    d = view_data(m, "p")
    assert d["kind"] == "particle" and d["planar"] == (m.scene["character"]["dim"] == 2)
    (sphere,) = [t for t in d["targets"] if t["kind"] == "sphere"]
    assert sphere["r"] == 0.1 and (sphere["t0"], sphere["t1"]) == (0.0, 1.0)
    assert "jet" in d["body_forces"]


LAYERS_THAT_NEVER_SOLVE = ("export", "viewer")


@pytest.mark.parametrize("layer", LAYERS_THAT_NEVER_SOLVE)
def test_never_imports_the_solver(layer):
    pkg = ROOT / "src" / "spacetime" / layer
    for f in pkg.rglob("*.py"):
        tree = ast.parse(f.read_text())
        for node in ast.walk(tree):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                names = [("." * node.level) + (node.module or "")]
            for n in names:
                assert "solver" not in n and "transcription" not in n and "casadi" not in n, (f, n)


def test_cli_view_prints_address_and_serves(arm, fake_three):
    _, out = arm
    env = {**os.environ, "SPACETIME_THREE": str(fake_three), "DISPLAY": "", "WAYLAND_DISPLAY": ""}
    proc = subprocess.Popen([sys.executable, "-m", "spacetime.cli", "view", str(out), "--port", "0"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    try:
        line = proc.stdout.readline()
        assert "http://127.0.0.1:" in line, line + proc.stderr.read() if proc.poll() is not None else line
        url = line.split()[3]
        port = int(url.rsplit(":", 1)[1].strip("/"))
        c = http.client.HTTPConnection("127.0.0.1", port, timeout=10)
        c.request("GET", "/api/motions.json")
        assert json.loads(c.getresponse().read()) == [{"id": 0, "label": "arm"}]
    finally:
        proc.terminate()
        proc.wait(timeout=10)


def test_cli_view_scene_solves_first(tmp_path, fake_three):
    env = {**os.environ, "SPACETIME_THREE": str(fake_three), "DISPLAY": "", "WAYLAND_DISPLAY": ""}
    out = tmp_path / "solved"
    proc = subprocess.Popen([sys.executable, "-m", "spacetime.cli", "view", str(ROOT / "examples" / "particle.toml"),
                             "--out", str(out), "--port", "0"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    try:
        line = ""
        while "http://" not in line:
            line = proc.stdout.readline()
            assert line or proc.poll() is None, proc.stderr.read()
        port = int(line.split("http://127.0.0.1:")[1].split("/")[0])
        assert (out / "motion.json").is_file() and (out / "plot.svg").is_file()
        c = http.client.HTTPConnection("127.0.0.1", port, timeout=10)
        c.request("GET", "/api/motion/0.json")
        d = json.loads(c.getresponse().read())
        assert d["kind"] == "particle" and d["status"] == "optimal"
    finally:
        proc.terminate()
        proc.wait(timeout=10)
