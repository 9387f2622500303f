"""The viewer in headless Chromium (Debian chromium + npm playwright-core): it loads without console errors,
draws something, moving the scrubber moves the character, and the plot cursor follows."""

import json
import os
import subprocess

import pytest

from conftest import ROOT, need
from spacetime.viewer.server import ViewerServer


def _drive(url: str, shots=None) -> dict:
    if not (ROOT / "node_modules" / "playwright-core").is_dir() or not (ROOT / "node_modules" / "three").is_dir():
        pytest.skip("node_modules (three, playwright-core) missing: run `make setup`")
    chromium = need("chromium")
    node = need("node")
    cmd = [node, str(ROOT / "tests" / "browser_check.mjs"), url] + ([str(shots)] if shots else [])
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=240, env={**os.environ, "CHROMIUM": chromium})
    assert r.returncode == 0, r.stderr[-3000:]
    return json.loads(r.stdout.strip().splitlines()[-1])


def _check(res: dict) -> None:
    assert res["errors"] == []
    # nothing from outside: every request went to our own server
    assert all(u.startswith("http://127.0.0.1:") for u in res["requests"]), res["requests"]
    assert res["before"]["colours"] > 20 and res["before"]["ink"] > 0.01, res["before"]   # not blank
    assert res["changed"] > 0.002, res["changed"]                                       # the character moved
    T = res["duration"]
    assert res["time"] == pytest.approx(0.6 * T, abs=0.03 * T)
    x0, x1 = res["cursorBefore"][0], res["cursorAfter"][0]
    w = res["plotWidth"]
    # the cursor sits at the plot's left edge at t = 0 and moves by 60% of the plotting width (46 + 110 px pads)
    assert x1 - x0 == pytest.approx(0.6 * (w - 46 - 110), abs=6)
    assert res["cursorAfter"][0] == res["cursorAfter"][1]
    assert res["timePlaying"] != pytest.approx(res["time"], abs=1e-3)                    # play advances time
    assert res["ghosts"]["ink"] > res["after"]["ink"]                                   # ghosts draw more


@pytest.mark.slow
def test_viewer_arm_in_chromium(arm, tmp_path):
    m, _ = arm
    with ViewerServer([("arm", m)]) as s:
        res = _drive(s.url, tmp_path / "arm")
    _check(res)


@pytest.mark.slow
def test_viewer_two_particles_side_by_side(tmp_path):
    from synth import particle_motion

    a, b = particle_motion(2), particle_motion(2, n=21)
    b.bodies["particle"]["position"][:, 1] *= 1.5
    with ViewerServer([("a", a), ("b", b)]) as s:
        res = _drive(s.url, tmp_path / "two")
    assert res["motions"] == ["a", "b"]
    _check(res)
    assert res["layoutChanged"] > 0.002  # side by side -> overlaid
