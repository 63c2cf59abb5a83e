"""Synthetic houses in the ProcTHOR-10k format, for the tests (DESIGN.md §3).

A house is a set of rooms, each a union of square grid cells (4 m): rectangles and L shapes. Like
the published dataset it has

* per room one wall per unit edge of its outline, ``wall|<n>|x0|z0|x1|z1`` with ``roomId`` the room;
* per outer unit edge an exterior wall ``wall|exterior|...`` with ``"roomId": "exterior"``, on the
  same segment as the room's own wall;
* one door per edge of a spanning tree of room adjacency (``wall0``/``wall1`` the two rooms'
  walls on the shared edge), and a front door on the first room's first outer edge
  (``room0 == room1``, ``wall1`` the exterior wall);
* receptacles and objects of real ProcTHOR assets (from the asset database), children on top.
"""

from __future__ import annotations

import gzip
import json
from collections.abc import Iterable, Sequence
from pathlib import Path

from epog_cli.scene.assets import assets_of_type

S = 4.0  # metres per grid cell
HEIGHT = 2.5
Cell = tuple[int, int]  # (column, row)

# What each room type holds: receptacle type -> small object types on it.
FURNISHING = {
    "Kitchen": [("CounterTop", ["Apple", "Bread", "Plate", "Fork", "Kettle", "Cup"])],
    "LivingRoom": [("DiningTable", []), ("Sofa", ["RemoteControl"])],
    "Bedroom": [("Desk", ["AlarmClock", "CD", "Pencil"]), ("Bed", ["Laptop", "Cloth"])],
    "Bathroom": [("CounterTop", ["SoapBottle"]), ("Faucet", [])],
}


def _fmt(v: float) -> str:
    return f"{v:.2f}"


def _asset(object_type: str):
    """Return the first asset of ``object_type`` that is not a RoboTHOR one (sorted by id)."""
    cands = [a for a in assets_of_type(object_type) if a.ithor] or assets_of_type(object_type)
    assert cands, f"no asset of type {object_type}"
    return min(cands, key=lambda a: (max(a.size_xyz[0], a.size_xyz[2]), a.asset_id))


def _edges(cell: Cell) -> list[tuple[tuple[float, float], tuple[float, float], Cell]]:
    """Return the 4 unit edges of a cell counter-clockwise, each with the neighbour across it."""
    c, r = cell
    x0, z0, x1, z1 = c * S, r * S, (c + 1) * S, (r + 1) * S
    return [((x0, z0), (x1, z0), (c, r - 1)), ((x1, z0), (x1, z1), (c + 1, r)),
            ((x1, z1), (x0, z1), (c, r + 1)), ((x0, z1), (x0, z0), (c - 1, r))]


def outline(cells: Sequence[Cell]) -> list[tuple[float, float]]:
    """Return the counter-clockwise outline of a union of cells (no collinear vertices)."""
    own = set(cells)
    nxt = {}
    for cell in own:
        for a, b, nb in _edges(cell):
            if nb not in own:
                nxt[a] = b
    start = min(nxt)
    pts = [start]
    while nxt[pts[-1]] != start:
        pts.append(nxt[pts[-1]])

    def straight(p, q, r):
        return (q[0] - p[0]) * (r[1] - q[1]) - (q[1] - p[1]) * (r[0] - q[0]) == 0

    n = len(pts)
    return [q for i, q in enumerate(pts) if not straight(pts[i - 1], q, pts[(i + 1) % n])]


def _wall(wid: str, room: str, a, b) -> dict:
    return {"id": wid, "roomId": room, "polygon": [
        {"x": a[0], "y": 0, "z": a[1]}, {"x": b[0], "y": 0, "z": b[1]},
        {"x": a[0], "y": HEIGHT, "z": a[1]}, {"x": b[0], "y": HEIGHT, "z": b[1]}],
        "material": {"name": "PureWhite"}}


def _wall_id(prefix: str, a, b) -> str:
    (x0, z0), (x1, z1) = sorted([a, b])
    return f"wall|{prefix}|{_fmt(x0)}|{_fmt(z0)}|{_fmt(x1)}|{_fmt(z1)}"


def _door(did: str, room0: str, room1: str, wall0: dict, wall1: dict) -> dict:
    return {"id": did, "assetId": "Doorway_1", "room0": room0, "room1": room1,
            "wall0": wall0["id"], "wall1": wall1["id"], "openable": True, "openness": 1,
            "holePolygon": [{"x": 1.5, "y": 0, "z": 0}, {"x": 2.5, "y": 2.1, "z": 0}],
            "assetPosition": {"x": 2.0, "y": 1.05, "z": 0}}


