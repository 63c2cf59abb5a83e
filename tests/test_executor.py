"""The PyBullet executor on small synthetic scenes: actions, observations, the four motion
exceptions (each where it must fire and where it must not), parking places, injection."""

from __future__ import annotations

from dataclasses import replace

import pytest


import pybullet as p  # noqa: E402

from epog_cli.errors import UserError  # noqa: E402
from epog_cli.executor.config import ExecutorConfig  # noqa: E402
from epog_cli.executor.inject import TYPES, plan_obstacles, raised  # noqa: E402
from epog_cli.executor.world import World  # noqa: E402
from epog_cli.planning.primitives import Action, parse_action  # noqa: E402
from epog_cli.scene.model import Box, Door, Node, Scene, Wall  # noqa: E402
from epog_cli.scene.navigation import build_navmap  # noqa: E402
from epog_cli.scene.tasks import GoalRelation, Task  # noqa: E402

BREAKFAST = Task("breakfast", "Breakfast", (
    GoalRelation("Apple", "on", "Plate"), GoalRelation("Bread", "on", "Plate"),
    GoalRelation("Fork", "on", "Plate"), GoalRelation("Plate", "on", "DiningTable")))
COUNTER, FRIDGE, TABLE = "CounterTop|1|0", "Fridge|1|1", "DiningTable|2|0"
PLATE, APPLE, BREAD, FORK = "Plate|1|2", "Apple|1|3", "Bread|1|4", "Fork|1|5"
PLAN = ["Open(Fridge|1|1)", "Pick(Apple|1|3, Fridge|1|1)", "Place(Apple|1|3, Plate|1|2)",
        "Close(Fridge|1|1)", "Pick(Bread|1|4, CounterTop|1|0)", "Place(Bread|1|4, Plate|1|2)",
        "Pick(Fork|1|5, CounterTop|1|0)", "Place(Fork|1|5, Plate|1|2)",
        "Pick(Plate|1|2, CounterTop|1|0)", "Place(Plate|1|2, DiningTable|2|0)"]


def _walls(rid: str, poly) -> list[Wall]:
    return [Wall(f"wall|{rid}|{i}", rid, poly[i], poly[(i + 1) % len(poly)]) for i in range(len(poly))]


def two_rooms() -> Scene:
    """A Kitchen (counter, closed fridge with an apple, plate, bread, fork) and a LivingRoom
    (dining table), joined by a door."""
    s = Scene.empty("synth/two_rooms")
    k = ((0.0, 0.0), (4.0, 0.0), (4.0, 4.0), (0.0, 4.0))
    liv = ((4.0, 0.0), (8.0, 0.0), (8.0, 4.0), (4.0, 4.0))
    s.add(Node("room|1", "Kitchen", "room", 1, room="room|1", polygon=k))
    s.add(Node("room|2", "LivingRoom", "room", 1, room="room|2", polygon=liv))
    s.doors = (Door("door|1|2", "room|1", "room|2", (4.0, 1.5), (4.0, 2.5)),)
    s.walls = tuple(_walls("room|1", k) + _walls("room|2", liv))
    for i, cat, room, c, size, kw in [
        (COUNTER, "CounterTop", "room|1", (1.2, 3.6, 0.45), (2.0, 0.6, 0.9), {}),
        (FRIDGE, "Fridge", "room|1", (3.5, 0.5, 0.9), (0.8, 0.7, 1.8), {"container": True, "open": False}),
        (TABLE, "DiningTable", "room|2", (6.0, 2.0, 0.375), (1.4, 0.8, 0.75), {}),
    ]:
        s.add(Node(i, cat, "receptacle", 2, room=room, box=Box(c, size), supports=True, **kw), parent=room)
    add_object(s, PLATE, COUNTER, (0.8, 3.6, 0.91), (0.22, 0.22, 0.02), supports=True)
    add_object(s, APPLE, FRIDGE, (3.5, 0.5, 0.1), (0.1, 0.1, 0.1), relation="in")
    add_object(s, BREAD, COUNTER, (1.5, 3.6, 0.975), (0.12, 0.29, 0.15))
    add_object(s, FORK, COUNTER, (1.9, 3.6, 0.91), (0.03, 0.25, 0.02))
    return s


def add_object(s: Scene, nid: str, parent: str, center, size, relation: str = "on", **kw) -> None:
    """Add a pickupable object node under ``parent``."""
    s.add(Node(nid, nid.split("|")[0], "object", s.node(parent).level + 1, room=s.room_of(parent),
               box=Box(center, size), pickupable=True, **kw), parent=parent, relation=relation)


