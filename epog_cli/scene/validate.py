"""Validation of ProcTHOR house JSON (before import) and of scenes (after import or generation).

:func:`validate_house` checks the structure of a ProcTHOR house so that the importer never meets
a surprise; :func:`validate_scene` checks the geometry of a finished :class:`Scene` (objects in
their rooms, children not below their parents, doors on room boundaries). Both raise
:class:`~epog_cli.errors.SceneFormatError` naming the file, the node and the field.

The small plane-geometry helpers the checks need (polygon area, simplicity, point in polygon,
distances) live here too; they take plain ``(x, y)`` tuples.
"""

from __future__ import annotations

import math
from typing import Any, Sequence

from epog_cli.errors import SceneFormatError, quoted
from epog_cli.scene.assets import assets
from epog_cli.scene.labels import is_safe_category, is_safe_id
from epog_cli.scene.limits import (MAX_ANGLE, MAX_COORDINATE_M, MAX_NESTING, SCALE_FIX, house_size_problem, number_problem,
                                   scene_size_problem)
from epog_cli.scene.model import Point, Scene

HOUSE_KEYS = ("rooms", "objects", "doors", "walls")
HOUSE_ID = "house"  # id of the level-0 node the importer creates; reserved
EXTERIOR = "exterior"  # the room of a wall that faces outside (allowed by the scene model)
EXTERIOR_PREFIX = "wall|exterior|"  # ProcTHOR's id of an outer wall segment
ASSET_FIX = "use an assetId of procthor's databases/asset-database.json"
ID_FIX = "ids may use only letters, digits and _ | . - (at most 80 characters)"
CATEGORY_FIX = "types may use only letters and digits, starting with a letter"

ROOM_TOLERANCE = 0.3  # m: how far outside its room polygon a receptacle's centre may be
SUPPORT_TOLERANCE = 0.05  # m: how far below its parent's underside a child may reach
DOOR_TOLERANCE = 0.05  # m: how far from a room boundary / wall a door end may be


# ------------------------------------------------------------------------------ geometry
def polygon_area(poly: Sequence[Point]) -> float:
    """Return the signed area of ``poly`` (shoelace formula; positive if counter-clockwise)."""
    s = 0.0
    for (x0, y0), (x1, y1) in zip(poly, [*poly[1:], poly[0]]):
        s += x0 * y1 - x1 * y0
    return s / 2


def _orient(a: Point, b: Point, c: Point) -> float:
    return (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])


def _on_segment(a: Point, b: Point, p: Point, eps: float = 1e-12) -> bool:
    return (min(a[0], b[0]) - eps <= p[0] <= max(a[0], b[0]) + eps
            and min(a[1], b[1]) - eps <= p[1] <= max(a[1], b[1]) + eps)


def segments_intersect(a: Point, b: Point, c: Point, d: Point, eps: float = 1e-12) -> bool:
    """Return whether the closed segments ab and cd share a point."""
    o1, o2, o3, o4 = _orient(a, b, c), _orient(a, b, d), _orient(c, d, a), _orient(c, d, b)
    if ((o1 > eps and o2 < -eps) or (o1 < -eps and o2 > eps)) and \
            ((o3 > eps and o4 < -eps) or (o3 < -eps and o4 > eps)):
        return True
    return any(abs(o) <= eps and _on_segment(p, q, r)
               for o, p, q, r in ((o1, a, b, c), (o2, a, b, d), (o3, c, d, a), (o4, c, d, b)))


def polygon_is_simple(poly: Sequence[Point]) -> bool:
    """Return whether no two non-adjacent edges of ``poly`` touch (no self-intersection)."""
    n = len(poly)
    edges = [(poly[i], poly[(i + 1) % n]) for i in range(n)]
    for i in range(n):
        for j in range(i + 1, n):
            if j == i + 1 or (i == 0 and j == n - 1):
                continue  # adjacent edges share a vertex by construction
            if segments_intersect(*edges[i], *edges[j]):
                return False
    return True


