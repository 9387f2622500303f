"""The editing page in headless Chromium (Debian chromium + npm playwright-core): a real mouse drag of the
particle's end handle moves the handle, changes the motion, and the moved goal holds in the new motion;
dragging its time marker moves the goal in time; Shift+drag on a plot sets the window; no console error,
every request to our own 127.0.0.1 server; "save" writes the edited scene."""

import json
import os
import shutil
import subprocess
import tomllib

import numpy as np
import pytest

from conftest import ROOT, need
from spacetime.viewer.editing import EditServer


def _drive(url: str, goal: str, dx: float, dy: float, shots=None) -> dict:
    if not (ROOT / "node_modules" / "playwright-core").is_dir() or not (ROOT / "node_modules" / "three").is_dir():
        pytest.skip("node_modules (three, playwright-core) missing: run `make setup`")
    chromium = need("chromium")
    node = need("node")
    cmd = [node, str(ROOT / "tests" / "edit_check.mjs"), url, goal, str(dx), str(dy)] + ([str(shots)] if shots else [])
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=240, env={**os.environ, "CHROMIUM": chromium})
    assert r.returncode == 0, r.stderr[-3000:]
    return json.loads(r.stdout.strip().splitlines()[-1])


@pytest.mark.slow
def test_drag_the_particles_end_handle(tmp_path):
    scene = tmp_path / "particle.toml"
    shutil.copy(ROOT / "examples" / "particle.toml", scene)
    with EditServer(scene) as s:
        res = _drive(s.url, "b", 90, -70, tmp_path / "edit")
        served = s.session.motion
    print(f"first frame after the first mouse move: {res['firstFramePageMs']:.1f} ms in the page "
          f"({res['firstFrameMs']} ms seen by the driver)")
    assert res["errors"] == []
    assert all(u.startswith(s.url) for u in res["requests"]), res["requests"]
    before = {h["name"]: h for h in res["handlesBefore"]}["b"]
    after = {h["name"]: h for h in res["handlesAfter"]}["b"]
    # the handle followed the mouse (within a few pixels: the drag ends where the mouse was let go)
    assert after["x"] - before["x"] == pytest.approx(90, abs=3)
    assert after["y"] - before["y"] == pytest.approx(-70, abs=3)
    assert after["value"][0] > before["value"][0] + 0.05 and after["value"][1] > before["value"][1] + 0.05
    # the motion changed, and the moved goal holds in it
    q0, q1 = np.asarray(res["motionBefore"]["q"]), np.asarray(res["motionAfter"]["q"])
    assert res["motionAfter"]["status"] == "optimal"
    assert np.abs(q1 - q0).max() > 0.05
    assert q1[-1] == pytest.approx(after["value"], abs=1e-6)
    assert q1[0] == pytest.approx([0.0, 0.0], abs=1e-6)
    assert res["status"].startswith("optimal")
    # the end handle's time marker dragged to 80% of the time axis: the goal holds at its new time
    timed = {h["name"]: h for h in res["handlesTimed"]}["b"]
    assert timed["t"] == pytest.approx(0.8, abs=0.02)
    mt = res["motionTimed"]
    assert mt["status"] == "optimal"
    i = int(np.argmin(np.abs(np.asarray(mt["times"]) - timed["t"])))
    assert mt["q"][i] == pytest.approx(after["value"], abs=1e-6)
    assert np.asarray(mt["q"]) == pytest.approx(np.asarray(served.q), abs=1e-9)   # the page's is the server's
    # Shift+drag on a plot from 50% to 90% of its time axis selected that window
    assert res["window"] == pytest.approx([0.5, 0.9], abs=0.02)
    saved = tomllib.loads((tmp_path / "particle-edited.toml").read_text())
    assert next(c for c in saved["constraint"] if c["name"] == "b")["value"] == pytest.approx(after["value"])
