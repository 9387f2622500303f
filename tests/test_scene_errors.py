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
    ("unknown formulation key", GOOD + '\n[formulation]\nlinear_cones = true\n',
     "formulation.linear_cones: expected one of the known keys: collision_aggregate, cone_facets, ghost_rest"),
    ("bad formulation switch", GOOD + '\n[formulation]\nlinear_cone = "sometimes"\n',
     "formulation.linear_cone: expected true, false or \"auto\", got 'sometimes'"),
    ("bad formulation flag", GOOD + '\n[formulation]\nghost_rest = "auto"\n',
     "formulation.ghost_rest: expected true or false, got 'auto'"),
    ("bad formulation push", GOOD + '\n[formulation]\nreduced_push_wavelet = "rows"\n',
     "formulation.reduced_push_wavelet: expected \"coefficients\" or \"samples\", got 'rows'"),
    ("formulation not a table", "formulation = 3\n" + GOOD,
     "formulation: expected a [formulation] table, got 3"),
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


# -- names, numbers, sizes, paths: each once gave a traceback -------------------------------------------------
from typer.testing import CliRunner  # noqa: E402

from spacetime.cli import app  # noqa: E402

CARTPOLE = """
[character]
type = "mjcf"
model = "{model}"

[time]
duration = 1.0
samples = 11

[[constraint]]
{term}
"""

# every articulated term that names something, with a name the cart-pole does not have
UNKNOWN_NAMES = [
    ('type = "pose"\nat = "start"\ndofs = ["slider", "nope"]\nvalue = [0.0, 0.0]', "constraint[0].dofs",
     "one of the character's dofs: slider, hinge, got 'nope'"),
    ('type = "joint_value"\nat = "end"\njoint = "nope"\nvalue = 1.0', "constraint[0].joint", "one of the character's dofs"),
    ('type = "rest"\nat = "start"\ndofs = ["nope"]', "constraint[0].dofs", "one of the character's dofs"),
    ('type = "joint_limits"\njoints = ["nope"]', "constraint[0].joints", "one of the character's joints: slider, hinge"),
    ('type = "max_step"\njoints = ["nope"]', "constraint[0].joints", "one of the character's joints"),
    ('type = "torque_bound"\nactuators = ["nope"]', "constraint[0].actuators", "one of the character's motors: push"),
    ('type = "periodic"\nexclude = ["nope"]', "constraint[0].exclude", "one of the character's dofs"),
    ('type = "periodic"\nnegate = ["nope"]', "constraint[0].negate", "one of the character's dofs"),
    ('type = "periodic"\nswap = ["slider=nope"]', "constraint[0].swap", "one of the character's dofs"),
    ('type = "periodic"\nswap = ["slider"]', "constraint[0].swap", 'pairs of dofs as "left=right"'),
    ('type = "contact"\nbody = "nope"\nduring = [0.0, 0.5]', "constraint[0].body",
     "one of the character's bodies: cart, pole, got 'nope'"),
    ('type = "no_penetration"\nbody = "nope"', "constraint[0].body", "one of the character's bodies"),
]


def _says(r) -> str:
    return " ".join(r.output.split())


def _no_traceback(r) -> None:
    assert r.exception is None or isinstance(r.exception, SystemExit), r.exception
    assert "Traceback" not in r.output


@pytest.mark.parametrize("term,key,message", UNKNOWN_NAMES, ids=[t[0].split('"')[1] + "." + t[1].split(".")[-1]
                                                                 for t in UNKNOWN_NAMES])
def test_a_term_naming_what_the_model_lacks_exits_2_from_check_and_solve(tmp_path, examples, term, key, message):
    f = tmp_path / "scene.toml"
    f.write_text(CARTPOLE.format(model=examples / "cartpole.xml", term=term))
    for cmd in (["check", str(f)], ["solve", str(f), "--out", str(tmp_path / "out"), "-q"]):
        r = CliRunner().invoke(app, cmd)
        _no_traceback(r)
        assert r.exit_code == 2, r.output
        assert f"{f}: {key}: expected {message}" in _says(r)
    assert not (tmp_path / "out").exists()


NON_FINITE = [
    ("duration = 1.0", "duration = inf", "time.duration: expected a finite number, got inf"),
    ("duration = 1.0", "duration = 1e300", "time.duration: expected a number of magnitude at most 1e+12, got 1e+300"),
    ("duration = 1.0", "duration = {min = 0.5, max = inf}", "time.duration.max: expected a finite number"),
    ("mass = 1.0", "mass = inf", "character.mass: expected a finite number, got inf"),
    ("mass = 1.0", "mass = nan", "character.mass: expected a finite number, got nan"),
    ("value = [0.0, 0.0]", "value = [0.0, nan]", "constraint[0].value[1]: expected a finite number, got nan"),
    ("value = [0.0, 0.0]", "value = [0.0, -inf]", "constraint[0].value[1]: expected a finite number, got -inf"),
    ('type = "effort"', 'type = "effort"\nweight = nan', "objective[0].weight: expected a finite number"),
    ("dim = 2", "dim = 2\ngravity = [0.0, 1e13]", "character.gravity[1]: expected a number of magnitude at most"),
    ('type = "effort"', 'type = "effort"\n[solver]\ntol = nan', "solver.tol: expected a finite number"),
    ('type = "effort"', 'type = "effort"\n[solver]\noptions = {bound_push = nan}',
     "solver.options.bound_push: expected a finite number"),
]


