"""Navigation grid and travel distances (DESIGN.md §4).

An occupancy grid of square cells (0.25 m by default) over the house's floor polygons:

* a cell is *inside* a room when its centre lies in that room's floor polygon; cells outside every
  polygon are blocked;
* every receptacle footprint (``Box.footprint()`` of a level-2 node) blocks the cells it overlaps,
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
= ``cell * sqrt 2``), computed once for all pairs of places by a Dijkstra from each standing cell.
Two places with no connecting path are ``math.inf`` apart, and :meth:`NavMap.path` between them is
an empty list.
"""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Mapping

import numpy as np

from epog_cli.scene.model import Scene

PARKING = "ParkingArea"
_EPS = 1e-9
_DOOR_TOL = 0.02  # metres: a wall crossing this close to a door segment is inside the hole

Cell = tuple[int, int]
Point = tuple[float, float]


# ---- the map --------------------------------------------------------------------------------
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
    _adj: tuple = field(default=(), repr=False)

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
        cells = _trace(self._pred[ca], cb, self.shape[1])
        return [self.center(rc) for rc in cells]

    def moves(self, rc: Cell) -> tuple[tuple[Cell, float], ...]:
        """Return the allowed one-step moves from cell ``rc``: (neighbour cell, step length in m)."""
        cols = self.shape[1]
        return tuple((divmod(j, cols), w) for j, w in self._adj[rc[0] * cols + rc[1]])

    def table(self) -> dict[tuple[str, str], float]:
        """Return a fresh dict of the distance for every ordered pair of places (a, a) included."""
        return dict(self._table)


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
    return _navmap_on(scene, *_build_grid(scene, cell))


def _navmap_on(scene: Scene, rooms, recs, foot_cells, grid: "_Grid") -> NavMap:
    """Return the NavMap on a built grid: standing cells, then a Dijkstra per standing cell."""
    cell = grid.cell
    origin, shape, free, room_grid, adj = grid.origin, grid.shape, grid.free, grid.room_grid, grid.adj
    room_ids = [n.id for n in rooms]
    cells, approach, notes, trees = _standing_cells(scene, grid, rooms, recs, foot_cells)
    places = tuple([n.id for n in rooms] + [n.id for n in recs])
    for p in places:
        if cells[p] not in trees:
            trees[cells[p]] = _dijkstra(adj, _flat(cells[p], shape))
    table = _table(places, cells, trees, shape)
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
        _adj=tuple(tuple(a) for a in adj),
    )


# ---- grid geometry ----------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class _Grid:
    cell: float
    origin: Point
    shape: tuple[int, int]
    free: np.ndarray
    room_grid: np.ndarray
    adj: list[list[tuple[int, float]]]
    comp: np.ndarray  # component label per flat cell, -1 for blocked cells


def _build_grid(scene: Scene, cell: float):
    """Return (rooms, receptacles, footprint cells by id, :class:`_Grid`) of ``scene``."""
    if not cell > 0:
        raise ValueError(f"cell size must be positive, got {cell!r}")
    rooms = [n for n in scene.rooms() if n.polygon]
    if not rooms:
        raise ValueError(f"scene {scene.id!r} has no room with a floor polygon")
    origin, shape = _grid_frame([n.polygon for n in rooms], cell)
    room_grid = _room_grid([n.polygon for n in rooms], origin, shape, cell)
    recs = scene.receptacles()
    free = room_grid >= 0
    foot_cells: dict[str, list[Cell]] = {}
    for rec in recs:
        foot_cells[rec.id] = _footprint_cells(rec.box, origin, shape, cell)
        if rec.category != PARKING:
            for r, c in foot_cells[rec.id]:
                free[r, c] = False
    adj = _adjacency(free, room_grid, origin, cell, scene.walls, scene.doors, [n.id for n in rooms])
    return rooms, recs, foot_cells, _Grid(cell, origin, shape, free, room_grid, adj, _components(adj))


