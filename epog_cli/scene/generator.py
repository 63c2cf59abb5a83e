"""ProcTHOR-like house generator (DESIGN.md §3, "Generator") — no Unity, no ai2thor.

A house is four rectangular rooms (Kitchen, LivingRoom, Bedroom, Bathroom) tiling a rectangle on a
0.25 m grid (a guillotine partition; room areas drawn from the range of the shared ProcTHOR
houses), with one wall per room-polygon edge and 1 m door holes on shared walls along a spanning
tree of the room adjacency (the LivingRoom is the hub when it can be), plus sometimes one extra
door. Floor furniture is drawn by ProcTHOR's room priors (``placement-annotations.json``:
``inKitchens`` ... 0 = never, 1 = sometimes, 2 = often; every Kitchen gets a CounterTop and a
Fridge, LivingRoom a Sofa, Bedroom a Bed, Bathroom a Toilet and a Sink with a Faucet, as in the
real houses) with real asset boxes (``asset-database.json``), set against walls, kept off door
and room-centre zones, and rejected when it would cut the walkable floor apart
(:mod:`epog_cli.scene.floorgrid`). Small objects are drawn per receptacle by ProcTHOR's
receptacle priors (``receptacles.json``: receptacle type → object type → p, scaled by
``DENSITY``), placed on the top surface (or on a shelf inside, for containers) without
overlapping. Flags follow the importer: ``supports`` = the asset is a receptacle (and the Faucet,
which the bath task puts things on), ``container`` = it opens and encloses (not the Toilet),
``open=False`` for everything openable; contents of containers are ``in`` them.

``require`` ({category: room type}) forces categories into rooms, by the same priors: a floor
receptacle joins that room's furniture; a small object goes on/in a receptacle of that room chosen
by the receptacle prior (adding a receptacle the room priors allow when none present can hold it),
with ``TASK_HALO`` of free surface around it so that sampled clutter does not hem it in (motion
exceptions are the injector's job, DESIGN.md §7).
``avoid`` ({category: host category}) keeps objects of a category off hosts of another. The paper
set uses ``require`` = the task's filter placement (DESIGN.md §5) and ``avoid`` = each goal
child's goal parent, so every scene passes its filter and every goal object has to be moved.

Everything is deterministic: one local ``random.Random`` per (seed, tag, index, attempt), sorted
iteration, canonical JSON from :func:`epog_cli.scene.io.save_scene`.
"""

from __future__ import annotations

import hashlib
import random
from dataclasses import dataclass, field, replace
from functools import lru_cache
from pathlib import Path
from typing import Mapping, Sequence

from epog_cli.scene.assets import EXTRA_SUPPORT_TYPES, Asset, assets_of_type, load_database
from epog_cli.scene.floorgrid import CELL, ROBOT_CLEARANCE, Rect, door_strip, room_walkable, walkable
from epog_cli.scene.model import Box, Door, Node, Relation, Scene, Wall
from epog_cli.vocabulary import ROOM_TYPES, TASKS

GENERATOR_VERSION = "1"
DOOR_WIDTH = 1.0
DOOR_CLEAR = 1.0                 # free depth kept in front of each door
CENTRE_CLEAR = 1.0               # free square at each room centre (the robot's start pose)
MAX_ATTEMPTS = 60
# Room areas (m^2) span those of the shared ProcTHOR 4-room houses (../shared/data/procthor-houses).
AREA = {"Kitchen": (20.0, 40.0), "LivingRoom": (15.0, 35.0), "Bedroom": (24.0, 48.0), "Bathroom": (12.0, 28.0)}
MIN_SIDE = {"Kitchen": 3.5, "LivingRoom": 3.5, "Bedroom": 3.5, "Bathroom": 2.75}
ANCHORS = {"Kitchen": ("CounterTop", "Fridge"), "LivingRoom": ("Sofa",), "Bedroom": ("Bed",),
           "Bathroom": ("Toilet", "Sink")}