@pytest.fixture()
def scene() -> Scene:
    return two_rooms()


@pytest.fixture(scope="module")
def nav():
    return build_navmap(two_rooms())


def world(scene, nav, start="room|1", **kw) -> World:
    return World(scene, nav, start_room=start, **kw)


def run(w: World, plan) -> list:
    return [w.step(parse_action(a)) for a in plan]


def poses(w: World) -> dict:
    return {n: p.getBasePositionAndOrientation(b, physicsClientId=w.cid) for n, b in w.bodies.items()}


# ---- a whole plan -----------------------------------------------------------------------------
def test_scripted_breakfast_reaches_goal_and_counts(scene, nav):
    with world(scene, nav, start="room|2") as w:
        assert not w.goal_reached(BREAKFAST)
        out = run(w, PLAN)
        assert [r.error or (r.exception and r.exception.sentence()) for r in out] == [None] * len(PLAN)
        assert w.goal_reached(BREAKFAST)
        assert w.holding is None
        # carried as one: the plate's load came along to the table, still on the plate
        for x in (APPLE, BREAD, FORK):
            assert w.scene.parent(x) == PLATE
            assert w.scene.node(x).box.bottom == pytest.approx(w.scene.node(PLATE).box.top, abs=0.01)
        assert w.scene.node(PLATE).box.bottom == pytest.approx(0.75, abs=0.01)
        # travel = the sum of walks; the path starts at the start room and ends where the robot is
        assert w.travel_distance_m == pytest.approx(sum(r.travel_m for r in out))
        walked = [("room|2", FRIDGE), (FRIDGE, COUNTER), (COUNTER, FRIDGE), (FRIDGE, COUNTER), (COUNTER, TABLE)]
        assert w.travel_distance_m == pytest.approx(sum(nav.distance(a, b) for a, b in walked))
        assert w.path[0] == nav.point("room|2") and w.path[-1] == nav.point(TABLE)
        # 2 rooms + 3 receptacles + 4 objects (parking mats and the house not counted)
        assert w.explored_nodes == 9
        assert w.robot_place == TABLE


def test_implicit_walk_counts_distance(scene, nav):
    with world(scene, nav, start="room|2") as w:
        r = w.step(parse_action(f"Pick({BREAD}, {COUNTER})"))
        assert r.ok and r.travel_m == pytest.approx(nav.distance("room|2", COUNTER))
        assert w.robot_place == COUNTER and w.holding == BREAD
        assert w.scene.parent(BREAD) == w.scene.house


# ---- observations -----------------------------------------------------------------------------
def test_observation_hides_closed_container_contents(scene, nav):
    with world(scene, nav) as w:
        obs = w.observe()
        ids = {s.id for s in obs.seen}
        assert {PLATE, BREAD, FORK, COUNTER, FRIDGE, "room|1"} <= ids
        assert APPLE not in ids and TABLE not in ids
        assert FRIDGE not in obs.searched and COUNTER in obs.searched and obs.searched[0] == "room|1"
        before = w.explored_nodes
        assert before == 6
        r = w.step(Action("Open", FRIDGE))
        assert r.ok and APPLE in {s.id for s in r.observation.seen}
        assert FRIDGE in r.observation.searched
        seen_apple = next(s for s in r.observation.seen if s.id == APPLE)
        assert (seen_apple.parent, seen_apple.relation) == (FRIDGE, "in")
        assert w.explored_nodes == before + 1
        r = w.step(Action("Walk", "room|2"))
        assert r.observation.room == "room|2" and TABLE in {s.id for s in r.observation.seen}
        assert w.explored_nodes == before + 3  # room|2 and its table


# ---- inaccessible -------------------------------------------------------------------------------
def test_inaccessible_fires_for_closed_container_only(scene, nav):
    with world(scene, nav) as w:
        r = w.step(Action("Pick", APPLE, FRIDGE))
        assert r.exception.type == "inaccessible" and r.exception.objects == (FRIDGE,)
        assert w.holding is None and w.scene.parent(APPLE) == FRIDGE
        assert run(w, [f"Pick({BREAD}, {COUNTER})"])[0].ok
        r = w.step(Action("Place", BREAD, FRIDGE))
        assert r.exception.type == "inaccessible"
        assert r.exception.sentence() == f"Placing {BREAD} on {FRIDGE} fails because {FRIDGE} is closed"
        assert w.step(Action("Open", FRIDGE)).ok  # open with a full hand
        r = w.step(Action("Place", BREAD, FRIDGE))
        assert r.ok and w.scene.relation(BREAD) == "in"
        bb, fb = w.scene.node(BREAD).box, w.scene.node(FRIDGE).box
        assert fb.bottom < bb.bottom < fb.top and fb.footprint()[0] < bb.center[0] < fb.footprint()[2]
        assert w.check(Action("Pick", APPLE, FRIDGE)) is None


