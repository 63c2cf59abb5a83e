"""Manipulation like a mobile manipulator (DESIGN.md §7): every action is tried from each reachable
approach pose, nearest first, before a motion exception is raised; furniture of several parts."""

from __future__ import annotations

import json
from dataclasses import replace

import pytest


from epog_cli.errors import SceneFormatError  # noqa: E402
from epog_cli.executor import checks  # noqa: E402
from epog_cli.executor import check_rays
from epog_cli.executor import check_place
from epog_cli.executor.config import ExecutorConfig  # noqa: E402
from epog_cli.scene.reach import approach_point, approach_poses, dist_xy, footprint_gap  # noqa: E402
from epog_cli.executor.world import World  # noqa: E402
from epog_cli.planning.primitives import Action  # noqa: E402
from epog_cli.scene.io import dumps_scene, loads_scene  # noqa: E402
from epog_cli.scene.model import Box, Node, Part  # noqa: E402
from epog_cli.scene.navigation import build_navmap  # noqa: E402

from test_executor import BREAD, COUNTER, FORK, add_object, two_rooms  # noqa: E402


def test_poses_are_every_approach_cell_nearest_first():
    scene = two_rooms()
    nav = build_navmap(scene)
    target = scene.node(BREAD).box.center[:2]
    poses = approach_poses(nav, COUNTER, target)
    brute = sorted(nav.center(rc) for rc in nav.approach_cells(COUNTER))
    assert sorted(poses) == brute and len(poses) > 5
    d = [dist_xy(p, target) for p in poses]
    assert d == sorted(d) and poses[0] == approach_point(nav, COUNTER, target)


def test_another_pose_sees_past_a_narrow_obstacle():
    scene = two_rooms()
    add_object(scene, "Statue|x|1", COUNTER, (1.5, 3.365, 1.005), (0.27, 0.13, 0.21))  # in front of the bread
    nav = build_navmap(scene)
    with World(scene, nav, start_room="room|1") as w:
        pick = Action("Pick", BREAD, COUNTER)
        near = check_rays.blocked(w, pick, w.scene.node(BREAD).box, {BREAD}, BREAD)  # the nearest pose alone
        assert near is not None and near.objects == ("Statue|x|1",)
        assert w.check(pick) is None  # a pose further along the counter sees the bread
        assert w.check(Action("Pick", FORK, COUNTER)) is None
        assert w.step(pick).ok and w.holding == BREAD


def test_place_uses_a_free_spot_reached_from_another_pose():
    scene = two_rooms()
    # the middle of the counter is covered; with a short arm only its ends are free
    add_object(scene, "Box|x|1", COUNTER, (1.2, 3.6, 1.1), (1.0, 0.6, 0.4))
    cfg = replace(ExecutorConfig(), reach_m=0.6)
    nav = build_navmap(scene)
    with World(scene, nav, start_room="room|1", config=cfg) as w:
        assert w.step(Action("Pick", FORK, COUNTER)).ok
        place = Action("Place", FORK, COUNTER)
        # from the pose nearest the counter's centre alone nothing fits: it sees the box
        ap = approach_point(nav, COUNTER, w.scene.node(COUNTER).box.center[:2])
        plan, exc = check_place._place_from(w, place, ap, check_place._search(w, place))
        assert plan is None and exc.objects == ("Box|x|1",)
        r = w.step(place)
        assert r.ok, r.exception
        spot = r.info["center"][:2]
        # brute force: the spot is off the box and within reach of some approach pose
        assert abs(spot[0] - 1.2) > 0.5
        assert any(dist_xy(p, spot) <= 0.6 for p in approach_poses(nav, COUNTER, spot))


def test_all_poses_failing_names_the_nearest_poses_offender():
    scene = two_rooms()
    nav = build_navmap(scene)
    with World(scene, nav, start_room="room|1") as w:
        assert w.step(Action("Pick", FORK, COUNTER)).ok
        w.add_obstacle(_obstacle(Node("Box|x|1", "Box", "object", 3, room="room|1",
                                      box=Box((1.2, 3.6, 1.1), (2.0, 0.6, 0.4)), pickupable=True), COUNTER))
        exc = w.check(Action("Place", FORK, COUNTER))  # the whole counter is covered
        assert exc is not None and exc.type == "collision" and exc.objects == ("Box|x|1",)