PRIOR_KEY = {"Kitchen": "inKitchens", "LivingRoom": "inLivingRooms", "Bedroom": "inBedrooms",
             "Bathroom": "inBathrooms"}
INCLUDE_P = {1: 0.3, 2: 0.7}     # chance to furnish a room with a category of room prior 1 / 2
MORE_P = 0.5                     # chance of each further piece (up to MAX_COPIES) if ``multiplePerRoom``
MAX_COPIES = 3
NOT_ENCLOSING = frozenset({"Toilet"})  # its lid opens, but things stand on its tank
MOUNTED = EXTRA_SUPPORT_TYPES  # sit on a receptacle and support things (paper Table I, bath task)
MAX_OBJECT_P = 0.8
FRONT_SHARE = 0.25               # required objects stand in this share of the top nearest the room
TASK_HALO = 0.15                 # free surface kept around objects placed for ``require``
DENSITY = 2.5                    # receptacle-prior p is scaled by this (capped at MAX_OBJECT_P)
# Layouts: guillotine trees over four slots; "V" splits along x, "H" along y.
LAYOUTS = (("V", ("H", 0, 1), ("H", 2, 3)), ("V", 0, ("H", 1, ("V", 2, 3))),
           ("H", ("V", 0, 1), ("V", 2, 3)), ("H", 0, ("V", 1, ("H", 2, 3))))

Point = tuple[float, float]


class GenerationError(RuntimeError):
    """One generation attempt failed (a required piece did not fit); the caller retries."""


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


@lru_cache(maxsize=None)
def floor_categories() -> tuple[str, ...]:
    """Return the furniture types that stand on the floor, sorted: not pickupable, not structure,
    and either a receptacle of ``receptacles.json`` or allowed in some room type."""
    pa = load_database("placement-annotations.json")
    recs = load_database("receptacles.json")
    return tuple(sorted(k for k, on in pa["onFloor"].items()
                        if on and not pa["isPickupable"].get(k) and not pa["isStructure"].get(k)
                        and (k in recs or any(pa[key].get(k) for key in PRIOR_KEY.values()))))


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


# ------------------------------------------------------------------------------ keep-out zones
def keep_out_zones(rect: Rect, doors: Sequence[Door]) -> list[Rect]:
    """Return the zones of a room no furniture may touch: DOOR_CLEAR deep in front of each of its
    doors (a cell wider on both sides) and a CENTRE_CLEAR square at its centre."""
    zones = []
    for d in doors:
        strip = door_strip(d, rect)
        if strip is None:
            continue
        (x0, y0), (x1, _) = d.p0, d.p1
        if abs(x0 - x1) < 1e-9:  # a door in a west or east wall
            xi = x0 + DOOR_CLEAR if strip.x0 >= x0 - 1e-9 else x0 - DOOR_CLEAR
            zones.append(Rect(min(x0, xi), strip.y0 - CELL, max(x0, xi), strip.y1 + CELL))
        else:
            yi = y0 + DOOR_CLEAR if strip.y0 >= y0 - 1e-9 else y0 - DOOR_CLEAR
            zones.append(Rect(strip.x0 - CELL, min(y0, yi), strip.x1 + CELL, max(y0, yi)))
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
    rects: dict[str, Rect]           # by room id
    doors: tuple[Door, ...]
    footprints: dict[str, list[Rect]]  # by room id
    avoid: Mapping[str, str]           # object category -> host category it never starts on
    roomy: frozenset[str]              # required categories drawn from their largest assets
    snug: frozenset[str]               # required categories drawn from their smaller assets
    required: set[str] = field(default_factory=set)  # ids of objects placed for ``require``


@lru_cache(maxsize=None)
def _assets_of(category: str) -> tuple[Asset, ...]:
    return tuple(assets_of_type(category))


def _asset_choices(category: str, room_type: str) -> list[Asset]:
    found = list(_assets_of(category))
    if load_database("placement-annotations.json")["isPickupable"].get(category):
        # draw the iTHOR assets the database marks CanPickup (as the shipped sets were built)
        found = [a for a in found if a.marked_pickup] or found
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