# ---- blocked ----------------------------------------------------------------------------------
def _statue(s: Scene, dy: float) -> None:
    # in front of the bread (the robot stands south of the counter) when dy < 0, behind when dy > 0
    add_object(s, "Statue|x|1", COUNTER, (1.5, 3.6 + dy, 1.005), (0.27, 0.13, 0.21))


def _screens(s: Scene) -> None:
    # low walls on the counter cutting off every other approach pose's view of the bread: along
    # the front to its left, along the front to its right, and across the counter's east end
    add_object(s, "Box|x|1", COUNTER, (0.75, 3.365, 1.075), (1.1, 0.13, 0.35))
    add_object(s, "Box|x|2", COUNTER, (1.95, 3.365, 1.075), (0.5, 0.13, 0.35))
    add_object(s, "Box|x|3", COUNTER, (2.1, 3.7, 1.075), (0.2, 0.4, 0.35))


def test_blocked_fires_when_obstacle_in_front(scene, nav):
    _statue(scene, -0.235)
    _screens(scene)
    with world(scene, nav) as w:
        exc = w.check(Action("Pick", BREAD, COUNTER))
        # blocked from every pose; named: what blocks the nearest pose (the statue)
        assert exc is not None and exc.type == "blocked" and exc.objects == ("Statue|x|1",)


def test_blocked_does_not_fire_when_obstacle_behind(scene, nav):
    _statue(scene, 0.22)
    with world(scene, nav) as w:
        assert w.check(Action("Pick", BREAD, COUNTER)) is None


# ---- collision --------------------------------------------------------------------------------
def test_collision_fires_when_goal_surface_is_covered(scene, nav):
    add_object(scene, "Box|x|1", PLATE, (0.8, 3.6, 1.08), (0.44, 0.5, 0.32))
    with world(scene, nav) as w:
        assert run(w, [f"Pick({BREAD}, {COUNTER})"])[0].ok
        before = poses(w)
        exc = w.check(Action("Place", BREAD, PLATE))
        assert exc.type == "collision" and exc.objects == ("Box|x|1",)
        assert exc.sentence() == f"Placing {BREAD} on {PLATE} fails because {BREAD} collides with Box|x|1"
        assert poses(w) == before  # the pose search put everything back
        r = w.step(Action("Place", BREAD, COUNTER))  # the counter still has room
        assert r.ok and w.scene.parent(BREAD) == COUNTER


def test_collision_does_not_fire_with_room_left(scene, nav):
    add_object(scene, "Cup|x|1", PLATE, (0.75, 3.55, 0.96), (0.08, 0.08, 0.08))
    with world(scene, nav) as w:
        run(w, [f"Pick({BREAD}, {COUNTER})"])
        r = w.step(Action("Place", BREAD, PLATE))
        assert r.ok
        from epog_cli.executor.geometry import boxes_overlap
        assert not boxes_overlap(w.scene.node(BREAD).box, w.scene.node("Cup|x|1").box, 0.004)


def test_collision_when_object_does_not_fit_container(scene, nav):
    scene.add(Node("Bowl|x|1", "Bowl", "object", 3, room="room|1", box=Box((0.3, 3.6, 0.95), (0.1, 0.1, 0.1)),
                   pickupable=True, container=True), parent=COUNTER)
    with world(scene, nav) as w:
        run(w, [f"Pick({BREAD}, {COUNTER})"])
        exc = w.check(Action("Place", BREAD, "Bowl|x|1"))
        assert exc.type == "collision" and exc.objects == ("Bowl|x|1",)


# ---- unstable ---------------------------------------------------------------------------------
def test_plate_with_fruit_is_carried(scene, nav):
    add_object(scene, "Orange|x|1", PLATE, (0.84, 3.62, 0.97), (0.08, 0.08, 0.08))
    with world(scene, nav) as w:
        assert w.check(Action("Pick", PLATE, COUNTER)) is None
        old = w.scene.node("Orange|x|1").box.center
        r = w.step(Action("Pick", PLATE, COUNTER))
        assert r.ok and w.scene.parent("Orange|x|1") == PLATE
        new_p, new_o = w.scene.node(PLATE).box.center, w.scene.node("Orange|x|1").box.center
        assert [round(new_o[i] - new_p[i], 6) for i in range(3)] == \
            [round(old[i] - c, 6) for i, c in enumerate((0.8, 3.6, 0.91))]
        body = p.getBasePositionAndOrientation(w.bodies["Orange|x|1"], physicsClientId=w.cid)[0]
        assert body == pytest.approx(new_o, abs=1e-6)


