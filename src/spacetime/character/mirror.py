"""The left/right mirror of a figure's bodies, by name (plain data: shared by the transcription and validation).

A mirror pairs bodies that swap roles when a gait's legs do: given as pairs ``"a=b"`` of body names, or by
default every body whose name turned left <-> right (or stance <-> swing) is another body's; the others
are their own mirror.
"""

from __future__ import annotations

from typing import Sequence

from ..errors import SceneError

SWAPS = (("left", "right"), ("stance", "swing"), ("Left", "Right"), ("Stance", "Swing"))


def swapped(name: str) -> str:
    """The name with its first left/right (or stance/swing) word turned into the other one."""
    for a, b in SWAPS:
        if a in name:
            return name.replace(a, b)
        if b in name:
            return name.replace(b, a)
    return name


def mirror_permutation(names: Sequence[str], pairs: Sequence[str] = (), key: str = "mirror") -> list[int]:
    """The mirror as a permutation of ``names`` (an involution): ``pairs`` ``"a=b"``, or by default the
    names that differ by left/right (or stance/swing). A SceneError on ``key`` for a pair that is not two of
    ``names`` or a body paired twice."""
    names = list(names)
    perm = list(range(len(names)))
    if pairs:
        for pair in pairs:
            a, sep, b = (s.strip() for s in str(pair).partition("="))
            if not sep or a not in names or b not in names:
                raise SceneError(key, f"pairs 'a=b' of the character's bodies ({', '.join(names)})", pair)
            ia, ib = names.index(a), names.index(b)
            perm[ia], perm[ib] = ib, ia
    else:
        for i, nm in enumerate(names):
            s = swapped(nm)
            if s != nm and s in names:
                perm[i] = names.index(s)
    if any(perm[perm[i]] != i for i in range(len(perm))):
        raise SceneError(key, "a mirror that pairs each body with at most one other", list(pairs))
    return perm