def _grid_frame(polygons: list, cell: float) -> tuple[Point, tuple[int, int]]:
    """Return (origin, (rows, cols)) of a grid covering every polygon."""
    pts = np.array([p for poly in polygons for p in poly], dtype=float)
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    cols = max(1, int(math.ceil((hi[0] - lo[0]) / cell - 1e-9)))
    rows = max(1, int(math.ceil((hi[1] - lo[1]) / cell - 1e-9)))
    return (float(lo[0]), float(lo[1])), (rows, cols)


def _centers(origin: Point, shape: tuple[int, int], cell: float) -> tuple[np.ndarray, np.ndarray]:
    """Return the x and y of every cell centre, each of shape ``shape``."""
    rows, cols = shape
    xs = origin[0] + (np.arange(cols) + 0.5) * cell
    ys = origin[1] + (np.arange(rows) + 0.5) * cell
    return np.meshgrid(xs, ys)


def _points_in_polygon(x: np.ndarray, y: np.ndarray, poly) -> np.ndarray:
    """Return a bool array: which points (x, y) lie inside ``poly`` (even-odd ray casting)."""
    inside = np.zeros(x.shape, dtype=bool)
    n = len(poly)
    for i in range(n):
        (x0, y0), (x1, y1) = poly[i], poly[(i + 1) % n]
        if y0 == y1:
            continue
        straddle = (y0 > y) != (y1 > y)
        xcross = x0 + (y - y0) * (x1 - x0) / (y1 - y0)
        inside ^= straddle & (x < xcross)
    return inside


def _room_grid(polygons: list, origin: Point, shape: tuple[int, int], cell: float) -> np.ndarray:
    """Return the room index of every cell (first room whose polygon holds its centre), else -1."""
    x, y = _centers(origin, shape, cell)
    grid = np.full(shape, -1, dtype=np.int32)
    for i, poly in enumerate(polygons):
        grid[(grid < 0) & _points_in_polygon(x, y, poly)] = i
    return grid


def _polygon_centroid(poly) -> Point:
    """Return the area centroid of a simple polygon (vertex mean if it is degenerate)."""
    p = np.asarray(poly, dtype=float)
    q = np.roll(p, -1, axis=0)
    cross = p[:, 0] * q[:, 1] - q[:, 0] * p[:, 1]
    area = cross.sum() / 2
    if abs(area) < 1e-12:
        m = p.mean(axis=0)
        return (float(m[0]), float(m[1]))
    cx = ((p[:, 0] + q[:, 0]) * cross).sum() / (6 * area)
    cy = ((p[:, 1] + q[:, 1]) * cross).sum() / (6 * area)
    return (float(cx), float(cy))


def _footprint_cells(box, origin: Point, shape: tuple[int, int], cell: float) -> list[Cell]:
    """Return the grid cells a box footprint overlaps (at least the cell of its centre, if any)."""
    if box is None:
        return []
    rows, cols = shape
    xmin, ymin, xmax, ymax = box.footprint()
    c0 = max(0, int(math.floor((xmin - origin[0]) / cell + 1e-9)))
    c1 = min(cols - 1, int(math.ceil((xmax - origin[0]) / cell - 1e-9)) - 1)
    r0 = max(0, int(math.floor((ymin - origin[1]) / cell + 1e-9)))
    r1 = min(rows - 1, int(math.ceil((ymax - origin[1]) / cell - 1e-9)) - 1)
    out = [(r, c) for r in range(r0, r1 + 1) for c in range(c0, c1 + 1)]
    if not out:
        r = int(math.floor((box.center[1] - origin[1]) / cell))
        c = int(math.floor((box.center[0] - origin[0]) / cell))
        if 0 <= r < rows and 0 <= c < cols:
            out = [(r, c)]
    return out


