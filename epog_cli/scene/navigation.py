"""Navigation grid and travel distances (DESIGN.md §4).

An occupancy grid of square cells (0.25 m by default) over the house's floor polygons:

* a cell is *inside* a room when its centre lies in that room's floor polygon; cells outside every
  polygon are blocked;
* every receptacle footprint (``Box.footprint()`` of a level-2 node, or the union of its ``parts``:
  the arms of an L/U counter, a turned chair) blocks the cells it overlaps,
  except receptacles of category ``"ParkingArea"`` (floor areas added by the executor);
* a move between two cells of *different* rooms is allowed only when the segment between their
  centres crosses a door hole joining those two rooms (``scene.doors`` p0/p1); any move whose segment
  crosses a wall segment (``scene.walls``) away from a door hole is blocked (the ProcTHOR importer
  turns open passages, ProcTHOR's ``empty`` walls, into door-like ``opening|...`` doors);
* moves are 8-connected; a diagonal move is allowed only when both orthogonal two-step routes around
  it are allowed, so it never cuts a blocked corner or a wall end.

Every *place* (each room and each receptacle) has exactly one standing cell, so travel distances
form a metric:

* a room stands at the free cell nearest its polygon centroid, preferring cells connected to the
  house's largest free region;
* a receptacle stands at one of its *approach cells* (free cells 8-adjacent to the cells its
  footprint covers, in its room, connected to the room's standing cell): the one with the shortest
  walk from the room's standing cell (ties: lowest row, then column). A receptacle with no such cell
  (boxed in by walls and other furniture) stands at the reachable free cell of its room nearest its
  footprint from which the footprint is not behind a wall; failing that, it is unreachable
  (distance inf). Every such fallback is recorded in :attr:`NavMap.notes`;
* a ParkingArea stands at the reachable free cell of its room nearest its footprint centre.

Distances are shortest 8-connected grid paths in metres (orthogonal step = ``cell``, diagonal step
= ``cell * sqrt 2``), computed once for all pairs of places by a Dijkstra from each standing cell (scipy's csgraph).
Two places with no connecting path are ``math.inf`` apart, and :meth:`NavMap.path` between them is
an empty list.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any, Mapping

import numpy as np

from epog_cli.scene.model import Scene
from epog_cli.scene.nav_grid import PARKING, Grid, build_grid
from epog_cli.scene.nav_paths import distance_table, flat, shortest_trees, trace
from epog_cli.scene.nav_standing import standing_cells

Cell = tuple[int, int]
Point = tuple[float, float]


# ---- the map --------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class MoveGraph:
    """A move graph as compressed sparse rows, the arrays scipy's CSR matrix holds: the moves of
    flat cell i are ``indices[indptr[i]:indptr[i + 1]]`` with lengths ``data[...]`` (metres)."""

    indptr: np.ndarray
    indices: np.ndarray
    data: np.ndarray
    shape: tuple[int, int]



@dataclass(frozen=True, eq=False)
class NavMap:
    """The occupancy grid of one scene, its places' standing cells and the all-pairs distances.

    Cell (r, c) covers x in [ox + c*cell, ox + (c+1)*cell) and y in [oy + r*cell, oy + (r+1)*cell)
    where ``origin = (ox, oy)``; rows run along y (north), columns along x (east). ``free`` and
    ``room_grid`` (index into ``rooms``, -1 outside every room) are read-only arrays.

    ``places`` lists the rooms (id order) then the receptacles (id order, ParkingAreas included);
    ``rooms`` the room ids in grid-index order; ``notes`` one sentence per place that needed a
    fallback standing cell (boxed-in or unreachable receptacles, rooms without a free cell).
    Build it with :func:`build_navmap`.
    """

    cell: float
    origin: tuple[float, float]
    shape: tuple[int, int]
    free: np.ndarray
    room_grid: np.ndarray
    places: tuple[str, ...]
    rooms: tuple[str, ...] = ()
    notes: tuple[str, ...] = ()
    _cells: Mapping[str, Cell] = field(default_factory=dict, repr=False)
    _approach: Mapping[str, tuple[Cell, ...]] = field(default_factory=dict, repr=False)
    _table: Mapping[tuple[str, str], float] = field(default_factory=dict, repr=False)
    _pred: Mapping[Cell, np.ndarray] = field(default_factory=dict, repr=False)
    _graph: Any = field(default=None, repr=False)

    def _check(self, place: str) -> Cell:
        try:
            return self._cells[place]
        except KeyError:
            raise KeyError(
                f"unknown place {place!r}: places are room and receptacle ids; "
                "use place_of(scene, node_id) to map a node to its place"
            ) from None

    def cell_of(self, place: str) -> Cell:
        """Return the (row, col) of the place's standing cell."""
        return self._check(place)

    def center(self, rc: Cell) -> Point:
        """Return the world (x, y) of the centre of cell ``rc``."""
        r, c = rc
        return (self.origin[0] + (c + 0.5) * self.cell, self.origin[1] + (r + 0.5) * self.cell)

    def point(self, place: str) -> Point:
        """Return the world (x, y) of the place's standing cell centre."""
        return self.center(self._check(place))

    def approach_cells(self, receptacle: str) -> tuple[Cell, ...]:
        """Return the receptacle's approach cells (sorted); the standing cell is one of them.

        For a room this is its standing cell alone; for a boxed-in receptacle, its fallback cell.
        """
        self._check(receptacle)
        return self._approach[receptacle]

    def distance(self, a: str, b: str) -> float:
        """Return the walking distance in metres between places ``a`` and ``b`` (a table lookup).

        ``math.inf`` when no path joins them.
        """
        self._check(a)
        self._check(b)
        return self._table[(a, b)]

    def path(self, a: str, b: str) -> list[Point]:
        """Return the grid path from ``a`` to ``b`` as world points (cell centres).

        It starts at ``point(a)`` and ends at ``point(b)`` and its length equals ``distance(a, b)``;
        ``[point(a)]`` when both share a standing cell, ``[]`` when ``b`` is unreachable.
        """
        ca, cb = self._check(a), self._check(b)
        if math.isinf(self._table[(a, b)]):
            return []
        if b < a:
            return self.path(b, a)[::-1]
        cells = trace(self._pred[ca], cb, self.shape[1])
        return [self.center(rc) for rc in cells]

    def moves(self, rc: Cell) -> tuple[tuple[Cell, float], ...]:
        """Return the allowed one-step moves from cell ``rc``: (neighbour cell, step length in m)."""
        cols, g = self.shape[1], self._graph
        i = rc[0] * cols + rc[1]
        lo, hi = g.indptr[i], g.indptr[i + 1]
        return tuple((divmod(int(j), cols), float(w)) for j, w in zip(g.indices[lo:hi], g.data[lo:hi]))

    def table(self) -> dict[tuple[str, str], float]:
        """Return a fresh dict of the distance for every ordered pair of places (a, a) included."""
        return dict(self._table)


    def to_state(self) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """Return the map as (named arrays, JSON-ready metadata), from which :meth:`from_state`
        rebuilds an equal map (same cells, distances, paths and moves)."""
        places, g = list(self.places), self._graph
        sources = sorted(self._pred)
        n = self.shape[0] * self.shape[1]
        arrays = {
            "free": self.free, "room_grid": self.room_grid,
            "graph_indptr": g.indptr, "graph_indices": g.indices, "graph_data": g.data,
            "pred": (np.stack([self._pred[c] for c in sources]) if sources else np.zeros((0, n))).astype(np.int32),
            "table": np.array([[self._table[(a, b)] for b in places] for a in places], dtype=float).reshape(
                len(places), len(places)),
        }
        meta = {
            "cell": self.cell, "origin": list(self.origin), "shape": list(self.shape), "places": places,
            "rooms": list(self.rooms), "notes": list(self.notes), "sources": [list(c) for c in sources],
            "cells": {p: list(self._cells[p]) for p in places},
            "approach": {p: [list(c) for c in self._approach[p]] for p in places},
        }
        return arrays, meta

    @classmethod
    def from_state(cls, arrays: Mapping[str, np.ndarray], meta: Mapping[str, Any]) -> "NavMap":
        """Return the map :meth:`to_state` described (KeyError/ValueError when parts are missing).
        Its move graph is held as plain CSR arrays (:class:`MoveGraph`): a map loaded from the
        scene cache needs no scipy (whose import costs a process ~30 MiB)."""
        shape = (int(meta["shape"][0]), int(meta["shape"][1]))
        n = shape[0] * shape[1]
        places = tuple(meta["places"])
        graph = MoveGraph(np.asarray(arrays["graph_indptr"]), np.asarray(arrays["graph_indices"]),
                          np.asarray(arrays["graph_data"]), (n, n))
        if len(graph.indptr) != n + 1 or len(graph.indices) != len(graph.data):
            raise ValueError("navigation map state has a malformed move graph")
        table = arrays["table"]
        if table.shape != (len(places), len(places)) or arrays["pred"].shape != (len(meta["sources"]), n):
            raise ValueError("navigation map state does not match its places or grid")
        free, room_grid = np.array(arrays["free"], dtype=bool), np.array(arrays["room_grid"], dtype=np.int32)
        free.setflags(write=False)
        room_grid.setflags(write=False)
        return cls(
            cell=float(meta["cell"]), origin=(float(meta["origin"][0]), float(meta["origin"][1])), shape=shape,
            free=free, room_grid=room_grid, places=places, rooms=tuple(meta["rooms"]), notes=tuple(meta["notes"]),
            _cells=MappingProxyType({p: (int(r), int(c)) for p, (r, c) in meta["cells"].items()}),
            _approach=MappingProxyType({p: tuple((int(r), int(c)) for r, c in cs) for p, cs in meta["approach"].items()}),
            _table=MappingProxyType({(a, b): float(table[i, j]) for i, a in enumerate(places)
                                     for j, b in enumerate(places)}),
            _pred=MappingProxyType({(int(r), int(c)): arrays["pred"][k].astype(np.int64)
                                    for k, (r, c) in enumerate(meta["sources"])}),
            _graph=graph,
        )

