"""ProcTHOR-like house generator (DESIGN.md §3, "Generator") — no Unity, no ai2thor.

A house is four rectangular rooms (Kitchen, LivingRoom, Bedroom, Bathroom) tiling a rectangle on a
0.25 m grid (a guillotine partition with sampled room areas), with one wall per room-polygon edge
and ~1 m door holes on shared walls along a spanning tree of the room adjacency (the LivingRoom is
the hub when it can be). Large receptacles are drawn by ProcTHOR's room priors
(``placement-annotations.json``: ``inKitchens`` ... 0 = never, 1 = sometimes, 2 = often) with
real asset boxes (``asset-database.json``), set against walls, kept off door and room-centre zones
and rejected when they would cut the walkable floor apart. Small objects are drawn per receptacle
by ProcTHOR's receptacle priors (``receptacles.json``: receptacle type → object type → p), placed
on the top surface (or inside, for containers) without overlapping; openable containers start
closed (``open=False``) with their contents ``in`` them.

``require`` ({category: room type}) forces categories into rooms, by the same priors: a large
receptacle is added to that room's furniture; a small object goes on/in a receptacle of that room
chosen by the receptacle prior (adding a receptacle that the priors allow in the room when none
present can hold it). This is how the paper set gets every task's objects into the rooms its
filter names (DESIGN.md §5) without sampling thousands of houses.

Everything is deterministic: one local ``random.Random`` per (seed, tag, index, attempt), sorted
iteration, canonical JSON from :func:`epog_cli.scene.io.save_scene`.
"""

from __future__ import annotations

import hashlib
import random
from collections import deque
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Mapping, Sequence

from epog_cli.scene.assets import Asset, assets_of_type, load_database
from epog_cli.scene.model import Box, Door, Node, Scene, Wall

GENERATOR_VERSION = "1"
ROOM_TYPES = ("Kitchen", "LivingRoom", "Bedroom", "Bathroom")
CELL = 0.25                      # floor-plan grid and walkability check resolution (DESIGN.md §4)
DOOR_WIDTH = 1.0
DOOR_CLEAR = 1.0                 # free depth kept in front of each door
CENTRE_CLEAR = 1.0               # free square at each room centre (the robot's start pose)
ROBOT_CLEARANCE = 0.25           # footprints are inflated by this in the walkability check
MAX_ATTEMPTS = 60
AREA = {"Kitchen": (10.0, 18.0), "LivingRoom": (16.0, 30.0), "Bedroom": (10.0, 18.0), "Bathroom": (5.0, 9.0)}
MIN_SIDE = {"Kitchen": 2.75, "LivingRoom": 3.25, "Bedroom": 2.75, "Bathroom": 2.0}
ANCHORS = {"Kitchen": ("CounterTop", "Fridge"), "LivingRoom": ("Sofa",), "Bedroom": ("Bed",),
           "Bathroom": ("Toilet", "Sink")}
PRIOR_KEY = {"Kitchen": "inKitchens", "LivingRoom": "inLivingRooms", "Bedroom": "inBedrooms",
             "Bathroom": "inBathrooms"}
INCLUDE_P = {1: 0.15, 2: 0.5}    # chance to furnish a room with a category of room prior 1 / 2
SECOND_P = 0.3                   # chance of a second piece when ``multiplePerRoom``
NOT_ENCLOSING = frozenset({"Toilet"})  # its lid opens, but things stand on its tank
MOUNTED = frozenset({"Faucet"})  # sits on a receptacle and supports things (paper Table I, bath task)
MAX_OBJECT_P = 0.8
DENSITY = 1.5                    # receptacle-prior p is scaled by this (capped at MAX_OBJECT_P)
# Layouts: guillotine trees over four slots; "V" splits along x, "H" along y.
LAYOUTS = (("V", ("H", 0, 1), ("H", 2, 3)), ("V", 0, ("H", 1, ("V", 2, 3))),
           ("H", ("V", 0, 1), ("V", 2, 3)), ("H", 0, ("V", 1, ("H", 2, 3))))

Point = tuple[float, float]


class GenerationError(RuntimeError):
    """One generation attempt failed (a required piece did not fit); the caller retries."""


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

    def grow(self, d: float) -> "Rect":
        """Return the rectangle grown by ``d`` on every side."""
        return Rect(self.x0 - d, self.y0 - d, self.x1 + d, self.y1 + d)

    def overlaps(self, o: "Rect") -> bool:
        """Return whether the interiors of ``self`` and ``o`` intersect."""
        eps = 1e-9
        return self.x0 < o.x1 - eps and o.x0 < self.x1 - eps and self.y0 < o.y1 - eps and o.y0 < self.y1 - eps

    def inside(self, o: "Rect") -> bool:
        """Return whether ``self`` lies within ``o``."""
        eps = 1e-9
        return self.x0 >= o.x0 - eps and self.y0 >= o.y0 - eps and self.x1 <= o.x1 + eps and self.y1 <= o.y1 + eps

    @property
    def centre(self) -> Point:
        """Return the centre point."""
        return ((self.x0 + self.x1) / 2, (self.y0 + self.y1) / 2)