# ---- moves ----------------------------------------------------------------------------------
def _cross_params(p, q, a, b) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Return (t, u, ok): p + t(q-p) = a + u(b-a) for segment pairs (N×M); ok where not parallel."""
    d = (q - p)[:, None, :]
    e = (b - a)[None, :, :]
    w = a[None, :, :] - p[:, None, :]
    den = d[..., 0] * e[..., 1] - d[..., 1] * e[..., 0]
    ok = np.abs(den) > _EPS
    den = np.where(ok, den, 1.0)
    t = (w[..., 0] * e[..., 1] - w[..., 1] * e[..., 0]) / den
    u = (w[..., 0] * d[..., 1] - w[..., 1] * d[..., 0]) / den
    return t, u, ok


def _in_hole(pts: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Return which points (N×2) lie on some door segment a→b (M×2 each), N.

    On = projecting within the segment's ends, and at most ``_DOOR_TOL`` from its line (doors are
    placed on walls with rounding; their length is never stretched).
    """
    ab = (b - a)[None, :, :]
    ap = pts[:, None, :] - a[None, :, :]
    ll = np.maximum((ab**2).sum(-1), _EPS)
    s = (ap * ab).sum(-1) / ll
    off = np.abs(ap[..., 0] * ab[..., 1] - ap[..., 1] * ab[..., 0]) / np.sqrt(ll)
    return ((s >= -1e-9) & (s <= 1 + 1e-9) & (off <= _DOOR_TOL)).any(axis=1)


def _door_arrays(doors) -> tuple[np.ndarray, np.ndarray]:
    dp = np.array([d.p0 for d in doors], dtype=float).reshape(-1, 2)
    dq = np.array([d.p1 for d in doors], dtype=float).reshape(-1, 2)
    return dp, dq


def _wall_blocked(p: np.ndarray, q: np.ndarray, walls, doors) -> np.ndarray:
    """Return which segments p→q (N×2 each) cross a wall segment away from every door hole.

    Touching a wall at either end of p→q does not count as crossing it.
    """
    hit_any = np.zeros(len(p), dtype=bool)
    if not walls or not len(p):
        return hit_any
    wa = np.array([w.p0 for w in walls], dtype=float)
    wb = np.array([w.p1 for w in walls], dtype=float)
    t, u, par = _cross_params(p, q, wa, wb)
    hit = par & (t > _EPS) & (t < 1 - _EPS) & (u >= -_EPS) & (u <= 1 + _EPS)
    if hit.any() and len(doors):
        dp, dq = _door_arrays(doors)
        ii, jj = np.nonzero(hit)
        x = p[ii] + t[ii, jj, None] * (q[ii] - p[ii])
        in_hole = _in_hole(x, dp, dq)
        hit[ii[in_hole], jj[in_hole]] = False
    return hit.any(axis=1)


def _allowed_moves(p, q, ra, rb, walls, doors, room_ids) -> np.ndarray:
    """Return which orthogonal moves p→q (N×2 each, rooms ra/rb) respect walls and doors."""
    n = len(p)
    ok = ~_wall_blocked(p, q, walls, doors)
    dp, dq = _door_arrays(doors)
    diff = ra != rb
    if diff.any():
        through = np.zeros(n, dtype=bool)
        if len(doors):
            idx = {r: i for i, r in enumerate(room_ids)}
            d0 = np.array([idx.get(d.room0, -2) for d in doors])
            d1 = np.array([idx.get(d.room1, -2) for d in doors])
            sel = np.nonzero(diff)[0]
            t, u, par = _cross_params(p[sel], q[sel], dp, dq)
            lim = _DOOR_TOL / max(float(np.linalg.norm(q[0] - p[0])), _EPS)
            cross = par & (t >= -lim) & (t <= 1 + lim)
            cross &= (u >= -1e-9) & (u <= 1 + 1e-9)
            a, b = ra[sel][:, None], rb[sel][:, None]
            joins = ((a == d0) & (b == d1)) | ((a == d1) & (b == d0))
            through[sel] = (cross & joins).any(axis=1)
        ok &= ~diff | through
    return ok


