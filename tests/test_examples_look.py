"""Once articulated examples are in examples/ (luxo-jump, luxo-heavy-base), everything this issue adds runs on
them: solve, export (glTF validated, BVH parsed), render a strip, and view both side by side in Chromium.
Skipped while the examples are not there."""

import json
import subprocess
import sys

import pytest

from conftest import EXAMPLES, ROOT

PAIR = ["luxo-jump", "luxo-heavy-base"]


def _solved(tmp_path, name):
    scene = EXAMPLES / f"{name}.toml"
    if not scene.is_file():
        pytest.skip(f"{scene.name} is not in examples/ yet")
    out = tmp_path / name
    r = subprocess.run([sys.executable, "-m", "spacetime.cli", "solve", str(scene), "--out", str(out), "-q"],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode in (0, 3), r.stdout + r.stderr
    return out


@pytest.mark.slow
def test_luxo_pair_export_render_view(tmp_path):
    from spacetime.export.bvh import bvh_text
    from spacetime.export.gltf import write_glb
    from spacetime.export.render import write_strip
    from spacetime.motion import Motion
    from spacetime.viewer.server import ViewerServer
    from test_export_gltf import _check_structure, _validate
    from test_viewer_browser import _check, _drive

    outs = [_solved(tmp_path, n) for n in PAIR]
    motions = [Motion.load(o) for o in outs]
    for name, m in zip(PAIR, motions):
        glb = write_glb(m, tmp_path / f"{name}.glb")
        _check_structure(m, glb)
        report = _validate(glb)
        assert report["issues"]["numErrors"] == 0, report["issues"]["messages"][:5]
        assert bvh_text(m).count("JOINT") == len(m.bodies) - 1
        assert write_strip(m, tmp_path / f"{name}.png", frames=4).stat().st_size > 5000
        assert (ROOT / "examples").is_dir()
        json.dumps(m.to_dict())
    with ViewerServer(list(zip(PAIR, motions))) as s:
        res = _drive(s.url, tmp_path / "luxo")
    _check(res)
