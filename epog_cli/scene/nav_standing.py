"""Standing cells of the navigation map's places (DESIGN.md §4): one cell per room and receptacle.

A room stands at the free cell nearest its centroid (preferring the house's largest free region); a
receptacle at its approach cell nearest the room's standing cell by walking, with the fallbacks
:func:`_receptacle_standing` lists; a ParkingArea at the reachable cell nearest its centre.
"""

from __future__ import annotations

import math

import numpy as np

from epog_cli.scene.model import Scene
from epog_cli.scene.nav_grid import PARKING, Cell, Grid, Point, polygon_centroid
from epog_cli.scene.nav_moves import wall_blocked
from epog_cli.scene.nav_paths import Tree, flat, shortest_trees


def _nearest(cands: list[Cell], key) -> Cell:
    """Return the candidate with the smallest (key, row, col)."""
    return min(cands, key=lambda rc: (key(rc), rc))


def _room_standing(grid: Grid, index: int, polygon) -> Cell:
    """Return a room's standing cell: the free cell nearest its centroid, preferring connected ones."""
    cols = grid.shape[1]
    cand = [(int(r), int(c)) for r, c in zip(*np.nonzero(grid.free & (grid.room_grid == index)))]
    if not cand:
        return _cell_at(grid, polygon_centroid(polygon))
    labels = np.array([grid.comp[r * cols + c] for r, c in cand])
    sizes = np.bincount(grid.comp[grid.comp >= 0]) if (grid.comp >= 0).any() else np.zeros(1)
    main = int(np.argmax(sizes))
    pool = [rc for rc, lab in zip(cand, labels) if lab == main]
    if not pool:  # the room is cut off from the house: use its own largest region
        own = labels[labels >= 0]
        best = int(np.bincount(own).argmax()) if len(own) else -1
        pool = [rc for rc, lab in zip(cand, labels) if lab == best] or cand
    cx, cy = polygon_centroid(polygon)
    return _nearest(pool, lambda rc: _sq(_center(grid, rc), (cx, cy)))


def _center(grid: Grid, rc: Cell) -> Point:
    """Return the world (x, y) of cell ``rc``'s centre."""
    return (grid.origin[0] + (rc[1] + 0.5) * grid.cell, grid.origin[1] + (rc[0] + 0.5) * grid.cell)


def _cell_at(grid: Grid, pt: Point) -> Cell:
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


def _reachable_in_room(grid: Grid, index: int, anchor: Cell) -> list[Cell]:
    """Return the free cells of room ``index`` connected to ``anchor``."""
    lab = grid.comp[flat(anchor, grid.shape)]
    if lab < 0:
        return []
    mask = grid.free & (grid.room_grid == index) & (grid.comp.reshape(grid.shape) == lab)
    return [(int(r), int(c)) for r, c in zip(*np.nonzero(mask))]


def _approach(grid: Grid, foot: list[Cell], index: int, reach: set[Cell] | None) -> list[Cell]:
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


def standing_cells(scene: Scene, grid: Grid, rooms, recs, foot_cells):
    """Return (cells, approach cells, notes, Dijkstra trees by cell) for every place."""
    shape = grid.shape
    index = {n.id: i for i, n in enumerate(rooms)}
    cells: dict[str, Cell] = {}
    approach: dict[str, tuple[Cell, ...]] = {}
    notes: list[str] = []
    reach: dict[str, list[Cell]] = {}
    for n in rooms:
        rc = _room_standing(grid, index[n.id], n.polygon)
        cells[n.id], approach[n.id] = rc, (rc,)
        reach[n.id] = _reachable_in_room(grid, index[n.id], rc)
        if not grid.free[rc]:
            notes.append(f"room {n.id} has no free cell: it is unreachable")
    homes = shortest_trees(grid.graph, [flat(cells[n.id], shape) for n in rooms])
    trees: dict[Cell, Tree] = {divmod(s, shape[1]): tree for s, tree in homes.items()}
    for rec in recs:
        room = _room_of_receptacle(scene, grid, rec, index)
        if room is None:
            rc = _cell_at(grid, (rec.box.center[0], rec.box.center[1])) if rec.box else (0, 0)
            cells[rec.id], approach[rec.id] = rc, (rc,)
            notes.append(f"receptacle {rec.id} lies in no room: it is unreachable")
            continue
        home = cells[room]
        rc, pts, note = _receptacle_standing(scene, grid, rec, foot_cells[rec.id], index[room],
                                             reach[room], trees[home][0])
        cells[rec.id], approach[rec.id] = rc, pts
        if note:
            notes.append(note)
    return cells, approach, notes, trees


def _receptacle_standing(scene, grid: Grid, rec, foot, index, reach, home_dist):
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
        return _nearest(pts, lambda p: home_dist[flat(p, shape)]), tuple(pts), ""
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


def _clear_of_walls(scene: Scene, grid: Grid, cells: list[Cell], box) -> list[Cell]:
    """Return the cells from whose centre the nearest point of ``box``'s footprint is not behind a wall."""
    cand = np.array([_center(grid, p) for p in cells])
    xmin, ymin, xmax, ymax = box.footprint()
    near = np.stack([np.clip(cand[:, 0], xmin, xmax), np.clip(cand[:, 1], ymin, ymax)], axis=1)
    clear = ~wall_blocked(cand, near, scene.walls, scene.doors)
    return [p for p, ok in zip(cells, clear) if ok]


def _room_of_receptacle(scene: Scene, grid: Grid, rec, index: dict[str, int]) -> str | None:
    """Return the room a receptacle is reached from: its scene room, else the room under its centre."""
    room = scene.room_of(rec.id)
    if room in index:
        return room
    if rec.box is None:
        return None
    i = int(grid.room_grid[_cell_at(grid, (rec.box.center[0], rec.box.center[1]))])
    return None if i < 0 else [k for k, v in index.items() if v == i][0]
