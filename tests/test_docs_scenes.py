"""docs/scenes.md documents exactly the tables, keys and term types the scene parser accepts."""

from __future__ import annotations

import copy
import re

import pytest

from conftest import EXAMPLES, ROOT
from spacetime.errors import SceneError
from spacetime.io import scene as S

DOC = ROOT / "docs" / "scenes.md"


def documented(text: str | None = None) -> dict[str, set[str]]:
    """Reference sections of docs/scenes.md: "### `ID`" followed by a table whose first column is `key`."""
    text = DOC.read_text() if text is None else text
    ref = text[text.index("## Reference"):]
    out: dict[str, set[str]] = {}
    for m in re.finditer(r"^### `([^`]+)`\n(.*?)(?=^### |\Z)", ref, re.M | re.S):
        out[m.group(1)] = set(re.findall(r"^\| `([a-z_]+)` \|", m.group(2), re.M))
    return out


def _accepted(raw: dict, path: list[str | int]) -> set[str]:
    """The keys the parser accepts at ``path`` of a valid scene: put an unknown key there and read them off
    the SceneError ("one of the known keys: ...")."""
    raw = copy.deepcopy(raw)
    t = raw
    for p in path:
        t = t[p]
    t["zz_not_a_key"] = 1
    with pytest.raises(SceneError) as exc:
        S.scene_from_dict(raw, EXAMPLES)
    m = re.search(r"one of the known keys: (.*)", str(exc.value))
    assert m and "zz_not_a_key" in exc.value.key, (path, str(exc.value))
    return set(m.group(1).split(", "))


PARTICLE = {"character": {"type": "particle"}, "time": {"duration": 1.0, "samples": 11}}
MJCF = {"character": {"type": "mjcf", "model": "cartpole.xml"}, "time": {"duration": 1.0, "samples": 11}}


def _tables() -> dict[str, set[str]]:
    """Every table of a scene and the keys the parser accepts in it."""
    out = {
        "scene": _accepted(PARTICLE, []),
        "character:particle": _accepted(PARTICLE, ["character"]),
        "character:mjcf": _accepted(MJCF, ["character"]),
        "character.collisions": _accepted({**MJCF, "character": {**MJCF["character"], "collisions": {}}},
                                          ["character", "collisions"]),
        "time": _accepted(PARTICLE, ["time"]),
        "time.duration": _accepted({**PARTICLE, "time": {"duration": {"min": 1.0, "max": 2.0}}},
                                   ["time", "duration"]),
        "time.refine": _accepted({**PARTICLE, "time": {"duration": 1.0, "refine": [{"during": [0.2, 0.4],
                                                                                     "factor": 2}]}},
                                 ["time", "refine", 0]),
        "basis": _accepted({**PARTICLE, "basis": {}}, ["basis"]),
        "basis.forces": _accepted({**PARTICLE, "basis": {"forces": {"type": "samples"}}}, ["basis", "forces"]),
        "solver": _accepted({**PARTICLE, "solver": {}}, ["solver"]),
        "formulation": _accepted({**PARTICLE, "formulation": {}}, ["formulation"]),
        "terrain:flat": _accepted({**MJCF, "terrain": {"type": "flat"}}, ["terrain"]),
        "terrain:slope": _accepted({**MJCF, "terrain": {"type": "slope", "grade": 0.1}}, ["terrain"]),
        "terrain:step": _accepted({**MJCF, "terrain": {"type": "step", "x": 0.5, "height": 0.1}}, ["terrain"]),
        "constraint.during": _accepted({**MJCF, "constraint": [{"type": "contact", "body": "pole", "during":
                                                                [0.0, {"min": 0.2, "max": 0.4}]}]},
                                       ["constraint", 0, "during", 1]),
    }
    assert _accepted({**PARTICLE, "basis": {"q": {"type": "samples"}}}, ["basis", "q"]) == out["basis.forces"]
    timing = None
    for section, registry in (("constraint", S._GOALS), ("objective", S._COSTS)):
        for kind, cls in registry.items():
            base = MJCF if cls.__module__.endswith("articulated") else PARTICLE
            keys = _accepted({**base, section: [{"type": kind}]}, [section, 0])
            own = set(S._term_fields(cls))
            common = keys - own
            timing = common if timing is None else timing
            assert common == timing, (kind, common)
            out[f"{section}:{kind}"] = own
        out[section] = timing
    return out


def _compare(doc: dict[str, set[str]], real: dict[str, set[str]]) -> None:
    assert set(doc) == set(real), {"undocumented": sorted(set(real) - set(doc)),
                                   "documented but not a table of the parser": sorted(set(doc) - set(real))}
    for table in real:
        assert doc[table] == real[table], {"table": table, "undocumented": sorted(real[table] - doc[table]),
                                           "documented, not accepted": sorted(doc[table] - real[table])}


@pytest.fixture(scope="module")
def real() -> dict[str, set[str]]:
    return _tables()


def test_every_documented_table_and_key_is_what_the_parser_accepts(real):
    _compare(documented(), real)


def test_the_registries_are_the_documented_types():
    doc = documented()
    assert {t.split(":")[1] for t in doc if t.startswith("character:")} == set(S._CHARACTERS)
    assert {t.split(":")[1] for t in doc if t.startswith("constraint:")} == set(S._GOALS)
    assert {t.split(":")[1] for t in doc if t.startswith("objective:")} == set(S._COSTS)


def test_the_reference_catches_a_key_it_does_not_list(real):
    """The check can fail: a page with a key misspelt (one missing, one invented) is not the parser's."""
    text = DOC.read_text()
    assert "| `tolerance` |" in text
    with pytest.raises(AssertionError, match="tolerence"):
        _compare(documented(text.replace("| `tolerance` |", "| `tolerence` |")), real)
