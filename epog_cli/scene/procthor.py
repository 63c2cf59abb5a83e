"""ProcTHOR house JSON → scene graph (DESIGN.md §3 "ProcTHOR import").

Frame change: ProcTHOR is (x, y up, z); the scene is (x, y = ProcTHOR z, z up = ProcTHOR y).

* one ``house`` node; one ``room`` node per ``rooms[]`` entry (category = ``roomType``);
* every top-level ``objects[]`` entry becomes a level-2 ``receptacle`` under the room whose floor
  polygon contains its position (the nearest room when it sits on a boundary); its ``children[]``
  become ``object`` nodes at parent level + 1, recursively, in the same room;
* categories, box sizes and flags come from the asset database, never from the id;
* furniture whose box is not its shape also gets ``parts`` (:func:`object_parts`): the arms of
  L- and U-shaped counters, the turned box of things standing at an odd angle;
* ``container`` = the asset opens and is a receptacle (Fridge, Microwave, Box, Safe...), except
  assets whose opening part does not enclose what stands on them (:data:`NOT_ENCLOSING`);
  every openable node starts closed (``open=False``); children of a container are ``in`` it;
* interior doors become :class:`Door` segments on their wall; front doors (on an exterior wall:
  ``room0 == room1`` and ``wall1`` is ``wall|exterior|...``) are dropped, since the robot never
  leaves the house: their hole stays wall, and outside every floor polygon nothing is walkable;
* exterior walls (``wall|exterior|...``; ``"roomId": "exterior"`` in ProcTHOR-10k) back a room's own
  wall on the same segment, so they are not added twice; one with no room wall beside it is kept
  as a wall of the ``exterior``;
* walls marked ``empty`` are open passages between two rooms: they are not walls, and each pair
  becomes a door-like :class:`Door` ``opening|...`` spanning the whole segment.
"""

from __future__ import annotations

import hashlib
import json
import math
from pathlib import Path
from typing import Any

from epog_cli.errors import UserError, quoted
from epog_cli.scene.assets import Asset, assets, counter_arms
from epog_cli.scene.io import dumps_scene, loads_scene
from epog_cli.scene.labels import is_safe_id
from epog_cli.scene.model import Box, Door, Node, Part, Point, Scene, Wall
from epog_cli.scene.validate import (EXTERIOR, HOUSE_ID, is_exterior_wall, point_in_polygon,
                                     polygon_distance, validate_house, validate_scene, wall_floor_segment)

# Openable receptacles whose opening part is not what holds things: a toilet's lid opens, but
# soap and paper stand on its tank.
NOT_ENCLOSING = frozenset({"Toilet"})


# ----------------------------------------------------------------------------- per element
def is_container(asset: Asset) -> bool:
    """Return whether objects go *in* this asset: it opens, is a receptacle and encloses."""
    return asset.openable and asset.receptacle and asset.object_type not in NOT_ENCLOSING


def _rotation_matrix(rx: float, ry: float, rz: float) -> list[list[float]]:
    """Return the rotation matrix Unity uses for Euler angles in degrees (about z, then x, then y).

    Written in ProcTHOR's (x, y-up, z) components; the formulas coincide with the usual ones."""
    cx, sx = math.cos(math.radians(rx)), math.sin(math.radians(rx))
    cy, sy = math.cos(math.radians(ry)), math.sin(math.radians(ry))
    cz, sz = math.cos(math.radians(rz)), math.sin(math.radians(rz))
    mx: list[list[float]] = [[1, 0, 0], [0, cx, -sx], [0, sx, cx]]
    my: list[list[float]] = [[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]]
    mz: list[list[float]] = [[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]]
    return _matmul(my, _matmul(mx, mz))


def _matmul(a: list[list[float]], b: list[list[float]]) -> list[list[float]]:
    return [[sum(a[i][k] * b[k][j] for k in range(3)) for j in range(3)] for i in range(3)]


def _is_quarter(deg: float) -> bool:
    return abs(deg / 90.0 - round(deg / 90.0)) < 1e-6


def aabb_size(size_xyz: tuple[float, float, float], rotation: tuple[float, float, float]) -> tuple[float, float, float]:
    """Return the scene-frame (dx, dy, dz) of an asset box of ProcTHOR size (x, y-up, z) turned by
    the Euler ``rotation`` (x, y, z degrees): a turn about the vertical by 90/270 swaps the
    horizontal extents; any other turn gives the axis-aligned extent of the rotated box (a
    tilted baseball bat lying on the floor is low and long, not upright)."""
    sx, sup, sz = size_xyz
    rx, ry, rz = rotation
    if _is_quarter(ry) and abs(rx) % 360 < 1e-6 and abs(rz) % 360 < 1e-6:
        return (sz, sx, sup) if round(ry / 90.0) % 2 else (sx, sz, sup)
    m = _rotation_matrix(rx, ry, rz)
    ext = [sum(abs(m[i][j]) * size_xyz[j] for j in range(3)) for i in range(3)]
    return (ext[0], ext[2], ext[1])


