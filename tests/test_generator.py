"""The house generator: determinism, validity, priors, reachability, and the shipped paper set."""

from __future__ import annotations

import hashlib
import json
import math
import os
import re
import subprocess
import sys
from pathlib import Path

import networkx as nx
import pytest

from epog_cli.scene import floorgrid, gen_build, gen_plan, generator as gen
from epog_cli.scene.assets import assets, load_database
from epog_cli.scene.catalog import load_task
from epog_cli.scene.io import dumps_scene, loads_scene
from epog_cli.scene.model import Door
from epog_cli.scene.tasks import goal_satisfied, passes_filter
from epog_cli.scene.validate import validate_scene

REPO = Path(__file__).resolve().parents[1]
PAPER = REPO / "scenes" / "paper"
ID_RE = re.compile(r"^[A-Za-z]+\|\d+\|\d+$")


@pytest.fixture(scope="module")
def houses():
    return [gen.generate_house(seed, i) for seed, i in ((0, 0), (1, 3), (7, 2), (42, 5), (9, 9), (3, 1))]


# ---------------------------------------------------------------------------- determinism
def test_same_arguments_give_identical_bytes():
    a = dumps_scene(gen.generate_house(5, 2))
    b = dumps_scene(gen.generate_house(5, 2))
    assert a == b
    assert dumps_scene(gen.generate_house(6, 2)) != a
    assert dumps_scene(gen.generate_house(5, 3)) != a


def test_determinism_does_not_depend_on_hash_seed():
    code = ("import hashlib; from epog_cli.scene.generator import generate_house; "
            "from epog_cli.scene.io import dumps_scene; "
            "print(hashlib.sha256(dumps_scene(generate_house(3, 4, {'Fork': 'Kitchen'})).encode()).hexdigest())")
    here = hashlib.sha256(dumps_scene(gen.generate_house(3, 4, {"Fork": "Kitchen"})).encode()).hexdigest()
    for hs in ("1", "12345"):
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                             env={**os.environ, "PYTHONHASHSEED": hs}, cwd=REPO)
        assert out.stdout.strip() == here


# ---------------------------------------------------------------------------- validity
def test_houses_pass_the_strict_reader_and_geometry_checks(houses):
    for h in houses:
        back = loads_scene(dumps_scene(h), h.id)
        validate_scene(back, h.id)
        assert dumps_scene(back) == dumps_scene(h)


def test_four_rooms_tiling_a_rectangle(houses):
    for h in houses:
        assert sorted(r.category for r in h.rooms()) == sorted(gen.ROOM_TYPES)
        rects = [_bbox(r.polygon) for r in h.rooms()]
        area = sum((x1 - x0) * (y1 - y0) for x0, y0, x1, y1 in rects)
        outer = _bbox([p for r in h.rooms() for p in r.polygon])
        assert math.isclose(area, (outer[2] - outer[0]) * (outer[3] - outer[1]))
        for a in range(4):
            for b in range(a + 1, 4):
                assert not floorgrid.Rect(*rects[a]).overlaps(floorgrid.Rect(*rects[b]))
        for r, (x0, y0, x1, y1) in zip(h.rooms(), rects):
            side = gen_plan.MIN_SIDE[r.category]
            assert x1 - x0 >= side and y1 - y0 >= side


def _bbox(points):
    xs, ys = [p[0] for p in points], [p[1] for p in points]
    return (min(xs), min(ys), max(xs), max(ys))


def test_doors_connect_all_rooms_on_shared_walls(houses):
    for h in houses:
        g = nx.Graph()
        g.add_nodes_from(r.id for r in h.rooms())
        rects = {r.id: floorgrid.Rect(*_bbox(r.polygon)) for r in h.rooms()}
        for d in h.doors:
            g.add_edge(d.room0, d.room1)
            seg = gen_plan.shared_segment(rects[d.room0], rects[d.room1])
            assert seg is not None
            assert math.isclose(math.dist(d.p0, d.p1), gen_plan.DOOR_WIDTH)
            for p in (d.p0, d.p1):  # the hole lies on the shared wall
                assert min(seg[0][0], seg[1][0]) - 1e-9 <= p[0] <= max(seg[0][0], seg[1][0]) + 1e-9
                assert min(seg[0][1], seg[1][1]) - 1e-9 <= p[1] <= max(seg[0][1], seg[1][1]) + 1e-9
        assert nx.is_connected(g)


def test_walls_cover_every_room_boundary(houses):
    for h in houses:
        for r in h.rooms():
            walls = [w for w in h.walls if w.room == r.id]
            assert len(walls) == len(r.polygon)
            assert math.isclose(sum(math.dist(w.p0, w.p1) for w in walls),
                                sum(math.dist(r.polygon[k], r.polygon[(k + 1) % len(r.polygon)])
                                    for k in range(len(r.polygon))))


