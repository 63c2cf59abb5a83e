"""Navigation grid and travel distances (DESIGN.md §4) on synthetic scenes and real ProcTHOR houses."""

from __future__ import annotations

import itertools
import json
import math
from pathlib import Path

import networkx as nx
import numpy as np
import pytest

from epog_cli.scene.model import Box, Door, Node, Scene, Wall
from epog_cli.scene.navigation import NavMap, build_navmap, place_of

HOUSES = Path(__file__).resolve().parents[2] / "shared" / "data" / "procthor-houses"
SQ2 = math.sqrt(2)


# ---- synthetic scenes -----------------------------------------------------------------------
def rect(x0, y0, x1, y1):
    return ((x0, y0), (x1, y0), (x1, y1), (x0, y1))


def room(scene: Scene, rid: str, category: str, poly) -> None:
    scene.add(Node(id=rid, category=category, kind="room", level=1, polygon=poly))


def receptacle(scene: Scene, rid: str, room_id: str, center, size, category="DiningTable") -> None:
    scene.add(Node(id=rid, category=category, kind="receptacle", level=2, room=room_id,
                   box=Box((center[0], center[1], size[2] / 2), size), supports=True), room_id)


def two_rooms(door: bool = True) -> Scene:
    """Kitchen [0,4]x[0,3] | LivingRoom [4,8]x[0,3]; the wall x=4 has a door hole y in [0.25, 1]."""
    s = Scene.empty("synthetic/two_rooms")
    room(s, "room|A", "Kitchen", rect(0, 0, 4, 3))
    room(s, "room|B", "LivingRoom", rect(4, 0, 8, 3))
    s.walls = tuple(Wall(f"wall|{r}|x4", r, (4.0, 0.0), (4.0, 3.0)) for r in ("room|A", "room|B")) + (
        Wall("wall|ext|s", "room|A", (0.0, 0.0), (8.0, 0.0)),
        Wall("wall|ext|n", "room|A", (0.0, 3.0), (8.0, 3.0)),
    )
    if door:
        s.doors = (Door("door|A|B", "room|A", "room|B", (4.0, 0.25), (4.0, 1.0)),)
    return s


def test_grid_frame_and_rooms():
    nm = build_navmap(two_rooms())
    assert nm.shape == (12, 32) and nm.origin == (0.0, 0.0) and nm.cell == 0.25
    assert nm.places == ("room|A", "room|B")
    assert (nm.room_grid[:, :16] == 0).all() and (nm.room_grid[:, 16:] == 1).all()
    assert nm.free.all()


def test_room_standing_cell_is_nearest_centroid():
    nm = build_navmap(two_rooms())
    # Centroid (2, 1.5) sits on a cell corner: the four cells tie, the lowest (row, col) wins.
    assert nm.cell_of("room|A") == (5, 7) and nm.point("room|A") == (1.875, 1.375)
    assert nm.cell_of("room|B") == (5, 23) and nm.point("room|B") == (5.875, 1.375)


def test_distance_through_door_matches_hand_computed_octile():
    nm = build_navmap(two_rooms())
    # Cross x=4 between columns 15|16 at a row whose centre lies in the hole (rows 1-3); best is
    # row 3: (5,7)->(3,15) = 6 straight + 2 diagonal, one step east, (3,16)->(5,23) = 5 + 2 diagonal.
    expect = 0.25 * (6 + 2 * SQ2 + 1 + 5 + 2 * SQ2)
    assert nm.distance("room|A", "room|B") == pytest.approx(expect, abs=1e-9)
    assert expect > 4.0  # longer than the straight line the wall forbids
    pts = nm.path("room|A", "room|B")
    crossing = [(p, q) for p, q in zip(pts, pts[1:]) if (p[0] < 4) != (q[0] < 4)]
    assert len(crossing) == 1
    (p, q), = crossing
    assert p[1] == q[1] and 0.25 <= p[1] <= 1.0


def test_no_door_makes_other_room_unreachable():
    nm = build_navmap(two_rooms(door=False))
    assert nm.distance("room|A", "room|B") == math.inf
    assert nm.distance("room|B", "room|A") == math.inf
    assert nm.path("room|A", "room|B") == []
    assert nm.distance("room|A", "room|A") == 0.0
    assert nm.path("room|A", "room|A") == [nm.point("room|A")]