def point_in_polygon(p: Point, poly: Sequence[Point]) -> bool:
    """Return whether ``p`` lies strictly inside ``poly`` (even-odd ray casting)."""
    x, y = p
    inside = False
    for (x0, y0), (x1, y1) in zip(poly, [*poly[1:], poly[0]]):
        if (y0 > y) != (y1 > y):
            xc = x0 + (y - y0) * (x1 - x0) / (y1 - y0)
            if xc > x:
                inside = not inside
    return inside


def segment_distance(p: Point, a: Point, b: Point) -> float:
    """Return the distance from ``p`` to the segment ab."""
    dx, dy = b[0] - a[0], b[1] - a[1]
    L2 = dx * dx + dy * dy
    t = 0.0 if L2 == 0 else max(0.0, min(1.0, ((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / L2))
    return math.hypot(p[0] - (a[0] + t * dx), p[1] - (a[1] + t * dy))


def boundary_distance(p: Point, poly: Sequence[Point]) -> float:
    """Return the distance from ``p`` to the boundary of ``poly``."""
    return min(segment_distance(p, a, b) for a, b in zip(poly, [*poly[1:], poly[0]]))


def polygon_distance(p: Point, poly: Sequence[Point]) -> float:
    """Return 0 if ``p`` is inside ``poly``, else its distance to the polygon."""
    return 0.0 if point_in_polygon(p, poly) else boundary_distance(p, poly)


def polygon_problem(poly: Sequence[Point]) -> str | None:
    """Return what is wrong with a floor polygon (fewer than 3 vertices, self-intersection,
    zero area), or ``None`` if it is fine. Coordinates must already be finite."""
    if len(poly) < 3:
        return f"a polygon needs at least 3 vertices, got {len(poly)}"
    if not polygon_is_simple(poly):
        return "polygon intersects itself"
    if abs(polygon_area(poly)) < 1e-9:
        return "polygon has zero area"
    return None


# ------------------------------------------------------------------------ house checks
class _HouseChecker:
    """Walks a house dict; every failure names file, node and field."""

    def __init__(self, file: str) -> None:
        self.file = file
        self.node_ids: set[str] = {HOUSE_ID}

    def fail(self, node: str | None, fld: str | None, problem: str, fix: str = "") -> None:
        raise SceneFormatError(self.file, node, fld, problem, fix)

    def field(self, d: dict, key: str, node: str, typ: type | tuple = object) -> Any:
        if key not in d:
            self.fail(node, key, "missing field", "every ProcTHOR house element needs it")
        v = d[key]
        if not isinstance(v, typ):
            name = typ.__name__ if isinstance(typ, type) else "/".join(t.__name__ for t in typ)
            self.fail(node, key, f"expected {name}, got {type(v).__name__}")
        return v

    def element(self, d: Any, where: str) -> str:
        """Check that ``d`` is an object with a safe ``id``; return the id (for messages)."""
        if not isinstance(d, dict):
            self.fail(where, None, f"expected an object, got {type(d).__name__}")
        nid = self.field(d, "id", where, str)
        if not is_safe_id(nid):
            self.fail(nid, "id", f"unsafe label {quoted(nid)}", ID_FIX)
        return nid

    def new_node_id(self, nid: str) -> None:
        if nid in self.node_ids:
            problem = "id reserved for the house node" if nid == HOUSE_ID else "duplicate id"
            self.fail(nid, "id", problem, "give every room and object its own id")
        self.node_ids.add(nid)

    def number(self, v: Any, node: str, fld: str, bound: float = MAX_COORDINATE_M) -> float:
        problem = number_problem(v, bound)
        if problem:
            self.fail(node, fld, problem)
        return float(v)

    def vec3(self, v: Any, node: str, fld: str, bound: float = MAX_COORDINATE_M) -> tuple[float, float, float]:
        if not isinstance(v, dict):
            self.fail(node, fld, "expected an object with x, y, z")
        for k in "xyz":
            if k not in v:
                self.fail(node, f"{fld}.{k}", "missing coordinate")
        return (self.number(v["x"], node, f"{fld}.x", bound), self.number(v["y"], node, f"{fld}.y", bound),
                self.number(v["z"], node, f"{fld}.z", bound))

    def points(self, v: Any, node: str, fld: str) -> list[tuple[float, float, float]]:
        if not isinstance(v, list):
            self.fail(node, fld, f"expected a list of points, got {type(v).__name__}")
        return [self.vec3(p, node, f"{fld}[{i}]") for i, p in enumerate(v)]

    # ---- elements ------------------------------------------------------------------
    def room(self, r: Any, i: int) -> str:
        rid = self.element(r, f"rooms[{i}]")
        self.new_node_id(rid)
        rtype = self.field(r, "roomType", rid)
        if not is_safe_category(rtype):
            self.fail(rid, "roomType", f"unsafe label {quoted(rtype)}", CATEGORY_FIX)
        poly = [(x, z) for x, _, z in self.points(self.field(r, "floorPolygon", rid), rid, "floorPolygon")]
        problem = polygon_problem(poly)
        if problem:
            self.fail(rid, "floorPolygon", problem, "give the room a simple polygon of 3 or more vertices")
        return rid

    def obj(self, o: Any, where: str, depth: int = 0) -> None:
        oid = self.element(o, where)
        if depth > MAX_NESTING:
            self.fail(oid, "children", f"objects nested more than {MAX_NESTING} deep", "a house nests two or three")
        self.new_node_id(oid)
        aid = self.field(o, "assetId", oid, str)
        asset = assets().get(aid)
        if asset is None:
            self.fail(oid, "assetId", f"unknown asset {quoted(aid)}", ASSET_FIX)
        if not is_safe_id(aid):
            self.fail(oid, "assetId", f"unsafe label {quoted(aid)}", ID_FIX)
        if not is_safe_category(asset.object_type):
            self.fail(oid, "assetId", f"asset has unsafe objectType {quoted(asset.object_type)}", ASSET_FIX)
        self.vec3(self.field(o, "position", oid), oid, "position")
        if "rotation" in o:
            self.vec3(o["rotation"], oid, "rotation", MAX_ANGLE)
        children = o.get("children", [])
        if not isinstance(children, list):
            self.fail(oid, "children", f"expected a list, got {type(children).__name__}")
        for j, c in enumerate(children):
            self.obj(c, f"{oid}.children[{j}]", depth + 1)

    def wall(self, w: Any, i: int, rooms: set[str], seen: dict[str, tuple]) -> None:
        wid = self.element(w, f"walls[{i}]")
        if wid in seen:
            self.fail(wid, "id", "duplicate wall id", "give every wall its own id")
        room = self.field(w, "roomId", wid, str)
        if room not in rooms and room != EXTERIOR:
            self.fail(wid, "roomId", f"names no room of this house: {quoted(room)}",
                      f"use a room id or {quoted(EXTERIOR)} for a wall facing outside")
        seen[wid] = wall_floor_segment(self.points(self.field(w, "polygon", wid), wid, "polygon"))
        a, b = seen[wid]
        if math.dist(a, b) < 1e-6:
            self.fail(wid, "polygon", "wall has no length on the floor", "give it two distinct floor vertices")

    def door(self, d: Any, i: int, rooms: set[str], walls: dict[str, tuple], seen: set[str],
             exterior: set[str]) -> None:
        did = self.element(d, f"doors[{i}]")
        if did in seen:
            self.fail(did, "id", "duplicate door id", "give every door its own id")
        seen.add(did)
        for key in ("room0", "room1"):
            if self.field(d, key, did, str) not in rooms and d[key] != EXTERIOR:
                self.fail(did, key, f"names no room of this house: {quoted(d[key])}")
        for key in ("wall0", "wall1"):
            if self.field(d, key, did, str) not in walls:
                self.fail(did, key, f"names no wall of this house: {quoted(d[key])}")
        inner = {d["room0"], d["room1"]} - {EXTERIOR}
        outside = d["wall0"] in exterior or d["wall1"] in exterior or EXTERIOR in (d["room0"], d["room1"])
        if not inner:
            self.fail(did, "room0", "a door needs a room on at least one side")
        if outside and len(inner) > 1:
            self.fail(did, "wall1", f"a door on an exterior wall joins two rooms ({quoted(d['room0'])}, {quoted(d['room1'])})",
                      "a front door names its one room as room0 and room1")
        if not outside and d["room0"] == d["room1"]:
            self.fail(did, "room1", "a door between a room and itself on an inner wall",
                      "name the room on the wall's other side, or an exterior wall as wall1")
        hole = self.points(self.field(d, "holePolygon", did), did, "holePolygon")
        if len(hole) < 2:
            self.fail(did, "holePolygon", "a door hole needs two corners")
        a, b = walls[d["wall0"]]
        lo, hi = min(p[0] for p in hole), max(p[0] for p in hole)
        if lo < -DOOR_TOLERANCE or hi > math.dist(a, b) + DOOR_TOLERANCE or hi - lo <= 0:
            self.fail(did, "holePolygon", f"hole x range [{lo:.3f}, {hi:.3f}] does not fit on wall0 "
                      f"(length {math.dist(a, b):.3f} m)")


def is_exterior_wall(wall: dict) -> bool:
    """Return whether a ProcTHOR wall faces outside: ``roomId`` ``"exterior"`` (ProcTHOR-10k) or an id
    ``wall|exterior|...`` (older houses name the room it backs)."""
    return wall.get("roomId") == EXTERIOR or str(wall.get("id", "")).startswith(EXTERIOR_PREFIX)


def wall_floor_segment(points: Sequence[tuple[float, float, float]]) -> tuple[Point, Point]:
    """Return the floor segment (first, second vertex at the lowest height, in polygon order) of a
    ProcTHOR wall polygon given as (x, y-up, z) points, in the scene's (x, y) plane."""
    if not points:
        return (0.0, 0.0), (0.0, 0.0)
    low = min(p[1] for p in points)
    floor = [(p[0], p[2]) for p in points if abs(p[1] - low) < 1e-6]
    if len(floor) < 2:
        return floor[0], floor[0]
    return floor[0], floor[1]


def validate_house(house: Any, file: str) -> None:
    """Return ``None`` if ``house`` is a well-formed ProcTHOR house; raise SceneFormatError naming
    ``file``, the node and the field of the first problem otherwise."""
    ck = _HouseChecker(file)
    if not isinstance(house, dict):
        ck.fail(None, None, f"expected a JSON object (a ProcTHOR house), got {type(house).__name__}")
    for key in HOUSE_KEYS:
        if key not in house:
            ck.fail(None, key, "missing field", "a ProcTHOR house has rooms, objects, doors and walls")
        if not isinstance(house[key], list):
            ck.fail(None, key, f"expected a list, got {type(house[key]).__name__}")
    rooms = {ck.room(r, i) for i, r in enumerate(house["rooms"])}
    if not rooms:
        ck.fail(None, "rooms", "a house needs at least one room")
    too_big = house_size_problem(house)
    if too_big:
        ck.fail(None, None, too_big, SCALE_FIX)
    for i, o in enumerate(house["objects"]):
        ck.obj(o, f"objects[{i}]")
    walls: dict[str, tuple] = {}
    for i, w in enumerate(house["walls"]):
        ck.wall(w, i, rooms, walls)
    exterior = {w["id"] for w in house["walls"] if is_exterior_wall(w)}
    doors: set[str] = set()
    for i, d in enumerate(house["doors"]):
        ck.door(d, i, rooms, walls, doors, exterior)


# ------------------------------------------------------------------------ scene checks
def _fail(file: str, node: str | None, fld: str | None, problem: str, fix: str = "") -> None:
    raise SceneFormatError(file, node, fld, problem, fix)


def _check_rooms(scene: Scene, file: str) -> None:
    for r in scene.rooms():
        problem = "room has no floor polygon" if r.polygon is None else polygon_problem(r.polygon)
        if problem:
            _fail(file, r.id, "polygon", problem)


def _check_placement(scene: Scene, file: str) -> None:
    polys = {r.id: r.polygon for r in scene.rooms()}
    for n in scene.nodes():
        if n.kind not in ("receptacle", "object"):
            continue
        if n.box is None:
            _fail(file, n.id, "box", f"{n.kind} without a box")
        if n.room not in polys:
            _fail(file, n.id, "room", f"names no room of this scene: {quoted(n.room)}")
        parent_id = scene.parent(n.id)
        if parent_id is None:
            _fail(file, n.id, "links", f"{n.kind} has no parent")
        parent = scene.node(parent_id)  # type: ignore[arg-type]
        if n.kind == "receptacle":
            if parent.kind != "room" or parent.id != n.room:
                _fail(file, n.id, "room", f"receptacle hangs under {quoted(parent.id)}, not under its room {quoted(n.room)}")
            d = polygon_distance(n.box.center[:2], polys[n.room])  # type: ignore[union-attr, index]
            if d > ROOM_TOLERANCE:
                _fail(file, n.id, "box.center", f"centre lies {d:.2f} m outside room {quoted(n.room)}")
            continue
        if parent.kind not in ("receptacle", "object"):
            _fail(file, n.id, "level", f"object hangs under {parent.kind} {quoted(parent.id)}")
        if n.room != parent.room:
            _fail(file, n.id, "room", f"room {quoted(n.room)} differs from its parent's {quoted(parent.room)}")
        if n.box.bottom < parent.box.bottom - SUPPORT_TOLERANCE:  # type: ignore[union-attr]
            _fail(file, n.id, "box.center", f"object reaches {parent.box.bottom - n.box.bottom:.2f} m "  # type: ignore[union-attr]
                  f"below the underside of its parent {quoted(parent.id)}")
        if scene.relation(n.id) == "in" and not parent.container:
            _fail(file, n.id, "relation", f"'in' under {quoted(parent.id)}, which is not a container")


def _check_doors(scene: Scene, file: str) -> None:
    polys = {r.id: r.polygon for r in scene.rooms()}
    for d in scene.doors:
        if d.room0 == d.room1:
            _fail(file, d.id, "room1", "a door must connect two different rooms")
        for key, rid in (("room0", d.room0), ("room1", d.room1)):
            if rid not in polys:
                _fail(file, d.id, key, f"names no room of this scene: {quoted(rid)}")
            for p in (d.p0, d.p1):
                dist = boundary_distance(p, polys[rid])  # type: ignore[arg-type]
                if dist > DOOR_TOLERANCE:
                    _fail(file, d.id, "p0/p1", f"door end {p} lies {dist:.2f} m off the boundary of {quoted(rid)}")
    for w in scene.walls:
        if w.room not in polys and w.room != EXTERIOR:
            _fail(file, w.id, "room", f"names no room of this scene: {quoted(w.room)}")


def check_scene_size(scene: Scene, file: str) -> None:
    """Return ``None`` if ``scene`` is within the size limits (:mod:`epog_cli.scene.limits`); raise
    SceneFormatError naming ``file`` and the broken limit otherwise."""
    too_big = scene_size_problem(scene)
    if too_big:
        _fail(file, None, None, too_big, SCALE_FIX)


def validate_scene(scene: Scene, file: str) -> None:
    """Return ``None`` if ``scene`` is geometrically sound (valid room polygons, within the size
    limits, receptacles inside
    their rooms, objects in their parent's room and not below its underside, ``in`` only under
    containers, doors on the boundaries of the two rooms they connect); raise SceneFormatError
    naming ``file``, the node and the field otherwise."""
    _check_rooms(scene, file)
    check_scene_size(scene, file)
    _check_placement(scene, file)
    _check_doors(scene, file)
