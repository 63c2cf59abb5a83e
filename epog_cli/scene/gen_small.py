"""House generator, part 5: small objects — ProcTHOR's small-object sampler per receptacle
(:func:`populate`), one object on or in a host (:func:`place_object`: a free spot on its surface or a
shelf inside) and the objects a task requires (:func:`require_object`)
(:mod:`epog_cli.scene.generator` documents the method)."""

from __future__ import annotations

import random
from typing import Sequence

from epog_cli.scene.assets import Asset, load_database
from epog_cli.scene.floorgrid import Rect
from epog_cli.scene.model import Box, Node, Part, Relation
# things go *in* a container exactly as the importer decides
from epog_cli.scene.procthor import is_container
from epog_cli.scene.gen_plan import (CHILD_BIAS, DEFAULT_PARENT_BIAS, DEFAULT_SURFACE, FRONT_SHARE, GenerationError,
                                     MAX_OF_TYPE_ON_RECEPTACLE, MOUNTED, NOT_SAMPLED, P_SPAWN_INSIDE, PARENT_BIAS,
                                     PRIOR_KEY, SURFACE, TASK_HALO, _multiple_per_room, _r, floor_categories,
                                     receptacle_prior, room_prior)
from epog_cli.scene.gen_build import _Build, _Room, _asset_choices, _pick_weighted
from epog_cli.scene.gen_furnish import place_furniture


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
