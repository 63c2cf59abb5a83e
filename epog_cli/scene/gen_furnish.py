"""House generator, part 2: the build state, floor furniture (with ProcTHOR's asset groups: L/U
counters, tucked chairs, a television on its stand) and small objects (:mod:`epog_cli.scene.generator`
documents the method)."""

from __future__ import annotations

import random
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Mapping, Sequence

from epog_cli.scene.assets import Asset, assets_of_type, counter_arms, load_database
from epog_cli.scene.floorgrid import CELL, ROBOT_CLEARANCE, Rect, room_walkable
from epog_cli.scene.model import Box, Door, Node, Part, Relation, Scene
# things go *in* a container, and furniture gets its box and parts, exactly as the importer decides
from epog_cli.scene.procthor import is_container, object_box, object_parts
from epog_cli.scene.gen_plan import (ANCHORS, CHAIR_DTHETA, CHAIR_DTUCK, CORNER_SHARE, CHAIR_PITCH, CHILD_BIAS, DEFAULT_PARENT_BIAS, FRONT_SHARE,
                                     GenerationError, HOUSE_PLANT_MAX_HEIGHT, INCLUDE_P, MAX_COPIES,
                                     MAX_OF_TYPE_ON_RECEPTACLE, MORE_P, MOUNTED, NO_PAINTINGS_ABOVE_M, NOT_SAMPLED,
                                     P_ALLOW_TV_GROUP, P_SPAWN_INSIDE, PAINTING_Z, PAINTINGS_PER_ROOM,
                                     DEFAULT_SURFACE, P_CHOOSE_ASSET_GROUP, P_CORNER, PILLOW_FROM_HEAD_M, P_FLUSH, PARENT_BIAS, SURFACE, PRIOR_KEY, PRIORITY, TASK_HALO, TUCK_M, TV_GROUP_ROOMS,
                                     _multiple_per_room, _r, floor_categories, keep_out_zones, receptacle_prior,
                                     room_prior)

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
    house_bias: float = 0.0            # ProcTHOR's per-house small-object bias
    sides: dict[str, str] = field(default_factory=dict)  # furniture id -> the wall it backs onto
    loose: list[Rect] = field(default_factory=list)  # footprints that may stand hemmed in


@lru_cache(maxsize=None)
def _assets_of(category: str) -> tuple[Asset, ...]:
    return tuple(assets_of_type(category))


def _asset_choices(category: str, room_type: str) -> list[Asset]:
    """Return the assets a ``category`` piece is drawn from, uniformly, as ProcTHOR draws an asset of
    a type: every asset of it (RoboTHOR's thin forks, pencils and plates too; L- and U-shaped
    counters as well as straight ones), bar the variants a room cannot take."""
    found = list(_assets_of(category))
    if category == "HousePlant":  # plants on receptacles are the small ones
        found = [a for a in found if a.size_xyz[1] < HOUSE_PLANT_MAX_HEIGHT] or found
    if category == "Faucet":
        prefix = "Bathroom_Faucet" if room_type == "Bathroom" else "Kitchen_Faucet"
        found = [a for a in found if a.asset_id.startswith(prefix)] or found
        if room_type == "Bathroom":  # wide faucets: the bath task puts things on them
            found = [a for a in found if a.size_xyz[0] >= 0.3] or found
    if category == "Sink" and room_type == "Bathroom":
        found = [a for a in found if a.size_xyz[1] >= 0.5] or found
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


def _fits(b: _Build, room: _Room, fp: Rect, side: str | None, mine: list[Rect], zones: list[Rect],
          ignore: Sequence[Rect] = (), loose: bool = False) -> bool:
    """Return whether a footprint may join the room: inside it, off the keep-out zones, 5 cm clear
    of the other furniture (``ignore`` aside: a chair's own table), the floor still walkable and
    every piece that must be (anchors, required pieces) still approachable; a ``loose`` piece may
    itself end up hemmed in, as ProcTHOR, which checks no approach, leaves some."""
    if not fp.inside(room.rect) or any(fp.overlaps(z) for z in zones):
        return False
    if any(fp.near(o, 0.05) for o in mine if o not in ignore):
        return False
    spare = [*b.loose, fp] if loose else b.loose
    return (side is not None and not ignore and _isolated(fp, side, room.rect, mine)) or \
        room_walkable(room.rect, b.doors, [*mine, fp], spare)