def test_lift_that_drops_an_object_fails(scene, nav):
    # a book lying on the plate's edge, its centre of mass beyond the rim
    add_object(scene, "Book|x|1", PLATE, (0.97, 3.6, 0.935), (0.25, 0.2, 0.03))
    with world(scene, nav) as w:
        before = poses(w)
        exc = w.check(Action("Pick", PLATE, COUNTER))
        assert exc is not None and exc.type == "unstable" and exc.objects == ("Book|x|1",)
        assert exc.sentence().endswith("lifting Plate|1|2 would make Book|x|1 fall")
        assert poses(w) == before  # simulated, then restored
        for b, m in w.masses.items():  # frozen bodies got their mass back
            assert p.getDynamicsInfo(b, -1, physicsClientId=w.cid)[0] == pytest.approx(m)
        assert w.step(Action("Pick", PLATE, COUNTER)).exception.type == "unstable"
        assert w.holding is None
        # remove the book (to the parking place) and the plate comes up
        assert all(r.ok for r in run(w, ["Pick(Book|x|1, Plate|1|2)", "Place(Book|x|1, ParkingArea|1)"]))
        assert w.step(Action("Pick", PLATE, COUNTER)).ok


def test_a_tilt_alone_counts_as_a_fall(scene, nav):
    """The lift check's tilt branch: with displacement ruled out (a 100 m threshold) only the
    book's tilt can make the lift unstable; allow any tilt and the same lift passes."""
    add_object(scene, "Book|x|1", PLATE, (0.97, 3.6, 0.935), (0.25, 0.2, 0.03))
    only_tilt = replace(ExecutorConfig(), fall_threshold_m=100.0)
    with world(scene, nav, config=only_tilt) as w:
        exc = w.check(Action("Pick", PLATE, COUNTER))
        assert exc is not None and exc.type == "unstable" and exc.objects == ("Book|x|1",)
    with world(scene, nav, config=replace(only_tilt, fall_tilt_deg=180.0)) as w:
        assert w.check(Action("Pick", PLATE, COUNTER)) is None


def test_near_edge_but_supported_is_decided_by_simulation(scene, nav):
    # centre of mass 5 mm inside the rim: outside the secure margin (so simulated), yet it stays
    add_object(scene, "Book|x|1", PLATE, (0.905, 3.6, 0.935), (0.2, 0.2, 0.03))
    with world(scene, nav) as w:
        assert w.check(Action("Pick", PLATE, COUNTER)) is None


def test_resting_thing_outside_the_subtree_counts(scene, nav):
    # graph says the book is on the counter, but it lies on the plate's top (bridging)
    add_object(scene, "Book|x|2", COUNTER, (1.0, 3.6, 0.935), (0.2, 0.2, 0.03))
    with world(scene, nav) as w:
        exc = w.check(Action("Pick", PLATE, COUNTER))
        assert exc is not None and exc.type == "unstable" and exc.objects == ("Book|x|2",)


# ---- invalid actions --------------------------------------------------------------------------
@pytest.mark.parametrize("action, why", [
    ("Pick(Ghost|0, CounterTop|1|0)", "unknown node Ghost|0"),
    ("Pick(Bread|1|4, Plate|1|2)", "Bread|1|4 is not on or in Plate|1|2"),
    ("Pick(CounterTop|1|0, room|1)", "CounterTop|1|0 cannot be picked up"),
    ("Place(Bread|1|4, Plate|1|2)", "the hand is empty"),
    ("Open(CounterTop|1|0)", "CounterTop|1|0 cannot be opened or closed"),
    ("Close(Fridge|1|1)", "Fridge|1|1 is already closed"),
    ("Walk(Bread|1|4)", "Bread|1|4 is not a place (walk to a room or a receptacle)"),
])
def test_invalid_actions_change_nothing(scene, nav, action, why):
    with world(scene, nav) as w:
        g0, p0 = sorted(w.scene.iter_edges()), poses(w)
        r = w.step(parse_action(action))
        assert r.error == why and r.exception is None and not r.ok and r.travel_m == 0
        assert sorted(w.scene.iter_edges()) == g0 and poses(w) == p0 and w.robot_place == "room|1"
        with pytest.raises(ValueError, match="."):
            w.check(parse_action(action))