def _obstacle(node, parent):
    from epog_cli.executor.inject import Obstacle
    return Obstacle(node, parent, "on")


# ---- furniture of several parts --------------------------------------------------------------
def _l_counter_scene():
    """One room; an L-shaped counter in its south-west corner (arms along the south and west
    walls), a cup on the far end of the west arm, a plate in the corner."""
    scene = two_rooms()
    scene.remove(COUNTER)
    arms = (Part((1.25, 0.3, 0.45), (2.5, 0.6, 0.9)), Part((0.3, 1.55, 0.45), (0.6, 1.9, 0.9)))
    hull = Box((1.25, 1.25, 0.45), (2.5, 2.5, 0.9))
    scene.add(Node("CounterTop|1|9", "CounterTop", "receptacle", 2, room="room|1", box=hull, supports=True,
                   parts=arms), parent="room|1")
    add_object(scene, "Cup|1|9", "CounterTop|1|9", (0.3, 2.3, 0.95), (0.08, 0.08, 0.1))
    return scene


def test_an_l_counter_blocks_only_its_arms_and_is_reached_at_its_far_end():
    scene = _l_counter_scene()
    nav = build_navmap(scene)
    inner = [(r, c) for r in range(3, 9) for c in range(3, 9)]  # x, y in 0.75..2.25: the L's inside
    assert all(nav.free[rc] for rc in inner)
    with World(scene, nav, start_room="room|1") as w:
        assert checks.invalid(w, Action("Pick", "Cup|1|9", "CounterTop|1|9")) is None
        assert w.step(Action("Pick", "Cup|1|9", "CounterTop|1|9")).ok
        # placing: only spots on the arms, never in the air over the L's inside
        for _ in range(3):
            r = w.step(Action("Place", "Cup|1|9", "CounterTop|1|9"))
            assert r.ok
            spot = r.info["center"][:2]
            assert any(q.contains_xy(spot) for q in w.scene.node("CounterTop|1|9").parts), spot
            assert w.step(Action("Pick", "Cup|1|9", "CounterTop|1|9")).ok
        # reach is measured to the nearest arm
        parts = w.scene.node("CounterTop|1|9").parts
        assert footprint_gap(parts, (1.5, 1.5)) == pytest.approx(0.9)


def test_parts_round_trip_and_absent_parts_keep_the_format():
    scene = _l_counter_scene()
    text = dumps_scene(scene)
    back = loads_scene(text)
    assert back.node("CounterTop|1|9").parts == scene.node("CounterTop|1|9").parts
    assert dumps_scene(back) == text
    plain = two_rooms()
    assert '"parts"' not in dumps_scene(plain)
    data = json.loads(text)
    node = next(n for n in data["nodes"] if n["id"] == "CounterTop|1|9")
    node["parts"][1]["size"] = [0.6, -1.0, 0.9]
    with pytest.raises(SceneFormatError, match=r"CounterTop\|1\|9.*parts\[1\]\.size"):
        loads_scene(json.dumps(data), "bad.json")


# ---- blockers that cannot be picked up ---------------------------------------------------------
def _ctx(known, holding=None):
    from epog_cli.planning.interfaces import KnownNode, RepairContext
    return RepairContext(holding=holding, parking="ParkingArea|1", robot_place="room|1",
                         known=tuple(KnownNode(*k) for k in known))


KNOWN = [("room|1", "Kitchen", "house"), ("room|2", "LivingRoom", "house"),
         ("TVStand|1|0", "TVStand", "room|1"), ("Television|1|1", "Television", "TVStand|1|0"),
         ("Watch|1|2", "Watch", "TVStand|1|0"), ("CounterTop|1|3", "CounterTop", "room|1"),
         ("CounterTop|2|4", "CounterTop", "room|2"), ("CounterTop|1|5", "CounterTop", "room|1"),
         ("Microwave|1|6", "Microwave", "CounterTop|1|3"), ("Book|1|7", "Book", "CounterTop|1|3")]