def _isolated(fp: Rect, side: str, rect: Rect, others: Sequence[Rect]) -> bool:
    """Return whether ``fp`` (against wall ``side``) keeps a free cell between itself and every
    other footprint and every other wall. Such a piece is a bump on one wall of a free region
    whose obstacles all hang on walls, so it cannot cut that region apart or cover another
    piece's approach cells; the full check (:func:`room_walkable`) is needed only otherwise."""
    halo = fp.grow(ROBOT_CLEARANCE + 2 * CELL)  # two cells: one free cell survives any grid offset
    if any(halo.near(o, ROBOT_CLEARANCE) for o in others):
        return False
    clear = {"S": halo.x0 > rect.x0 and halo.x1 < rect.x1 and halo.y1 < rect.y1,
             "N": halo.x0 > rect.x0 and halo.x1 < rect.x1 and halo.y0 > rect.y0,
             "W": halo.y0 > rect.y0 and halo.y1 < rect.y1 and halo.x1 < rect.x1,
             "E": halo.y0 > rect.y0 and halo.y1 < rect.y1 and halo.x0 > rect.x0}
    return clear[side]


def place_furniture(b: _Build, room: _Room, category: str, tries: int = 40) -> Node | None:
    """Place one ``category`` piece against a wall of ``room``; return its node or None."""
    choices = _asset_choices(category, room.type)
    if not choices:
        return None
    zones = keep_out_zones(room.rect, b.doors)
    mine = b.footprints.setdefault(room.id, [])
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
        if any(fp.near(o, 0.05) for o in mine):
            continue
        if not _isolated(fp, side, room.rect, mine) and not room_walkable(room.rect, b.doors, [*mine, fp]):
            continue
        mine.append(fp)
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
            copies = 1
            while _multiple_per_room(cat) and copies < MAX_COPIES and rng.random() < MORE_P:
                plan.append(cat)
                copies += 1
    return plan


# ------------------------------------------------------------------------------ small objects
def _surface_spot(b: _Build, host: Node, w: float, d: float, halo: float,
                  front: bool = False) -> tuple[float, float] | None:
    """Return a free (x, y) centre for a w x d footprint on ``host``'s top, ``halo`` clear of the
    objects already there (TASK_HALO of objects placed for ``require``); ``front``: within the
    FRONT_SHARE of positions nearest the room, so nothing sampled later stands between the robot
    and it. None when nothing fits in a dozen tries."""
    x0, y0, x1, y1 = host.box.footprint()
    margin = 0.02
    if w > (x1 - x0) - 2 * margin or d > (y1 - y0) - 2 * margin:
        return None
    taken = [(Rect(*b.scene.node(c).box.footprint()), TASK_HALO if c in b.required else halo)
             for c in b.scene.children(host.id) if b.scene.node(c).box is not None]
    xr = [x0 + margin + w / 2, x1 - margin - w / 2]
    yr = [y0 + margin + d / 2, y1 - margin - d / 2]
    if front and host.kind == "receptacle":  # the quarter of the top nearest the room (yaw: facing)
        rng_ = xr if host.box.yaw in (90.0, 270.0) else yr
        span = (rng_[1] - rng_[0]) * FRONT_SHARE
        if host.box.yaw in (0.0, 90.0):
            rng_[0] = rng_[1] - span
        else:
            rng_[1] = rng_[0] + span
    for _ in range(12):
        cx = b.rng.uniform(*xr)
        cy = b.rng.uniform(*yr)
        fp = Rect(cx - w / 2, cy - d / 2, cx + w / 2, cy + d / 2)
        if not any(fp.near(t, gap) for t, gap in taken):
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


def _by_footprint(choices: list[Asset], share: float, largest: bool) -> list[Asset]:
    """Return the ``share`` of ``choices`` with the largest (or smallest) footprints (at least one)."""
    ranked = sorted(choices, key=lambda a: (a.size_xyz[0] * a.size_xyz[2] * (-1 if largest else 1), a.asset_id))
    return ranked[:max(1, int(len(ranked) * share))]


