"""The product grid of a sweep's variants: the walk its chains follow, neighbours along a key, costs out of
line with their neighbours', and samples spread over the grid (the audit's)."""

from __future__ import annotations

import numpy as np

#: The audit (module docstring): a variant's cost is out of line when it is above what its neighbours along
#: one key predict (the mean of the two either side; at a line's end the straight line through the next two,
#: or the parabola through the next three where that is higher) by more than this fraction of it.
JUMP_TOL = 0.02


def _chains(n: int, k: int) -> list[list[int]]:
    """``range(n)`` cut into at most ``k`` contiguous pieces of nearly equal length."""
    k = max(1, min(k, n))
    bounds = np.linspace(0, n, k + 1).round().astype(int)
    return [list(range(bounds[i], bounds[i + 1])) for i in range(k) if bounds[i + 1] > bounds[i]]


def walk(shape: tuple[int, ...]) -> list[int]:
    """Every variant of the product grid of ``shape`` (the number of values of each key, in order) once, each
    one step from the one before along one key: a boustrophedon (reflected mixed-radix Gray code) in which the
    key with the most values varies fastest (ties: the later key), so that a warm chain moves in the smallest
    steps the grid has and changes a coarse key only at the end of a line, walking the next line back."""
    axes = sorted(range(len(shape)), key=lambda a: (shape[a], a))  # slowest first, the longest last

    def snake(dims: list[int]) -> list[tuple[int, ...]]:
        if not dims:
            return [()]
        rest = snake(dims[1:])
        return [(a, *r) for a in range(dims[0]) for r in (rest if a % 2 == 0 else rest[::-1])]

    out = []
    for c in snake([shape[a] for a in axes]):
        coords = [0] * len(shape)
        for a, x in zip(axes, c):
            coords[a] = x
        out.append(int(np.ravel_multi_index(coords, shape)) if shape else 0)
    return out


def grid_neighbours(shape: tuple[int, ...], i: int) -> list[int]:
    """The variants one step from variant ``i`` along one key, in the product grid of ``shape`` (the number
    of values of each key, in order)."""
    coords = np.unravel_index(i, shape)
    out = []
    for a in range(len(shape)):
        for d in (-1, 1):
            c = [int(x) for x in coords]
            c[a] += d
            if 0 <= c[a] < shape[a]:
                out.append(int(np.ravel_multi_index(c, shape)))
    return out


def out_of_line(shape: tuple[int, ...], cost: dict[int, float | None], tol: float = JUMP_TOL) -> set[int]:
    """The variants whose cost rises abruptly against their neighbours' trend along some key: on every line
    of the grid (one key varying, the others fixed) of at least 3 variants, an inner variant whose cost is
    above the mean of its two neighbours', an end variant above the straight line through the next two (and
    above the parabola through the next three, where there are three), by more than ``tol`` times its cost.
    A variant without a cost (None or missing: not optimal) with an optimal neighbour is out of line too."""
    idx = np.arange(int(np.prod(shape))).reshape(shape)
    found: set[int] = set()
    for a in range(len(shape)):
        for line in np.moveaxis(idx, a, -1).reshape(-1, shape[a]):
            c = [cost.get(int(i)) for i in line]
            m = len(c)
            for p in range(m):
                if c[p] is None:
                    if any(0 <= q < m and c[q] is not None for q in (p - 1, p + 1)):
                        found.add(int(line[p]))
                    continue
                if m < 3:
                    continue
                if 0 < p < m - 1:
                    near = (c[p - 1], c[p + 1])
                    pred = None if None in near else (near[0] + near[1]) / 2
                else:
                    inward = (c[1:4] if p == 0 else c[-2:-5:-1]) + [None]  # the next three (or two) inwards
                    near = inward[:3]
                    pred = None if None in near[:2] else 2 * near[0] - near[1]
                    if pred is not None and near[2] is not None:  # the parabola too: a convex trend
                        pred = max(pred, 3 * near[0] - 3 * near[1] + near[2])
                if pred is not None and c[p] > pred + tol * abs(c[p]):
                    found.add(int(line[p]))
    return found


def spread(shape: tuple[int, ...], known: set[int] | list[int], k: int) -> list[int]:
    """``k`` variants of the product grid of ``shape`` outside ``known``, each in turn the farthest from
    ``known`` and those picked before it (each key's values scaled to [0, 1], distance summed over the keys;
    ties to the lowest index)."""
    n = int(np.prod(shape))
    xy = np.array(np.unravel_index(np.arange(n), shape), float).T / np.maximum(np.array(shape) - 1, 1)
    dist = np.full(n, np.inf)
    for i in known:
        dist = np.minimum(dist, np.abs(xy - xy[i]).sum(axis=1))
    dist[list(known)] = -1.0
    picked: list[int] = []
    for _ in range(max(0, min(k, n - len(set(known))))):
        j = int(np.argmax(dist))
        picked.append(j)
        dist = np.minimum(dist, np.abs(xy - xy[j]).sum(axis=1))
        dist[j] = -1.0
    return picked