def test_furniture_inside_rooms_without_overlap(houses):
    """Floor furniture never overlaps, except a chair tucked under the one table or desk it faces
    (by at most the tuck plus its turn), and paintings hang on a wall above low furniture only."""
    from epog_cli.scene.gen_plan import NO_PAINTINGS_ABOVE_M, TUCK_M
    tucked = 0
    for h in houses:
        for r in h.rooms():
            room = floorgrid.Rect(*_bbox(r.polygon))
            recs = h.receptacles(r.id)
            floor = [n for n in recs if n.category != "Painting"]
            fps = {n.id: floorgrid.Rect(*n.box.footprint()) for n in recs}
            assert all(fp.inside(room.grow(1e-5)) for fp in fps.values())
            for i, a in enumerate(floor):
                for b in floor[i + 1:]:
                    if not fps[a.id].grow(-1e-5).overlaps(fps[b.id]):
                        continue
                    chair, table = (a, b) if a.category == "Chair" else (b, a)
                    assert chair.category == "Chair" and table.category in ("DiningTable", "Desk"), (a.id, b.id)
                    ov = fps[chair.id].grow(0).x1 - fps[table.id].x0, fps[table.id].x1 - fps[chair.id].x0, \
                        fps[chair.id].y1 - fps[table.id].y0, fps[table.id].y1 - fps[chair.id].y0
                    assert min(ov) <= TUCK_M + 0.05 + 0.3, (chair.id, table.id)  # tucked, not stood on the table
                    tucked += 1
            assert all(not fps[n.id].grow(-1e-5).overlaps(z) for n in floor for z in gen_plan.keep_out_zones(room, h.doors))
            for p in (n for n in recs if n.category == "Painting"):
                fp = fps[p.id]
                assert min(fp.w, fp.h) < 0.06 and (abs(fp.x0 - room.x0) < 1e-6 or abs(fp.x1 - room.x1) < 1e-6
                                                   or abs(fp.y0 - room.y0) < 1e-6 or abs(fp.y1 - room.y1) < 1e-6)
                for n in floor:
                    if fps[n.id].overlaps(fp.grow(0.01)):
                        assert n.box.top <= NO_PAINTINGS_ABOVE_M and p.box.bottom > n.box.top, (p.id, n.id)
    assert tucked > 0  # the fixture houses do tuck chairs


def test_l_and_u_counters_stand_open_to_the_room():
    """An L/U counter is the importer's union of 2-ft arms (the same ``parts``), its back on a wall,
    the floor between its arms free and reachable: objects on it stand on an arm."""
    from epog_cli.scene.assets import assets as _assets, counter_arms
    from epog_cli.scene.procthor import object_parts
    seen = 0
    for seed in range(12):
        h = gen.generate_house(seed, 0)
        for n in h.by_category("CounterTop"):
            a = _assets()[n.asset_id]
            if counter_arms(a) is None:
                assert n.parts is None
                continue
            seen += 1
            obj = {"position": {"x": n.box.center[0], "y": n.box.center[2], "z": n.box.center[1]},
                   "rotation": {"x": 0, "y": n.box.yaw, "z": 0}}
            want = object_parts(obj, a)
            assert len(n.parts) == len(want) == (2 if "_L_" in n.asset_id else 3)
            for q, w in zip(n.parts, want):
                assert all(math.isclose(x, y, abs_tol=1e-5) for x, y in zip(q.center + q.size, w.center + w.size))
            fp = floorgrid.Rect(*n.box.footprint())
            room = floorgrid.Rect(*_bbox(h.node(n.room).polygon))
            assert any(abs(u - v) < 1e-6 for u, v in ((fp.x0, room.x0), (fp.x1, room.x1), (fp.y0, room.y0), (fp.y1, room.y1)))
            for c in h.children(n.id):
                cx, cy = h.node(c).box.center[:2]
                assert any(q.contains_xy((cx, cy)) for q in n.parts), c
    assert seen >= 3


def test_ids_flags_and_relations_follow_procthor(houses):
    db = assets()
    for h in houses:
        for n in h.receptacles() + h.objects():
            assert ID_RE.match(n.id), n.id
            assert n.id.split("|")[1] == n.room.split("|")[1]
            a = db[n.asset_id]
            assert a.object_type == n.category
            assert n.open is (False if a.openable else None)  # openable things start closed
            assert n.container == (a.openable and a.receptacle and n.category != "Toilet")
            rel = h.relation(n.id)
            if n.kind == "object" and n.category != "Faucet":
                assert rel == ("in" if h.node(h.parent(n.id)).container else "on")