@pytest.mark.parametrize("old,new,message", NON_FINITE, ids=[c[1] for c in NON_FINITE])
def test_non_finite_and_overflowing_numbers_exit_2_from_check_and_solve(tmp_path, old, new, message):
    f = tmp_path / "scene.toml"
    assert old in GOOD
    f.write_text(GOOD.replace(old, new, 1))
    for cmd in (["check", str(f)], ["solve", str(f), "--out", str(tmp_path / "out"), "-q"]):
        r = CliRunner().invoke(app, cmd)
        _no_traceback(r)
        assert r.exit_code == 2, r.output
        assert f"{f}: {message}" in _says(r)
    assert not (tmp_path / "out").exists()


def test_ipopt_options_keep_their_own_large_numbers(tmp_path):
    f = tmp_path / "scene.toml"
    f.write_text(GOOD + "\n[solver]\noptions = {nlp_upper_bound_inf = 1e19}\n")
    assert load_scene(f).solver.options == {"nlp_upper_bound_inf": 1e19}


def test_the_python_api_refuses_non_finite_numbers_too():
    from spacetime import Particle, Position, Problem

    with pytest.raises(SceneError, match="time.duration: expected a finite number"):
        Problem(Particle(), float("inf"))
    with pytest.raises(SceneError, match="time.duration: expected a finite number"):
        Problem(Particle(), 1e300)
    with pytest.raises(SceneError, match="character.mass"):
        Problem(Particle(mass=float("inf")), 1.0)
    p = Problem(Particle(), 1.0, 11)
    with pytest.raises(SceneError, match=r"value\[0\]: expected a finite number"):
        p.add(Position(value=(float("nan"), 0.0)).at("end"))
    with pytest.raises(SceneError, match="at: expected a finite number"):
        p.add(Position(value=(0.0, 0.0)).at(float("nan")))


def test_a_problem_too_big_for_memory_is_refused_in_seconds_with_the_estimate(tmp_path):
    import time

    f = tmp_path / "scene.toml"
    f.write_text(GOOD.replace("samples = 21", "samples = 10000000"))
    for cmd in (["check", str(f)], ["solve", str(f), "--out", str(tmp_path / "out"), "-q"]):
        t = time.perf_counter()
        r = CliRunner().invoke(app, cmd)
        took = time.perf_counter() - t
        _no_traceback(r)
        assert r.exit_code == 2, r.output
        said = _says(r)
        assert f"{f}: time.samples: expected a problem that fits in memory: 10000000 samples" in said
        assert "unknowns" in said and "nonzeros" in said and "available" in said
        assert took < 5, took
    assert not (tmp_path / "out").exists()


def test_the_memory_estimate_bounds_the_transcription_it_skips(examples):
    """The estimate comes from sizes alone; its unknowns bound the real NLP's and are close for the samples
    basis, and a refined grid's sample count is bounded too."""
    from spacetime.problem import check_fits, memory_estimate
    from spacetime.transcription import transcribe

    for name in ("particle.toml", "luxo-jump.toml", "luxo-heavy-base.toml"):
        p = load_scene(examples / name).problem
        est, tr = memory_estimate(p), transcribe(p)
        assert p.n <= est.samples <= 1.5 * p.n
        assert tr.nw <= est.unknowns <= 1.5 * tr.nw
        assert est.nonzeros > est.unknowns and est.bytes > 0
        with pytest.raises(SceneError, match="time.samples: expected a problem that fits in memory"):
            check_fits(p, available=est.bytes - 1)
        assert check_fits(p, available=est.bytes) == est


def test_scene_paths_that_are_not_scene_files(tmp_path):
    (tmp_path / "folder.toml").mkdir()
    (tmp_path / "latin1.toml").write_bytes(GOOD.replace("effort", "eff\xe9rt").encode("latin-1"))
    (tmp_path / "json.toml").write_text('{"character": {"type": "particle"}}')
    (tmp_path / "binary.toml").write_bytes(bytes(range(256)))
    cases = [("folder.toml", "(file): expected a scene file (TOML), not a folder"),
             ("missing.toml", "(file): expected an existing scene file"),
             ("latin1.toml", "(file): expected a UTF-8 text file (TOML)"),
             ("json.toml", "(syntax): expected valid TOML"),
             ("binary.toml", "(file): expected a UTF-8 text file (TOML)")]
    for name, message in cases:
        for cmd in ("check", "solve"):
            r = CliRunner().invoke(app, [cmd, str(tmp_path / name), "--out", str(tmp_path / "out")][: 2 if cmd == "check" else 4])
            _no_traceback(r)
            assert r.exit_code == 2, (name, r.output)
            assert message in _says(r), (name, r.output)
    assert not (tmp_path / "out").exists()


