"""The `spacetime export` command is thin: it writes what the export modules write."""

from typer.testing import CliRunner

from spacetime.cli import app
from spacetime.export.bvh import bvh_text


def test_export_both(arm, tmp_path):
    m, out = arm
    r = CliRunner().invoke(app, ["export", str(out), "--gltf", str(tmp_path / "a.glb"),
                                 "--bvh", str(tmp_path / "a.bvh")])
    assert r.exit_code == 0, r.output
    assert (tmp_path / "a.glb").read_bytes()[:4] == b"glTF"
    assert (tmp_path / "a.bvh").read_text() == bvh_text(m)


def test_export_needs_a_target(arm):
    _, out = arm
    r = CliRunner().invoke(app, ["export", str(out)])
    assert r.exit_code == 2
    assert "nothing to export" in r.output


def test_export_bad_motion(tmp_path):
    r = CliRunner().invoke(app, ["export", str(tmp_path), "--gltf", str(tmp_path / "x.glb")])
    assert r.exit_code == 2
    assert "not a readable motion" in " ".join(r.output.split())


def test_missing_model_is_one_clear_line(arm, tmp_path):
    m, out = arm
    m.scene_file = str(tmp_path / "elsewhere" / "scene.toml")
    m.save(out / "motion.json")
    for cmd in (["export", str(out), "--gltf", str(tmp_path / "x.glb")],
                ["render", str(out), "--strip", str(tmp_path / "x.png")]):
        r = CliRunner().invoke(app, cmd)
        assert r.exit_code == 2, r.output
        assert "MJCF model" in r.output and "does not exist" in r.output


def test_export_bvh_fps(arm, tmp_path):
    m, out = arm
    r = CliRunner().invoke(app, ["export", str(out), "--bvh", str(tmp_path / "a.bvh"), "--bvh-fps", "30"])
    assert r.exit_code == 0, r.output
    text = (tmp_path / "a.bvh").read_text()
    assert text == bvh_text(m, fps=30) and "Frames: 31\n" in text
    r = CliRunner().invoke(app, ["export", str(out), "--bvh", str(tmp_path / "b.bvh"), "--bvh-fps", "0"])
    assert r.exit_code != 0 and "--bvh-fps" in r.output


def test_file_names_and_values_in_messages_are_not_read_as_markup(arm, tmp_path):
    """rich would eat "[red]" or "[upright]" from a path or a value; the commands print them as given."""
    _, out = arm
    folder = tmp_path / "take[red]"
    folder.mkdir()
    r = CliRunner().invoke(app, ["export", str(out), "--gltf", str(folder / "a[b].glb")])
    assert r.exit_code == 0, r.output
    assert "take[red]/a[b].glb" in "".join(r.output.split())
    r = CliRunner().invoke(app, ["export", str(out), "--bvh", str(folder / "x.bvh"), "--bvh-units", "[bold]km"])
    assert r.exit_code == 2 and "'[bold]km'" in r.output
    r = CliRunner().invoke(app, ["render", str(out), "--strip", str(folder / "x.png"), "--size", "[i]9x9"])
    assert r.exit_code == 2 and "'[i]9x9'" in r.output
