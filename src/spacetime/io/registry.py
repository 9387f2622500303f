"""The scene registry: characters and terms by their scene ``type`` name, and a term's table read into a Term.

A new kind of character registers a factory (``register_character``), a new term its class
(``register_goal`` / ``register_cost``); ``io.scene`` reads ``[character]``, ``[[constraint]]`` and
``[[objective]]`` tables through these tables. docs/scenes.md documents every registered type and key.
"""

from __future__ import annotations

import dataclasses
from dataclasses import replace
import functools
import types
import typing
from pathlib import Path
from typing import Any, Callable

from ..character.base import Character
from ..errors import SceneError
from ..terms.base import Cost, Goal, Term
from ..terms.library import Duration, Effort, ForceBound, KeepOut, Position, Smoothness, Velocity
from .values import _finite, _list, _number, _numbers, _only

# -- registries: later characters and terms add themselves here --------------------------------------
CharacterFactory = Callable[[dict, Path, str], Character]
_CHARACTERS: dict[str, tuple[CharacterFactory, dict[str, str]]] = {}
_GOALS: dict[str, type[Goal]] = {}
_COSTS: dict[str, type[Cost]] = {}


def register_character(type_name: str, factory: CharacterFactory, keys: dict[str, str]) -> None:
    """``factory(table, scene_dir, key_prefix)`` builds the character; ``keys`` maps allowed keys to what
    each expects (for messages)."""
    _CHARACTERS[type_name] = (factory, keys)


def register_goal(type_name: str, cls: type[Goal]) -> None:
    _GOALS[type_name] = cls


def register_cost(type_name: str, cls: type[Cost]) -> None:
    _COSTS[type_name] = cls



def kind_of(cls: type[Term]) -> str:
    """The ``type = "..."`` a term class answers to in a scene file."""
    return next(f.default for f in dataclasses.fields(cls) if f.name == "kind")


for _cls in (Position, Velocity, ForceBound, KeepOut):
    register_goal(kind_of(_cls), _cls)
for _cls in (Effort, Smoothness, Duration):
    register_cost(kind_of(_cls), _cls)


_TIMING_KEYS = {"name", "at", "during", "weight", "type"}


def _term(table: Any, key: str, registry: dict[str, type[Term]], section: str) -> Term:
    if not isinstance(table, dict):
        raise SceneError(key, "a table ([[" + section + "]])", table)
    kind = table.get("type")
    if not isinstance(kind, str) or kind not in registry:
        raise SceneError(f"{key}.type", f"one of {', '.join(repr(k) for k in registry)}", kind)
    cls = registry[kind]
    own = _term_fields(cls)
    _only(table, _TIMING_KEYS | set(own), key)
    kw: dict[str, Any] = {}
    for name, hint in own.items():
        if name in table:
            kw[name] = _coerce(table[name], hint, f"{key}.{name}")
    term = cls(**kw)
    if "name" in table:
        if not isinstance(table["name"], str) or not table["name"]:
            raise SceneError(f"{key}.name", "a non-empty string", table["name"])
        term = term.named(table["name"])
    if "at" in table and "during" in table:
        raise SceneError(f"{key}", "either 'at' or 'during', not both", None)
    if "at" in table:
        at = table["at"]
        if isinstance(at, str):
            if at not in ("start", "end"):
                raise SceneError(f"{key}.at", "a time in seconds or 'start' / 'end'", at)
            term = term.at(at)
        else:
            term = term.at(_number(at, f"{key}.at", "a time in seconds or 'start' / 'end'", positive=False))
    if "during" in table:
        d = table["during"]
        if _has_free_end(d):
            term = replace(term, when=_free_phases(d, f"{key}.during", term))
        elif isinstance(d, list) and d and all(isinstance(x, list) for x in d):  # several phases
            want = "an interval [t0, t1] in seconds, or several: [[t0, t1], [t2, t3], ...]"
            ivs = [_numbers(x, f"{key}.during", want) for x in d]
            if any(len(x) != 2 for x in ivs):
                raise SceneError(f"{key}.during", want, d)
            term = term.during_phases(*[tuple(x) for x in ivs])
        else:
            d = _numbers(d, f"{key}.during", "an interval [t0, t1] in seconds")
            if len(d) != 2:
                raise SceneError(f"{key}.during", "an interval [t0, t1] in seconds", table["during"])
            term = term.during(*d)
    if "weight" in table:
        w = _number(table["weight"], f"{key}.weight", "a positive weight", positive=False)
        term = term.soft(w) if isinstance(term, Goal) else term.weighted(w)
    return term