def test_small_objects_follow_receptacle_priors(houses):
    for h in houses:
        for o in h.objects():
            parent = h.node(h.parent(o.id))
            if o.category == "Faucet" and parent.category == "Sink":
                continue  # every bathroom sink carries a faucet
            if o.category == "Television" and parent.category == "TVStand":
                continue  # ProcTHOR's television group
            assert gen_plan.receptacle_prior(parent.category).get(o.category, 0) > 0, (o.id, parent.id)
            assert gen_plan.room_prior(h.node(o.room).category, o.category) > 0 or o.category not in \
                load_database("placement-annotations.json")["inKitchens"]


def test_large_receptacles_follow_room_priors(houses):
    for h in houses:
        for n in h.receptacles():
            rtype = h.node(n.room).category
            if n.category == "Painting":  # wall decor, hung in every room type as ProcTHOR does
                continue
            if n.category == "TVStand" and rtype in gen_plan.TV_GROUP_ROOMS:
                continue  # ProcTHOR's television group stands in bedrooms too
            assert n.category in gen.ANCHORS[rtype] or gen_plan.room_prior(rtype, n.category) > 0, n.id


def test_objects_rest_on_or_inside_their_parent(houses):
    for h in houses:
        for o in h.objects():
            p = h.node(h.parent(o.id)).box
            x0, y0, x1, y1 = p.footprint()
            ox0, oy0, ox1, oy1 = o.box.footprint()
            assert x0 - 1e-6 <= ox0 and ox1 <= x1 + 1e-6 and y0 - 1e-6 <= oy0 and oy1 <= y1 + 1e-6
            if h.relation(o.id) == "on":
                assert math.isclose(o.box.bottom, p.top, abs_tol=1e-3)
            else:
                assert p.bottom <= o.box.bottom and o.box.top <= p.top + 1e-6


def test_require_places_categories_in_rooms():
    need = {"Fork": "Kitchen", "Cloth": "Bedroom", "DiningTable": "LivingRoom", "Laptop": "LivingRoom",
            "Faucet": "Bathroom"}
    for idx in range(4):
        h = gen.generate_house(11, idx, need)
        for cat, rtype in need.items():
            assert any(h.node(h.room_of(n.id)).category == rtype for n in h.by_category(cat)), (idx, cat)
    with pytest.raises(ValueError, match="unknown room type"):
        gen.generate_house(0, 0, {"Fork": "Garage"})


def test_walkable_detects_a_blocked_room():
    rooms = {"room|1": floorgrid.Rect(0, 0, 4, 4), "room|2": floorgrid.Rect(4, 0, 8, 4)}
    door = (Door("door|1|2", "room|1", "room|2", (4.0, 1.5), (4.0, 2.5)),)
    assert gen.walkable(rooms, door, [floorgrid.Rect(0, 0, 1, 1)])
    assert not gen.walkable(rooms, (), [])                                # no door: two regions
    assert not gen.walkable(rooms, door, [floorgrid.Rect(5, 0, 5.5, 4)])          # a wall of furniture
    assert not gen.walkable(rooms, door, [floorgrid.Rect(3.5, 1.0, 4.0, 3.0)])    # the door is blocked
    assert not gen.walkable(rooms, door, [floorgrid.Rect(0, 0, 1, 1), floorgrid.Rect(0, 1.2, 1.6, 2.2),
                                          floorgrid.Rect(1.2, 0, 2.2, 1.6)])       # first box hemmed in
    assert not gen.walkable(rooms, door, [floorgrid.Rect(3.5, 3.0, 4.5, 3.5)])    # straddles two rooms


def test_bitboard_flood_matches_brute_force():
    import random as _random

    from epog_cli.scene.floorgrid import flood

    rng = _random.Random(3)
    for _ in range(200):
        nx, ny = rng.randint(1, 7), rng.randint(1, 7)
        stride = nx + 1
        cells = {(i, j) for i in range(nx) for j in range(ny) if rng.random() < 0.6}
        if not cells:
            continue
        free = sum(1 << (j * stride + i) for i, j in cells)
        start = min(cells)
        seen, todo = {start}, [start]
        while todo:  # brute-force 4-connected BFS
            i, j = todo.pop()
            for c in ((i + 1, j), (i - 1, j), (i, j + 1), (i, j - 1)):
                if c in cells and c not in seen:
                    seen.add(c)
                    todo.append(c)
        want = sum(1 << (j * stride + i) for i, j in seen)
        assert flood(free, 1 << (start[1] * stride + start[0]), stride) == want


