"""House generator, part 2: the build state the furnishing steps share (rooms with their id counters,
footprints per room, the required and hemmed-in pieces) and their placement primitives: the assets a
type is drawn from, a footprint against a wall, the fit check (keep-out zones, walkable floor), a
piece's box and parts as the importer computes them, a weighted draw (:mod:`epog_cli.scene.generator`
documents the method)."""

from __future__ import annotations

import random
from dataclasses import dataclass, field, replace
from functools import lru_cache
from typing import Mapping, Sequence

from epog_cli.scene.assets import Asset, assets_of_type
from epog_cli.scene.floorgrid import CELL, ROBOT_CLEARANCE, Rect, room_walkable
from epog_cli.scene.model import Box, Door, Node, Part, Scene
# furniture gets its box and parts exactly as the importer decides
from epog_cli.scene.procthor import is_container, object_box, object_parts
from epog_cli.scene.gen_plan import HOUSE_PLANT_MAX_HEIGHT, _r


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


def _furniture_node(room: _Room, category: str, asset: Asset, centre: tuple[float, float], ry: float) -> Node:
    """Return a floor piece of ``asset`` standing at ``centre`` turned by ProcTHOR rotation ``ry``
    (degrees about the vertical): box and parts computed by the importer's own functions, from the
    same position and rotation a ProcTHOR house would give. It has no id yet: :func:`_named` gives it
    the room's next one once it fits."""
    h = asset.size_xyz[1]
    obj = {"position": {"x": centre[0], "y": h / 2, "z": centre[1]}, "rotation": {"x": 0.0, "y": ry, "z": 0.0}}
    box = object_box(obj, asset)
    parts = object_parts(obj, asset)
    box = Box(tuple(_r(v) for v in box.center), tuple(_r(v) for v in box.size), _r(box.yaw % 360.0))  # type: ignore[arg-type]
    if parts:
        parts = tuple(Part(tuple(_r(v) for v in q.center), tuple(_r(v) for v in q.size), _r(q.yaw))  # type: ignore[arg-type]
                      for q in parts)
    return Node(id="", category=category, kind="receptacle", level=2, room=room.id, box=box,
                supports=asset.receptacle, container=is_container(asset), open=False if asset.openable else None,
                asset_id=asset.asset_id, parts=parts or None)


def _named(room: _Room, node: Node) -> Node:
    """Return ``node`` with the next id ``room`` gives its category (drawn for a piece that fits, so
    the ids of a room's pieces count up without gaps)."""
    return replace(node, id=room.next_id(node.category))


def _hull(node: Node) -> Rect:
    return Rect(*node.box.footprint())  # type: ignore[union-attr]


def _pick_weighted(rng: random.Random, weights: Sequence[float]) -> int:
    r = rng.uniform(0, sum(weights))
    acc = 0.0
    for k, wt in enumerate(weights):
        acc += wt
        if r <= acc:
            return k
    return len(weights) - 1