def _snap(v: float) -> float:
    return round(round(v / CELL) * CELL, 6)


def _r(v: float) -> float:
    return round(v, 6)


# ------------------------------------------------------------------------------ priors (data)
def room_prior(room_type: str, category: str) -> int:
    """Return ProcTHOR's room prior (0 never, 1 sometimes, 2 often) of ``category`` in a room type."""
    v = load_database("placement-annotations.json")[PRIOR_KEY[room_type]].get(category)
    return int(v or 0)


def receptacle_prior(receptacle: str) -> dict[str, float]:
    """Return {object type: p} of ProcTHOR's receptacle priors for ``receptacle`` (empty if none)."""
    entry = load_database("receptacles.json").get(receptacle, {})
    return {o: float(d["p"]) for o, d in sorted(entry.items())}


def floor_categories() -> tuple[str, ...]:
    """Return the receptacle types that stand on the floor (not pickupable), sorted."""
    pa = load_database("placement-annotations.json")
    return tuple(sorted(k for k in load_database("receptacles.json")
                        if pa["onFloor"].get(k) and not pa["isPickupable"].get(k)))


def _multiple_per_room(category: str) -> bool:
    return bool(load_database("placement-annotations.json")["multiplePerRoom"].get(category))


# ------------------------------------------------------------------------------ floor plan
def _slots(tree, rect: Rect, areas: Sequence[float], out: dict[int, Rect]) -> None:
    if isinstance(tree, int):
        out[tree] = rect
        return
    axis, a, b = tree
    wa, wb = _tree_area(a, areas), _tree_area(b, areas)
    if axis == "V":
        cut = _snap(rect.x0 + rect.w * wa / (wa + wb))
        _slots(a, Rect(rect.x0, rect.y0, cut, rect.y1), areas, out)
        _slots(b, Rect(cut, rect.y0, rect.x1, rect.y1), areas, out)
    else:
        cut = _snap(rect.y0 + rect.h * wa / (wa + wb))
        _slots(a, Rect(rect.x0, rect.y0, rect.x1, cut), areas, out)
        _slots(b, Rect(rect.x0, cut, rect.x1, rect.y1), areas, out)


def _tree_area(tree, areas: Sequence[float]) -> float:
    return areas[tree] if isinstance(tree, int) else _tree_area(tree[1], areas) + _tree_area(tree[2], areas)


def sample_floorplan(rng: random.Random) -> dict[str, Rect]:
    """Return {room type: rectangle}: four rooms tiling a rectangle, every side >= its minimum."""
    for _ in range(200):
        order = list(ROOM_TYPES)
        rng.shuffle(order)
        areas = [rng.uniform(*AREA[t]) for t in order]
        tree = LAYOUTS[rng.randrange(len(LAYOUTS))]
        total = sum(areas)
        width = _snap(total ** 0.5 * rng.uniform(0.8, 1.25))
        depth = _snap(total / width)
        slots: dict[int, Rect] = {}
        _slots(tree, Rect(0.0, 0.0, width, depth), areas, slots)
        rects = {order[i]: r for i, r in slots.items()}
        if all(min(r.w, r.h) >= MIN_SIDE[t] and max(r.w, r.h) / min(r.w, r.h) <= 2.6 for t, r in rects.items()):
            return rects
    raise GenerationError("no floor plan met the room-size limits")


def shared_segment(a: Rect, b: Rect) -> tuple[Point, Point] | None:
    """Return the wall segment rooms ``a`` and ``b`` share (None when they only touch at a corner)."""
    for xa, xb in ((a.x1, b.x0), (a.x0, b.x1)):
        if abs(xa - xb) < 1e-9:
            lo, hi = max(a.y0, b.y0), min(a.y1, b.y1)
            if hi - lo > 1e-9:
                return (xa, lo), (xa, hi)
    for ya, yb in ((a.y1, b.y0), (a.y0, b.y1)):
        if abs(ya - yb) < 1e-9:
            lo, hi = max(a.x0, b.x0), min(a.x1, b.x1)
            if hi - lo > 1e-9:
                return (lo, ya), (hi, ya)
    return None


def _door_on(rng: random.Random, seg: tuple[Point, Point]) -> tuple[Point, Point]:
    (x0, y0), (x1, y1) = seg
    length = abs(x1 - x0) + abs(y1 - y0)
    slack = length - DOOR_WIDTH - 2 * CELL
    start = CELL + _snap(rng.uniform(0, max(slack, 0.0)))
    if x0 == x1:
        return (x0, y0 + start), (x0, y0 + start + DOOR_WIDTH)
    return (x0 + start, y0), (x0 + start + DOOR_WIDTH, y0)