def test_door_between_other_rooms_does_not_open_the_wall():
    s = two_rooms(door=False)
    s.doors = (Door("door|A|C", "room|A", "room|C", (4.0, 0.25), (4.0, 1.0)),)
    assert build_navmap(s).distance("room|A", "room|B") == math.inf


def one_room_two_tables(walls=(), doors=()) -> Scene:
    """Kitchen [0,4]x[0,3] with a table in each top corner (approached from row 9, below them)."""
    s = Scene.empty("synthetic/one_room")
    room(s, "room|A", "Kitchen", rect(0, 0, 4, 3))
    receptacle(s, "Left|A|0", "room|A", (0.5, 2.75), (1.0, 0.5, 0.5))
    receptacle(s, "Right|A|1", "room|A", (3.5, 2.75), (1.0, 0.5, 0.5))
    s.walls, s.doors = tuple(walls), tuple(doors)
    return s


def test_interior_wall_is_walked_around():
    open_room = build_navmap(one_room_two_tables())
    mid = Wall("wall|A|mid", "room|A", (2.0, 0.0), (2.0, 2.4))
    walled_scene = one_room_two_tables([mid])
    walled = build_navmap(walled_scene)
    assert walled.distance("Left|A|0", "Right|A|1") > open_room.distance("Left|A|0", "Right|A|1")
    pts = walled.path("Left|A|0", "Right|A|1")
    for p, q in zip(pts, pts[1:]):
        if (p[0] < 2) != (q[0] < 2):
            assert min(p[1], q[1]) > 2.4  # it goes round the wall's end
    check_paths(walled_scene, walled)
    # A wall that spans the room cuts it in two; a door hole in it opens it again.
    full = Wall("wall|A|mid", "room|A", (2.0, 0.0), (2.0, 3.0))
    assert build_navmap(one_room_two_tables([full])).distance("Left|A|0", "Right|A|1") == math.inf
    hole = Door("door|A|A", "room|A", "room|A", (2.0, 0.5), (2.0, 1.5))
    holed_scene = one_room_two_tables([full], [hole])
    holed = build_navmap(holed_scene)
    assert math.isfinite(holed.distance("Left|A|0", "Right|A|1"))
    check_paths(holed_scene, holed)


def test_diagonal_may_not_cut_a_wall_end():
    # A wall from (2, 0) up to (2, 1.5) ends on the corner of cells (5|6, 7|8): rounding its end
    # must step orthogonally along row 6, never diagonally between rows 5 and 6 across x = 2.
    s = Scene.empty("synthetic/wall_end")
    room(s, "room|A", "Kitchen", rect(0, 0, 4, 3))
    s.walls = (Wall("wall|A|mid", "room|A", (2.0, 0.0), (2.0, 1.5)),)
    nm = build_navmap(s)
    assert (6, 8) not in dict(nm.moves((5, 7))) and (5, 8) not in dict(nm.moves((6, 7)))
    assert (5, 8) not in dict(nm.moves((5, 7)))
    assert dict(nm.moves((6, 7)))[(6, 8)] == 0.25
    assert dict(nm.moves((6, 7)))[(7, 8)] == pytest.approx(0.25 * SQ2)
    assert (7, 6) in dict(nm.moves((6, 7)))


# ---- receptacles and places ---------------------------------------------------------------------
def furnished() -> Scene:
    s = two_rooms()
    receptacle(s, "DiningTable|A|0", "room|A", (1.0, 1.5), (1.0, 0.8, 0.8))
    receptacle(s, "CounterTop|A|1", "room|A", (3.0, 2.75), (1.5, 0.5, 0.9), "CounterTop")
    receptacle(s, "ParkingArea|B|0", "room|B", (6.0, 1.5), (1.0, 1.0, 0.01), "ParkingArea")
    s.add(Node(id="Apple|A|0", category="Apple", kind="object", level=3, room="room|A",
               box=Box((1.0, 1.5, 0.85), (0.1, 0.1, 0.1)), pickupable=True), "DiningTable|A|0")
    s.add(Node(id="Bowl|B|0", category="Bowl", kind="object", level=3, room="room|B",
               box=Box((6.0, 1.5, 0.05), (0.2, 0.2, 0.1)), pickupable=True), "ParkingArea|B|0")
    s.add(Node(id="Box|B|1", category="Box", kind="object", level=2, room="room|B",
               box=Box((7.0, 0.5, 0.1), (0.2, 0.2, 0.2)), pickupable=True), "room|B")
    return s