def test_generated_places_are_mutually_reachable(houses):
    from epog_cli.scene import navigation as nav
    for h in houses:
        nm = nav.build_navmap(h)
        # like ProcTHOR's own houses, a painting or a piece no task needs may stand hemmed in
        # (noted; it stands at its nearest cell), but every place stays a finite walk away
        anchors = {c for cs in gen.ANCHORS.values() for c in cs}
        for note in nm.notes:
            nid = note.split()[1]
            assert note.startswith("receptacle ") and h.node(nid).category not in anchors, note
        for a in nm.places:
            for b in nm.places:
                assert math.isfinite(nm.distance(a, b)), (h.id, a, b)


# ---------------------------------------------------------------------------- the paper set
def test_paper_set_manifest_and_filters():
    m = json.loads((PAPER / "manifest.json").read_text())
    assert m["set"] == "paper" and m["command"].startswith("epog scenes generate --paper-set")
    counts = {}
    for e in m["scenes"]:
        path = PAPER / e["file"]
        assert hashlib.sha256(path.read_bytes()).hexdigest() == e["sha256"]
        s = loads_scene(path.read_text(), str(path))
        assert s.id == e["id"] == f"paper/{path.stem}"
        task = load_task(e["task"])
        assert passes_filter(s, task) and not goal_satisfied(s, task), e["id"]
        counts[e["task"]] = counts.get(e["task"], 0) + 1
    assert counts == {"breakfast": 10, "bedroom_work": 10, "movie_snack": 10, "tea_relax": 10, "bath": 6}
    assert sorted(p.name for p in PAPER.glob("*.json")) == sorted([e["file"] for e in m["scenes"]] + ["manifest.json"])


def test_paper_set_regenerates_byte_for_byte(tmp_path):
    m = json.loads((PAPER / "manifest.json").read_text())
    seed = m["generator"]["seed"]
    assert m["command"] == gen.paper_set_command(seed, "paper", "scenes/paper")
    gen.build_paper_set(tmp_path, seed)
    for f in sorted(PAPER.glob("*.json")):
        assert (tmp_path / f.name).read_bytes() == f.read_bytes(), f.name


def test_paper_scenes_are_fully_reachable():
    from epog_cli.scene import navigation as nav
    from epog_cli.scene.feasibility import task_feasibility
    # one scene per task here (all 46 were checked when the set was built: generator.usable_for)
    m = {e["file"]: e["task"] for e in json.loads((PAPER / "manifest.json").read_text())["scenes"]}
    for f in sorted(PAPER.glob("*_00.json")):
        s = loads_scene(f.read_text(), str(f))
        task = load_task(m[f.name])
        nm = nav.build_navmap(s)
        assert all(math.isfinite(nm.distance(nm.places[0], p)) for p in nm.places), f.name
        assert task_feasibility(s, task, nm).feasible, f.name
        for note in nm.notes:  # a hemmed-in piece is never one the task needs, nor holds its objects
            node = s.node(note.split()[1])
            assert node.category not in task.categories(), (f.name, note)
            assert not any(s.node(c).category in task.categories() for c in s.children(node.id)), (f.name, note)


def test_objects_of_pickupable_types_are_pickupable(houses):
    pick = load_database("placement-annotations.json")["isPickupable"]
    for h in houses:
        for o in h.objects():
            assert o.pickupable == bool(pick.get(o.category)) or o.category not in pick, o.id


def test_task_spec_and_avoid_and_asset_sizes():
    spec = gen.Spec.for_task(load_task("breakfast"))
    assert spec.roomy == {"Plate"} and spec.snug == {"Apple", "Bread", "Fork"}
    assert dict(spec.require)["DiningTable"] == "LivingRoom"
    assert gen.Spec.for_task(load_task("bath")).roomy == {"Faucet"}
    assert gen.Spec.for_task(load_task("tea_relax")).roomy == frozenset()
    plates = sorted(gen_build._asset_choices("Plate", "Kitchen"), key=lambda a: a.size_xyz[0] * a.size_xyz[2])
    big = plates[-len(plates) // 4].size_xyz[0] * plates[-len(plates) // 4].size_xyz[2]
    for idx in range(3):
        h = gen.generate_house(8, idx, spec=spec, tag="t")
        kitchen = next(r.id for r in h.rooms() if r.category == "Kitchen")
        for g in load_task("breakfast").goals:  # avoid holds for every instance, sampled or required
            assert all(h.node(h.parent(n.id)).category != g.parent for n in h.by_category(g.child))
        kplates = [n for n in h.by_category("Plate") if h.room_of(n.id) == kitchen]
        assert any(assets()[n.asset_id].size_xyz[0] * assets()[n.asset_id].size_xyz[2] >= big - 1e-12
                   for n in kplates)
        assert h.source["require"] == dict(spec.require) and h.source["roomy"] == ["Plate"]