@pytest.mark.parametrize("kind", ["blocked", "unstable"])
def test_a_blocker_that_cannot_be_picked_is_never_picked(kind):
    from epog_cli.planning.primitives import MotionException
    from epog_cli.planning.rules import rule_repair
    pick = Action("Pick", "Watch|1|2", "TVStand|1|0")
    out = rule_repair(MotionException(kind, pick, ("Television|1|1",)), _ctx(KNOWN))
    assert out.actions == () and out.failure == "not_pickupable"


def test_a_place_spoiled_by_a_microwave_goes_to_another_counter_of_the_room():
    from epog_cli.planning.primitives import MotionException
    from epog_cli.planning.rules import rule_repair
    place = Action("Place", "Apple|9", "CounterTop|1|3")
    for kind in ("collision", "blocked"):
        out = rule_repair(MotionException(kind, place, ("Microwave|1|6",)), _ctx(KNOWN, holding="Apple|9"))
        assert out.actions == (Action("Place", "Apple|9", "CounterTop|1|5"),)  # same room before room|2
    # nothing fits on the counter at all (the exception names the target): another counter too
    out = rule_repair(MotionException("collision", place, ("CounterTop|1|3",)), _ctx(KNOWN, holding="Apple|9"))
    assert out.actions == (Action("Place", "Apple|9", "CounterTop|1|5"),)
    # no other instance known: the rules give up with the true reason
    lone = [k for k in KNOWN if k[0] not in ("CounterTop|2|4", "CounterTop|1|5")]
    out = rule_repair(MotionException("collision", place, ("Microwave|1|6",)), _ctx(lone, holding="Apple|9"))
    assert out.actions == () and out.failure == "not_pickupable"


def test_a_blocker_that_can_be_picked_is_cleared_as_before():
    from epog_cli.planning.primitives import MotionException
    from epog_cli.planning.rules import rule_repair
    place = Action("Place", "Apple|9", "CounterTop|1|3")
    out = rule_repair(MotionException("collision", place, ("Book|1|7",)), _ctx(KNOWN, holding="Apple|9"))
    assert out.actions == (Action("Place", "Apple|9", "ParkingArea|1"), Action("Pick", "Book|1|7", "CounterTop|1|3"),
                           Action("Place", "Book|1|7", "ParkingArea|1"), Action("Pick", "Apple|9", "ParkingArea|1"),
                           place)


def test_a_television_on_the_table_sends_the_bread_to_the_other_table():
    from epog_cli.llm.predictor import make_agents
    from epog_cli.llm.settings import LLMSettings
    from epog_cli.planning import local
    from epog_cli.planning.belief import initial_belief, initial_knowledge, update_belief
    from epog_cli.planning.loop import EpisodeState
    from schema_defaults import planner_config
    from test_executor import BREAKFAST, TABLE
    scene = two_rooms()
    scene.add(Node("DiningTable|2|1", "DiningTable", "receptacle", 2, room="room|2",
                   box=Box((6.0, 3.3, 0.375), (1.0, 0.6, 0.75)), supports=True), parent="room|2")
    scene.add(Node("Television|2|2", "Television", "object", 3, room="room|2",
                   box=Box((6.0, 2.0, 1.05), (1.4, 0.8, 0.6))), parent=TABLE)  # covers the whole table
    _, repairer, _ = make_agents(LLMSettings(backend="offline"), "rules")  # the rule set under test
    with World(scene, build_navmap(scene), start_room="room|1") as w:
        b = initial_belief(initial_knowledge(w.scene), BREAKFAST, w.robot_place)
        st = EpisodeState(w, BREAKFAST, planner_config(), update_belief(b, w.observe(), BREAKFAST).belief)
        assert st.execute(Action("Pick", BREAD, COUNTER)).ok
        res = st.execute(Action("Place", BREAD, TABLE))
        assert res.exception is not None and res.exception.objects == ("Television|2|2",)
        assert local.resolve(st, res.exception, repairer, max_depth=3) is None
        assert w.scene.parent(BREAD) == "DiningTable|2|1"
        assert not any(a.startswith("Pick(Television") for a in st.actions) and not st.errors
