"""The navigation grid's geometry (DESIGN.md §4): frame, cell centres, rooms and footprints.

:func:`build_grid` rasterises a scene's floor polygons into square cells, blocks the cells that
receptacle footprints overlap (ParkingAreas excepted; a node with ``parts`` blocks the cells its
parts overlap, so the floor inside a U-shaped counter stays free) and links the free cells by the moves
:mod:`.nav_moves` allows; :class:`Grid` holds the result. See :mod:`.navigation` for the rules.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from epog_cli.scene.model import Scene
from epog_cli.scene.nav_moves import adjacency, centers
from epog_cli.scene.nav_paths import components
from epog_cli.vocabulary import PARKING_CATEGORY as PARKING


Cell = tuple[int, int]
Point = tuple[float, float]


@dataclass(frozen=True, eq=False)
class Grid:
    """A scene's grid: frame, free and room arrays, move graph, component labels."""

    cell: float
    origin: Point
    shape: tuple[int, int]
    free: np.ndarray
    room_grid: np.ndarray
    graph: object  # the move graph (scipy.sparse CSR over flat cell indices, step lengths in m)
    comp: np.ndarray  # component label per flat cell, -1 for blocked cells


def build_grid(scene: Scene, cell: float):
    """Return (rooms, receptacles, footprint cells by id, :class:`Grid`) of ``scene``."""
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
        foot_cells[rec.id] = node_footprint_cells(rec, origin, shape, cell)
        if rec.category != PARKING:
            for r, c in foot_cells[rec.id]:
                free[r, c] = False
    graph = adjacency(free, room_grid, origin, cell, scene.walls, scene.doors, [n.id for n in rooms])
    return rooms, recs, foot_cells, Grid(cell, origin, shape, free, room_grid, graph, components(graph))


def _grid_frame(polygons: list, cell: float) -> tuple[Point, tuple[int, int]]:
    """Return (origin, (rows, cols)) of a grid covering every polygon."""
    pts = np.array([p for poly in polygons for p in poly], dtype=float)
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    cols = max(1, int(math.ceil((hi[0] - lo[0]) / cell - 1e-9)))
    rows = max(1, int(math.ceil((hi[1] - lo[1]) / cell - 1e-9)))
    return (float(lo[0]), float(lo[1])), (rows, cols)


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
    x, y = centers(origin, shape, cell)
    grid = np.full(shape, -1, dtype=np.int32)
    for i, poly in enumerate(polygons):
        grid[(grid < 0) & _points_in_polygon(x, y, poly)] = i
    return grid


def polygon_centroid(poly) -> Point:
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


def node_footprint_cells(node, origin: Point, shape: tuple[int, int], cell: float) -> list[Cell]:
    """Return the sorted cells a node's footprint overlaps: its box's, or for a node with
    ``parts`` (an L-shaped counter's arms, a chair turned 30°) the union of its parts' cells."""
    if not node.parts:
        return _footprint_cells(node.box, origin, shape, cell)
    out: set[Cell] = set()
    for part in node.parts:
        hull = _footprint_cells(part.hull(), origin, shape, cell)
        if abs(math.sin(math.radians(2 * part.yaw))) < 1e-9:  # a quarter turn: the hull is exact
            out.update(hull)
        else:
            out.update(rc for rc in hull if _square_meets_part(rc, part, origin, cell))
    return sorted(out)


def _square_meets_part(rc: Cell, part, origin: Point, cell: float) -> bool:
    """Return whether the interior of cell ``rc``'s square overlaps a turned part's footprint
    (separating axes: the square's two and the part's two)."""
    x0, y0 = origin[0] + rc[1] * cell, origin[1] + rc[0] * cell
    square = [(x0, y0), (x0 + cell, y0), (x0 + cell, y0 + cell), (x0, y0 + cell)]
    rect = part.corners()
    if max(p[0] for p in rect) <= x0 + 1e-9 or min(p[0] for p in rect) >= x0 + cell - 1e-9:
        return False
    if max(p[1] for p in rect) <= y0 + 1e-9 or min(p[1] for p in rect) >= y0 + cell - 1e-9:
        return False
    hx, hy = part.size[0] / 2, part.size[1] / 2
    us = [part.local(p) for p in square]
    return not (min(u for u, _ in us) >= hx - 1e-9 or max(u for u, _ in us) <= -hx + 1e-9
                or min(v for _, v in us) >= hy - 1e-9 or max(v for _, v in us) <= -hy + 1e-9)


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


