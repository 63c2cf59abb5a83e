"""House generator, part 2: the build state, floor furniture and small objects (moved unchanged
from :mod:`epog_cli.scene.generator`, which documents the method)."""

from __future__ import annotations

import random
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Mapping, Sequence

from epog_cli.scene.assets import Asset, assets_of_type, load_database
from epog_cli.scene.floorgrid import CELL, ROBOT_CLEARANCE, Rect, room_walkable
from epog_cli.scene.model import Box, Door, Node, Relation, Scene
from epog_cli.scene.procthor import is_container  # things go *in* it exactly as the importer decides
from epog_cli.scene.gen_plan import (ANCHORS, DENSITY, FRONT_SHARE, GenerationError, INCLUDE_P, MAX_COPIES, MAX_OBJECT_P, MORE_P, MOUNTED, PRIOR_KEY, TASK_HALO, _multiple_per_room, _r, floor_categories, keep_out_zones, receptacle_prior, room_prior)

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