# ---- public entry points --------------------------------------------------------------------
def place_of(scene: Scene, node_id: str) -> str:
    """Return the place where ``node_id`` is acted on.

    Its receptacle (``Scene.receptacle_of``) when it has one, except a ParkingArea, which maps to
    its room; otherwise its room (rooms map to themselves). ValueError for the house node.
    """
    rec = scene.receptacle_of(node_id)
    if rec is not None and scene.node(rec).category != PARKING:
        return rec
    room = scene.room_of(node_id)
    if room is None:
        raise ValueError(f"node {node_id!r} is not in any room, so it has no place")
    return room


def build_navmap(scene: Scene, cell: float = 0.25) -> NavMap:
    """Return the :class:`NavMap` of ``scene``: grid, standing cells and all-pairs distances."""
    return navmap_on_grid(scene, *build_grid(scene, cell))


def navmap_on_grid(scene: Scene, rooms, recs, foot_cells, grid: Grid) -> NavMap:
    """Return the NavMap on a built grid: standing cells, then a Dijkstra per standing cell."""
    cell = grid.cell
    origin, shape, free, room_grid = grid.origin, grid.shape, grid.free, grid.room_grid
    room_ids = [n.id for n in rooms]
    cells, approach, notes, trees = standing_cells(scene, grid, rooms, recs, foot_cells)
    places = tuple([n.id for n in rooms] + [n.id for n in recs])
    rest = shortest_trees(grid.graph, [flat(cells[p], shape) for p in places if cells[p] not in trees])
    trees.update({divmod(s, shape[1]): tree for s, tree in rest.items()})
    table = distance_table(places, cells, trees, shape)
    free.setflags(write=False)
    room_grid.setflags(write=False)
    return NavMap(
        cell=cell,
        origin=origin,
        shape=shape,
        free=free,
        room_grid=room_grid,
        places=places,
        rooms=tuple(room_ids),
        notes=tuple(notes),
        _cells=MappingProxyType(cells),
        _approach=MappingProxyType(approach),
        _table=MappingProxyType(table),
        _pred=MappingProxyType({rc: pred for rc, (_, pred) in trees.items()}),
        _graph=grid.graph,
    )