def _vec(v: dict) -> tuple[float, float, float]:
    """Return a ProcTHOR (x, y-up, z) point in the scene frame (x, y, z-up)."""
    return (float(v["x"]), float(v["z"]), float(v["y"]))


def object_box(obj: dict, asset: Asset) -> Box:
    """Return the scene-frame box of a ProcTHOR object: centre = its ``position``, size = the
    asset's bounding box turned by ``rotation``, yaw = ``rotation.y`` (degrees)."""
    rot = obj.get("rotation", {})
    euler = (float(rot.get("x", 0.0)), float(rot.get("y", 0.0)), float(rot.get("z", 0.0)))
    return Box(center=_vec(obj["position"]), size=aabb_size(asset.size_xyz, euler), yaw=euler[1])


def object_parts(obj: dict, asset: Asset) -> tuple[Part, ...] | None:
    """Return the oriented parts of a piece of furniture when its box is not its shape: the arms of
    an L- or U-shaped counter (:func:`~epog_cli.scene.assets.counter_arms`), or the one turned
    box of an asset standing at an angle that is no quarter turn (its rotated footprint); None
    for everything else (upright quarter turns are their box; tilted things keep their hull)."""
    rot = obj.get("rotation", {})
    rx, ry, rz = (float(rot.get(k, 0.0)) for k in "xyz")
    if abs(rx) % 360 > 1e-6 or abs(rz) % 360 > 1e-6:
        return None
    arms = counter_arms(asset)
    if arms is None and _is_quarter(ry):
        return None
    sx, sup, sz = asset.size_xyz
    rects = arms or ((-sx / 2, -sz / 2, sx / 2, sz / 2),)
    px, py, pz = _vec(obj["position"])
    c, s = math.cos(math.radians(ry)), math.sin(math.radians(ry))
    yaw = (-ry) % 360.0  # Unity turns clockwise seen from above; the scene counts counter-clockwise
    out = []
    for x0, z0, x1, z1 in rects:
        lx, lz = (x0 + x1) / 2, (z0 + z1) / 2
        out.append(Part((px + lx * c + lz * s, py - lx * s + lz * c, pz), (x1 - x0, z1 - z0, sup), yaw))
    return tuple(out)


def room_node(room: dict) -> Node:
    """Return the room node of a ProcTHOR ``rooms[]`` entry (polygon in the scene's (x, y))."""
    poly = tuple((float(p["x"]), float(p["z"])) for p in room["floorPolygon"])
    return Node(id=room["id"], category=room["roomType"], kind="room", level=1, polygon=poly)


def object_node(obj: dict, level: int, room: str) -> Node:
    """Return the node of a ProcTHOR object at ``level`` in ``room`` (category, box and flags
    from the asset database)."""
    asset = assets()[obj["assetId"]]
    return Node(
        id=obj["id"], category=asset.object_type, kind="receptacle" if level == 2 else "object",
        level=level, room=room, box=object_box(obj, asset), pickupable=asset.pickupable,
        supports=asset.supports, container=is_container(asset),
        open=False if asset.openable else None, asset_id=asset.asset_id,
        parts=object_parts(obj, asset) if level == 2 else None)


def room_containing(point: Point, rooms: list[Node]) -> Node:
    """Return the room whose polygon contains ``point``, else the nearest one."""
    for r in rooms:
        if point_in_polygon(point, r.polygon):  # type: ignore[arg-type]
            return r
    return min(rooms, key=lambda r: polygon_distance(point, r.polygon))  # type: ignore[arg-type]


def _add_subtree(scene: Scene, obj: dict, parent: Node, level: int, room: str) -> int:
    """Add ``obj`` and its children under ``parent``; return how many nodes were added."""
    node = object_node(obj, level, room)
    scene.add(node, parent.id, "in" if parent.container else "on")
    return 1 + sum(_add_subtree(scene, c, node, level + 1, room) for c in obj.get("children", []))


# ------------------------------------------------------------------------- doors and walls
def _floor_segments(house: dict) -> dict[str, tuple[Point, Point]]:
    return {w["id"]: wall_floor_segment([_procthor_xyz(p) for p in w["polygon"]]) for w in house["walls"]}


def _procthor_xyz(p: dict) -> tuple[float, float, float]:
    return (float(p["x"]), float(p["y"]), float(p["z"]))


def door_segment(door: dict, wall: tuple[Point, Point]) -> tuple[Point, Point]:
    """Return the world (x, y) ends of a door hole: its ``holePolygon`` x range measured along
    ``wall`` (wall0's floor segment) from the wall's first vertex."""
    (ax, ay), (bx, by) = wall
    length = math.hypot(bx - ax, by - ay)
    ux, uy = (bx - ax) / length, (by - ay) / length
    xs = [float(p["x"]) for p in door["holePolygon"]]
    lo, hi = min(xs), max(xs)
    return (ax + ux * lo, ay + uy * lo), (ax + ux * hi, ay + uy * hi)


