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
    assert name == "hand down" and t0 == m.times[np.argmax(m.times >= 0.7)] and t1 == m.times[-2]


def test_plot_has_three_time_panels_for_mjcf(arm, tmp_path):
    m, _ = arm
    img = iio.imread(plot_motion(m, tmp_path / "plot.png"))
    assert img.shape[1] > 2.5 * img.shape[0]  # three panels side by side


def test_plot_particle(particle, tmp_path):
    m, _ = particle
    assert plot_motion(m, tmp_path / "plot.png").stat().st_size > 10_000


def test_same_interval_phases_merge():
    from spacetime.io.report import merged_phases

    got = merged_phases([("back", 0.0, 0.35), ("front", 0.0, 0.35), ("land", 0.65, 1.0)])
    assert got == [("back, front", 0.0, 0.35), ("land", 0.65, 1.0)]


def test_contact_channels_are_not_actuation(arm, tmp_path):
    """The articulated solver also lists each contact's force as a channel "contact:<name>"."""
    from spacetime.io.report import is_contact_channel

    m, _ = arm
    assert is_contact_channel("contact:hand down", m.contacts) and is_contact_channel("hand down", m.contacts)
    assert not is_contact_channel("shoulder", m.contacts)


def test_plot_com_panel_when_present(arm, tmp_path):
    m, _ = arm
    m.articulated.com = m.bodies["upper"]["position"]
    img = iio.imread(plot_motion(m, tmp_path / "plot.png"))
    assert img.shape[1] > 3.5 * img.shape[0]  # four panels: centre of mass, DOFs, actuation, contacts


def test_report_of_an_optimal_motion_with_listed_violations_says_they_are_within_the_solver_tolerance(particle):
    # IPOPT's tolerance is on its scaled rows, the report's list on the scene's units: an optimal motion can
    # list terms off by more than 1e-6, and the report must not call them violated
    from dataclasses import replace

    from spacetime.io.report import report_text
    from spacetime.motion import Violation

    m, _ = particle
    listed = replace(m, violations=[Violation("weak contact", 0.35, 2.7e-5)])
    text = report_text(listed)
    assert "within the solver's scaled tolerance" in text and "violated terms" not in text
    assert "violated terms" in report_text(replace(listed, status="iteration_limit"))