def place_object(b: _Build, host: Node, category: str, room: _Room, required: bool = False) -> Node | None:
    """Put one ``category`` object on (or in) ``host``; return its node or None if it does not
    fit. ``required``: keep TASK_HALO of free surface around it, near the front, and draw the
    asset from the largest quarter (``b.roomy``) or the smallest half (``b.snug``) of its type."""
    choices = _asset_choices(category, room.type)
    if required and category in b.roomy:
        choices = _by_footprint(choices, 0.25, largest=True)
    elif required and category in b.snug:
        choices = _by_footprint(choices, 0.5, largest=False)
    if not choices:
        return None
    relation: Relation = "in" if host.container and category not in MOUNTED else "on"
    for _ in range(4):
        asset = choices[b.rng.randrange(len(choices))]
        sx, sh, sz = asset.size_xyz
        yaw = 90.0 if b.rng.random() < 0.5 else 0.0
        w, d = (sz, sx) if yaw else (sx, sz)
        spot = _surface_spot(b, host, w, d, TASK_HALO if required else 0.01, front=required)
        z = _object_z(b, host, relation, sh)
        if spot is None or z is None:
            continue
        node = Node(id=room.next_id(category), category=category, kind="object", level=host.level + 1,
                    room=room.id, box=Box((_r(spot[0]), _r(spot[1]), _r(z)), (_r(w), _r(d), _r(sh)), yaw),
                    pickupable=asset.pickupable, supports=asset.supports,
                    container=is_container(asset), open=False if asset.openable else None,
                    asset_id=asset.asset_id)
        b.scene.add(node, host.id, relation)
        if required:
            b.required.add(node.id)
        return node
    return None


def _room_allows(room_type: str, category: str) -> bool:
    v = load_database("placement-annotations.json")[PRIOR_KEY[room_type]].get(category, 1)
    return v is None or int(v) > 0


def _in_room(b: _Build, room: _Room, category: str) -> bool:
    return any(n.room == room.id for n in b.scene.by_category(category))


def populate(b: _Build, room: _Room, host: Node) -> list[Node]:
    """Draw small objects for ``host`` from its receptacle prior; return the nodes placed."""
    out: list[Node] = []
    area = host.box.size[0] * host.box.size[1]
    budget = max(1, int(area / 0.12))
    floor = set(floor_categories())
    for cat, p in receptacle_prior(host.category).items():
        if len(out) >= budget:
            break
        if cat in floor or not _room_allows(room.type, cat) or b.avoid.get(cat) == host.category:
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


def require_object(b: _Build, room: _Room, category: str) -> Node:
    """Place ``category`` in ``room`` on a host chosen by the receptacle prior (adding a host the
    room priors allow when none can hold it), never on a host of category ``b.avoid[category]``;
    return the node or raise GenerationError."""
    avoid = b.avoid.get(category)
    hosts = [n for n in b.scene.nodes() if n.room == room.id and n.kind in ("receptacle", "object")
             and n.category != avoid and receptacle_prior(n.category).get(category, 0) > 0]
    for host in _weighted(b.rng, [(receptacle_prior(h.category)[category], h) for h in hosts]):
        node = place_object(b, host, category, room, True)  # type: ignore[arg-type]
        if node is not None:
            return node
    new_hosts = [(receptacle_prior(c).get(category, 0.0), c) for c in floor_categories()
                 if room_prior(room.type, c) > 0 and c != avoid]
    for cat in _weighted(b.rng, new_hosts):
        host = place_furniture(b, room, cat)  # type: ignore[arg-type]
        if host is not None:
            node = place_object(b, host, category, room, True)
            if node is not None:
                return node
    raise GenerationError(f"cannot place required {category} in the {room.type}")