def place_doors(rng: random.Random, rects: Mapping[str, Rect], ids: Mapping[str, str]) -> tuple[Door, ...]:
    """Return doors along a spanning tree of the room adjacency (LivingRoom first), plus at most
    one extra door between two non-Bathroom rooms; raises GenerationError if rooms cannot connect."""
    types = sorted(rects, key=lambda t: ids[t])
    edges = []
    for i, a in enumerate(types):
        for b in types[i + 1:]:
            seg = shared_segment(rects[a], rects[b])
            if seg is not None and abs(seg[1][0] - seg[0][0]) + abs(seg[1][1] - seg[0][1]) >= DOOR_WIDTH + 2 * CELL:
                hub = 0 if "LivingRoom" in (a, b) else 1
                edges.append((hub, rng.random(), a, b, seg))
    edges.sort()
    comp = {t: t for t in types}

    def find(t: str) -> str:
        while comp[t] != t:
            t = comp[t]
        return t

    chosen, rest = [], []
    for e in edges:
        ra, rb = find(e[2]), find(e[3])
        if ra != rb:
            comp[ra] = rb
            chosen.append(e)
        else:
            rest.append(e)
    if len({find(t) for t in types}) != 1:
        raise GenerationError("rooms cannot all be connected by doors")
    extra = [e for e in rest if "Bathroom" not in (e[2], e[3])]
    if extra and rng.random() < 0.5:
        chosen.append(extra[0])
    doors = []
    for _, _, a, b, seg in sorted(chosen, key=lambda e: (ids[e[2]], ids[e[3]])):
        r0, r1 = sorted((ids[a], ids[b]))
        p0, p1 = _door_on(rng, seg)
        doors.append(Door(f"door|{r0.split('|')[1]}|{r1.split('|')[1]}", r0, r1, p0, p1))
    return tuple(doors)


def room_polygon(rect: Rect, others: Sequence[Rect]) -> tuple[Point, ...]:
    """Return the counter-clockwise floor polygon of ``rect``, with a vertex wherever another
    room's corner lies on its boundary (so each wall segment faces one neighbour, as in ProcTHOR)."""
    corners = [(rect.x0, rect.y0), (rect.x1, rect.y0), (rect.x1, rect.y1), (rect.x0, rect.y1)]
    out: list[Point] = []
    for k in range(4):
        (ax, ay), (bx, by) = corners[k], corners[(k + 1) % 4]
        mids = set()
        for o in others:
            for px, py in ((o.x0, o.y0), (o.x1, o.y0), (o.x1, o.y1), (o.x0, o.y1)):
                on = (ax == bx == px and min(ay, by) < py < max(ay, by)) or \
                     (ay == by == py and min(ax, bx) < px < max(ax, bx))
                if on:
                    mids.add((px, py))
        out.append((ax, ay))
        out.extend(sorted(mids, key=lambda p: abs(p[0] - ax) + abs(p[1] - ay)))
    return tuple(out)


def room_walls(room_id: str, polygon: Sequence[Point]) -> list[Wall]:
    """Return one wall per polygon edge, ids like ProcTHOR's ``wall|4|2.06|0.00|2.06|6.16``."""
    num = room_id.split("|")[1]
    walls = []
    for k, p0 in enumerate(polygon):
        p1 = polygon[(k + 1) % len(polygon)]
        wid = f"wall|{num}|{p0[0]:.2f}|{p0[1]:.2f}|{p1[0]:.2f}|{p1[1]:.2f}"
        walls.append(Wall(wid, room_id, p0, p1))
    return walls


# ------------------------------------------------------------------------------ walkability
def walkable(rooms: Mapping[str, Rect], doors: Sequence[Door], footprints: Sequence[Rect]) -> bool:
    """Return whether the free floor (cells not touching a footprint grown by ROBOT_CLEARANCE)
    is one connected region through the doors, every room has some, and every footprint has a
    free cell of its own room next to its grown box (an approach cell)."""
    xs = [r.x0 for r in rooms.values()] + [r.x1 for r in rooms.values()]
    ys = [r.y0 for r in rooms.values()] + [r.y1 for r in rooms.values()]
    bx, by = min(xs), min(ys)
    nx, ny = round((max(xs) - bx) / CELL), round((max(ys) - by) / CELL)
    order = sorted(rooms)
    room_at = [[-1] * ny for _ in range(nx)]
    for k, t in enumerate(order):
        r = rooms[t]
        for i in range(round((r.x0 - bx) / CELL), round((r.x1 - bx) / CELL)):
            for j in range(round((r.y0 - by) / CELL), round((r.y1 - by) / CELL)):
                room_at[i][j] = k
    blocked = [[False] * ny for _ in range(nx)]
    grown = [fp.grow(ROBOT_CLEARANCE) for fp in footprints]
    for g in grown:
        for i, j in _cells_touching(g, bx, by, nx, ny):
            blocked[i][j] = True
    crossings = _door_crossings(doors, bx, by)
    free = [(i, j) for i in range(nx) for j in range(ny) if room_at[i][j] >= 0 and not blocked[i][j]]
    if not free:
        return False
    seen = {free[0]}
    todo = deque([free[0]])
    while todo:
        i, j = todo.popleft()
        for di, dj in ((1, 0), (-1, 0), (0, 1), (0, -1)):
            a, b = i + di, j + dj
            if not (0 <= a < nx and 0 <= b < ny) or (a, b) in seen or blocked[a][b] or room_at[a][b] < 0:
                continue
            if room_at[a][b] != room_at[i][j] and frozenset(((i, j), (a, b))) not in crossings:
                continue
            seen.add((a, b))
            todo.append((a, b))
    if len(seen) != len(free) or len({room_at[i][j] for i, j in free}) != len(order):
        return False
    for fp, g in zip(footprints, grown):
        home = next(k for k, t in enumerate(order) if fp.grow(-1e-6).inside(rooms[t].grow(1e-6)))
        ring = _cells_touching(g.grow(CELL), bx, by, nx, ny)
        if not any(c in seen and room_at[c[0]][c[1]] == home for c in ring):
            return False
    return True