def _furniture_node(b: _Build, room: _Room, category: str, asset: Asset, centre: tuple[float, float],
                    ry: float) -> Node:
    """Return a floor piece of ``asset`` standing at ``centre`` turned by ProcTHOR rotation ``ry``
    (degrees about the vertical): box and parts computed by the importer's own functions, from the
    same position and rotation a ProcTHOR house would give."""
    h = asset.size_xyz[1]
    obj = {"position": {"x": centre[0], "y": h / 2, "z": centre[1]}, "rotation": {"x": 0.0, "y": ry, "z": 0.0}}
    box = object_box(obj, asset)
    parts = object_parts(obj, asset)
    box = Box(tuple(_r(v) for v in box.center), tuple(_r(v) for v in box.size), _r(box.yaw % 360.0))  # type: ignore[arg-type]
    if parts:
        parts = tuple(Part(tuple(_r(v) for v in q.center), tuple(_r(v) for v in q.size), _r(q.yaw))  # type: ignore[arg-type]
                      for q in parts)
    return Node(id=room.next_id(category), category=category, kind="receptacle", level=2, room=room.id, box=box,
                supports=asset.receptacle, container=is_container(asset), open=False if asset.openable else None,
                asset_id=asset.asset_id, parts=parts or None)


def _hull(node: Node) -> Rect:
    return Rect(*node.box.footprint())  # type: ignore[union-attr]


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
        node = _furniture_node(b, room, "CounterTop", asset, fp.centre, ry)
        if _opens_to_room(node.parts or (), fp, r) and _fits(b, room, fp, None, mine, zones):
            return node
        room.counter -= 1  # the id was not used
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


def tuck_chairs(b: _Build, room: _Room, table: Node, side: str) -> list[Node]:
    """Set chairs at the free edges of ``table`` (standing against wall ``side``), as ProcTHOR's
    chair-diningtable and desk-with-chair groups do: a Desk one in front, a DiningTable up to two
    per free edge (one per CHAIR_PITCH of it), each facing the table, pushed TUCK_M (± CHAIR_DTUCK) under
    its top and turned by up to CHAIR_DTHETA; a chair that does not fit is left out."""
    choices = _asset_choices("Chair", room.type)
    tb = _hull(table)
    front = {"S": "N", "N": "S", "W": "E", "E": "W"}[side]
    edges = [front] if table.category == "Desk" else [e for e in ("S", "N", "W", "E") if e != side]
    zones = keep_out_zones(room.rect, b.doors)
    mine = b.footprints[room.id]
    out = []
    for edge in edges:
        along = tb.w if edge in ("S", "N") else tb.h
        n = 1 if table.category == "Desk" else min(2, int(along / CHAIR_PITCH))
        for k in range(n):
            asset = choices[b.rng.randrange(len(choices))]
            cw, _, cd = asset.size_xyz
            tuck = TUCK_M + b.rng.uniform(-CHAIR_DTUCK, CHAIR_DTUCK)
            t = (k + 0.5) / n + b.rng.uniform(-0.05, 0.05)
            if edge in ("S", "N"):
                cx = tb.x0 + t * tb.w
                cy = tb.y0 - cd / 2 + tuck if edge == "S" else tb.y1 + cd / 2 - tuck
            else:
                cy = tb.y0 + t * tb.h
                cx = tb.x0 - cd / 2 + tuck if edge == "W" else tb.x1 + cd / 2 - tuck
            ry = {"S": 0.0, "N": 180.0, "W": 90.0, "E": 270.0}[edge] + round(b.rng.uniform(-CHAIR_DTHETA, CHAIR_DTHETA))
            chair = _furniture_node(b, room, "Chair", asset, (_r(cx), _r(cy)), ry % 360.0)
            fp = _hull(chair)
            if not _fits(b, room, fp, None, mine, zones, ignore=[tb], loose=True):
                room.counter -= 1
                continue
            mine.append(fp)
            b.loose.append(fp)
            b.scene.add(chair, room.id, "on")
            out.append(chair)
    return out