# ------------------------------------------------------------------------------ houses
def _rng(seed: int, index: int, tag: str, attempt: int) -> random.Random:
    return random.Random(f"epog-generator/{GENERATOR_VERSION}/{seed}/{tag}/{index}/{attempt}")


@dataclass(frozen=True)
class Spec:
    """What a house must hold beyond the priors (see the module docstring): ``require``
    (category, room type) pairs, ``avoid`` (category, host category) pairs, and the ``roomy`` /
    ``snug`` categories whose required instance takes a large / small asset."""

    require: tuple[tuple[str, str], ...] = ()
    avoid: tuple[tuple[str, str], ...] = ()
    roomy: frozenset[str] = frozenset()
    snug: frozenset[str] = frozenset()

    @classmethod
    def for_task(cls, task) -> "Spec":
        """Return the paper-set spec of a task: its filter placement required, each goal child
        kept off its goal parent, goal parents with two or more children roomy, those children snug."""
        parents = [g.parent for g in task.goals]
        roomy = frozenset(c for c in parents if parents.count(c) >= 2)
        return cls(require=tuple(sorted(task.placement)),
                   avoid=tuple(sorted({(g.child, g.parent) for g in task.goals})),
                   roomy=roomy, snug=frozenset(g.child for g in task.goals if g.parent in roomy))

    def to_dict(self) -> dict:
        """Return the spec as JSON-ready data (recorded in each scene's ``source``)."""
        return {"require": dict(self.require), "avoid": dict(self.avoid),
                "roomy": sorted(self.roomy), "snug": sorted(self.snug)}


def _layout(rng: random.Random, scene_id: str, source: dict) -> tuple[Scene, dict[str, _Room], dict[str, str]]:
    """Return a scene with rooms, walls and doors only, its rooms by type, and room ids by type."""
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
    return scene, rooms, ids


def _furnish(b: _Build, require: Mapping[str, str], ids: Mapping[str, str]) -> None:
    """Place every room's floor furniture (anchors and required pieces must fit)."""
    floor = set(floor_categories())
    for t in sorted(ROOM_TYPES, key=lambda t: ids[t]):
        required = [c for c, rt in sorted(require.items()) if rt == t and c in floor]
        must = set(ANCHORS[t]) | set(required)
        for cat in furniture_plan(b.rng, t, required):
            if place_furniture(b, b.rooms[t], cat) is None and cat in must and not _in_room(b, b.rooms[t], cat):
                raise GenerationError(f"cannot place {cat} in the {t}")
    footprints = [fp for r in sorted(b.footprints) for fp in b.footprints[r]]
    if not walkable(b.rects, b.doors, footprints):  # implied by the per-room checks; make sure
        raise GenerationError("the floor is not one walkable region")


def _fill(b: _Build, require: Mapping[str, str], ids: Mapping[str, str]) -> None:
    """Place the bathroom faucets, the required small objects, then the sampled small objects."""
    bath = b.rooms["Bathroom"]
    for sink in [n for n in b.scene.receptacles(bath.id) if n.category == "Sink"]:
        place_object(b, sink, "Faucet", bath)  # every ProcTHOR bathroom sink carries a faucet
    floor = set(floor_categories())
    for cat, rt in sorted(require.items()):
        if cat not in floor and not _in_room(b, b.rooms[rt], cat):
            require_object(b, b.rooms[rt], cat)
    for t in sorted(ROOM_TYPES, key=lambda t: ids[t]):
        for host in list(b.scene.receptacles(b.rooms[t].id)):
            for small in populate(b, b.rooms[t], host):
                if receptacle_prior(small.category):
                    populate(b, b.rooms[t], small)


def _build_once(rng: random.Random, scene_id: str, source: dict, spec: Spec) -> Scene:
    scene, rooms, ids = _layout(rng, scene_id, source)
    b = _Build(scene, rng, rooms, {ids[t]: rooms[t].rect for t in rooms}, scene.doors, {},
               dict(spec.avoid), spec.roomy, spec.snug)
    require = dict(spec.require)
    _furnish(b, require, ids)
    _fill(b, require, ids)
    return scene