def room_walkable(rect: Rect, doors: Sequence[Door], footprints: Sequence[Rect]) -> bool:
    """Return whether one room stays walkable with ``footprints`` in it: its free cells (not
    touching a footprint grown by ROBOT_CLEARANCE) form one region that reaches the inside of
    every door on its boundary and an approach cell of every footprint.

    Checking each room alone suffices: rooms are joined by the door tree, and keep-out zones keep
    both sides of every door free, so whole-house connectivity (:func:`walkable`) follows."""
    nx, ny = round(rect.w / CELL), round(rect.h / CELL)
    blocked = [[False] * ny for _ in range(nx)]
    grown = [fp.grow(ROBOT_CLEARANCE) for fp in footprints]
    for g in grown:
        for i, j in _cells_touching(g, rect.x0, rect.y0, nx, ny):
            blocked[i][j] = True
    free = [(i, j) for i in range(nx) for j in range(ny) if not blocked[i][j]]
    if not free:
        return False
    seen = {free[0]}
    todo = deque([free[0]])
    while todo:
        i, j = todo.popleft()
        for a, b in ((i + 1, j), (i - 1, j), (i, j + 1), (i, j - 1)):
            if 0 <= a < nx and 0 <= b < ny and not blocked[a][b] and (a, b) not in seen:
                seen.add((a, b))
                todo.append((a, b))
    if len(seen) != len(free):
        return False
    for d in doors:
        inside = [c for c in _cells_touching(_door_strip(d, rect), rect.x0, rect.y0, nx, ny)]
        if inside and not all(c in seen for c in inside):
            return False
    return all(any(c in seen for c in _cells_touching(g.grow(CELL), rect.x0, rect.y0, nx, ny)) for g in grown)


def _door_strip(d: Door, rect: Rect) -> Rect:
    """Return the one-cell strip just inside ``rect`` along door ``d`` (empty if not on ``rect``)."""
    (x0, y0), (x1, y1) = d.p0, d.p1
    if abs(x0 - x1) < 1e-9:
        if abs(x0 - rect.x0) < 1e-9:
            return Rect(x0, min(y0, y1), x0 + CELL, max(y0, y1))
        if abs(x0 - rect.x1) < 1e-9:
            return Rect(x0 - CELL, min(y0, y1), x0, max(y0, y1))
    else:
        if abs(y0 - rect.y0) < 1e-9:
            return Rect(min(x0, x1), y0, max(x0, x1), y0 + CELL)
        if abs(y0 - rect.y1) < 1e-9:
            return Rect(min(x0, x1), y0 - CELL, max(x0, x1), y0)
    return Rect(0.0, 0.0, 0.0, 0.0)


def _cells_touching(r: Rect, bx: float, by: float, nx: int, ny: int) -> list[tuple[int, int]]:
    import math

    i0, i1 = max(0, math.floor((r.x0 - bx) / CELL + 1e-9)), min(nx, math.ceil((r.x1 - bx) / CELL - 1e-9))
    j0, j1 = max(0, math.floor((r.y0 - by) / CELL + 1e-9)), min(ny, math.ceil((r.y1 - by) / CELL - 1e-9))
    return [(i, j) for i in range(i0, i1) for j in range(j0, j1)]


def _door_crossings(doors: Sequence[Door], bx: float, by: float) -> set[frozenset]:
    out: set[frozenset] = set()
    for d in doors:
        (x0, y0), (x1, y1) = d.p0, d.p1
        if abs(x0 - x1) < 1e-9:
            i = round((x0 - bx) / CELL)
            for j in range(round((min(y0, y1) - by) / CELL), round((max(y0, y1) - by) / CELL)):
                out.add(frozenset(((i - 1, j), (i, j))))
        else:
            j = round((y0 - by) / CELL)
            for i in range(round((min(x0, x1) - bx) / CELL), round((max(x0, x1) - bx) / CELL)):
                out.add(frozenset(((i, j - 1), (i, j))))
    return out