# -- motion files ------------------------------------------------------------------------------------------------
def _motion_variants(arm_dir: Path, tmp_path: Path) -> list[tuple[Path, str]]:
    import json

    good = json.loads((arm_dir / "motion.json").read_text())
    n = len(good["times"])
    out = []

    def put(name, data, message):
        f = tmp_path / name
        f.write_text(data if isinstance(data, str) else json.dumps(data))
        out.append((f, message))

    for key in ("status", "times", "dofs", "q", "forces", "bodies", "objective", "objective_terms",
                "max_violation", "violations", "solver"):
        put(f"no-{key}.json", {k: v for k, v in good.items() if k != key}, f"{key}: expected")
    put("truncated.json", (arm_dir / "motion.json").read_text()[:500], "(syntax): expected valid JSON")
    put("list.json", [1, 2, 3], "(motion): expected a JSON object (a Spacetime motion)")
    put("format.json", {**good, "format": "other/1"}, "format: expected 'spacetime.motion/2'")
    put("short-q.json", {**good, "q": good["q"][:-1]}, f"q: expected {n} rows (one per sample)")
    put("wide-q.json", {**good, "q": [row + [0.0] for row in good["q"]]}, "q[0]: expected")
    put("text-q.json", {**good, "q": [["a"] * len(good["dofs"])] * n}, "q[0]: expected numbers or null")
    put("times.json", {**good, "times": list(reversed(good["times"]))}, "times: expected the sample times")
    body = next(iter(good["bodies"]))
    put("pose.json", {**good, "bodies": {body: {"position": [[0.0, 0.0]] * n}}}, f"bodies.{body}.position[0]")
    put("solver.json", {**good, "solver": {**good["solver"], "iterations": "many"}}, "solver.iterations")
    put("no-solver-name.json", {**good, "solver": {k: v for k, v in good["solver"].items() if k != "name"}},
        "solver.name: expected the solver's name (the key is missing)")
    (tmp_path / "not-utf8.json").write_bytes(b"\xff\xfe{}")
    out.append((tmp_path / "not-utf8.json", "(file): expected a UTF-8 JSON file"))
    out.append((tmp_path / "nothing-here", "(file): expected an existing motion.json"))
    return out


def test_every_command_that_reads_a_motion_names_the_file_and_what_is_missing(arm, tmp_path):
    _, arm_dir = arm
    for f, message in _motion_variants(arm_dir, tmp_path):
        for cmd in (["validate", str(f)], ["export", str(f), "--gltf", str(tmp_path / "x.glb")],
                    ["render", str(f), "--strip", str(tmp_path / "x.png")], ["view", str(f), "--no-browser"]):
            r = CliRunner().invoke(app, cmd)
            _no_traceback(r)
            assert r.exit_code == 2, (cmd, r.output)
            assert f"not a readable motion: {f}: {message}" in _says(r), (cmd, r.output)
    assert not (tmp_path / "x.glb").exists() and not (tmp_path / "x.png").exists()


def test_a_motion_error_is_a_value_error_naming_the_key(arm, tmp_path):
    from spacetime.errors import MotionError
    from spacetime.motion import Motion

    _, arm_dir = arm
    f, _ = _motion_variants(arm_dir, tmp_path)[3]  # no q
    with pytest.raises(MotionError) as e:
        Motion.load(f)
    assert isinstance(e.value, ValueError) and e.value.file == str(f) and e.value.key == "q"


@pytest.mark.parametrize("basis,message", [
    ('type = "wavelet"\nlevels = 40', "basis.levels: expected detail levels with coarse * 2^levels + 3 <= 21"),
    ('type = "wavelet"\nlevels = 4', "basis.levels: expected detail levels"),  # 2 * 16 + 3 = 35 > 21
    ('type = "wavelet"\ncoarse = 4611686018427387904', "basis.coarse: expected at most 18 coarse intervals"),
    ('q = {type = "wavelet", levels = 99}', "basis.q.levels: expected detail levels"),
    ('forces = {type = "wavelet", coarse = 30}', "basis.forces.coarse: expected at most 18"),
])
def test_a_wavelet_basis_has_at_most_one_function_per_sample(tmp_path, basis, message):
    f = tmp_path / "scene.toml"
    f.write_text(GOOD + "\n[basis]\n" + basis + "\n")
    r = CliRunner().invoke(app, ["check", str(f)])
    _no_traceback(r)
    assert r.exit_code == 2 and f"{f}: {message}" in _says(r), r.output
    f.write_text(GOOD + '\n[basis]\ntype = "wavelet"\nlevels = 3\n')  # 2 * 8 + 3 = 19 <= 21
    assert load_scene(f).problem.basis.levels == 3