def generate_house(seed: int, index: int, require: Mapping[str, str] | None = None,
                   scene_id: str | None = None, tag: str = "", spec: Spec | None = None,
                   max_attempts: int = MAX_ATTEMPTS) -> Scene:
    """Return house ``index`` of the stream ``seed`` (and ``tag``), a ProcTHOR-like 4-room scene.

    ``require`` maps categories to room types that must hold one; ``spec`` says the same and more
    (see :class:`Spec`; ``require`` is added to it). Deterministic: the same arguments give the
    same scene. Raises GenerationError if no attempt of ``max_attempts`` succeeds and ValueError
    for an unknown room type.
    """
    spec = spec or Spec()
    if require:
        spec = replace(spec, require=tuple(sorted({**dict(spec.require), **dict(require)}.items())))
    for cat, rt in spec.require:
        if rt not in ROOM_TYPES:
            raise ValueError(f"require: {cat} -> unknown room type {rt!r} (one of {ROOM_TYPES})")
    sid = scene_id or f"procgen/house_{index:04d}"
    for attempt in range(max_attempts):
        source = {"generator": "epog_cli.scene.generator", "version": GENERATOR_VERSION, "seed": seed,
                  "index": index, "tag": tag, "attempt": attempt, **spec.to_dict()}
        try:
            return _build_once(_rng(seed, index, tag, attempt), sid, source, spec)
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
    stream (seed, task name) are drawn with :meth:`Spec.for_task`, and the first ``count`` that
    qualify are kept."""
    from epog_cli.scene.tasks import passes_filter

    spec = Spec.for_task(task)
    out: list[Scene] = []
    index = 0
    while len(out) < count:
        if index > 50 * (count + 1):
            raise GenerationError(f"too few houses pass the {task.name} filter")
        scene = generate_house(seed, index, None, f"{set_name}/{task.name}_{len(out):02d}", tag=task.name, spec=spec)
        index += 1
        if passes_filter(scene, task) and unsatisfied_start(scene, task):
            scene.source["task"] = task.name
            out.append(scene)
    return out


# ------------------------------------------------------------------------------ scene sets
PAPER_SEED = 2025
PAPER_TASKS = TASKS


def sha256_file(path: Path) -> str:
    """Return the hex sha256 of a file's bytes."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


class SetFolderTaken(ValueError):
    """A scene set's folder already holds scene files of another set (``others``, sorted); nothing
    was written."""

    def __init__(self, folder: Path, others: Sequence[str]) -> None:
        self.folder, self.others = Path(folder), tuple(others)
        super().__init__(f"{self.folder} holds other scene files ({self.listing()})")

    def listing(self) -> str:
        """Return the first three other files, comma-separated (``...`` when there are more)."""
        return ", ".join(self.others[:3]) + (", ..." if len(self.others) > 3 else "")


def write_scene_set(scenes: Sequence[Scene], out_dir: Path, set_name: str, command: str,
                    params: dict, tasks: Sequence[str | None]) -> Path:
    """Write each scene as ``<out_dir>/<name>.json`` and a ``manifest.json``; return the manifest path.

    Scenes are validated (a round trip through the strict reader, then the geometry checks of
    :func:`epog_cli.scene.validate.validate_scene`) before anything is written; a folder holding
    other scene files raises :class:`SetFolderTaken`.
    """
    from epog_cli.atomic import write_json_atomic
    from epog_cli.scene.io import dumps_scene, loads_scene, save_scene
    from epog_cli.scene.validate import validate_scene

    for s in scenes:
        validate_scene(loads_scene(dumps_scene(s), s.id), s.id)
    out_dir = Path(out_dir)
    names = {f"{s.id.split('/')[-1]}.json" for s in scenes} | {"manifest.json"}
    stale = sorted(p.name for p in out_dir.glob("*.json") if p.name not in names) if out_dir.is_dir() else []
    if stale:
        raise SetFolderTaken(out_dir, stale)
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
