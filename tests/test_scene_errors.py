"""Bad scenes get a clear error naming the file, the key and what was expected: part of the API."""

import subprocess
import sys
from pathlib import Path

import pytest

from spacetime import SceneError
from spacetime.io.scene import load_scene

GOOD = """
[character]
type = "particle"
mass = 1.0
dim = 2

[time]
duration = 1.0
samples = 21

[[constraint]]
type = "position"
at = "start"
value = [0.0, 0.0]

[[objective]]
type = "effort"
"""

CASES = [
    ("unknown key", GOOD.replace("mass = 1.0", "mass = 1.0\nmas = 2"),
     "character.mas: expected one of the known keys: dim, gravity, mass, type"),
    ("negative mass", GOOD.replace("mass = 1.0", "mass = -1.0"), "character.mass: expected a positive mass in kg, got -1.0"),
    ("mass of wrong type", GOOD.replace("mass = 1.0", 'mass = "heavy"'),
     "character.mass: expected a positive mass in kg, got 'heavy'"),
    ("bad dim", GOOD.replace("dim = 2", "dim = 4"), "character.dim: expected 2 or 3, got 4"),
    ("unknown character", GOOD.replace('type = "particle"', 'type = "robot"'),
     "character.type: expected one of 'particle'"),
    ("waypoint outside horizon", GOOD.replace('at = "start"', "at = 1.5"),
     "constraint[0].at: expected a time within the horizon [0, 1] s, got 1.5"),
    ("bad at string", GOOD.replace('at = "start"', 'at = "middle"'),
     "constraint[0].at: expected a time in seconds or 'start' / 'end', got 'middle'"),
    ("value of wrong length", GOOD.replace("value = [0.0, 0.0]", "value = [0.0, 0.0, 1.0]"),
     "constraint[0].value: expected 2 numbers (a point in the character's 2D world), got [0.0, 0.0, 1.0]"),
    ("value not numbers", GOOD.replace("value = [0.0, 0.0]", 'value = ["a", 0.0]'),
     "constraint[0].value: expected a list of numbers, got 'a'"),
    ("unknown term", GOOD.replace('type = "position"', 'type = "teleport"'),
     "constraint[0].type: expected one of 'position', 'velocity', 'force_bound', 'keep_out'"),
    ("unknown term key", GOOD.replace('value = [0.0, 0.0]', 'value = [0.0, 0.0]\nvalu = 3'),
     "constraint[0].valu: expected one of the known keys"),
    ("unknown force", GOOD.replace('type = "effort"', 'type = "effort"\nforce = "rocket"'),
     "objective[0].force: expected one of the character's forces: jet, got 'rocket'"),
    ("negative duration", GOOD.replace("duration = 1.0", "duration = -2"), "time.duration: expected a positive duration in seconds, got -2.0"),
    ("too few samples", GOOD.replace("samples = 21", "samples = 2"), "time.samples: expected a whole number of samples, at least 3, got 2"),
    ("missing time", GOOD.replace("[time]", "[timing]"), "timing: expected one of the known keys"),
    ("interval reversed", GOOD.replace('at = "start"', "during = [0.8, 0.2]"),
     "constraint[0].during: expected an interval [t0, t1] with t0 <= t1, got [0.8, 0.2]"),
    ("unknown solver", GOOD + '\n[solver]\nname = "snopt"\n', "solver.name: expected one of ipopt, sqp, fatrop, auto, got 'snopt'"),
    ("toml syntax", GOOD.replace("mass = 1.0", "mass = = 1.0"), "(syntax): expected valid TOML"),
    ("duplicate names", GOOD.replace('type = "effort"', 'type = "effort"\nname = "fuel"') + '\n[[objective]]\ntype = "smoothness"\nname = "fuel"\n',
     "term 'fuel': expected a name no other term of the problem has"),
]


@pytest.mark.parametrize("label,text,message", CASES, ids=[c[0] for c in CASES])
def test_scene_error_names_file_key_and_expectation(tmp_path, label, text, message):
    f = tmp_path / "scene.toml"
    f.write_text(text)
    with pytest.raises(SceneError) as e:
        load_scene(f)
    assert str(e.value).startswith(f"{f}: "), str(e.value)
    assert message in str(e.value)


def test_good_scene_loads(tmp_path):
    f = tmp_path / "scene.toml"
    f.write_text(GOOD)
    sc = load_scene(f)
    assert sc.problem.samples == 21 and [t.name for t in sc.problem.terms] == ["position", "effort"]


def _cli(*args, cwd=None):
    exe = Path(sys.executable).with_name("spacetime")
    return subprocess.run([str(exe), *args], capture_output=True, text=True, cwd=cwd, timeout=120)


def test_cli_bad_scene_exits_2_without_traceback(tmp_path):
    f = tmp_path / "scene.toml"
    f.write_text(GOOD.replace("mass = 1.0", "mass = -1.0"))
    for cmd in ("solve", "check"):
        r = _cli(cmd, str(f), *(["--out", str(tmp_path / "out")] if cmd == "solve" else []))
        assert r.returncode == 2, r
        assert "Traceback" not in r.stderr + r.stdout
        assert f"{f}: character.mass: expected a positive mass in kg" in " ".join((r.stderr + r.stdout).split())
    assert not (tmp_path / "out").exists()


def test_cli_missing_file_exits_2(tmp_path):
    r = _cli("check", str(tmp_path / "nope.toml"))
    assert r.returncode == 2 and "Traceback" not in r.stderr


def test_free_duration_on_a_figure_that_cannot_float_is_a_scene_error(tmp_path, examples):
    """Variational rows are posed on one numeric step: a floating duration is a clear error (the central
    rows float: tests/test_free_time_articulated.py)."""
    text = (examples / "cartpole.toml").read_text()
    text = "\n".join("duration = {min = 0.8, max = 1.2}" if ln.startswith("duration") else ln for ln in text.splitlines())
    text = text.replace('model = "cartpole.xml"', f'model = "{examples / "cartpole.xml"}"\ndiscretization = "variational"')
    f = tmp_path / "free.toml"
    f.write_text(text)
    r = _cli("solve", str(f), "--out", str(tmp_path / "out"), "-q")
    assert r.returncode == 2, r.stdout + r.stderr
    assert "Traceback" not in r.stderr
    assert "time.duration: expected a fixed duration with variational rows" in " ".join(r.stderr.split())
