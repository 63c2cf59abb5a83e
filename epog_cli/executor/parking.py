"""Parking places (paper Fig. 5: "you may temporarily place objects in a designated parking area").

One per room: a receptacle node of category ``ParkingArea`` — a 1 cm floor mat on free floor
near the room's standing point, that supports anything. Being flat, it does not block navigation
(the navigation grid skips ParkingArea footprints too), and ``navigation.place_of`` maps it to its
room, so the robot acts on it from the room's standing point.

The mat is the largest square of ``ExecutorConfig.parking_sizes_m`` whose grid cells are all free
and in the room, that keeps clear of the robot's own footprint at the standing point and lies
within reach; among those, the one nearest the standing point (ties: row, then column).
"""

from __future__ import annotations

import math
import weakref

import numpy as np

from epog_cli.executor.config import ExecutorConfig
from epog_cli.scene.model import Box, Node, Scene
from epog_cli.vocabulary import PARKING_CATEGORY as PARKING

MAT_HEIGHT = 0.01
# {NavMap: {(room, settings the box depends on): Box}}: every world of a scene (its episodes, the
# obstacle search's probes) shares its navigation map, and the mats depend on nothing else
_BOXES: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()


def parking_id(room: str) -> str:
    """Return the parking node id of ``room`` (``room|4`` → ``ParkingArea|4``)."""
    return f"{PARKING}|{room.split('|', 1)[1]}" if "|" in room else f"{PARKING}|{room}"


def _cells_free(nav, ri: int, cx: float, cy: float, half: float, sums=None) -> bool:
    """Return whether every grid cell under the square of half-side ``half`` centred at (cx, cy)
    is free and in room index ``ri``; ``sums`` (:func:`_free_sums` of ``ri``) answers by four
    look-ups instead of scanning the block."""
    c0 = int(math.floor((cx - half - nav.origin[0]) / nav.cell + 1e-9))
    c1 = int(math.ceil((cx + half - nav.origin[0]) / nav.cell - 1e-9)) - 1
    r0 = int(math.floor((cy - half - nav.origin[1]) / nav.cell + 1e-9))
    r1 = int(math.ceil((cy + half - nav.origin[1]) / nav.cell - 1e-9)) - 1
    rows, cols = nav.shape
    if r0 < 0 or c0 < 0 or r1 >= rows or c1 >= cols:
        return False
    if sums is not None:
        if r1 < r0 or c1 < c0:  # no cell under it (as an empty block's all() says)
            return True
        inside = sums[r1 + 1, c1 + 1] - sums[r0, c1 + 1] - sums[r1 + 1, c0] + sums[r0, c0]
        return bool(inside == (r1 - r0 + 1) * (c1 - c0 + 1))
    block = nav.free[r0:r1 + 1, c0:c1 + 1]
    rooms = nav.room_grid[r0:r1 + 1, c0:c1 + 1]
    return bool(block.all() and (rooms == ri).all())


def _free_sums(nav, ri: int) -> np.ndarray:
    """Return the 2-D prefix sums (a leading row and column of zeros) of the cells that are free
    and in room index ``ri``: any block's count of such cells in four look-ups."""
    ok = (nav.free & (nav.room_grid == ri)).astype(np.int64)
    out = np.zeros((ok.shape[0] + 1, ok.shape[1] + 1), dtype=np.int64)
    out[1:, 1:] = ok.cumsum(axis=0).cumsum(axis=1)
    return out


def _near_cells(nav, ri: int, point, radius: float) -> list[tuple[int, int]]:
    """Return the free cells of room index ``ri`` whose centres lie within ``radius`` (plus a µm,
    so that no cell the exact test keeps is missed) of ``point``, row by row, column by column."""
    rr, cc = np.nonzero((nav.room_grid == ri) & nav.free)
    xs = nav.origin[0] + (cc + 0.5) * nav.cell
    ys = nav.origin[1] + (rr + 0.5) * nav.cell
    keep = np.hypot(xs - point[0], ys - point[1]) <= radius + 1e-6
    return [(int(r), int(c)) for r, c in zip(rr[keep], cc[keep])]


def parking_box(nav, room: str, cfg: ExecutorConfig) -> Box:
    """Return the floor-mat box of ``room``'s parking place (see the module doc); computed once
    per navigation map, room and the settings it depends on."""
    key = (room, tuple(cfg.parking_sizes_m), cfg.robot_radius_m, cfg.reach_m)
    try:
        memo = _BOXES.setdefault(nav, {})
    except TypeError:  # a map that cannot be weakly referenced: no memo
        return _parking_box(nav, room, cfg)
    if key not in memo:
        memo[key] = _parking_box(nav, room, cfg)
    return memo[key]


def _parking_box(nav, room: str, cfg: ExecutorConfig) -> Box:
    ri = list(nav.rooms).index(room)
    sx, sy = nav.point(room)
    sums = _free_sums(nav, ri)
    near = _near_cells(nav, ri, (sx, sy), cfg.reach_m - 0.1)  # the same for every mat size
    for size in cfg.parking_sizes_m:
        half = size / 2
        best = None
        for r, c in near:
            cx, cy = nav.center((r, c))
            gap = max(abs(cx - sx) - half, abs(cy - sy) - half)  # Chebyshev gap mat → point
            d = math.hypot(cx - sx, cy - sy)
            if gap < cfg.robot_radius_m + 0.05 or d > cfg.reach_m - 0.1:
                continue
            if not _cells_free(nav, ri, cx, cy, half, sums):
                continue
            key = (round(d, 9), r, c)
            if best is None or key < best[0]:
                best = (key, cx, cy)
        if best is not None:
            return Box((best[1], best[2], MAT_HEIGHT / 2), (size, size, MAT_HEIGHT))
    # No free square near the standing point: a small mat beside it (still flat, still reachable).
    off = cfg.robot_radius_m + 0.3
    return Box((sx + off, sy, MAT_HEIGHT / 2), (0.4, 0.4, MAT_HEIGHT))


def add_parking(scene: Scene, nav, cfg: ExecutorConfig) -> dict[str, str]:
    """Add one ParkingArea receptacle per room of ``scene`` (in place); return {room: parking id}."""
    out = {}
    for room in scene.rooms():
        if room.id not in nav.rooms:
            continue
        pid = parking_id(room.id)
        if pid in scene:
            out[room.id] = pid
            continue
        sib = [c for c in scene.children(room.id) if scene.node(c).kind == "receptacle"]
        rel = scene.relation(sib[0]) if sib else "on"
        scene.add(Node(id=pid, category=PARKING, kind="receptacle", level=2, room=room.id,
                       box=parking_box(nav, room.id, cfg), supports=True), parent=room.id, relation=rel)
        out[room.id] = pid
    return out
