"""Shortest paths on the navigation grid's move graph (DESIGN.md §4), by scipy's compiled Dijkstra.

The graph is the symmetric CSR matrix :func:`~epog_cli.scene.nav_moves.adjacency` returns, over
flat cell indices (``row * cols + col``); a tree is a (distance, predecessor) pair of arrays.
"""

from __future__ import annotations

import numpy as np

Cell = tuple[int, int]
Tree = tuple[np.ndarray, np.ndarray]


def flat(rc: Cell, shape: tuple[int, int]) -> int:
    """Return the flat index of cell ``rc`` in a grid of ``shape``."""
    return rc[0] * shape[1] + rc[1]


def components(graph) -> np.ndarray:
    """Return a connected-component label per flat cell (-1 for cells with no moves).

    Labels count up from 0 in the order of each component's lowest cell index.
    """
    from scipy.sparse.csgraph import connected_components

    _, raw = connected_components(graph, directed=False)
    moves = np.diff(graph.indptr) > 0
    comp = np.full(graph.shape[0], -1, dtype=np.int64)
    if moves.any():
        _, first, inverse = np.unique(raw[moves], return_index=True, return_inverse=True)
        rank = np.empty(len(first), dtype=np.int64)
        rank[np.argsort(first, kind="stable")] = np.arange(len(first))
        comp[moves] = rank[inverse]
    return comp


def shortest_trees(graph, sources) -> dict[int, Tree]:
    """Return {source: (distance, predecessor)} for every flat source cell: the shortest paths
    from it to every cell. Unreached cells have distance inf and predecessor -1; the source is its
    own predecessor."""
    from scipy.sparse.csgraph import dijkstra

    srcs = sorted({int(s) for s in sources})
    if not srcs:
        return {}
    dist, pred = dijkstra(graph, directed=True, indices=srcs, return_predecessors=True)
    pred = pred.astype(np.int64)
    pred[pred < 0] = -1
    out = {}
    for k, s in enumerate(srcs):
        pred[k, s] = s
        out[s] = (dist[k], pred[k])
    return out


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