def put_television(b: _Build, room: _Room, stand: Node) -> Node | None:
    """Stand a Television in the middle of ``stand``'s top, facing the room (ProcTHOR's "television"
    group: the TV above its stand at the group's centre); None when no Television asset fits."""
    sb = stand.box
    turned = sb.yaw in (90.0, 270.0)
    length, depth = (sb.size[1], sb.size[0]) if turned else (sb.size[0], sb.size[1])
    fits = [a for a in _assets_of("Television") if a.size_xyz[0] <= length - 0.04 and a.size_xyz[2] <= depth - 0.04]
    if not fits:
        return None
    a = fits[b.rng.randrange(len(fits))]
    w, h, d = a.size_xyz
    size = (d, w, h) if turned else (w, d, h)
    node = Node(id=room.next_id("Television"), category="Television", kind="object", level=3, room=room.id,
                box=Box((sb.center[0], sb.center[1], _r(sb.top + h / 2)), tuple(_r(v) for v in size), sb.yaw),  # type: ignore[arg-type]
                pickupable=a.pickupable, supports=a.supports, container=is_container(a),
                open=False if a.openable else None, asset_id=a.asset_id)
    b.scene.add(node, stand.id, "on")
    return node


def put_pillows(b: _Build, room: _Room, bed: Node, side: str, count: int) -> list[Node]:
    """Lay ``count`` pillows at the head of ``bed`` (its ``side`` wall), as ProcTHOR's single- and
    double-pillow groups do: centred PILLOW_FROM_HEAD_M from the head edge, one in the middle or
    two at its left and right edges 5 cm in. Return the nodes (a pillow that does not fit is left out)."""
    fp = _hull(bed)
    choices = _asset_choices("Pillow", room.type)
    out = []
    for k in range(count):
        a = choices[b.rng.randrange(len(choices))]
        pw, ph, pd = a.size_xyz
        across = fp.w if side in ("S", "N") else fp.h
        if pw + 0.1 > across / count or pd + 0.05 > (fp.h if side in ("S", "N") else fp.w):
            continue
        t = 0.0 if count == 1 else (-1 if k == 0 else 1) * (across / 2 - 0.05 - pw / 2)
        head = max(PILLOW_FROM_HEAD_M, pd / 2 + 0.02)
        cx, cy = fp.centre
        if side in ("S", "N"):
            cx, cy, size = cx + t, (fp.y0 + head if side == "S" else fp.y1 - head), (pw, pd, ph)
        else:
            cx, cy, size = (fp.x0 + head if side == "W" else fp.x1 - head), cy + t, (pd, pw, ph)
        node = Node(id=room.next_id("Pillow"), category="Pillow", kind="object", level=3, room=room.id,
                    box=Box((_r(cx), _r(cy), _r(bed.box.top + ph / 2)), tuple(_r(v) for v in size), bed.box.yaw),  # type: ignore[union-attr, arg-type]
                    pickupable=a.pickupable, supports=a.supports, container=is_container(a),
                    open=False if a.openable else None, asset_id=a.asset_id)
        b.scene.add(node, bed.id, "on")
        out.append(node)
    return out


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


