"""Headless pictures: the renderer draws the character where the motion says, and videos hold every frame."""

import imageio.v2 as iio
import numpy as np
from typer.testing import CliRunner

from spacetime.cli import app
from spacetime.export.render import Renderer, frame_times


def _ink(img):
    """Pixels that are neither background nor floor: where something is drawn."""
    return np.any(np.abs(img.astype(int) - [244, 245, 247]) > 40, axis=2)


def test_particle_drawn_where_it_is(particle):
    m, _ = particle
    r = Renderer(m, 320, 200)
    a, b = r.frame(0.0), r.frame(m.times[-1])
    assert a.shape == (200, 320, 3)
    assert (a != b).any()  # it moved
    # the orange-ish sphere is at the left at t=0 and at the right at the end (x runs 0 -> 1)
    def orange_x(img):
        mask = (img[..., 0] > 120) & (img[..., 2] < 90) & (img[..., 0] > img[..., 1] + 40)
        return np.nonzero(mask)[1].mean()
    assert orange_x(a) < 0.4 * 320 < 0.6 * 320 < orange_x(b)


def test_arm_frames_differ(arm):
    m, _ = arm
    r = Renderer(m, 240, 160)
    f0, f1 = r.frame(0.0), r.frame(0.5)
    assert _ink(f0).sum() > 500
    assert np.mean(f0 != f1) > 0.005


def test_render_cli_gif_mp4_strip(arm, tmp_path):
    m, out = arm
    gif, mp4, strip = tmp_path / "a.gif", tmp_path / "a.mp4", tmp_path / "s.png"
    r = CliRunner().invoke(app, ["render", str(out), "--gif", str(gif), "--mp4", str(mp4), "--strip", str(strip),
                                 "--fps", "10", "--size", "160x96", "--frames", "3"])
    assert r.exit_code == 0, r.output
    n = len(frame_times(m, 10))
    assert n == 11
    g = iio.mimread(gif)
    assert len(g) == n
    with iio.get_reader(mp4) as rd:
        frames = [f for f in rd]
    assert len(frames) == n and frames[0].shape == (96, 160, 3)
    s = iio.imread(strip)
    assert s.shape[1] >= 3 * 160 // 2 and s.shape[0] == 300


def test_render_needs_a_target(arm):
    _, out = arm
    r = CliRunner().invoke(app, ["render", str(out)])
    assert r.exit_code == 2
