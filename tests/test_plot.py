"""plot.png: DOFs, actuation and contact forces against time, contact phases shaded."""

import imageio.v2 as iio
import numpy as np

from spacetime.io.report import contact_phases, plot_motion


def test_phases_from_scene(arm):
    m, _ = arm
    assert contact_phases(m) == [("hand down", 0.7, 1.0)]


def test_phases_from_contact_forces(arm):
    m, _ = arm
    m.scene = {**m.scene, "constraint": [c for c in m.scene["constraint"] if c["type"] != "contact"]}
    ((name, t0, t1),) = contact_phases(m)
    # the last sample carries no force (null), so the phase read from the data ends one sample early
    assert name == "hand" and t0 == m.times[np.argmax(m.times >= 0.7)] and t1 == m.times[-2]


def test_plot_has_three_time_panels_for_mjcf(arm, tmp_path):
    m, _ = arm
    img = iio.imread(plot_motion(m, tmp_path / "plot.png"))
    assert img.shape[1] > 2.5 * img.shape[0]  # three panels side by side


def test_plot_particle(particle, tmp_path):
    m, _ = particle
    assert plot_motion(m, tmp_path / "plot.png").stat().st_size > 10_000