def _orth_masks(free, room_grid, origin, cell, walls, doors, room_ids) -> dict[Cell, np.ndarray]:
    """Return the allowed-move masks for the east (0, 1) and north (1, 0) steps."""
    x, y = _centers(origin, free.shape, cell)
    out = {}
    for dr, dc in ((0, 1), (1, 0)):
        rows, cols = free.shape[0] - dr, free.shape[1] - dc
        a = (slice(0, rows), slice(0, cols))
        b = (slice(dr, dr + rows), slice(dc, dc + cols))
        mask = free[a] & free[b]
        ii = np.nonzero(mask)
        p = np.stack([x[a][ii], y[a][ii]], axis=1)
        q = np.stack([x[b][ii], y[b][ii]], axis=1)
        mask[ii] = _allowed_moves(p, q, room_grid[a][ii], room_grid[b][ii], walls, doors, room_ids)
        out[(dr, dc)] = mask
    return out


def _adjacency(free, room_grid, origin, cell, walls, doors, room_ids) -> list[list[tuple[int, float]]]:
    """Return, per flat cell index, the list of (neighbour index, step length in metres)."""
    rows, cols = free.shape
    east, north = (m for m in _orth_masks(free, room_grid, origin, cell, walls, doors, room_ids).values())
    adj: list[list[tuple[int, float]]] = [[] for _ in range(rows * cols)]
    diag = cell * math.sqrt(2)

    def link(i: int, j: int, w: float) -> None:
        adj[i].append((j, w))
        adj[j].append((i, w))

    for r, c in zip(*np.nonzero(east)):
        link(r * cols + c, r * cols + c + 1, cell)
    for r, c in zip(*np.nonzero(north)):
        link(r * cols + c, (r + 1) * cols + c, cell)
    # A diagonal step needs both L-shaped routes around it, i.e. all four sides of its 2x2 square.
    square = east[:-1, :] & east[1:, :] & north[:, :-1] & north[:, 1:]
    for r, c in zip(*np.nonzero(square)):
        link(r * cols + c, (r + 1) * cols + c + 1, diag)  # north-east
        link(r * cols + c + 1, (r + 1) * cols + c, diag)  # north-west
    for lst in adj:
        lst.sort()
    return adj


# ---- graph search ---------------------------------------------------------------------------
def _flat(rc: Cell, shape: tuple[int, int]) -> int:
    return rc[0] * shape[1] + rc[1]


def _components(adj: list[list[tuple[int, float]]]) -> np.ndarray:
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


def _dijkstra(adj: list[list[tuple[int, float]]], src: int) -> tuple[np.ndarray, np.ndarray]:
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


def _trace(pred: np.ndarray, target: Cell, cols: int) -> list[Cell]:
    """Return the cells from the tree's source to ``target`` along the predecessor array."""
    i = target[0] * cols + target[1]
    out = [i]
    while pred[i] != i:
        i = int(pred[i])
        out.append(i)
    return [divmod(k, cols) for k in reversed(out)]


def _table(places, cells, trees, shape) -> dict[tuple[str, str], float]:
    """Return the distance of every ordered pair, both orders read from the smaller id's tree."""
    table: dict[tuple[str, str], float] = {}
    for a in places:
        dist = trees[cells[a]][0]
        for b in places:
            if a <= b:
                table[(a, b)] = table[(b, a)] = float(dist[_flat(cells[b], shape)])
    return table


# ---- standing cells ---------------------------------------------------------------------------
def _nearest(cands: list[Cell], key) -> Cell:
    """Return the candidate with the smallest (key, row, col)."""
    return min(cands, key=lambda rc: (key(rc), rc))


