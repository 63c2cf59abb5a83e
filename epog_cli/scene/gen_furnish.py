"""House generator, part 3: floor furniture — the large receptacles a room tries (:func:`furniture_plan`)
and each placed against a wall (:func:`place_furniture`: flush beside a neighbour, in a corner, L/U
counters open to the room); a placed table, TV stand or bed gets its asset group from
:mod:`.gen_groups` (:mod:`epog_cli.scene.generator` documents the method)."""

from __future__ import annotations

import random
from typing import Sequence

from epog_cli.scene.assets import Asset, counter_arms, load_database
from epog_cli.scene.floorgrid import Rect
from epog_cli.scene.model import Box, Node, Part
from epog_cli.scene.procthor import is_container
from epog_cli.scene.gen_plan import (ANCHORS, CORNER_SHARE, INCLUDE_P, MAX_COPIES, MORE_P, P_ALLOW_TV_GROUP,
                                     P_CHOOSE_ASSET_GROUP, P_CORNER, P_FLUSH, PRIORITY, TV_GROUP_ROOMS,
                                     _multiple_per_room, _r, floor_categories, keep_out_zones, room_prior)
from epog_cli.scene.gen_build import (_Build, _Room, _asset_choices, _fits, _footprint_on, _furniture_node, _hull, _named,
                                      _sides)
from epog_cli.scene.gen_groups import put_pillows, put_television, tuck_chairs


def _in_corner(category: str) -> bool:
    return bool(load_database("placement-annotations.json")["inCorner"].get(category))


TV_GROUP = "TVStand+Television"


def place_furniture(b: _Build, room: _Room, category: str, tries: int = 40, must: bool = True) -> Node | None:
    """Place one ``category`` piece against a wall of ``room`` (flush in a corner with P_CORNER when
    ProcTHOR allows the type there; an L/U counter in a corner or against a wall, open to the room);
    return its node or None. A piece that need not be approached (``must`` false: neither an anchor
    nor required) may end up hemmed in by later ones. Beside a piece already on that wall it stands flush (5 cm off) with
    P_FLUSH, as ProcTHOR fills the free rectangle next to what it placed. A DiningTable or Desk gets
    its tucked chairs, the television group's TVStand its Television."""
    with_tv = category == TV_GROUP
    category = category.split("+")[0]
    choices = _asset_choices(category, room.type)
    if not choices:
        return None
    zones = keep_out_zones(room.rect, b.doors)
    mine = b.footprints.setdefault(room.id, [])
    for _ in range(tries):
        asset = choices[b.rng.randrange(len(choices))]
        if counter_arms(asset) is not None:
            node = _counter_try(b, room, asset, mine, zones)
            if node is None:
                continue
            side = None
        else:
            w, h, d = asset.size_xyz
            side, length = _sides(room.rect)[b.rng.randrange(4)]
            if w > length - 0.1:
                continue
            offset = round(b.rng.uniform(0.05, length - w - 0.05) / 0.05) * 0.05
            if _in_corner(category) and b.rng.random() < CORNER_SHARE.get(category, P_CORNER):
                offset = 0.0 if b.rng.random() < 0.5 else length - w
            elif b.rng.random() < P_FLUSH:
                offset = _flush_offset(b, room.rect, side, w, mine, offset)
            fp, yaw = _footprint_on(room.rect, side, offset, w, d)
            if not _fits(b, room, fp, side, mine, zones, loose=not must):
                continue
            (cx, cy) = fp.centre
            node = Node(id=room.next_id(category), category=category, kind="receptacle", level=2, room=room.id,
                        box=Box((_r(cx), _r(cy), _r(h / 2)), (_r(fp.w), _r(fp.h), _r(h)), yaw),
                        supports=asset.receptacle, container=is_container(asset),
                        open=False if asset.openable else None, asset_id=asset.asset_id)
        mine.append(_hull(node))
        if not must:
            b.loose.append(_hull(node))
        b.scene.add(node, room.id, "on")
        if side is not None:
            b.sides[node.id] = side
            if category in ("DiningTable", "Desk"):
                tuck_chairs(b, room, node, side)
            elif with_tv:
                put_television(b, room, node)
            elif category == "Bed" and b.rng.random() < P_CHOOSE_ASSET_GROUP:
                put_pillows(b, room, node, side, 1 + (b.rng.random() < 0.5))
        return node
    return None


def _flush_offset(b: _Build, rect: Rect, side: str, w: float, mine: list[Rect], offset: float) -> float:
    """Return the offset along wall ``side`` that sets a ``w`` wide piece 5 cm beside a piece
    already against that wall (one drawn at random, left or right of it), else ``offset``."""
    gap = 0.051
    on = {"S": lambda o: abs(o.y0 - rect.y0) < 1e-6, "N": lambda o: abs(o.y1 - rect.y1) < 1e-6,
          "W": lambda o: abs(o.x0 - rect.x0) < 1e-6, "E": lambda o: abs(o.x1 - rect.x1) < 1e-6}[side]
    there = [o for o in mine if on(o)]
    if not there:
        return offset
    o = there[b.rng.randrange(len(there))]
    lo, hi = (o.x0 - rect.x0, o.x1 - rect.x0) if side in ("S", "N") else (o.y0 - rect.y0, o.y1 - rect.y0)
    return _r(hi + gap) if b.rng.random() < 0.5 else _r(lo - gap - w)


