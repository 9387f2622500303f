"""What a sweep varies: ``--vary`` specs, keys into a scene's table, and the product of the variants."""

from __future__ import annotations

import copy
import itertools
import json
import re
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import SceneError

_SEGMENT = re.compile(r"([A-Za-z_][\w-]*)((?:\[[^\]]*\])*)$")


def parse_vary(spec: str) -> tuple[str, list]:
    """``KEY=VALUES`` from the command line. VALUES: ``lo:hi:n`` (n evenly spaced numbers, both ends
    included), a comma-separated list (``0.8,1.0,1.2``; words stay strings), or a JSON array of values
    (``[[0.5, 0], [1.0, 0]]`` for vector values)."""
    if "=" not in spec:
        raise SceneError("--vary", "KEY=VALUES, e.g. time.duration=0.8,1.0 or constraint[b].value[0]=0.5:1.5:5", spec)
    key, text = (s.strip() for s in spec.split("=", 1))
    split_key(key)  # a malformed key is an error now, not after the first solves
    if not text:
        raise SceneError(f"--vary {key}", "at least one value", text)
    if text.startswith("["):
        try:
            values = json.loads(text)
        except json.JSONDecodeError as exc:
            raise SceneError(f"--vary {key}", f"a JSON array of values ({exc})", text) from None
        if not isinstance(values, list) or not values:
            raise SceneError(f"--vary {key}", "a non-empty JSON array of values", text)
        return key, values
    parts = text.split(":")
    if len(parts) == 3:
        try:
            lo, hi, n = float(parts[0]), float(parts[1]), int(parts[2])
        except ValueError:
            raise SceneError(f"--vary {key}", "lo:hi:n with numbers lo, hi and a whole count n", text) from None
        if n < 1:
            raise SceneError(f"--vary {key}", "lo:hi:n with n >= 1", text)
        return key, [float(v) for v in np.linspace(lo, hi, n)]
    return key, [_scalar(v.strip()) for v in text.split(",")]


def _scalar(text: str) -> Any:
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return {"true": True, "false": False}.get(text.lower(), text)


def split_key(key: str) -> list[str | int]:
    """``constraint[landing pose].value[0]`` -> ["constraint", "landing pose", "value", 0]: table keys, the
    name (or index) of an entry of an array of tables, list indices."""
    out: list[str | int] = []
    for seg in _segments(key):
        m = _SEGMENT.match(seg)
        if not m:
            raise SceneError(f"--vary {key}", "dotted keys with optional [name] or [index] selectors, e.g. "
                             "constraint[b].value[0]", seg)
        out.append(m.group(1))
        for sel in re.findall(r"\[([^\]]*)\]", m.group(2)):
            out.append(int(sel) if re.fullmatch(r"-?\d+", sel.strip()) else sel)
    return out


def _segments(key: str) -> list[str]:
    segs, depth, cur = [], 0, ""
    for ch in key:  # dots inside [...] belong to a name
        depth += ch == "["
        depth -= ch == "]"
        if ch == "." and depth == 0:
            segs.append(cur)
            cur = ""
        else:
            cur += ch
    segs.append(cur)
    return segs


def set_value(raw: dict, key: str, value: Any) -> None:
    """Replace the value at ``key`` in a parsed scene table (in place). Arrays and their entries must exist;
    missing tables and keys are added (the scene parser then says whether they are allowed)."""
    path = split_key(key)
    node: Any = raw
    for i, step in enumerate(path):
        last = i == len(path) - 1
        where = key if last else f"{key} (at {step!r})"
        if isinstance(node, dict) and isinstance(step, str):
            if last:
                node[step] = value
                return
            if step not in node:
                if not isinstance(path[i + 1], str):
                    raise SceneError(where, f"an existing array; the scene has {sorted(node)}", None)
                node[step] = {}  # a table the scene left out ([solver]); the parser says if it may exist
            node = node[step]
        elif isinstance(node, list) and isinstance(step, int):
            if not -len(node) <= step < len(node):
                raise SceneError(where, f"an index below {len(node)}", step)
            if last:
                node[step] = value
                return
            node = node[step]
        elif isinstance(node, list) and isinstance(step, str):
            named = [e for e in node if isinstance(e, dict) and e.get("name") == step]
            if len(named) != 1:
                names = [e.get("name") for e in node if isinstance(e, dict)]
                raise SceneError(where, f"the name of exactly one entry; the entries are {names}", step)
            if last:
                raise SceneError(key, "a key inside the entry, e.g. [name].value", None)
            node = named[0]
        else:
            raise SceneError(where, "a table key after a table, an index or a name after an array", step)


@dataclass
class Variant:
    index: int
    values: dict[str, Any]
    raw: dict = field(repr=False)


def product(raw: dict, vary: dict[str, list], scene_file: str | None = None) -> list[Variant]:
    """Every variant of the scene table ``raw``: the Cartesian product of the values of ``vary`` (key ->
    values, the last key varying fastest), each a deep copy of ``raw`` with its keys set (``set_value``); a
    key that does not fit is a ``SceneError`` naming the variant, the key and the file."""
    keys = list(vary)
    for k in keys:
        if not isinstance(vary[k], (list, tuple)) or not vary[k]:
            raise SceneError(f"--vary {k}", "a non-empty list of values", vary[k])
    out = []
    for i, combo in enumerate(itertools.product(*(vary[k] for k in keys))):
        values = dict(zip(keys, combo))
        r = copy.deepcopy(raw)
        try:
            for k, v in values.items():
                set_value(r, k, v)
        except SceneError as exc:
            raise _in_variant(exc, i, values, scene_file) from None
        out.append(Variant(i, values, r))
    return out


def _in_variant(exc: SceneError, i: int, values: dict, scene_file: str | None) -> SceneError:
    return SceneError(f"variant {i} ({_label(values)}): {exc.key}", exc.expected, exc.got,
                      file=scene_file or exc.file)


def _label(values: dict[str, Any]) -> str:
    return ", ".join(f"{k}={v!r}" for k, v in values.items())