def footprint_cells(nm: NavMap, box: Box) -> set[tuple[int, int]]:
    xmin, ymin, xmax, ymax = box.footprint()
    out = set()
    for r in range(nm.shape[0]):
        for c in range(nm.shape[1]):
            x0, y0 = nm.origin[0] + c * nm.cell, nm.origin[1] + r * nm.cell
            if x0 < xmax and x0 + nm.cell > xmin and y0 < ymax and y0 + nm.cell > ymin:
                out.add((r, c))
    return out


def test_receptacle_footprints_block_and_approach_cells_touch_them():
    s = furnished()
    nm = build_navmap(s)
    assert nm.places == ("room|A", "room|B", "CounterTop|A|1", "DiningTable|A|0", "ParkingArea|B|0")
    for rid in ("DiningTable|A|0", "CounterTop|A|1"):
        foot = footprint_cells(nm, s.node(rid).box)
        assert foot and not any(nm.free[rc] for rc in foot)
        cells = nm.approach_cells(rid)
        assert nm.cell_of(rid) in cells
        for r, c in cells:
            assert nm.free[r, c] and nm.room_grid[r, c] == 0
            assert (r, c) not in foot
            assert any((r + dr, c + dc) in foot for dr in (-1, 0, 1) for dc in (-1, 0, 1))
        assert nm.distance("room|A", rid) < math.inf
    # The table is approached from the side facing the room's standing cell (east of it).
    assert nm.point("DiningTable|A|0")[0] > 1.5
    assert nm.notes == ()


def test_parking_area_does_not_block():
    s = furnished()
    nm = build_navmap(s)
    foot = footprint_cells(nm, s.node("ParkingArea|B|0").box)
    assert all(nm.free[rc] for rc in foot)
    assert nm.cell_of("ParkingArea|B|0") in foot


def test_place_of():
    s = furnished()
    assert place_of(s, "Apple|A|0") == "DiningTable|A|0"
    assert place_of(s, "DiningTable|A|0") == "DiningTable|A|0"
    assert place_of(s, "room|A") == "room|A"
    assert place_of(s, "Bowl|B|0") == "room|B"  # on a ParkingArea: acted on from its room
    assert place_of(s, "ParkingArea|B|0") == "room|B"
    assert place_of(s, "Box|B|1") == "room|B"  # a node hanging straight off the room
    with pytest.raises(ValueError):
        place_of(s, s.house)


def test_boxed_in_receptacle_falls_back_to_nearest_reachable_cell():
    s = two_rooms()
    receptacle(s, "Shelf|A|0", "room|A", (0.25, 2.75), (0.5, 0.5, 1.0), "Shelf")  # corner cells (10-11, 0-1)
    receptacle(s, "Sofa|A|1", "room|A", (1.0, 2.5), (0.5, 1.0, 0.5), "Sofa")      # cols 3, rows 8-11
    receptacle(s, "Desk|A|2", "room|A", (0.5, 2.125), (1.0, 0.25, 0.5), "Desk")   # row 8, cols 0-3
    nm = build_navmap(s)
    assert any("Shelf|A|0" in n for n in nm.notes)
    rc = nm.cell_of("Shelf|A|0")
    assert nm.free[rc] and nm.room_grid[rc] == 0 and nm.approach_cells("Shelf|A|0") == (rc,)
    assert nm.distance("room|A", "Shelf|A|0") < math.inf
    # Its free neighbours form a pocket walled in by the desk and the sofa: it does not stand there.
    pocket = {(9, 0), (9, 1), (9, 2), (10, 2), (11, 2)}
    assert all(nm.free[rc] for rc in pocket) and rc not in pocket
    # Nearest reachable cells to the footprint [0, 0.5]x[2.5, 3]: (7, 0) and (7, 1), 0.625 m below
    # it, tie on the distance to its centre too; the lower (row, col) wins.
    assert rc == (7, 0)
    assert nm.distance("Sofa|A|1", "Desk|A|2") < math.inf