def keep_out_zones(rect: Rect, doors: Sequence[Door]) -> list[Rect]:
    """Return the zones of a room no furniture may touch: in front of its doors and its centre."""
    zones = []
    for d in doors:
        (x0, y0), (x1, y1) = d.p0, d.p1
        if abs(x0 - x1) < 1e-9:
            if not (rect.x0 - 1e-9 <= x0 <= rect.x1 + 1e-9 and rect.y0 - 1e-9 <= min(y0, y1) and max(y0, y1) <= rect.y1 + 1e-9):
                continue
            xi = x0 + DOOR_CLEAR if abs(x0 - rect.x0) < 1e-9 else x0 - DOOR_CLEAR
            zones.append(Rect(min(x0, xi), min(y0, y1) - CELL, max(x0, xi), max(y0, y1) + CELL))
        else:
            if not (rect.y0 - 1e-9 <= y0 <= rect.y1 + 1e-9 and rect.x0 - 1e-9 <= min(x0, x1) and max(x0, x1) <= rect.x1 + 1e-9):
                continue
            yi = y0 + DOOR_CLEAR if abs(y0 - rect.y0) < 1e-9 else y0 - DOOR_CLEAR
            zones.append(Rect(min(x0, x1) - CELL, min(y0, yi), max(x0, x1) + CELL, max(y0, yi)))
    cx, cy = rect.centre
    zones.append(Rect(cx - CENTRE_CLEAR / 2, cy - CENTRE_CLEAR / 2, cx + CENTRE_CLEAR / 2, cy + CENTRE_CLEAR / 2))
    return zones


# ------------------------------------------------------------------------------ the build state
@dataclass
class _Room:
    id: str
    type: str
    rect: Rect
    counter: int = 0

    def next_id(self, category: str) -> str:
        nid = f"{category}|{self.id.split('|')[1]}|{self.counter}"
        self.counter += 1
        return nid


@dataclass
class _Build:
    scene: Scene
    rng: random.Random
    rooms: dict[str, _Room]          # by room type
    rects: dict[str, Rect]           # by room type
    doors: tuple[Door, ...]
    footprints: list[Rect]


@lru_cache(maxsize=None)
def _assets_of(category: str) -> tuple[Asset, ...]:
    return tuple(assets_of_type(category))


def _asset_choices(category: str, room_type: str) -> list[Asset]:
    found = list(_assets_of(category))
    if category == "Faucet":
        prefix = "Bathroom_Faucet" if room_type == "Bathroom" else "Kitchen_Faucet"
        found = [a for a in found if a.asset_id.startswith(prefix)] or found
        if room_type == "Bathroom":  # wide faucets: the bath task puts things on them
            found = [a for a in found if a.size_xyz[0] >= 0.3] or found
    if category == "Sink" and room_type == "Bathroom":
        found = [a for a in found if a.size_xyz[1] >= 0.5] or found
    if category == "CounterTop":  # straight runs only (L/U counters do not fit a wall segment)
        found = [a for a in found if a.size_xyz[2] <= 0.8 or a.size_xyz[0] <= 0.8] or found
    return found


def _sides(rect: Rect) -> list[tuple[str, float]]:
    return [("S", rect.w), ("N", rect.w), ("W", rect.h), ("E", rect.h)]


def _footprint_on(rect: Rect, side: str, offset: float, w: float, d: float) -> tuple[Rect, float]:
    if side == "S":
        return Rect(rect.x0 + offset, rect.y0, rect.x0 + offset + w, rect.y0 + d), 0.0
    if side == "N":
        return Rect(rect.x0 + offset, rect.y1 - d, rect.x0 + offset + w, rect.y1), 180.0
    if side == "W":
        return Rect(rect.x0, rect.y0 + offset, rect.x0 + d, rect.y0 + offset + w), 90.0
    return Rect(rect.x1 - d, rect.y0 + offset, rect.x1, rect.y0 + offset + w), 270.0


def place_furniture(b: _Build, room: _Room, category: str, tries: int = 40) -> Node | None:
    """Place one ``category`` piece against a wall of ``room``; return its node or None."""
    choices = _asset_choices(category, room.type)
    if not choices:
        return None
    zones = keep_out_zones(room.rect, b.doors)
    for _ in range(tries):
        asset = choices[b.rng.randrange(len(choices))]
        w, h, d = asset.size_xyz
        side, length = _sides(room.rect)[b.rng.randrange(4)]
        if w > length - 0.1:
            continue
        offset = round(b.rng.uniform(0.05, length - w - 0.05) / 0.05) * 0.05
        fp, yaw = _footprint_on(room.rect, side, offset, w, d)
        if not fp.inside(room.rect) or any(fp.overlaps(z) for z in zones):
            continue
        if any(fp.overlaps(o.grow(0.05)) for o in b.footprints):
            continue
        mine = [o for o in b.footprints if o.grow(-1e-6).inside(room.rect)]
        if not room_walkable(room.rect, b.doors, [*mine, fp]):
            continue
        b.footprints.append(fp)
        (cx, cy) = fp.centre
        node = Node(id=room.next_id(category), category=category, kind="receptacle", level=2, room=room.id,
                    box=Box((_r(cx), _r(cy), _r(h / 2)), (_r(fp.w), _r(fp.h), _r(h)), yaw),
                    supports=asset.receptacle, container=is_container(asset),
                    open=False if asset.openable else None, asset_id=asset.asset_id)
        b.scene.add(node, room.id, "on")
        return node
    return None