def is_front_door(door: dict, exterior: set[str]) -> bool:
    """Return whether a ProcTHOR door leads outside: it joins a room to itself or to the
    ``exterior``, or one of its walls is in ``exterior`` (the ids of the exterior walls)."""
    return (door["room0"] == door["room1"] or EXTERIOR in (door["room0"], door["room1"])
            or door["wall0"] in exterior or door["wall1"] in exterior)


def interior_doors(house: dict, segments: dict[str, tuple[Point, Point]]) -> list[Door]:
    """Return the doors between two different rooms (front doors are dropped)."""
    exterior = {w["id"] for w in house["walls"] if is_exterior_wall(w)}
    out = []
    for d in house["doors"]:
        if is_front_door(d, exterior):
            continue
        p0, p1 = door_segment(d, segments[d["wall0"]])
        out.append(Door(d["id"], d["room0"], d["room1"], p0, p1))
    return out


def _segment_key(seg: tuple[Point, Point]) -> tuple:
    return tuple(sorted((round(p[0], 3), round(p[1], 3)) for p in seg))


def openings(house: dict, segments: dict[str, tuple[Point, Point]]) -> list[Door]:
    """Return one ``opening|...`` door per pair of ``empty`` walls of two rooms on one segment."""
    groups: dict[tuple, list[dict]] = {}
    for w in house["walls"]:
        if w.get("empty"):
            groups.setdefault(_segment_key(segments[w["id"]]), []).append(w)
    out = []
    for ws in groups.values():
        ws = sorted(ws, key=lambda w: w["id"])
        rooms = sorted({w["roomId"] for w in ws})
        if len(rooms) != 2:
            continue
        first = ws[0]
        room1 = next(w["roomId"] for w in ws if w["roomId"] != first["roomId"])
        p0, p1 = segments[first["id"]]
        out.append(Door("opening|" + first["id"].split("|", 1)[1], first["roomId"], room1, p0, p1))
    return out


def solid_walls(house: dict, segments: dict[str, tuple[Point, Point]]) -> list[Wall]:
    """Return every wall that is not ``empty`` as its floor segment; an exterior wall only when no
    room wall lies on the same segment (then as a wall of the ``exterior``)."""
    inner = [w for w in house["walls"] if not is_exterior_wall(w)]
    taken = {_segment_key(segments[w["id"]]) for w in inner if not w.get("empty")}
    out = [Wall(w["id"], w["roomId"], *segments[w["id"]]) for w in inner if not w.get("empty")]
    out += [Wall(w["id"], EXTERIOR, *segments[w["id"]]) for w in house["walls"]
            if is_exterior_wall(w) and _segment_key(segments[w["id"]]) not in taken]
    return out


# ---------------------------------------------------------------------------------- house
def sha256_of(house: dict) -> str:
    """Return the sha256 of the canonical JSON of ``house`` (for houses that come without bytes)."""
    return hashlib.sha256(json.dumps(house, sort_keys=True).encode("utf-8")).hexdigest()


def house_to_scene(house: dict, scene_id: str, file: str, sha256: str | None = None) -> Scene:
    """Return the scene of ProcTHOR ``house`` (validated first; SceneFormatError naming ``file``,
    node and field if malformed). ``sha256`` is that of the input bytes; when omitted, that of
    the house's canonical JSON."""
    validate_house(house, file)
    source = {"type": "procthor", "file": Path(file).name, "sha256": sha256 or sha256_of(house)}
    scene = Scene.empty(scene_id, HOUSE_ID, source)
    rooms = [scene.add(room_node(r)) for r in house["rooms"]]
    for obj in house["objects"]:
        room = room_containing(_vec(obj["position"])[:2], rooms)
        _add_subtree(scene, obj, room, 2, room.id)
    segments = _floor_segments(house)
    scene.doors = tuple(interior_doors(house, segments) + openings(house, segments))
    scene.walls = tuple(solid_walls(house, segments))
    return scene


def scene_prefix(out_dir: Path) -> str:
    """Return the scene-id prefix of an output folder (its name); UserError if unusable."""
    prefix = out_dir.name or out_dir.resolve().name
    if not is_safe_id(prefix):
        raise UserError(str(out_dir), f"folder name {quoted(prefix)} cannot prefix a scene id",
                        "use a folder name of letters, digits and _ . -")
    return prefix


def checked_scene_text(house: Any, scene_id: str, file: str, sha256: str | None = None,
                       source: dict | None = None) -> tuple[Scene, str]:
    """Return (scene, scene file text) of ``house`` after every check: house format and size,
    scene geometry, and a round trip through the scene file format (so what is written will
    load). ``source`` adds fields to the scene's ``source`` record."""
    scene = house_to_scene(house, scene_id, file, sha256)
    if source:
        scene.source.update(source)
    validate_scene(scene, file)
    text = dumps_scene(scene)
    loads_scene(text, file)
    return scene, text


def checked_scene(house: Any, scene_id: str, file: str, sha256: str | None = None) -> Scene:
    """Return the imported scene after every check (see :func:`checked_scene_text`)."""
    return checked_scene_text(house, scene_id, file, sha256)[0]