# ------------------------------------------------------------------------------ small objects
def _spot_in_part(b: _Build, q: Part, w: float, d: float, margin: float, taken, front_to=None):
    """Return a free (x, y) centre for a w x d footprint lying wholly on part ``q`` (shrunk by
    ``margin``), or None after a dozen tries; ``front_to``: within the FRONT_SHARE of the part's
    depth nearest that point."""
    hu, hv = q.size[0] / 2, q.size[1] / 2
    if min(hu, hv) * 2 < min(w, d) + 2 * margin:
        return None
    lo, hi = [-hu, -hv], [hu, hv]
    if front_to is not None:  # the front share of the shorter axis, on the side facing the room
        k = 0 if q.size[0] < q.size[1] else 1
        sign = 1.0 if q.local(front_to)[k] > 0 else -1.0
        span = (hi[k] - lo[k]) * FRONT_SHARE + (w if k == 0 else d)
        lo[k], hi[k] = (hi[k] - span, hi[k]) if sign > 0 else (lo[k], lo[k] + span)
    for _ in range(12):
        c = q.world((b.rng.uniform(lo[0], hi[0]), b.rng.uniform(lo[1], hi[1])))
        fp = Rect(c[0] - w / 2, c[1] - d / 2, c[0] + w / 2, c[1] + d / 2)
        corners = ((fp.x0, fp.y0), (fp.x1, fp.y0), (fp.x1, fp.y1), (fp.x0, fp.y1))
        if all(q.contains_xy(p, margin) for p in corners) and not any(fp.near(t, gap) for t, gap in taken):
            return c
    return None


def _surface_spot(b: _Build, host: Node, w: float, d: float, halo: float,
                  front: bool = False) -> tuple[float, float] | None:
    """Return a free (x, y) centre for a w x d footprint on ``host``'s top, ``halo`` clear of the
    objects already there (TASK_HALO of objects placed for ``require``); ``front``: within the
    FRONT_SHARE of positions nearest the room, so nothing sampled later stands between the robot
    and it. On furniture with ``parts`` (an L/U counter, a turned chair) the footprint lies on one
    part, drawn by area. None when nothing fits in a dozen tries."""
    x0, y0, x1, y1 = host.box.footprint()
    margin = 0.02
    if w > (x1 - x0) - 2 * margin or d > (y1 - y0) - 2 * margin:
        return None
    taken = [(Rect(*b.scene.node(c).box.footprint()), TASK_HALO if c in b.required else halo)
             for c in b.scene.children(host.id) if b.scene.node(c).box is not None]
    if host.parts:
        parts = list(host.parts)
        q = parts[0] if len(parts) == 1 else \
            parts[_pick_weighted(b.rng, [p.size[0] * p.size[1] for p in parts])]
        centre = b.rects[host.room].centre if (front and host.room in b.rects) else None
        return _spot_in_part(b, q, w, d, margin, taken, centre)
    xr = [x0 + margin + w / 2, x1 - margin - w / 2]
    yr = [y0 + margin + d / 2, y1 - margin - d / 2]
    if host.kind == "receptacle" and not host.container:  # its receptacle surface (SURFACE)
        (d0, d1), (w0, w1) = SURFACE.get(host.category, DEFAULT_SURFACE)
        depth_x = host.box.yaw in (90.0, 270.0)
        back_low = host.box.yaw in (0.0, 90.0)  # the wall side is the low coordinate
        dr, wr = (xr, yr) if depth_x else (yr, xr)
        lo, hi = (x0, x1) if depth_x else (y0, y1)
        f0, f1 = (d0, d1) if back_low else (1 - d1, 1 - d0)
        dr[0], dr[1] = max(dr[0], lo + f0 * (hi - lo)), min(dr[1], lo + f1 * (hi - lo))
        lo, hi = (y0, y1) if depth_x else (x0, x1)
        wr[0], wr[1] = max(wr[0], lo + w0 * (hi - lo)), min(wr[1], lo + w1 * (hi - lo))
        if dr[0] > dr[1] or wr[0] > wr[1]:
            return None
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


def _pick_weighted(rng: random.Random, weights: Sequence[float]) -> int:
    r = rng.uniform(0, sum(weights))
    acc = 0.0
    for k, wt in enumerate(weights):
        acc += wt
        if r <= acc:
            return k
    return len(weights) - 1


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
    for _ in range(4 if required else 1):  # ProcTHOR draws one asset per spawn and drops a failed one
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
    """Return whether a small object of ``category`` may spawn in a room of ``room_type``: its room
    weight is not 0 and it is no structure (a Window is part of a wall, never set on a table)."""
    pa = load_database("placement-annotations.json")
    if pa["isStructure"].get(category):
        return False
    v = pa[PRIOR_KEY[room_type]].get(category, 1)
    return v is None or int(v) > 0