def _objects(num: int, room_type: str, cells: Sequence[Cell]) -> list[dict]:
    """Return the furniture of one room: one receptacle per cell corner area, children on top."""
    out = []
    c, r = cells[0]
    for k, (rtype, smalls) in enumerate(FURNISHING.get(room_type, [])):
        a = _asset(rtype)
        x = c * S + (1.2 if k == 0 else 2.8)
        z = r * S + S / 2
        rec = {"id": f"{rtype}|{num}|{k}", "assetId": a.asset_id, "kinematic": True,
               "position": {"x": x, "y": a.size_xyz[1] / 2, "z": z}, "rotation": {"x": 0, "y": 0, "z": 0},
               "children": []}
        span = max(0.1, min(a.size_xyz[0], a.size_xyz[2]) * 0.6)
        for j, otype in enumerate(smalls):
            o = _asset(otype)
            dz = -span / 2 + span * (j + 0.5) / len(smalls)
            rec["children"].append({
                "id": f"{otype}|surface|{num}|{k}{j}", "assetId": o.asset_id, "kinematic": False,
                "position": {"x": x, "y": a.size_xyz[1] + o.size_xyz[1] / 2, "z": z + dz},
                "rotation": {"x": 0, "y": 0, "z": 0}})
        out.append(rec)
    return out


def make_house(rooms: Sequence[tuple[str, Sequence[Cell]]]) -> dict:
    """Return a ProcTHOR-10k-format house of ``rooms`` ((roomType, cells) each; cells of different
    rooms disjoint, the union connected). Room ``k`` gets id ``room|<k+2>`` as in the dataset."""
    owner: dict[Cell, int] = {}
    for k, (_, cells) in enumerate(rooms):
        for cell in cells:
            assert cell not in owner, f"cell {cell} in two rooms"
            owner[cell] = k
    rid = [f"room|{k + 2}" for k in range(len(rooms))]
    house = {"rooms": [], "walls": [], "doors": [], "objects": [], "windows": [],
             "metadata": {"schema": "1.0.0"}, "proceduralParameters": {}}
    walls_at: dict[tuple, dict] = {}  # (room index, edge key) -> wall
    outer: list[tuple[int, dict, dict]] = []
    shared: dict[frozenset, tuple] = {}
    for k, (rtype, cells) in enumerate(rooms):
        house["rooms"].append({"id": rid[k], "roomType": rtype, "children": [], "ceilings": [],
                               "floorMaterial": {"name": "OakFloor"},
                               "floorPolygon": [{"x": x, "y": 0, "z": z} for x, z in outline(cells)]})
        for cell in sorted(cells):
            for a, b, nb in _edges(cell):
                if owner.get(nb) == k:
                    continue
                w = _wall(_wall_id(str(k + 2), a, b), rid[k], a, b)
                house["walls"].append(w)
                key = tuple(sorted([a, b]))
                walls_at[(k, key)] = w
                if nb not in owner:
                    ext = _wall(_wall_id("exterior", a, b), "exterior", b, a)
                    house["walls"].append(ext)
                    outer.append((k, w, ext))
                else:
                    shared.setdefault(frozenset({k, owner[nb]}), key)
        house["objects"] += _objects(k + 2, rtype, list(cells))
    joined, todo = {0}, [0]
    while todo:  # one door per edge of a BFS spanning tree of room adjacency
        k = todo.pop(0)
        for pair in sorted(shared, key=lambda p: sorted(p)):
            if k in pair:
                (other,) = pair - {k}
                if other not in joined:
                    joined.add(other)
                    todo.append(other)
                    key = shared[pair]
                    house["doors"].append(_door(f"door|{k + 2}|{other + 2}", rid[k], rid[other],
                                                walls_at[(k, key)], walls_at[(other, key)]))
    assert joined == set(range(len(rooms))), "rooms must form one connected house"
    k, w, ext = outer[0]
    house["doors"].append(_door("door|1|2", rid[k], rid[k], w, ext))
    return house


def one_room() -> dict:
    """Return a 1-room house (a Kitchen) with exterior walls and a front door."""
    return make_house([("Kitchen", [(0, 0)])])


def five_rooms() -> dict:
    """Return a 5-room house whose Kitchen is L-shaped (three cells); two Bedrooms."""
    return make_house([("Kitchen", [(0, 0), (0, 1), (1, 1)]), ("LivingRoom", [(1, 0)]),
                       ("Bedroom", [(2, 0)]), ("Bathroom", [(2, 1)]), ("Bedroom", [(3, 0)])])


def ten_rooms() -> dict:
    """Return a 10-room house on a 5x2 grid: three LivingRooms, Bedrooms and Bathrooms each."""
    types = ["Kitchen", "LivingRoom", "LivingRoom", "LivingRoom", "Bedroom",
             "Bedroom", "Bedroom", "Bathroom", "Bathroom", "Bathroom"]
    return make_house([(t, [(i % 5, i // 5)]) for i, t in enumerate(types)])


def four_rooms() -> dict:
    """Return a 4-room house with one room of each type (it passes the tasks' room filter)."""
    return make_house([("Bedroom", [(0, 0)]), ("Kitchen", [(1, 0), (1, 1), (2, 1)]),
                       ("LivingRoom", [(2, 0)]), ("Bathroom", [(0, 1)])])


def write_jsonl(houses: Iterable[dict], path: Path) -> Path:
    """Write ``houses`` as JSON Lines (gzip-compressed when ``path`` ends in ``.gz``); return it."""
    path = Path(path)
    opener = gzip.open if path.suffix == ".gz" else open
    with opener(path, "wt", encoding="utf-8") as f:
        for h in houses:
            f.write(json.dumps(h, separators=(",", ":")) + "\n")
    return path