def furniture_plan(rng: random.Random, room_type: str, required: Sequence[str]) -> list[str]:
    """Return the large receptacle categories to try in a room: anchors, required ones, then
    categories drawn by the room prior (``INCLUDE_P``), larger-first order kept stable."""
    plan = list(ANCHORS[room_type]) + [c for c in required if c not in ANCHORS[room_type]]
    for cat in floor_categories():
        if cat in plan:
            continue
        v = room_prior(room_type, cat)
        if v > 0 and rng.random() < INCLUDE_P.get(v, 0.0):
            plan.append(cat)
            if _multiple_per_room(cat) and rng.random() < SECOND_P:
                plan.append(cat)
    return plan


# ------------------------------------------------------------------------------ small objects
def _surface_spot(b: _Build, host: Node, w: float, d: float) -> tuple[float, float] | None:
    x0, y0, x1, y1 = host.box.footprint()
    margin = 0.02
    if w > (x1 - x0) - 2 * margin or d > (y1 - y0) - 2 * margin:
        return None
    taken = [Rect(*b.scene.node(c).box.footprint()) for c in b.scene.children(host.id)
             if b.scene.node(c).box is not None]
    for _ in range(12):
        cx = b.rng.uniform(x0 + margin + w / 2, x1 - margin - w / 2)
        cy = b.rng.uniform(y0 + margin + d / 2, y1 - margin - d / 2)
        fp = Rect(cx - w / 2, cy - d / 2, cx + w / 2, cy + d / 2)
        if not any(fp.overlaps(t.grow(0.01)) for t in taken):
            return cx, cy
    return None


def _object_z(b: _Build, host: Node, relation: str, height: float) -> float | None:
    top, bottom, hh = host.box.top, host.box.bottom, host.box.size[2]
    if relation == "on":
        return top + height / 2
    if host.openable and hh > 1.0:  # a fridge-like cabinet: pick a shelf that fits
        shelves = [f for f in (0.1, 0.35, 0.6) if bottom + f * hh + height <= top - 0.02]
        if not shelves:
            return None
        return bottom + shelves[b.rng.randrange(len(shelves))] * hh + height / 2
    floor = max(bottom + 0.02, top - min(0.25, 0.8 * hh))
    return floor + height / 2


def place_object(b: _Build, host: Node, category: str, room: _Room) -> Node | None:
    """Put one ``category`` object on (or in) ``host``; return its node or None if it does not fit."""
    choices = _asset_choices(category, room.type)
    if not choices:
        return None
    relation = "in" if host.container and category not in MOUNTED else "on"
    for _ in range(4):
        asset = choices[b.rng.randrange(len(choices))]
        sx, sh, sz = asset.size_xyz
        yaw = 90.0 if b.rng.random() < 0.5 else 0.0
        w, d = (sz, sx) if yaw else (sx, sz)
        spot = _surface_spot(b, host, w, d)
        z = _object_z(b, host, relation, sh)
        if spot is None or z is None:
            continue
        node = Node(id=room.next_id(category), category=category, kind="object", level=host.level + 1,
                    room=room.id, box=Box((_r(spot[0]), _r(spot[1]), _r(z)), (_r(w), _r(d), _r(sh)), yaw),
                    pickupable=asset.pickupable, supports=asset.receptacle or category in MOUNTED,
                    container=is_container(asset), open=False if asset.openable else None,
                    asset_id=asset.asset_id)
        b.scene.add(node, host.id, relation)
        return node
    return None


def _room_allows(room_type: str, category: str) -> bool:
    v = load_database("placement-annotations.json")[PRIOR_KEY[room_type]].get(category, 1)
    return v is None or int(v) > 0


def _in_room(b: _Build, room: _Room, category: str) -> bool:
    return any(n.room == room.id for n in b.scene.by_category(category))


def populate(b: _Build, room: _Room, host: Node) -> list[Node]:
    """Draw small objects for ``host`` from its receptacle prior; return the nodes placed."""
    out = []
    area = host.box.size[0] * host.box.size[1]
    budget = max(1, int(area / 0.12))
    floor = set(floor_categories())
    for cat, p in receptacle_prior(host.category).items():
        if len(out) >= budget:
            break
        if cat in floor or not _room_allows(room.type, cat):
            continue
        if not _multiple_per_room(cat) and _in_room(b, room, cat):
            continue
        if cat in MOUNTED and any(b.scene.node(c).category == cat for c in b.scene.children(host.id)):
            continue
        if b.rng.random() < min(p * DENSITY, MAX_OBJECT_P):
            node = place_object(b, host, cat, room)
            if node is not None:
                out.append(node)
    return out


def is_container(asset: Asset) -> bool:
    """Return whether things go *in* the asset (it opens and encloses), as the importer decides."""
    return asset.openable and asset.receptacle and asset.object_type not in NOT_ENCLOSING


def _weighted(rng: random.Random, items: Sequence[tuple[float, object]]) -> list[object]:
    """Return the items in a random order drawn without replacement by weight."""
    pool = [(w, x) for w, x in items if w > 0]
    out = []
    while pool:
        total = sum(w for w, _ in pool)
        r = rng.uniform(0, total)
        acc = 0.0
        for k, (w, x) in enumerate(pool):
            acc += w
            if r <= acc or k == len(pool) - 1:
                out.append(x)
                pool.pop(k)
                break
    return out


