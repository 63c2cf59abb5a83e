"""House generator, part 1: constants, ProcTHOR priors, the floor plan (rooms, doors, walls) and
the keep-out zones (moved unchanged from :mod:`epog_cli.scene.generator`, which documents the method)."""

from __future__ import annotations

import random
from functools import lru_cache
from typing import Mapping, Sequence

from epog_cli.scene.assets import EXTRA_SUPPORT_TYPES, load_database
from epog_cli.scene.floorgrid import CELL, Rect, door_strip
from epog_cli.scene.model import Door, Wall
from epog_cli.vocabulary import ROOM_TYPES

GENERATOR_VERSION = "2"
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
# ProcTHOR's floor-object sampler (facts from procthor/constants.py and generation/objects.py):
# its PRIORITY_ASSET_TYPES are placed first in each room, and a type of room weight 1
# ("sometimes") is skipped with P_W1_ASSET_SKIPPED = 0.8 whenever it is drawn.
PRIORITY = {"Kitchen": ("CounterTop", "Fridge"), "LivingRoom": ("DiningTable", "Sofa"),
            "Bedroom": ("Bed", "Dresser"), "Bathroom": ("Toilet", "Sink")}
P_W1_ASSET_SKIPPED = 0.8
# chance to furnish a room with a further type of room prior 1 / 2: ProcTHOR fills a room's free
# rectangles one type at a time, drawn uniformly, so a non-priority type of prior 2 stands in about
# 0.3 of the rooms that allow it (0.07-0.79 in the 14 shared real houses, mean 0.3); prior 1 too,
# but skipped with P_W1_ASSET_SKIPPED.
INCLUDE_P = {1: 0.3 * (1 - P_W1_ASSET_SKIPPED), 2: 0.3}
# Asset groups (procthor/databases/asset_groups): a TVStand carries a Television (group
# "television", room weights LivingRoom 1, Bedroom 1, allowed in a room with P_ALLOW_TV_GROUP = 0.5);
# a DiningTable comes with chairs (chair-diningtable-N) and a Desk with one (desk-with-chair), each
# chair tucked TUCK_M under the top (the groups' z offset of 0.1 m), turned by up to CHAIR_DTHETA.
# A Bed takes one of the pillow groups (single-pillow, double-pillow) with P_CHOOSE_ASSET_GROUP:
# pillows at its head, PILLOW_FROM_HEAD_M from the head edge (two: at its left and right edges,
# 5 cm in).
P_CHOOSE_ASSET_GROUP = 0.6
PILLOW_FROM_HEAD_M = 0.25
TV_GROUP_ROOMS = ("LivingRoom", "Bedroom")
P_ALLOW_TV_GROUP = 0.5
TUCK_M = 0.1
CHAIR_DTHETA = 27.0
CHAIR_DTUCK = 0.11               # the groups' randomness: dz 0.11 m, dtheta 27 deg
CHAIR_PITCH = 0.65               # one chair per this much free table edge (at most 2 a side)
# Where furniture stands along its wall: flush in a corner when ProcTHOR allows the type ``inCorner``,
# with the share of its pieces that touch two walls in the 14 real houses (CORNER_SHARE; P_CORNER,
# their mean over all types, for the others), else 5 cm beside
# a piece already on that wall with P_FLUSH (ProcTHOR fills the free rectangle left next to what it
# placed: beds side by side, a bed against a dresser), else anywhere along it.
P_CORNER = 0.25
CORNER_SHARE = {"Bed": 0.39, "Dresser": 0.47, "CounterTop": 0.36, "Fridge": 0.29, "GarbageCan": 0.32,
                "Sofa": 0.25, "DiningTable": 0.11, "TVStand": 0.08}  # types seen >= 12 times there
P_FLUSH = 1.0
MORE_P = 0.25                    # chance of each further piece (up to MAX_COPIES) if ``multiplePerRoom``
MAX_COPIES = 3
MOUNTED = EXTRA_SUPPORT_TYPES  # sit on a receptacle and support things (paper Table I, bath task)
FRONT_SHARE = 0.25               # required objects stand in this share of the top nearest the room
TASK_HALO = 0.15                 # free surface kept around objects placed for ``require``
# ProcTHOR's small-object sampler (generation/small_objects.py): a (receptacle, object type) pair
# spawns when a draw falls below p + PARENT_BIAS[receptacle] + CHILD_BIAS[type] + the house's bias
# (a Beta(3.5, 1.9) draw scaled to [HOUSE_BIAS_LO, HOUSE_BIAS_HI]); then 1 + one more while a draw
# falls below p, at most MAX_OF_TYPE_ON_RECEPTACLE. Faucets come only with sinks (sink-with-faucet):
# none of the 14 shared real houses has one anywhere else.
PARENT_BIAS = {"Chair": 0.0, "ArmChair": 0.0, "CounterTop": 0.2, "ShelvingUnit": 0.4}
DEFAULT_PARENT_BIAS = 0.2
CHILD_BIAS = {"HousePlant": 0.25, "BasketBall": 0.2, "SprayBottle": 0.2, "Pot": 0.1, "Pan": 0.1,
              "Bowl": 0.05, "BaseballBat": 0.1}
HOUSE_BIAS_LO, HOUSE_BIAS_HI = -0.3, 0.1
MAX_OF_TYPE_ON_RECEPTACLE = 3
HOUSE_PLANT_MAX_HEIGHT = 0.75    # house plants on receptacles are the small ones
NOT_SAMPLED = frozenset({"Faucet"})
# Where on a piece's top small objects stand (its receptacle surface): the range of their centres
# as shares of its depth, from the wall side (back) to the room side (front), and of its width, as
# measured in the 14 real houses: a toilet's tank lid at the back, a sink's rim behind the basin, a
# sofa's seat in front of the backrest; elsewhere the top inset by a tenth on every side.
SURFACE = {"Toilet": ((0.05, 0.3), (0.1, 0.9)), "Sink": ((0.1, 0.3), (0.2, 0.8)), "Sofa": ((0.45, 0.9), (0.1, 0.9))}
DEFAULT_SURFACE = ((0.1, 0.9), (0.1, 0.9))
# Spawning into a closed receptacle (a Fridge) succeeds about half as often as the sampler draws:
# the 14 real houses hold 24 objects in their 14 fridges where the formula above draws 3.3 a fridge.
P_SPAWN_INSIDE = 0.6
# Paintings (procthor/generation/wall_objects.py): per room at most 0-4 attempted (weights
# PAINTINGS_PER_ROOM), none above furniture taller than NO_PAINTINGS_ABOVE_M, no asset twice.
PAINTINGS_PER_ROOM = ((0, 1, 2, 3, 4), (0.05, 0.1, 0.5, 0.25, 0.1))
NO_PAINTINGS_ABOVE_M = 1.15
PAINTING_Z = (1.0, 1.8)          # painting centre heights seen in the 14 real houses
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


