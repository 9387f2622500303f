"""plot.svg: DOFs, actuation and contact forces against time, contact phases shaded."""

import xml.etree.ElementTree as ET

import numpy as np
import pytest

from spacetime.io.phases import contact_phases
from spacetime.io.plot import plot_motion
from spacetime.io.svg import nice_ticks

SVG = "{http://www.w3.org/2000/svg}"


def panels(path):
    """{title: panel element} of a plot.svg, which must parse as XML."""
    root = ET.parse(path).getroot()
    return {g.get("data-title"): g for g in root.iter(SVG + "g") if g.get("class") == "panel"}


def legend(panel):
    return [t.text for g in panel.iter(SVG + "g") if g.get("class") == "legend" for t in g.iter(SVG + "text")]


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
    got = panels(plot_motion(m, tmp_path / "plot.svg"))
    assert list(got) == ["degrees of freedom", "actuation", "contact forces"]
    dofs = got["degrees of freedom"]
    assert set(m.dofs) <= set(legend(dofs)) and "contact: hand down" in legend(dofs)
    assert len(dofs.findall(f".//{SVG}rect[@class='span']")) == 1  # the one contact phase, shaded
    for p in got.values():
        assert p.findall(f".//{SVG}polyline[@class='line']")


def test_plot_particle(particle, tmp_path):
    m, _ = particle
    got = panels(plot_motion(m, tmp_path / "plot.svg"))
    assert list(got) == ["path (side view)", "degrees of freedom", "actuation"]
    path = got["path (side view)"]
    assert "path" in legend(path) and "jet force" in legend(path)
    (line,) = path.findall(f".//{SVG}polyline[@class='line']")
    assert len(line.get("points").split()) == len(m.times)  # every sample, none dropped


def test_a_line_breaks_at_missing_values(particle, tmp_path):
    """The end samples of a force are null (NaN): the curve stops there instead of dropping to a corner."""
    m, _ = particle
    act = panels(plot_motion(m, tmp_path / "plot.svg"))["actuation"]
    for line in act.findall(f".//{SVG}polyline[@class='line']"):
        pts = [tuple(map(float, p.split(","))) for p in line.get("points").split()]
        assert all(np.isfinite(pts).ravel()) and len(pts) >= len(m.times) - 2  # forces at the interior samples


@pytest.mark.parametrize("lo, hi", [(0.0, 1.0), (-6.1, 6.1), (0.013, 0.0171), (-1e-4, 3e4), (2.5, 2.5)])
def test_ticks_are_round_and_inside_the_range(lo, hi):
    ticks = nice_ticks(lo, hi)
    assert ticks and all(lo - 1e-12 <= v <= hi + 1e-12 for v in ticks)
    if hi > lo:
        steps = np.diff(ticks)
        assert 2 <= len(ticks) <= 11 and np.allclose(steps, steps[0])
        mantissa = steps[0] / 10 ** np.floor(np.log10(steps[0] * (1 + 1e-9)))
        assert any(np.isclose(mantissa, k) for k in (1, 2, 5))


def test_same_interval_phases_merge():
    from spacetime.io.phases import merged_phases

    got = merged_phases([("back", 0.0, 0.35), ("front", 0.0, 0.35), ("land", 0.65, 1.0)])
    assert got == [("back, front", 0.0, 0.35), ("land", 0.65, 1.0)]


def test_contact_channels_are_not_actuation(arm, tmp_path):
    """The articulated solver also lists each contact's force as a channel "contact:<name>"."""
    from spacetime.io.phases import is_contact_channel

    m, _ = arm
    assert is_contact_channel("contact:hand down", m.contacts) and is_contact_channel("hand down", m.contacts)
    assert not is_contact_channel("shoulder", m.contacts)


def test_plot_com_panel_when_present(arm, tmp_path):
    m, _ = arm
    m.articulated.com = m.bodies["upper"]["position"]
    got = panels(plot_motion(m, tmp_path / "plot.svg"))
    assert list(got) == ["centre of mass", "degrees of freedom", "actuation", "contact forces"]
    assert legend(got["centre of mass"]) == ["contact: hand down", "centre of mass height"]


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