def require_object(b: _Build, room: _Room, category: str, avoid: str | None = None) -> Node:
    """Place ``category`` in ``room`` on a host chosen by the receptacle prior (adding a host the
    room priors allow when none can hold it), never on a host of category ``avoid``; return the
    node or raise GenerationError."""
    hosts = [n for n in b.scene.nodes() if n.room == room.id and n.kind in ("receptacle", "object")
             and n.category != avoid and receptacle_prior(n.category).get(category, 0) > 0]
    for host in _weighted(b.rng, [(receptacle_prior(h.category)[category], h) for h in hosts]):
        node = place_object(b, host, category, room)  # type: ignore[arg-type]
        if node is not None:
            return node
    new_hosts = [(receptacle_prior(c).get(category, 0.0), c) for c in floor_categories()
                 if room_prior(room.type, c) > 0 and c != avoid]
    for cat in _weighted(b.rng, new_hosts):
        host = place_furniture(b, room, cat)  # type: ignore[arg-type]
        if host is not None:
            node = place_object(b, host, category, room)
            if node is not None:
                return node
    raise GenerationError(f"cannot place required {category} in the {room.type}")


# ------------------------------------------------------------------------------ houses
def _rng(seed: int, index: int, tag: str, attempt: int) -> random.Random:
    return random.Random(f"epog-generator/{GENERATOR_VERSION}/{seed}/{tag}/{index}/{attempt}")


def _build_once(rng: random.Random, scene_id: str, source: dict, require: Mapping[str, str],
                avoid: Mapping[str, str]) -> Scene:
    rects = sample_floorplan(rng)
    order = list(ROOM_TYPES)
    rng.shuffle(order)
    ids = {t: f"room|{k + 2}" for k, t in enumerate(order)}
    doors = place_doors(rng, rects, ids)
    scene = Scene.empty(scene_id, source=source)
    walls: list[Wall] = []
    rooms: dict[str, _Room] = {}
    for t in sorted(ROOM_TYPES, key=lambda t: ids[t]):
        poly = room_polygon(rects[t], [rects[o] for o in ROOM_TYPES if o != t])
        scene.add(Node(id=ids[t], category=t, kind="room", level=1, polygon=poly), None, "on")
        walls.extend(room_walls(ids[t], poly))
        rooms[t] = _Room(ids[t], t, rects[t])
    scene.doors, scene.walls = doors, tuple(walls)
    b = _Build(scene, rng, rooms, dict(rects), doors, [])
    floor = set(floor_categories())
    for t in sorted(ROOM_TYPES, key=lambda t: ids[t]):
        required = [c for c, rt in sorted(require.items()) if rt == t and c in floor]
        plan = furniture_plan(rng, t, required)
        must = set(ANCHORS[t]) | set(required)
        for cat in plan:
            if place_furniture(b, rooms[t], cat) is None and cat in must and not _in_room(b, rooms[t], cat):
                raise GenerationError(f"cannot place {cat} in the {t}")
    if not walkable(b.rects, doors, b.footprints):  # the per-room checks imply it; make sure
        raise GenerationError("the floor is not one walkable region")
    if "Bathroom" in rooms:  # every ProcTHOR bathroom sink carries a faucet
        for sink in [n for n in scene.receptacles(rooms["Bathroom"].id) if n.category == "Sink"]:
            place_object(b, sink, "Faucet", rooms["Bathroom"])
    for cat, rt in sorted(require.items()):
        if cat not in floor and not _in_room(b, rooms[rt], cat):
            require_object(b, rooms[rt], cat, avoid.get(cat))
    for t in sorted(ROOM_TYPES, key=lambda t: ids[t]):
        for host in list(scene.receptacles(rooms[t].id)):
            for small in populate(b, rooms[t], host):
                if receptacle_prior(small.category):
                    populate(b, rooms[t], small)
    return scene


def generate_house(seed: int, index: int, require: Mapping[str, str] | None = None,
                   scene_id: str | None = None, tag: str = "", max_attempts: int = MAX_ATTEMPTS,
                   avoid: Mapping[str, str] | None = None) -> Scene:
    """Return house ``index`` of the stream ``seed`` (and ``tag``), a ProcTHOR-like 4-room scene.

    ``require`` maps categories to room types that must hold one (see the module docstring);
    ``avoid`` maps a required small category to a host category it must not be placed on (the
    paper set keeps each goal object off its goal parent).
    Deterministic: the same arguments give the same scene. Raises GenerationError if no attempt
    of ``max_attempts`` succeeds; unknown room types in ``require`` raise ValueError.
    """
    require, avoid = dict(require or {}), dict(avoid or {})
    for cat, rt in require.items():
        if rt not in ROOM_TYPES:
            raise ValueError(f"require: {cat} -> unknown room type {rt!r} (one of {ROOM_TYPES})")
    sid = scene_id or f"procgen/house_{index:04d}"
    for attempt in range(max_attempts):
        source = {"generator": "epog_cli.scene.generator", "version": GENERATOR_VERSION, "seed": seed,
                  "index": index, "tag": tag, "attempt": attempt, "require": dict(sorted(require.items()))}
        if avoid:
            source["avoid"] = dict(sorted(avoid.items()))
        try:
            return _build_once(_rng(seed, index, tag, attempt), sid, source, require, avoid)
        except GenerationError:
            continue
    raise GenerationError(f"house {index} (seed {seed}) failed {max_attempts} attempts")