def _in_room(b: _Build, room: _Room, category: str) -> bool:
    return any(n.room == room.id for n in b.scene.by_category(category))


def populate(b: _Build, room: _Room, host: Node) -> list[Node]:
    """Draw small objects for ``host`` as ProcTHOR's small-object sampler does (see ``PARENT_BIAS``
    in :mod:`.gen_plan`): each object type of its receptacle prior spawns with p + the parent's and
    the child's bias + the house's, then 1-3 of it; a type the room never holds, a floor type, one
    only sinks carry, one ``b.avoid`` keeps off this host, or a second of a type that is one per room
    is left out, and so is an object that does not fit. Return the nodes placed."""
    out: list[Node] = []
    floor = set(floor_categories())
    bias = PARENT_BIAS.get(host.category, DEFAULT_PARENT_BIAS) + b.house_bias
    groups = []
    for cat, p in receptacle_prior(host.category).items():
        if cat in floor or cat in NOT_SAMPLED or not _room_allows(room.type, cat) or b.avoid.get(cat) == host.category:
            continue
        if b.rng.random() <= p + bias + CHILD_BIAS.get(cat, 0.0):
            groups.append((cat, p))
    b.rng.shuffle(groups)
    for cat, p in groups:
        count = 1
        while b.rng.random() <= p:
            count += 1
            if count >= MAX_OF_TYPE_ON_RECEPTACLE:
                break
        for _ in range(count):
            if not _multiple_per_room(cat) and _in_room(b, room, cat):
                break
            if host.container and b.rng.random() >= P_SPAWN_INSIDE:
                continue
            node = place_object(b, host, cat, room)
            if node is not None:
                out.append(node)
    return out


def hang_paintings(b: _Build, room: _Room) -> list[Node]:
    """Hang up to a drawn number of paintings (PAINTINGS_PER_ROOM) on the walls of ``room``, as
    ProcTHOR's wall objects do: off the doors, never over furniture taller than
    NO_PAINTINGS_ABOVE_M (and above what they hang over), apart from each other, no asset twice in
    the house; each a thin receptacle node against its wall. Return the nodes."""
    counts, weights = PAINTINGS_PER_ROOM
    n = counts[_pick_weighted(b.rng, weights)]
    used = {x.asset_id for x in b.scene.by_category("Painting")}
    zones = keep_out_zones(room.rect, b.doors)[:-1]
    furniture = [x for x in b.scene.receptacles(room.id) if x.box is not None]
    out: list[Node] = []
    for _ in range(n):
        for _try in range(10):
            choices = [a for a in _assets_of("Painting") if a.asset_id not in used]
            if not choices:
                return out
            asset = choices[b.rng.randrange(len(choices))]
            w, h, d = asset.size_xyz
            side, length = _sides(room.rect)[b.rng.randrange(4)]
            if w > length - 0.2:
                continue
            offset = round(b.rng.uniform(0.1, length - w - 0.1) / 0.05) * 0.05
            fp, yaw = _footprint_on(room.rect, side, offset, w, d)
            if any(fp.grow(0.05).overlaps(z) for z in zones):
                continue
            below = [x for x in furniture if fp.grow(0.02).overlaps(_hull(x))]
            if any(x.box.top > NO_PAINTINGS_ABOVE_M for x in below):  # type: ignore[union-attr]
                continue
            floor = max([x.box.top + 0.05 for x in below if x.category != "Painting"], default=0.0)  # type: ignore[union-attr]
            cz = b.rng.uniform(*PAINTING_Z)
            if cz - h / 2 < floor or any(x.category == "Painting" for x in below):
                continue
            cx, cy = fp.centre
            node = Node(id=room.next_id("Painting"), category="Painting", kind="receptacle", level=2, room=room.id,
                        box=Box((_r(cx), _r(cy), _r(cz)), (_r(fp.w), _r(fp.h), _r(h)), yaw),
                        supports=asset.receptacle, container=False, open=None, asset_id=asset.asset_id)
            b.scene.add(node, room.id, "on")
            furniture.append(node)
            used.add(asset.asset_id)
            out.append(node)
            break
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


