"""Walkability of a floor plan on a 0.25 m grid, for the house generator.

Rooms are axis-aligned rectangles on the grid; furniture footprints block every cell their box,
grown by a robot clearance, touches. A room is *walkable* when its free cells form one
4-connected region that reaches the inside of each of its doors and an approach cell next to every
footprint; a house is walkable when every room is and the doors join all rooms.

The grid of one room is a bitboard: cell (i, j) is bit ``j * stride + i`` of a Python int, with
one always-empty padding column (``stride = nx + 1``) so shifts never wrap between rows. A flood
fill is then a few big-int operations per step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Mapping, Sequence

from epog_cli.scene.model import Door

CELL = 0.25
ROBOT_CLEARANCE = 0.25  # footprints are grown by this before they block cells


@dataclass(frozen=True)
class Rect:
    """An axis-aligned rectangle in the floor plan (metres)."""

    x0: float
    y0: float
    x1: float
    y1: float

    @property
    def w(self) -> float:
        """Return the extent along x."""
        return self.x1 - self.x0

    @property
    def h(self) -> float:
        """Return the extent along y."""
        return self.y1 - self.y0

    @property
    def centre(self) -> tuple[float, float]:
        """Return the centre point."""
        return ((self.x0 + self.x1) / 2, (self.y0 + self.y1) / 2)

    def grow(self, d: float) -> "Rect":
        """Return the rectangle grown by ``d`` on every side (shrunk when ``d`` < 0)."""
        return Rect(self.x0 - d, self.y0 - d, self.x1 + d, self.y1 + d)

    def overlaps(self, o: "Rect") -> bool:
        """Return whether the interiors of ``self`` and ``o`` intersect."""
        eps = 1e-9
        return self.x0 < o.x1 - eps and o.x0 < self.x1 - eps and self.y0 < o.y1 - eps and o.y0 < self.y1 - eps

    def near(self, o: "Rect", gap: float) -> bool:
        """Return whether ``self`` overlaps ``o`` grown by ``gap`` (without building it)."""
        eps = 1e-9
        return (self.x0 < o.x1 + gap - eps and o.x0 - gap < self.x1 - eps
                and self.y0 < o.y1 + gap - eps and o.y0 - gap < self.y1 - eps)

    def inside(self, o: "Rect") -> bool:
        """Return whether ``self`` lies within ``o``."""
        eps = 1e-9
        return self.x0 >= o.x0 - eps and self.y0 >= o.y0 - eps and self.x1 <= o.x1 + eps and self.y1 <= o.y1 + eps


@dataclass(frozen=True)
class _Board:
    """The cell grid of one room as bitboard geometry."""

    rect: Rect
    nx: int
    ny: int

    @property
    def stride(self) -> int:
        return self.nx + 1

    def mask(self, r: Rect) -> int:
        """Return the bits of the cells whose squares ``r`` overlaps (clipped to the room)."""
        i0 = max(0, math.floor((r.x0 - self.rect.x0) / CELL + 1e-9))
        i1 = min(self.nx, math.ceil((r.x1 - self.rect.x0) / CELL - 1e-9))
        j0 = max(0, math.floor((r.y0 - self.rect.y0) / CELL + 1e-9))
        j1 = min(self.ny, math.ceil((r.y1 - self.rect.y0) / CELL - 1e-9))
        if i1 <= i0 or j1 <= j0:
            return 0
        row = ((1 << (i1 - i0)) - 1) << i0
        return sum(row << (j * self.stride) for j in range(j0, j1))

    def all(self) -> int:
        """Return the bits of every cell of the room."""
        return self.mask(self.rect)


def _board(rect: Rect) -> _Board:
    return _Board(rect, round(rect.w / CELL), round(rect.h / CELL))


def flood(free: int, seed: int, stride: int) -> int:
    """Return the cells of ``free`` 4-connected to the cells of ``seed`` (bitboards)."""
    reach = seed & free
    while True:
        nxt = (reach | (reach << 1) | (reach >> 1) | (reach << stride) | (reach >> stride)) & free
        if nxt == reach:
            return reach
        reach = nxt


def door_strip(d: Door, rect: Rect) -> Rect | None:
    """Return the one-cell strip just inside ``rect`` along door ``d``, or None if ``d`` is not
    on ``rect``'s boundary."""
    (x0, y0), (x1, y1) = d.p0, d.p1
    lo_y, hi_y, lo_x, hi_x = min(y0, y1), max(y0, y1), min(x0, x1), max(x0, x1)
    if abs(x0 - x1) < 1e-9 and rect.y0 - 1e-9 <= lo_y and hi_y <= rect.y1 + 1e-9:
        if abs(x0 - rect.x0) < 1e-9:
            return Rect(x0, lo_y, x0 + CELL, hi_y)
        if abs(x0 - rect.x1) < 1e-9:
            return Rect(x0 - CELL, lo_y, x0, hi_y)
    if abs(y0 - y1) < 1e-9 and rect.x0 - 1e-9 <= lo_x and hi_x <= rect.x1 + 1e-9:
        if abs(y0 - rect.y0) < 1e-9:
            return Rect(lo_x, y0, hi_x, y0 + CELL)
        if abs(y0 - rect.y1) < 1e-9:
            return Rect(lo_x, y0 - CELL, hi_x, y0)
    return None


def room_walkable(rect: Rect, doors: Sequence[Door], footprints: Sequence[Rect],
                  boxed_in_ok: Sequence[Rect] = ()) -> bool:
    """Return whether one room is walkable with ``footprints`` in it: its free cells (not touching
    a footprint grown by ROBOT_CLEARANCE) form one 4-connected region that covers the cells just
    inside each door on its boundary and touches an approach cell of every footprint but those in
    ``boxed_in_ok`` (pieces that may stand hemmed in, as in ProcTHOR's own houses)."""
    b = _board(rect)
    grown = [fp.grow(ROBOT_CLEARANCE) for fp in footprints]
    blocked = 0
    for g in grown:
        blocked |= b.mask(g)
    free = b.all() & ~blocked
    if not free:
        return False
    reach = flood(free, free & -free, b.stride)
    if reach != free:
        return False
    for d in doors:
        strip = door_strip(d, rect)
        if strip is not None and b.mask(strip) & ~reach:
            return False
    return all(b.mask(g.grow(CELL)) & reach for fp, g in zip(footprints, grown) if fp not in boxed_in_ok)


def walkable(rooms: Mapping[str, Rect], doors: Sequence[Door], footprints: Sequence[Rect],
             room_ids: Mapping[str, str] | None = None, boxed_in_ok: Sequence[Rect] = ()) -> bool:
    """Return whether a house is walkable: every room (with the footprints inside it) passes
    :func:`room_walkable` (``boxed_in_ok`` as there) and the doors join all rooms. ``room_ids``
    maps the keys of ``rooms`` to the ids doors use (identity when omitted)."""
    ids = dict(room_ids or {k: k for k in rooms})
    for rect in rooms.values():
        mine = [fp for fp in footprints if fp.grow(-1e-6).inside(rect)]
        if not room_walkable(rect, doors, mine, boxed_in_ok):
            return False
    if any(not any(fp.grow(-1e-6).inside(r) for r in rooms.values()) for fp in footprints):
        return False  # a footprint straddles rooms
    joined = {next(iter(ids.values()))} if ids else set()
    grew = True
    while grew:
        grew = False
        for d in doors:
            if (d.room0 in joined) != (d.room1 in joined):
                joined |= {d.room0, d.room1}
                grew = True
    return joined == set(ids.values())
