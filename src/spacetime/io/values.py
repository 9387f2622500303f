"""Checked scene values: a table, a list, a finite number, a table's known keys (each mistake a SceneError)."""

from __future__ import annotations

import math
from typing import Any

from ..errors import SceneError
from ..problem import MAX_MAGNITUDE


def _check_numbers(v: Any, key: str) -> None:
    """Every number of the scene is finite (TOML allows ``nan`` and ``inf``) and at most MAX_MAGNITUDE in
    size (no physical quantity of a scene is larger, and squares of larger ones overflow), except the NLP
    solver's own ``solver.options``, which IPOPT reads with its own conventions (e.g. 1e19 for infinity)."""
    if isinstance(v, float):
        if not math.isfinite(v):
            raise SceneError(key or "(scene)", "a finite number", v)
        if abs(v) > MAX_MAGNITUDE and key != "solver.options" and not key.startswith("solver.options."):
            raise SceneError(key, f"a number of magnitude at most {MAX_MAGNITUDE:g}", v)
    elif isinstance(v, dict):
        for k, x in v.items():
            _check_numbers(x, f"{key}.{k}" if key else str(k))
    elif isinstance(v, list):
        for i, x in enumerate(v):
            _check_numbers(x, f"{key}[{i}]")


def _only(table: dict, allowed: set[str], where: str) -> None:
    for k in table:
        if k not in allowed:
            key = f"{where}.{k}" if where else k
            raise SceneError(key, f"one of the known keys: {', '.join(sorted(allowed))}", None)


def _table(raw: dict, name: str, required: bool = False) -> dict:
    if name not in raw:
        if required:
            raise SceneError(f"[{name}]", f"a [{name}] section", None)
        return {}
    t = raw[name]
    if not isinstance(t, dict):
        raise SceneError(name, f"a [{name}] table", t)
    return t


def _array(raw: dict, name: str) -> list:
    v = raw.get(name, [])
    if not isinstance(v, list):
        raise SceneError(name, f"an array of tables ([[{name}]])", v)
    return v


def _list(v: Any, key: str, expected: str) -> list:
    if not isinstance(v, list):
        raise SceneError(key, expected, v)
    return v


def _number(v: Any, key: str, expected: str, positive: bool = False) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise SceneError(key, expected, v)
    return _finite(v, key)


def _finite(v: int | float, key: str) -> float:
    """``v`` as a float, if it is finite and at most MAX_MAGNITUDE in size (ints of any size included)."""
    x = float(v) if abs(v) <= MAX_MAGNITUDE else math.inf
    if not math.isfinite(x):
        raise SceneError(key, f"a finite number of magnitude at most {MAX_MAGNITUDE:g}", v)
    return x


def _numbers(v: Any, key: str, expected: str) -> list[float]:
    items = _list(v, key, expected)
    for x in items:
        if isinstance(x, bool) or not isinstance(x, (int, float)):
            raise SceneError(key, expected, v)
    return [_finite(x, key) for x in items]
