"""House generator, part 4: ProcTHOR's asset groups and wall objects — chairs tucked under a DiningTable or
Desk, a Television on its TVStand, pillows at a bed's head, paintings on the walls
(:mod:`epog_cli.scene.generator` documents the method)."""

from __future__ import annotations

from epog_cli.scene.model import Box, Node
from epog_cli.scene.procthor import is_container
from epog_cli.scene.gen_plan import (CHAIR_DTHETA, CHAIR_DTUCK, CHAIR_PITCH, NO_PAINTINGS_ABOVE_M, PAINTING_Z,
                                     PAINTINGS_PER_ROOM, PILLOW_FROM_HEAD_M, TUCK_M, _r, keep_out_zones)
from epog_cli.scene.gen_build import (_Build, _Room, _asset_choices, _assets_of, _fits, _footprint_on, _furniture_node,
                                      _hull, _named, _pick_weighted, _sides)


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
            chair = _furniture_node(room, "Chair", asset, (_r(cx), _r(cy)), ry % 360.0)
            fp = _hull(chair)
            if not _fits(b, room, fp, None, mine, zones, ignore=[tb], loose=True):
                continue
            chair = _named(room, chair)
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
