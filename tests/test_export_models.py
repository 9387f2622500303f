"""Exporters on MJCF models we did not write: gymnasium's (shipped in its wheel), posed by MuJoCo."""

import os

import numpy as np
import pytest

from spacetime.export.bvh import bvh_text
from spacetime.export.gltf import write_glb
from spacetime.viewer.data import view_data
from test_export_gltf import _check_structure, _validate

gymnasium = pytest.importorskip("gymnasium")
ASSETS = os.path.join(os.path.dirname(gymnasium.__file__), "envs", "mujoco", "assets")


@pytest.mark.parametrize("name", ["hopper", "half_cheetah", "humanoid", "ant"])
def test_gym_models_export(name, tmp_path):
    from synth import mjcf_motion

    m = mjcf_motion(os.path.join(ASSETS, f"{name}.xml"))
    path = write_glb(m, tmp_path / f"{name}.glb")
    _check_structure(m, path)
    report = _validate(path)
    assert report["issues"]["numErrors"] == 0, report["issues"]["messages"][:5]
    text = bvh_text(m)
    assert text.count("JOINT") + text.count("ROOT") == len(m.bodies) + (1 if text.count("ROOT root") else 0)
    frames = [line for line in text.split("Frame Time:")[1].splitlines()[1:] if line.strip()]
    assert len(frames) == len(m.times)
    d = view_data(m, name)
    assert all(d["bodies"][b]["meshes"] for b in m.bodies if b not in ("world",)) or name == "ant"
    assert np.isfinite(d["extent"])
