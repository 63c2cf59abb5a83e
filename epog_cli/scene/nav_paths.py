"""Shortest paths on the navigation grid's move graph (DESIGN.md §4).

The graph is a list, per flat cell index (``row * cols + col``), of (neighbour index, step length).
"""

from __future__ import annotations

import heapq
import math

import numpy as np

Cell = tuple[int, int]


def flat(rc: Cell, shape: tuple[int, int]) -> int:
    return rc[0] * shape[1] + rc[1]


def components(adj: list[list[tuple[int, float]]]) -> np.ndarray:
    """Return a connected-component label per flat cell (-1 for cells with no moves)."""
    comp = np.full(len(adj), -1, dtype=np.int64)
    label = 0
    for s in range(len(adj)):
        if comp[s] >= 0 or not adj[s]:
            continue
        comp[s] = label
        stack = [s]
        while stack:
            i = stack.pop()
            for j, _ in adj[i]:
                if comp[j] < 0:
                    comp[j] = label
                    stack.append(j)
        label += 1
    return comp


def dijkstra(adj: list[list[tuple[int, float]]], src: int) -> tuple[np.ndarray, np.ndarray]:
    """Return (distance, predecessor) arrays of the shortest paths from flat cell ``src``.

    Unreached cells have distance inf and predecessor -1; the source is its own predecessor.
    """
    n = len(adj)
    dist = [math.inf] * n
    pred = [-1] * n
    dist[src], pred[src] = 0.0, src
    heap = [(0.0, src)]
    pop, push = heapq.heappop, heapq.heappush
    while heap:
        d, i = pop(heap)
        if d > dist[i]:
            continue
        for j, w in adj[i]:
            nd = d + w
            if nd < dist[j] - 1e-12:
                dist[j], pred[j] = nd, i
                push(heap, (nd, j))
    return np.array(dist), np.array(pred, dtype=np.int64)


def trace(pred: np.ndarray, target: Cell, cols: int) -> list[Cell]:
    """Return the cells from the tree's source to ``target`` along the predecessor array."""
    i = target[0] * cols + target[1]
    out = [i]
    while pred[i] != i:
        i = int(pred[i])
        out.append(i)
    return [divmod(k, cols) for k in reversed(out)]


def distance_table(places, cells, trees, shape) -> dict[tuple[str, str], float]:
    """Return the distance of every ordered pair, both orders read from the smaller id's tree."""
    table: dict[tuple[str, str], float] = {}
    for a in places:
        dist = trees[cells[a]][0]
        for b in places:
            if a <= b:
                table[(a, b)] = table[(b, a)] = float(dist[flat(cells[b], shape)])
    return table