def test_hand_rules(scene, nav):
    with world(scene, nav) as w:
        run(w, [f"Pick({BREAD}, {COUNTER})"])
        assert w.step(Action("Pick", FORK, COUNTER)).error == f"the hand already holds {BREAD}"
        assert w.step(Action("Place", FORK, PLATE)).error == f"the hand holds {BREAD}, not {FORK}"
        assert w.step(Action("Place", BREAD, APPLE)).error == f"{APPLE} cannot support objects"


# ---- parking ----------------------------------------------------------------------------------
def test_parking_places(scene, nav):
    with world(scene, nav) as w:
        assert w.parking_place("room|1") == "ParkingArea|1" and w.parking_place("room|2") == "ParkingArea|2"
        for room in ("room|1", "room|2"):
            n = w.scene.node(w.parking_place(room))
            assert (n.category, n.kind, n.supports, w.scene.room_of(n.id)) == ("ParkingArea", "receptacle", True, room)
            x0, y0, x1, y1 = n.box.footprint()
            for r in w.scene.receptacles(room):
                if r.category != "ParkingArea":
                    rx0, ry0, rx1, ry1 = r.box.footprint()
                    assert x1 <= rx0 or rx1 <= x0 or y1 <= ry0 or ry1 <= y0
        # the mats do not change navigation
        nav2 = build_navmap(w.scene)
        for a in nav.places:
            for b in nav.places:
                assert nav2.distance(a, b) == pytest.approx(nav.distance(a, b))
        # anything can be parked, several things at once
        out = run(w, [f"Pick({BREAD}, {COUNTER})", "Place(Bread|1|4, ParkingArea|2)",
                      f"Pick({FORK}, {COUNTER})", "Place(Fork|1|5, ParkingArea|2)",
                      "Pick(Bread|1|4, ParkingArea|2)"])
        assert [r.error or r.exception for r in out] == [None] * 5
        assert w.robot_place == "room|2"


# ---- injection --------------------------------------------------------------------------------
def test_injection_is_deterministic_and_each_obstacle_raises_its_type(scene, nav):
    for seed in range(3):
        a = plan_obstacles(scene, BREAKFAST, seed, nav=nav)
        assert a == plan_obstacles(scene, BREAKFAST, seed, nav=nav)
        assert len(a) == 2 and len({o.purpose for o in a}) == 2 and {o.purpose for o in a} <= set(TYPES)
        with world(scene, nav, obstacles=a) as w:
            for o in a:
                assert "|inj|" in o.node.id and o.node.pickupable and o.node.category not in BREAKFAST.categories()
                exc = raised(w, o)
                assert exc.type == o.purpose and exc.objects[0] == o.node.id
                assert o.node.id in {s.id for s in World.observe(w).seen} or w.scene.room_of(o.node.id) != "room|1"
    assert {o.node.id for s in range(6) for o in plan_obstacles(scene, BREAKFAST, s, nav=nav)} != \
        {o.node.id for o in plan_obstacles(scene, BREAKFAST, 0, nav=nav)}


def test_config_from_mapping():
    assert ExecutorConfig.from_mapping({"reach_m": 1.5, "gui": False, "inject_exceptions": True}).reach_m == 1.5
    with pytest.raises(UserError, match="unknown executor setting"):
        ExecutorConfig.from_mapping({"reach": 2})
    with pytest.raises(UserError, match="bad value"):
        ExecutorConfig.from_mapping({"gui": "maybe"})


def test_reach_limit(scene, nav):
    cfg = replace(ExecutorConfig(), reach_m=0.05)
    with world(scene, nav, config=cfg) as w:
        r = w.step(Action("Pick", BREAD, COUNTER))
        assert r.error and "out of reach" in r.error


def test_snapshot_png(scene, nav, tmp_path):
    obs = plan_obstacles(scene, BREAKFAST, 0, nav=nav)
    with world(scene, nav, obstacles=obs) as w:
        run(w, [f"Pick({BREAD}, {COUNTER})", "Walk(room|2)"])
        from epog_cli.executor.snapshot import COLOURS, render
        img = render(w, 120, 120)
        assert img.shape == (120, 120, 3)
        colours = {tuple(int(v) for v in px) for px in img.reshape(-1, 3)}
        assert any(c[0] > 120 and c[1] < 80 for c in colours)  # the injected obstacles are red
        assert COLOURS["obstacle"] != COLOURS["object"]
        w.snapshot_png(tmp_path / "w.png", 64, 48)
        data = (tmp_path / "w.png").read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and data[16:24] == (64).to_bytes(4, "big") + (48).to_bytes(4, "big")