def _room_standing(grid: _Grid, index: int, polygon) -> Cell:
    """Return a room's standing cell: the free cell nearest its centroid, preferring connected ones."""
    cols = grid.shape[1]
    cand = [(int(r), int(c)) for r, c in zip(*np.nonzero(grid.free & (grid.room_grid == index)))]
    if not cand:
        return _cell_at(grid, _polygon_centroid(polygon))
    labels = np.array([grid.comp[r * cols + c] for r, c in cand])
    sizes = np.bincount(grid.comp[grid.comp >= 0]) if (grid.comp >= 0).any() else np.zeros(1)
    main = int(np.argmax(sizes))
    pool = [rc for rc, lab in zip(cand, labels) if lab == main]
    if not pool:  # the room is cut off from the house: use its own largest region
        own = labels[labels >= 0]
        best = int(np.bincount(own).argmax()) if len(own) else -1
        pool = [rc for rc, lab in zip(cand, labels) if lab == best] or cand
    cx, cy = _polygon_centroid(polygon)
    return _nearest(pool, lambda rc: _sq(_center(grid, rc), (cx, cy)))


def _center(grid: _Grid, rc: Cell) -> Point:
    """Return the world (x, y) of cell ``rc``'s centre."""
    return (grid.origin[0] + (rc[1] + 0.5) * grid.cell, grid.origin[1] + (rc[0] + 0.5) * grid.cell)


def _cell_at(grid: _Grid, pt: Point) -> Cell:
    """Return the grid cell holding world point ``pt`` (clamped to the grid)."""
    r = int(math.floor((pt[1] - grid.origin[1]) / grid.cell))
    c = int(math.floor((pt[0] - grid.origin[0]) / grid.cell))
    return (min(max(r, 0), grid.shape[0] - 1), min(max(c, 0), grid.shape[1] - 1))


def _sq(a: Point, b: Point) -> float:
    return (a[0] - b[0]) ** 2 + (a[1] - b[1]) ** 2


def _rect_dist(pt: Point, box) -> float:
    """Return the distance from ``pt`` to a box footprint (0 inside)."""
    if box is None:
        return 0.0
    xmin, ymin, xmax, ymax = box.footprint()
    dx = max(xmin - pt[0], 0.0, pt[0] - xmax)
    dy = max(ymin - pt[1], 0.0, pt[1] - ymax)
    return math.hypot(dx, dy)


def _reachable_in_room(grid: _Grid, index: int, anchor: Cell) -> list[Cell]:
    """Return the free cells of room ``index`` connected to ``anchor``."""
    lab = grid.comp[_flat(anchor, grid.shape)]
    if lab < 0:
        return []
    mask = grid.free & (grid.room_grid == index) & (grid.comp.reshape(grid.shape) == lab)
    return [(int(r), int(c)) for r, c in zip(*np.nonzero(mask))]


def _approach(grid: _Grid, foot: list[Cell], index: int, reach: set[Cell] | None) -> list[Cell]:
    """Return the sorted free cells 8-adjacent to ``foot`` in room ``index`` (and in ``reach``)."""
    rows, cols = grid.shape
    fs = set(foot)
    out = set()
    for r, c in foot:
        for dr in (-1, 0, 1):
            for dc in (-1, 0, 1):
                rc = (r + dr, c + dc)
                if rc in fs or not (0 <= rc[0] < rows and 0 <= rc[1] < cols):
                    continue
                if grid.free[rc] and grid.room_grid[rc] == index and (reach is None or rc in reach):
                    out.add(rc)
    return sorted(out)


def _standing_cells(scene: Scene, grid: _Grid, rooms, recs, foot_cells):
    """Return (cells, approach cells, notes, Dijkstra trees by cell) for every place."""
    shape = grid.shape
    index = {n.id: i for i, n in enumerate(rooms)}
    cells: dict[str, Cell] = {}
    approach: dict[str, tuple[Cell, ...]] = {}
    notes: list[str] = []
    trees: dict[Cell, tuple[np.ndarray, np.ndarray]] = {}
    reach: dict[str, list[Cell]] = {}
    for n in rooms:
        rc = _room_standing(grid, index[n.id], n.polygon)
        cells[n.id], approach[n.id] = rc, (rc,)
        reach[n.id] = _reachable_in_room(grid, index[n.id], rc)
        if not grid.free[rc]:
            notes.append(f"room {n.id} has no free cell: it is unreachable")
    for rec in recs:
        room = _room_of_receptacle(scene, grid, rec, index)
        if room is None:
            rc = _cell_at(grid, (rec.box.center[0], rec.box.center[1])) if rec.box else (0, 0)
            cells[rec.id], approach[rec.id] = rc, (rc,)
            notes.append(f"receptacle {rec.id} lies in no room: it is unreachable")
            continue
        home = cells[room]
        if home not in trees:
            trees[home] = _dijkstra(grid.adj, _flat(home, shape))
        rc, pts, note = _receptacle_standing(scene, grid, rec, foot_cells[rec.id], index[room],
                                             reach[room], trees[home][0])
        cells[rec.id], approach[rec.id] = rc, pts
        if note:
            notes.append(note)
    return cells, approach, notes, trees


