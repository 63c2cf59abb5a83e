"""Real ProcTHOR assets (DESIGN.md §3 "Real assets to get right"), on the 14 shared houses."""

from __future__ import annotations

import json
from collections import Counter

import pytest

from epog_cli.executor.geometry import parts_overlap
from epog_cli.scene.assets import assets, counter_arms, load_database, pickupable_types
from epog_cli.scene.model import Node, Part
from epog_cli.scene.procthor import house_to_scene, object_box, object_parts


@pytest.fixture(scope="module")
def real_scenes(shared_houses):
    return {h.stem: house_to_scene(json.loads(h.read_text()), h.stem, str(h)) for h in shared_houses}


# ---- pickupability ---------------------------------------------------------------------------
def test_pickupable_types_agree_with_procthors_own_category_flags():
    # an independent source: ProcTHOR's placement annotations flag each category isPickupable
    flags = load_database("placement-annotations.json")["isPickupable"]
    assert pickupable_types() == {t for t, v in flags.items() if v}
    assert {"Fork", "RemoteControl", "Laptop", "Pencil", "Plate"} <= pickupable_types()
    assert not {"Microwave", "CoffeeMachine", "Television", "DeskLamp", "Sofa"} & pickupable_types()


def test_robothor_assets_follow_their_category_not_their_mark():
    robo = [a for a in assets().values() if a.asset_id.startswith("RoboTHOR_")]
    assert robo and not any(a.marked_pickup for a in robo)  # the database's flaw this fixes
    fork = next(a for a in robo if a.object_type == "Fork")
    sofa = next(a for a in robo if a.object_type == "Sofa")
    assert fork.pickupable and not sofa.pickupable
    for a in assets().values():
        if a.ithor:  # iTHOR assets keep their mark
            assert a.pickupable == a.marked_pickup, a.asset_id


def test_real_objects_are_pickupable_by_what_they_are(real_scenes):
    flags = load_database("placement-annotations.json")["isPickupable"]
    robo_objects = Counter()
    for scene in real_scenes.values():
        for n in scene.objects():
            assert n.pickupable == bool(flags[n.category]), (scene.id, n.id, n.category)
            if n.asset_id.startswith("RoboTHOR_") and n.pickupable:
                robo_objects[n.category] += 1
    # goal objects of the tasks among them (measured on the 14 houses)
    assert {"Fork", "RemoteControl", "Laptop", "Pencil"} <= set(robo_objects)
    assert sum(robo_objects.values()) == 55


# ---- L- and U-shaped counters, turned furniture ------------------------------------------------
def _walk(objs):
    for o in objs:
        yield o
        yield from _walk(o.get("children", []))


def _counters(paths):
    """Yield (house file, raw counter object, its asset) for every L/U counter in ``paths``."""
    for f in paths:
        for o in json.loads(f.read_text())["objects"]:
            a = assets()[o["assetId"]]
            if counter_arms(a) is not None:
                yield f, o, a


def test_every_thing_procthor_put_on_an_l_or_u_counter_stands_on_an_arm(shared_houses):
    ten_k = sorted((shared_houses[0].parent.parent / "procthor10k-houses").glob("*.json"))
    seen, shapes = 0, set()
    for f, o, a in _counters(shared_houses + ten_k):
        parts = object_parts(o, a)
        shapes.add((a.asset_id[11], len(parts), round(o["rotation"]["y"]) % 360))
        for c in o.get("children", []):
            p = (c["position"]["x"], c["position"]["z"])
            assert any(q.contains_xy(p) for q in parts), (f.name, o["id"], c["id"])
            seen += 1
        # the arms span the asset's bounding box (turned like it) and no more
        hull = object_box(o, a)
        xs = [x for q in parts for x, _ in q.corners()]
        ys = [y for q in parts for _, y in q.corners()]
        assert (min(xs), min(ys), max(xs), max(ys)) == pytest.approx(hull.footprint(), abs=1e-6)
    assert seen >= 118
    # L and U shapes, turned all four ways between them: the layout is checked in every frame
    assert {s[0] for s in shapes} == {"L", "C"} and {s[2] for s in shapes} == {0, 90, 180, 270}


def test_the_floor_inside_a_u_is_walkable_and_its_inner_arms_are_reachable(real_scenes):
    from epog_cli.scene.navigation import build_navmap
    houses = 0
    for scene in real_scenes.values():
        us = [n for n in scene.receptacles() if n.parts and len(n.parts) == 3]
        if not us:
            continue
        houses += 1
        nav = build_navmap(scene)
        for u in us:
            others = [n for n in scene.receptacles() if n.id != u.id]
            x0, y0, x1, y1 = u.box.footprint()
            inner = []
            for r in range(nav.shape[0]):
                for c in range(nav.shape[1]):
                    cx, cy = nav.center((r, c))
                    if not (x0 + 0.125 < cx < x1 - 0.125 and y0 + 0.125 < cy < y1 - 0.125):
                        continue
                    square = Part((cx, cy, 0.5), (0.25, 0.25, 1.0))
                    if any(parts_overlap(square, q, -1e-6) for q in u.parts):
                        continue
                    if any(parts_overlap(square, q, -1e-6) for n in others for q in n.solid_parts()):
                        continue  # a fridge or stove standing in the U
                    inner.append((r, c))
            assert inner, u.id
            assert all(nav.free[rc] for rc in inner), u.id  # brute force: no arm touches these cells
            assert set(inner) & set(nav.approach_cells(u.id)), u.id  # the robot stands inside the U
    assert houses == 5