def generate_houses(count: int, seed: int, set_name: str = "procgen",
                    require: Mapping[str, str] | None = None) -> list[Scene]:
    """Return ``count`` houses ``<set_name>/house_0000`` ... of stream ``seed``."""
    return [generate_house(seed, i, require, f"{set_name}/house_{i:04d}") for i in range(count)]


def unsatisfied_start(scene: Scene, task) -> bool:
    """Return whether no goal relation of ``task`` holds yet for any node: no goal child sits
    directly on/in a node of its goal parent's category (every goal object must be moved)."""
    for g in task.goals:
        for n in scene.by_category(g.child):
            parent = scene.parent(n.id)
            if parent is not None and scene.node(parent).category == g.parent:
                return False
    return True


def generate_task_houses(task, count: int, seed: int, set_name: str) -> list[Scene]:
    """Return ``count`` houses that pass ``task``'s filter with every goal relation unsatisfied
    (:func:`unsatisfied_start`), ids ``<set_name>/<task>_00`` ...; house indices 0, 1, ... of the
    stream (seed, task name) are drawn with ``require=task.placement`` and ``avoid`` = each goal
    child's goal parent, and the first ``count`` that qualify are kept."""
    from epog_cli.scene.tasks import passes_filter

    avoid = {g.child: g.parent for g in task.goals}
    out: list[Scene] = []
    index = 0
    while len(out) < count:
        if index > 50 * (count + 1):
            raise GenerationError(f"too few houses pass the {task.name} filter")
        scene = generate_house(seed, index, dict(task.placement), f"{set_name}/{task.name}_{len(out):02d}",
                               tag=task.name, avoid=avoid)
        index += 1
        if passes_filter(scene, task) and unsatisfied_start(scene, task):
            scene.source["task"] = task.name
            out.append(scene)
    return out


# ------------------------------------------------------------------------------ scene sets
PAPER_SEED = 2025
PAPER_TASKS = ("breakfast", "bedroom_work", "movie_snack", "tea_relax", "bath")


def sha256_file(path: Path) -> str:
    """Return the hex sha256 of a file's bytes."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def write_scene_set(scenes: Sequence[Scene], out_dir: Path, set_name: str, command: str,
                    params: dict, tasks: Sequence[str | None]) -> Path:
    """Write each scene as ``<out_dir>/<name>.json`` and a ``manifest.json``; return the manifest path.

    Scenes are validated (a round trip through the strict reader, then the geometry checks of
    :func:`epog_cli.scene.validate.validate_scene`) before anything is written.
    """
    from epog_cli.atomic import write_json_atomic
    from epog_cli.scene.io import dumps_scene, loads_scene, save_scene

    from epog_cli.scene.validate import validate_scene

    for s in scenes:
        validate_scene(loads_scene(dumps_scene(s), s.id), s.id)
    out_dir = Path(out_dir)
    entries = []
    for s, task in zip(scenes, tasks):
        name = s.id.split("/")[-1]
        path = save_scene(s, out_dir / f"{name}.json")
        entries.append({"id": s.id, "file": path.name, "task": task, "sha256": sha256_file(path),
                        "rooms": len(s.rooms()), "receptacles": len(s.receptacles()), "objects": len(s.objects())})
    manifest = {"set": set_name, "command": command, "generator": {"version": GENERATOR_VERSION, **params},
                "scenes": entries}
    return write_json_atomic(out_dir / "manifest.json", manifest)


def paper_set_command(seed: int, set_name: str, out: str) -> str:
    """Return the ``epog scenes generate`` command line that builds a paper set."""
    return f"epog scenes generate --paper-set --seed {seed} --set {set_name} --out {out}"


def build_paper_set(out_dir: Path, seed: int = PAPER_SEED, set_name: str = "paper",
                    command_out: str | None = None) -> Path:
    """Generate the 46-scene paper set (10/10/10/10/6 per task) into ``out_dir``; return the
    manifest path. The manifest records the command with ``--out command_out`` (default
    ``scenes/<set_name>``, the shipped location), so regenerating anywhere with the same seed
    reproduces every file, the manifest included, byte for byte."""
    from epog_cli.scene.catalog import load_task

    scenes, tasks = [], []
    for name in PAPER_TASKS:
        task = load_task(name)
        got = generate_task_houses(task, task.scene_count, seed, set_name)
        scenes.extend(got)
        tasks.extend([name] * len(got))
    command = paper_set_command(seed, set_name, command_out or f"scenes/{set_name}")
    return write_scene_set(scenes, out_dir, set_name, command,
                           {"seed": seed, "tasks": list(PAPER_TASKS), "mode": "paper-set"}, tasks)