def _counter_try(b: _Build, room: _Room, asset: Asset, mine: list[Rect], zones: list[Rect]) -> Node | None:
    """Return an L counter placed in a corner of ``room`` or a U counter against a wall (its back
    on the wall, open to the room; the corner or spot along the wall drawn, then the quarter turn
    that faces the room), or None when this draw does not fit."""
    r = room.rect
    east, north = b.rng.random() < 0.5, b.rng.random() < 0.5
    slide = b.rng.random() if asset.asset_id.startswith("Countertop_C_") else None  # a U slides along a wall
    along_x = b.rng.random() < 0.5
    turns = [0.0, 90.0, 180.0, 270.0]
    b.rng.shuffle(turns)
    for ry in turns:
        dx, dy = (asset.size_xyz[2], asset.size_xyz[0]) if ry in (90.0, 270.0) else (asset.size_xyz[0], asset.size_xyz[2])
        if dx > r.w or dy > r.h:
            continue
        x0 = r.x1 - dx if east else r.x0
        y0 = r.y1 - dy if north else r.y0
        if slide is not None and along_x:
            x0 = min(_r(r.x0 + round(slide * (r.w - dx) / 0.05) * 0.05), r.x1 - dx)
        elif slide is not None:
            y0 = min(_r(r.y0 + round(slide * (r.h - dy) / 0.05) * 0.05), r.y1 - dy)
        fp = Rect(x0, y0, x0 + dx, y0 + dy)
        node = _furniture_node(room, "CounterTop", asset, fp.centre, ry)
        if _opens_to_room(node.parts or (), fp, r) and _fits(b, room, fp, None, mine, zones):
            return _named(room, node)
    return None


def _opens_to_room(parts: Sequence[Part], fp: Rect, room: Rect) -> bool:
    """Return whether a counter's arms stand along the walls its hull ``fp`` touches and leave the
    floor between them open to the room: an L (two arms) fills the room corner its hull stands in
    and leaves the opposite hull corner free; a U (three arms) covers the middle of a hull edge on a
    wall and leaves the middle of the opposite edge, off the walls, free."""
    inset = 0.05

    def covered(x: float, y: float) -> bool:
        return any(q.contains_xy((x, y)) for q in parts)

    west, east = abs(fp.x0 - room.x0) < 1e-6, abs(fp.x1 - room.x1) < 1e-6
    south, north = abs(fp.y0 - room.y0) < 1e-6, abs(fp.y1 - room.y1) < 1e-6
    if len(parts) == 2:
        if (west == east) or (south == north):  # an L stands in exactly one corner
            return False
        cx, ox = (fp.x0 + inset, fp.x1 - inset) if west else (fp.x1 - inset, fp.x0 + inset)
        cy, oy = (fp.y0 + inset, fp.y1 - inset) if south else (fp.y1 - inset, fp.y0 + inset)
        return covered(cx, cy) and not covered(ox, oy)
    mx, my = (fp.x0 + fp.x1) / 2, (fp.y0 + fp.y1) / 2
    backs = [(south and not north, (mx, fp.y0 + inset), (mx, fp.y1 - inset)),
             (north and not south, (mx, fp.y1 - inset), (mx, fp.y0 + inset)),
             (west and not east, (fp.x0 + inset, my), (fp.x1 - inset, my)),
             (east and not west, (fp.x1 - inset, my), (fp.x0 + inset, my))]
    return any(on and covered(*back) and not covered(*front) for on, back, front in backs)


def furniture_plan(rng: random.Random, room_type: str, required: Sequence[str]) -> list[str]:
    """Return the large receptacle categories to try in a room: anchors, required ones, ProcTHOR's
    priority types, the television group (``TV_GROUP``: a TVStand with its Television) with
    P_ALLOW_TV_GROUP where it may stand, then categories drawn by the room prior (``INCLUDE_P``),
    larger-first order kept stable."""
    plan = list(ANCHORS[room_type]) + [c for c in required if c not in ANCHORS[room_type]]
    plan += [c for c in PRIORITY[room_type] if c not in plan]
    if room_type in TV_GROUP_ROOMS and rng.random() < P_ALLOW_TV_GROUP:
        plan.append(TV_GROUP)
    for cat in floor_categories():
        if cat in plan:  # a type placed first may be drawn again (two beds side by side)
            while _multiple_per_room(cat) and plan.count(cat) < MAX_COPIES and rng.random() < MORE_P:
                plan.append(cat)
            continue
        v = room_prior(room_type, cat)
        if v > 0 and rng.random() < INCLUDE_P.get(v, 0.0):
            plan.append(cat)
            copies = 1
            while _multiple_per_room(cat) and copies < MAX_COPIES and rng.random() < MORE_P:
                plan.append(cat)
                copies += 1
    return plan
