"""Property-based fuzzing of the inputs: mutated copies of the shipped scenes through ``spacetime check``
(in-process), and mutated motion files through ``Motion.load``.

Whatever the input, the CLI ends with exit 0, 2 or 3 and no uncaught exception (no traceback), writes no
file when it refuses (exit 2), and ``Motion.load`` returns a well-shaped Motion or raises MotionError.
The scenes' sample counts are capped (a few samples; a huge count only as a mutation, which the memory
estimate refuses before anything is built), so every case stays cheap.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import tomllib
from pathlib import Path
from unittest import mock

import numpy as np
import pytest
import typer
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from spacetime.cli import app
from spacetime.errors import MotionError
from spacetime.motion import Motion

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
SCENES = {p.name: tomllib.loads(p.read_text()) for p in sorted(EXAMPLES.glob("*.toml"))}
BASE_SAMPLES = 7  # the shipped scenes' grids, cut down: an articulated check then builds in ~0.1 s

# sized for the default suite (about 25 s of CPU in all on the 2-core machine); SPACETIME_FUZZ_SCALE=10 digs deeper
SCALE = float(os.environ.get("SPACETIME_FUZZ_SCALE", "1"))
CASES_CHECK = int(1800 * SCALE)
CASES_MOTION = int(1200 * SCALE)
SETTINGS = dict(deadline=None, database=None, derandomize=True, print_blob=True,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                       HealthCheck.large_base_example])


# -- TOML out --------------------------------------------------------------------------------------------------
def _str(s: str) -> str:
    return json.dumps(s).replace("\x7f", "\\u007f")  # a JSON string is a TOML basic string (DEL escaped)


def _val(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf") if math.isinf(v) else repr(v)
    if isinstance(v, str):
        return _str(v)
    if isinstance(v, list):
        return "[" + ", ".join(_val(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{_str(str(k))} = {_val(x)}" for k, x in v.items()) + "}"
    raise TypeError(v)


def to_toml(raw: dict) -> str:
    """TOML for a table: one ``key = value`` line per top-level key, everything below inline."""
    return "".join(f"{_str(str(k))} = {_val(v)}\n" for k, v in raw.items())


# -- mutations ---------------------------------------------------------------------------------------------------
EXTREME = [0, -1, 1, 2, 3, -0.0, 1e300, -1e300, 1e-300, 5e-324, 1e13, -1e13, 2**62, -(2**63), 2**63 - 1,
           math.nan, math.inf, -math.inf, 0.5, 1e12]
SAMPLES = [-1, 0, 1, 2, 3, 4, 5, 9, 2**40, 10**7, 10**9, 2**63 - 1, 1.5, "101", True]
VOCAB = sorted({s for raw in SCENES.values() for s in json.dumps(raw).split('"')[1::2]}
               | {"mjcf", "particle", "samples", "bspline", "wavelet", "derived", "start", "end", "always", "auto",
                  "ipopt", "sqp", "fatrop", "luxo.xml", "cartpole.xml", "missing.xml", "."})
UNICODE = st.text(st.characters(blacklist_categories=("Cs",)), max_size=12)
scalars = st.one_of(st.booleans(), st.integers(-(2**63), 2**63 - 1), st.floats(), st.sampled_from(EXTREME),
                    UNICODE, st.sampled_from(VOCAB))
junk = st.recursive(scalars, lambda inner: st.lists(inner, max_size=4)
                    | st.dictionaries(st.one_of(UNICODE, st.sampled_from(VOCAB)), inner, max_size=4), max_leaves=12)
huge = st.builds(lambda n, x: [list(x) if isinstance(x, list) else x for _ in range(n)], st.integers(100, 2000),
                 st.sampled_from([0.0, 1, "a", [0.0, 0.0]]))


def _paths(v, path=(), depth=6):
    """The (path, value) pairs below ``v`` (dict keys and list indices; of a long list only its first two
    items and its last), the root excluded, at most ``depth`` levels down."""
    if depth == 0:
        return
    if isinstance(v, dict):
        items = list(v.items())
    elif isinstance(v, list):
        items = list(enumerate(v))
        if len(items) > 3:
            items = items[:2] + items[-1:]
    else:
        items = []
    for k, x in items:
        yield path + (k,), x
        yield from _paths(x, path + (k,), depth - 1)


def _with(root, path, value=None, delete=False, append=False):
    """``root`` with the item at ``path`` replaced (or deleted, or a copy of it appended to its list): the
    containers along the path are copied, nothing else (the shipped data is never changed)."""
    if len(path) == 1:
        out = dict(root) if isinstance(root, dict) else list(root)
        k = path[0]
        if delete:
            del out[k]
        elif append:
            out.append(out[k])
        else:
            out[k] = value
        return out
    out = dict(root) if isinstance(root, dict) else list(root)
    out[path[0]] = _with(root[path[0]], path[1:], value, delete, append)
    return out


def _pick(draw, items: list):
    return items[draw(st.integers(0, len(items) - 1))]


def _cap(raw: dict) -> dict:
    raw = json.loads(json.dumps(raw))  # a deep copy
    t = raw.get("time")
    if isinstance(t, dict) and isinstance(t.get("samples"), int):
        t["samples"] = min(t["samples"], BASE_SAMPLES)
    if isinstance(t, dict):
        t.setdefault("samples", BASE_SAMPLES)
    b = raw.get("basis")
    if isinstance(b, dict):
        for k in ("control_points", "levels", "coarse"):
            if isinstance(b.get(k), int):
                b[k] = min(b[k], {"control_points": 5, "levels": 2, "coarse": 3}[k])
    return raw


CAPPED = {name: _cap(raw) for name, raw in SCENES.items()}
NAMES = sorted(CAPPED)
OPS = ["delete", "junk", "extreme", "word", "add", "duplicate", "samples", "huge", "drop_table",
       "number", "number", "number"]


def _mutate(draw, raw, ops: list[str], depth: int = 6):
    """One mutation of ``raw`` (a fresh root; ``raw`` itself is left as it was)."""
    paths = list(_paths(raw, depth=depth))
    op = _pick(draw, ops)
    if op == "samples":
        return _with(raw, ("time", "samples"), draw(st.sampled_from(SAMPLES))) \
            if isinstance(raw.get("time"), dict) else raw
    if op == "drop_table":
        return _with(raw, (_pick(draw, list(raw)),), delete=True) if raw else raw
    if op == "add":  # a new key, junk under it, in some table
        tables = [()] + [p for p, x in paths if isinstance(x, dict)]
        where = _pick(draw, tables)
        key = draw(st.one_of(UNICODE, st.sampled_from(VOCAB)))
        return _with(raw, where + (key,), draw(junk))
    if op == "number":  # a number for a number: the type checks pass, the values' own checks are fuzzed
        numeric = [p for p, x in paths if isinstance(x, (int, float)) and not isinstance(x, bool)
                   and p[:2] != ("time", "samples")]
        if not numeric:
            return raw
        return _with(raw, _pick(draw, numeric), draw(st.one_of(st.sampled_from(EXTREME), st.floats(-1e3, 1e3))))
    if not paths:
        return raw
    path, value = _pick(draw, paths)
    if op == "delete":
        return _with(raw, path, delete=True)
    if op == "duplicate":
        parent = raw
        for k in path[:-1]:
            parent = parent[k]
        return _with(raw, path, append=True) if isinstance(parent, list) else raw
    if op == "short":
        return _with(raw, path, value[: draw(st.integers(0, len(value) - 1))]) \
            if isinstance(value, list) and value else raw
    new = {"junk": junk, "extreme": st.sampled_from(EXTREME + [None] if "short" in ops else EXTREME),
           "word": st.sampled_from(VOCAB), "huge": huge}[op]
    return _with(raw, path, draw(new))


@st.composite
def mutated_scenes(draw):
    name = _pick(draw, NAMES)
    raw = CAPPED[name]
    for _ in range(draw(st.integers(1, 4))):
        raw = _mutate(draw, raw, OPS)
    text = to_toml(raw)
    if draw(st.integers(0, 9)) == 0:  # now and then, the text itself: cut short, or bytes that are not UTF-8
        data = text.encode()
        cut = draw(st.integers(0, len(data)))
        data = data[:cut] + draw(st.sampled_from([b"", b"\xff\xfe", b"= =", b"[[", b"\x00"]))
        return name, data
    return name, text.encode()


@pytest.fixture(scope="module")
def scene_dir(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("fuzz")
    for p in EXAMPLES.glob("*.xml"):
        shutil.copy(p, d / p.name)
    return d


def _listing(d: Path) -> set[str]:
    return {str(p.relative_to(d)) for p in d.rglob("*")}


def test_every_mutated_scene_is_checked_or_refused_cleanly(scene_dir):
    runner = CliRunner()
    command = typer.main.get_command(app)  # built once: typer would build it for every case (~20 ms)
    scene = scene_dir / "scene.toml"
    before = _listing(scene_dir) | {"scene.toml"}
    seen = {"cases": 0, "codes": {}}

    @settings(max_examples=CASES_CHECK, **SETTINGS)
    @given(mutated_scenes())
    def run(case):
        name, data = case
        scene.write_bytes(data)
        with mock.patch("typer.testing._get_command", lambda _app: command):
            r = runner.invoke(app, ["check", str(scene)])
        seen["cases"] += 1
        seen["codes"][r.exit_code] = seen["codes"].get(r.exit_code, 0) + 1
        assert r.exception is None or isinstance(r.exception, SystemExit), (name, data[:2000], r.exception)
        assert "Traceback" not in r.output, (name, r.output)
        assert r.exit_code in (0, 2, 3), (name, data[:2000], r.output)
        if r.exit_code == 2:
            assert "error:" in r.output and str(scene) in r.output, (name, r.output)
            assert _listing(scene_dir) == before, (name, sorted(_listing(scene_dir) - before))

    run()
    print(f"\ncheck: {seen['cases']} cases, exit codes {seen['codes']}")
    assert seen["cases"] >= CASES_CHECK * 0.9
    assert seen["codes"].get(0, 0) > 0.05 * seen["cases"] and seen["codes"].get(2, 0) > 0.3 * seen["cases"]


# -- motion files ------------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def motion_json() -> dict:
    from synth import arm_motion

    return json.loads(arm_motion(n=11).to_json())


@st.composite
def mutated_motions(draw, good: dict):
    d = good
    for _ in range(draw(st.integers(1, 3))):
        d = _mutate(draw, d, ["delete", "junk", "extreme", "word", "huge", "drop_table", "short", "short"],
                    depth=draw(st.sampled_from([2, 3, 6])))  # the top-level keys and rows hold the shapes
    text = json.dumps(d, allow_nan=True)
    if draw(st.integers(0, 9)) == 0:
        text = text[: draw(st.integers(0, len(text)))]  # truncated
    if draw(st.integers(0, 19)) == 0:
        return draw(st.sampled_from(['[1, 2]', '"motion"', "null", "3", "[" * 100000, "\xff"]))
    return text


def test_every_mutated_motion_file_loads_well_shaped_or_is_a_motion_error(motion_json, tmp_path_factory):
    f = tmp_path_factory.mktemp("motions") / "motion.json"
    seen = {"cases": 0, "loaded": 0}

    @settings(max_examples=CASES_MOTION, **SETTINGS)
    @given(mutated_motions(motion_json))
    def run(text):
        f.write_text(text, encoding="utf-8", errors="surrogateescape")
        seen["cases"] += 1
        try:
            m = Motion.load(f)
        except MotionError as exc:
            assert exc.file == str(f) and str(exc).startswith(f"{f}: "), str(exc)
            return
        seen["loaded"] += 1
        n = len(m.times)
        assert n >= 2 and np.all(np.diff(m.times) > 0)
        assert m.q.shape == (n, len(m.dofs))
        assert all(F.ndim == 2 and len(F) == n for F in m.forces.values())
        assert all(pose["position"].shape == (n, 3) for pose in m.bodies.values())

    run()
    print(f"\nMotion.load: {seen['cases']} cases, {seen['loaded']} loaded")
    assert seen["cases"] >= CASES_MOTION * 0.9 and seen["loaded"] > 0