def test_unknown_place_is_a_clear_key_error():
    nm = build_navmap(two_rooms())
    with pytest.raises(KeyError, match="place_of"):
        nm.distance("room|A", "Apple|A|0")


# ---- brute force: distances against networkx on an independently built grid graph -----------
def test_distances_match_brute_force_in_a_furnished_room():
    s = Scene.empty("synthetic/furnished")
    room(s, "room|A", "Kitchen", rect(0, 0, 3, 2.5))
    receptacle(s, "T|A|0", "room|A", (1.0, 1.0), (0.5, 1.0, 0.8))
    receptacle(s, "C|A|1", "room|A", (2.25, 1.75), (0.5, 0.5, 0.8), "Chair")
    receptacle(s, "F|A|2", "room|A", (1.625, 0.25), (0.25, 0.5, 1.8), "Fridge")
    nm = build_navmap(s)
    g = nx.Graph()
    rows, cols = nm.shape
    for r, c in itertools.product(range(rows), range(cols)):
        if not nm.free[r, c]:
            continue
        for dr, dc in ((0, 1), (1, 0), (1, 1), (1, -1)):
            r2, c2 = r + dr, c + dc
            if not (0 <= r2 < rows and 0 <= c2 < cols) or not nm.free[r2, c2]:
                continue
            if dr and dc and not (nm.free[r, c2] and nm.free[r2, c]):
                continue  # corner cutting
            g.add_edge((r, c), (r2, c2), weight=0.25 * (SQ2 if dr and dc else 1.0))
    for a, b in itertools.product(nm.places, repeat=2):
        expect = nx.dijkstra_path_length(g, nm.cell_of(a), nm.cell_of(b))
        assert nm.distance(a, b) == pytest.approx(expect, abs=1e-9)


# ---- properties on every pair: synthetic and real houses ----------------------------------------
def _room_at(scene: Scene, pt) -> str | None:
    for n in scene.rooms():
        if _inside(pt, n.polygon):
            return n.id
    return None


def _inside(p, poly) -> bool:
    x, y = p
    inside = False
    for (x0, y0), (x1, y1) in zip(poly, [*poly[1:], poly[0]]):
        if (y0 > y) != (y1 > y) and x < x0 + (y - y0) * (x1 - x0) / (y1 - y0):
            inside = not inside
    return inside


def _crossing(p, q, a, b):
    """Return the point where segment pq meets segment ab (None if parallel or apart)."""
    d = (q[0] - p[0], q[1] - p[1])
    e = (b[0] - a[0], b[1] - a[1])
    den = d[0] * e[1] - d[1] * e[0]
    if abs(den) < 1e-12:
        return None
    w = (a[0] - p[0], a[1] - p[1])
    t = (w[0] * e[1] - w[1] * e[0]) / den
    u = (w[0] * d[1] - w[1] * d[0]) / den
    if -1e-9 <= t <= 1 + 1e-9 and -1e-9 <= u <= 1 + 1e-9:
        return (p[0] + t * d[0], p[1] + t * d[1]), t
    return None


def _near_door(pt, doors, tol=0.03) -> bool:
    """Return whether ``pt`` lies within a door hole: between its ends, at most ``tol`` off its line."""
    for d in doors:
        (ax, ay), (bx, by) = d.p0, d.p1
        L = math.hypot(bx - ax, by - ay)
        s = ((pt[0] - ax) * (bx - ax) + (pt[1] - ay) * (by - ay)) / L**2
        off = abs((pt[0] - ax) * (by - ay) - (pt[1] - ay) * (bx - ax)) / L
        if -1e-9 <= s <= 1 + 1e-9 and off <= tol:
            return True
    return False