_FREE_WANT = ("an interval [t0, t1] in seconds, or several [[t0, t1], ...], where a contact's free switch time "
              "is a table {min = lo, max = hi} (guess optional)")


def _has_free_end(d: Any) -> bool:
    """Whether a ``during`` names a free end (a table) anywhere."""
    return isinstance(d, list) and any(isinstance(x, dict) or (isinstance(x, list) and any(isinstance(y, dict)
                                                                                        for y in x)) for x in d)


def _free_end(v: Any, key: str):
    from ..terms.timing import Switch

    if not isinstance(v, dict):
        return _number(v, key, _FREE_WANT, positive=False)
    _only(v, {"min", "max", "guess"}, key)
    if "min" not in v or "max" not in v:
        raise SceneError(key, "a free switch time {min = lo, max = hi} (guess optional)", v)
    lo = _number(v["min"], f"{key}.min", "a time in seconds", positive=False)
    hi = _number(v["max"], f"{key}.max", "a time in seconds", positive=False)
    guess = _number(v["guess"], f"{key}.guess", "a time in seconds", positive=False) if "guess" in v else None
    return Switch(lo, hi, guess)


def _free_phases(d: list, key: str, term: Term):
    """``during`` with free ends: [a, b] or [[a, b], ...], each end a number or {min, max, guess}."""
    from ..terms.articulated import Contact
    from ..terms.timing import FreePhases

    if not isinstance(term, Contact):
        raise SceneError(key, "times in seconds: only a contact's phases may have free switch times "
                         "({min, max})", d)
    ivs = d if all(isinstance(x, list) for x in d) else [d]
    if any(not isinstance(iv, list) or len(iv) != 2 for iv in ivs):
        raise SceneError(key, _FREE_WANT, d)
    return FreePhases(tuple((_free_end(a, key), _free_end(b, key)) for a, b in ivs))


@functools.cache
def _term_fields(cls: type) -> dict[str, Any]:
    hints = typing.get_type_hints(cls)
    return {f.name: hints[f.name] for f in dataclasses.fields(cls)
            if f.init and f.name not in ("name", "when", "weight")}


def _coerce(v: Any, hint: Any, key: str) -> Any:
    origin = typing.get_origin(hint)
    if origin in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(hint) if a is not type(None)]
        return _coerce(v, args[0], key)
    if hint is float:
        return _number(v, key, "a number", positive=False)
    if hint is int:
        if not isinstance(v, int) or isinstance(v, bool):
            raise SceneError(key, "a whole number", v)
        return v
    if hint is str:
        if not isinstance(v, str):
            raise SceneError(key, "a string", v)
        return v
    if hint is bool:
        if not isinstance(v, bool):
            raise SceneError(key, "true or false", v)
        return v
    if origin is tuple:
        args = typing.get_args(hint)
        if len(args) == 2 and args[1] is Ellipsis:
            if isinstance(v, (int, float)) and not isinstance(v, bool):
                v = [v]
            return tuple(_coerce_item(x, args[0], key) for x in _list(v, key, "a list of numbers"))
        items = _list(v, key, f"a list of {len(args)} numbers")
        if len(items) != len(args):
            raise SceneError(key, f"a list of {len(args)} numbers", v)
        return tuple(_coerce_item(x, a, key) for x, a in zip(items, args))
    if origin is dict or hint is dict:
        if not isinstance(v, dict):
            raise SceneError(key, "a table", v)
        return v
    return v


def _coerce_item(x: Any, hint: Any, key: str) -> Any:
    if hint is float:
        if not isinstance(x, (int, float)) or isinstance(x, bool):
            raise SceneError(key, "a list of numbers", x)
        return _finite(x, key)
    if hint is str:
        if not isinstance(x, str):
            raise SceneError(key, "a list of strings", x)
        return x
    return x


def _register_articulated_terms() -> None:
    from ..terms import articulated as art

    for cls in (art.Pose, art.JointValue, art.Rest, art.JointLimits, art.TorqueBound, art.Motor, art.FloorForce, art.MaxStep, art.ComConsistency, art.MidpointDynamics,
                art.Periodic, art.HeelStrike,
                art.Contact, art.NoPenetration, art.Collisions):
        register_goal(kind_of(cls), cls)
    register_cost(kind_of(art.MusclePower), art.MusclePower)


_register_articulated_terms()