def _receptacle_standing(scene, grid: _Grid, rec, foot, index, reach, home_dist):
    """Return (standing cell, approach cells, note or "") of one receptacle.

    In order: the reachable approach cell nearest the room's standing cell by walking; for a
    ParkingArea, the reachable cell nearest its centre; else the reachable cell of the room nearest
    the footprint whose straight reach to it crosses no wall; else an unreachable free adjacent
    cell; else the room's nearest free cell.
    """
    shape = grid.shape
    target = (rec.box.center[0], rec.box.center[1]) if rec.box else None
    if rec.category == PARKING and reach and target is not None:
        rc = _nearest(reach, lambda p: _sq(_center(grid, p), target))
        return rc, (rc,), ""
    adjacent = _approach(grid, foot, index, None)
    reach_set = set(reach)
    pts = [p for p in adjacent if p in reach_set]
    if pts:
        return _nearest(pts, lambda p: home_dist[_flat(p, shape)]), tuple(pts), ""
    if rec.box is not None and reach:
        pool = _clear_of_walls(scene, grid, reach, rec.box)
        if pool:
            def key(p: Cell) -> tuple[float, float]:
                c = _center(grid, p)
                return (_rect_dist(c, rec.box), _sq(c, target))

            rc = _nearest(pool, key)
            return rc, (rc,), f"receptacle {rec.id} has no reachable free adjacent cell: it stands at cell {rc}"
    if adjacent:
        note = f"receptacle {rec.id} is cut off from its room: it is unreachable"
        return adjacent[0], tuple(adjacent), note
    free = [(int(r), int(c)) for r, c in zip(*np.nonzero(grid.free & (grid.room_grid == index)))]
    if not free:
        rc = _cell_at(grid, target or grid.origin)
        return rc, (rc,), f"receptacle {rec.id} has no free cell in its room: it is unreachable"
    rc = _nearest(free, lambda p: _rect_dist(_center(grid, p), rec.box))
    return rc, (rc,), f"receptacle {rec.id} can be reached from no connected cell: it stands at cell {rc}"


def _clear_of_walls(scene: Scene, grid: _Grid, cells: list[Cell], box) -> list[Cell]:
    """Return the cells from whose centre the nearest point of ``box``'s footprint is not behind a wall."""
    cand = np.array([_center(grid, p) for p in cells])
    xmin, ymin, xmax, ymax = box.footprint()
    near = np.stack([np.clip(cand[:, 0], xmin, xmax), np.clip(cand[:, 1], ymin, ymax)], axis=1)
    clear = ~_wall_blocked(cand, near, scene.walls, scene.doors)
    return [p for p, ok in zip(cells, clear) if ok]


def _room_of_receptacle(scene: Scene, grid: _Grid, rec, index: dict[str, int]) -> str | None:
    """Return the room a receptacle is reached from: its scene room, else the room under its centre."""
    room = scene.room_of(rec.id)
    if room in index:
        return room
    if rec.box is None:
        return None
    i = int(grid.room_grid[_cell_at(grid, (rec.box.center[0], rec.box.center[1]))])
    return None if i < 0 else [k for k, v in index.items() if v == i][0]