def check_paths(scene: Scene, nm: NavMap) -> int:
    """Assert every path respects walls and doors and matches its distance; return the number of
    distinct steps checked."""
    steps = set()
    for a, b in itertools.combinations(nm.places, 2):
        pts = nm.path(a, b)
        if math.isinf(nm.distance(a, b)):
            assert pts == []
            continue
        assert pts[0] == nm.point(a) and pts[-1] == nm.point(b)
        length = sum(math.dist(p, q) for p, q in zip(pts, pts[1:]))
        assert length == pytest.approx(nm.distance(a, b), abs=1e-6)
        steps.update(zip(pts, pts[1:]))
    rooms_at: dict = {}
    for p, q in steps:
        assert max(abs(p[0] - q[0]), abs(p[1] - q[1])) == pytest.approx(nm.cell)
        ra = rooms_at.setdefault(p, _room_at(scene, p))
        rb = rooms_at.setdefault(q, _room_at(scene, q))
        assert ra is not None and rb is not None, (p, q)
        if ra != rb:
            doors = [d for d in scene.doors if {d.room0, d.room1} == {ra, rb}]
            assert any(_crossing(p, q, d.p0, d.p1) for d in doors), (p, q)
        for w in scene.walls:
            hit = _crossing(p, q, w.p0, w.p1)
            if hit and 1e-9 < hit[1] < 1 - 1e-9:
                assert _near_door(hit[0], scene.doors), (p, q, w.id)
    return len(steps)


def check_metric(nm: NavMap) -> None:
    """Assert symmetry, identity, the triangle inequality and the straight-line lower bound."""
    n = len(nm.places)
    D = np.array([[nm.distance(a, b) for b in nm.places] for a in nm.places])
    assert (np.diag(D) == 0).all()
    assert (D == D.T).all()
    for i, j in itertools.product(range(n), repeat=2):
        if math.isfinite(D[i, j]):
            assert D[i, j] >= math.dist(nm.point(nm.places[i]), nm.point(nm.places[j])) - 1e-9
    via = D[:, :, None] + D[None, :, :]  # via[i, j, k] = d(i, j) + d(j, k)
    assert (D[:, None, :] <= via + 1e-9).all()
    pairs = itertools.product(enumerate(nm.places), repeat=2)
    assert nm.table() == {(a, b): D[i, j] for (i, a), (j, b) in pairs}


def test_synthetic_paths_and_metric():
    for s in (two_rooms(), furnished(), two_rooms(door=False)):
        nm = build_navmap(s)
        check_metric(nm)
        check_paths(s, nm)


# ---- real ProcTHOR houses --------------------------------------------------------------------------
def _houses() -> list[Path]:
    return sorted(HOUSES.glob("house_*.json"), key=lambda p: int(p.stem.split("_")[1]))


@pytest.fixture(scope="module")
def house_maps():
    from epog_cli.scene import procthor
    files = _houses()
    assert files, f"no ProcTHOR houses at {HOUSES}"
    out = []
    for f in files:
        scene = procthor.house_to_scene(json.loads(f.read_text()), f"procthor/{f.stem}", str(f))
        out.append((scene, build_navmap(scene)))
    return out


def test_houses_places_are_rooms_and_receptacles_all_reachable(house_maps):
    for scene, nm in house_maps:
        assert set(nm.places) == {n.id for n in scene.rooms()} | {n.id for n in scene.receptacles()}
        for p in nm.places:
            rc = nm.cell_of(p)
            assert nm.free[rc], (scene.id, p)
            room_id = scene.room_of(p) if p not in nm.rooms else p
            assert nm.rooms[nm.room_grid[rc]] == room_id, (scene.id, p)
        # The shipped houses are fully connected through their doors and open passages.
        assert all(math.isfinite(v) for v in nm.table().values()), scene.id


def test_houses_metric(house_maps):
    for _, nm in house_maps:
        check_metric(nm)


def test_houses_paths_cross_walls_only_at_doors(house_maps):
    total = 0
    for scene, nm in house_maps:
        total += check_paths(scene, nm)
    assert total > 5000


def test_cell_size_is_a_parameter():
    coarse = build_navmap(two_rooms(), cell=0.5)
    assert coarse.shape == (6, 16) and coarse.cell == 0.5
    # Door y in [0.25, 1]: only row 1 (centre 0.75) crosses. (2,3)->(1,7) = 3 straight + 1 diagonal,
    # one step east, (1,8)->(2,11) = 2 straight + 1 diagonal.
    assert coarse.cell_of("room|A") == (2, 3) and coarse.cell_of("room|B") == (2, 11)
    assert coarse.distance("room|A", "room|B") == pytest.approx(0.5 * (3 + 1 + 2 + 2 * SQ2), abs=1e-9)
    with pytest.raises(ValueError, match="cell"):
        build_navmap(two_rooms(), cell=0.0)