def test_turned_furniture_blocks_the_cells_its_turned_footprint_meets():
    from epog_cli.scene.nav_grid import node_footprint_cells
    chair = Node("Chair|1|0", "Chair", "receptacle", 2, room="r", box=Part((2.0, 2.0, 0.5), (1.0, 0.4, 1.0), 30).hull(),
                 parts=(Part((2.0, 2.0, 0.5), (1.0, 0.4, 1.0), 30),))
    cells = set(node_footprint_cells(chair, (0.0, 0.0), (16, 16), 0.25))
    aabb = set(node_footprint_cells(Node("x", "Chair", "receptacle", 2, box=chair.box), (0.0, 0.0), (16, 16), 0.25))
    part = chair.parts[0]
    sampled = set()  # brute force: a cell is met when a point of its open square lies on the part
    for r in range(16):
        for c in range(16):
            pts = [(c * 0.25 + (i + 0.5) * 0.0125, r * 0.25 + (j + 0.5) * 0.0125) for i in range(20) for j in range(20)]
            if any(part.contains_xy(p) for p in pts):
                sampled.add((r, c))
    assert sampled <= cells <= aabb and len(cells) < len(aabb)
    for r, c in cells - sampled:  # only grazing cells may differ from the sampling
        centre = (c * 0.25 + 0.125, r * 0.25 + 0.125)
        near = part.nearest_xy(centre)
        assert max(abs(near[0] - centre[0]), abs(near[1] - centre[1])) <= 0.125 + 0.0125


def test_real_turned_chairs_block_fewer_cells_than_their_boxes(real_scenes):
    from epog_cli.scene.nav_grid import node_footprint_cells
    turned = saved = 0
    for scene in real_scenes.values():
        for n in scene.receptacles():
            if n.parts and len(n.parts) == 1:
                turned += 1
                args = ((0.0, 0.0), (80, 80), 0.25)
                box_only = Node(n.id, n.category, n.kind, n.level, box=n.box)
                mine, full = set(node_footprint_cells(n, *args)), set(node_footprint_cells(box_only, *args))
                assert mine <= full
                saved += len(full) - len(mine)
    assert turned >= 40 and saved > 0


# ---- overlapping source boxes ------------------------------------------------------------------
def test_chairs_tucked_under_tables_are_no_false_collisions(real_scenes):
    from epog_cli.executor import check_place
    from epog_cli.executor.geometry import grid_points, top_face
    from epog_cli.executor.inject import Obstacle
    from epog_cli.executor.world import World
    from epog_cli.scene.model import Box
    from epog_cli.scene.navigation import build_navmap
    pairs, tables = Counter(), 0
    for name in ("house_2", "house_4", "house_8"):
        scene = real_scenes[name]
        with World(scene, build_navmap(scene), start_room=scene.rooms()[0].id) as w:
            for a, others in w.overlapping.items():
                for b in others:
                    pairs[tuple(sorted((w.scene.node(a).category, w.scene.node(b).category)))] += 1
            probe = Node("Probe|t", "Box", "object", 3, box=Box((0, 0, -5), (0.06, 0.06, 0.06)), pickupable=True)
            w.add_obstacle(Obstacle(probe, w.scene.house, "in"))
            furniture = {n.id for n in w.scene.receptacles()}
            for y in w.scene.receptacles():
                if y.category != "DiningTable" or not w.overlapping.get(y.id):
                    continue
                tables += 1  # its chairs are tucked under it
                for px, py in grid_points(top_face(y.box, 0.03), 9):
                    box = Box((px, py, y.box.top + 0.031), (0.06, 0.06, 0.06))
                    w.pose_bodies({probe.id: box})
                    assert not check_place.colliding(w, {probe.id: box}, check_place._place_ignore(w, y.id)) & furniture
    assert pairs[("Chair", "DiningTable")] >= 2 * 10 and tables >= 3  # pairs: both directions


def test_everything_on_an_l_or_u_counter_is_within_reach(real_scenes):
    from epog_cli.executor import checks
    from epog_cli.executor.world import World
    from epog_cli.planning.primitives import Action
    from epog_cli.scene.navigation import build_navmap
    tried = 0
    for scene in real_scenes.values():
        counters = [n.id for n in scene.receptacles() if n.parts and len(n.parts) > 1]
        if not counters:
            continue
        with World(scene, build_navmap(scene), start_room=scene.rooms()[0].id) as w:
            for c in counters:
                for x in w.scene.children(c):
                    if w.scene.node(x).pickupable:
                        tried += 1
                        assert checks.invalid(w, Action("Pick", x, c)) is None, (scene.id, x)
    assert tried >= 90
