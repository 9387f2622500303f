"""The one rule by which every strategy ranks two motions of the same problem (``better``, ``best``)."""

from __future__ import annotations

from typing import Iterable, TypeVar

from ..motion import Motion

#: Relative cost difference below which two optima count as the same optimum.
SAME_COST = 1e-8

T = TypeVar("T")


def better(a: Motion, b: Motion | None, same_cost: float = SAME_COST) -> bool:
    """Whether ``a`` ranks strictly above the incumbent ``b`` (None: anything does).

    The ordering, first difference decides:

    1. an optimal motion beats one that is not (``Motion.ok``);
    2. between two optima, the lower cost, by more than ``same_cost`` relative:
       f_a < f_b - same_cost * max(1, |f_b|) (an optimum found again keeps the incumbent);
    3. between two motions that are not optimal, the smaller largest violation, then the lower cost
       (lexicographically, exactly).

    Ties keep the incumbent, so the order candidates are offered in breaks them.
    """
    if b is None:
        return True
    if a.ok != b.ok:
        return a.ok
    if a.ok:
        return a.objective < b.objective - same_cost * max(1.0, abs(b.objective))
    return (a.max_violation, a.objective) < (b.max_violation, b.objective)


def best(found: Iterable[tuple[T, Motion]], same_cost: float = SAME_COST) -> tuple[T | None, Motion | None]:
    """The (key, motion) that ranks first by ``better`` (the earliest among ties); (None, None) if empty."""
    best_key, best_m = None, None
    for key, m in found:
        if better(m, best_m, same_cost):
            best_key, best_m = key, m
    return best_key, best_m
