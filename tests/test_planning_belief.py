"""Knowledge, belief estimation, UpdateGraph, goal binding, edit operations, rule repairs."""

from __future__ import annotations

from test_planning_loop import ListPredictor
from test_planning_world import BREAKFAST, FakeWorld, dist, house

from epog_cli.planning.belief import (effective_excluded, estimate_belief, initial_belief, initial_knowledge,
                                      is_placeholder, needs_estimate, update_belief)
from epog_cli.planning.edits import GoalEdge, bind_goal, edit_actions
from epog_cli.planning.interfaces import KnownNode, RepairContext
from epog_cli.planning.primitives import Action, MotionException, Observation, SeenNode
from epog_cli.planning.rules import rule_repair
from epog_cli.scene.tasks import GoalRelation, Task

OBJ = [("Apple|1", "Fridge|1"), ("Bread|1", "CounterTop|2"), ("Plate|1", "CounterTop|1"), ("Fork|1", "Plate|1")]


def test_initial_knowledge_keeps_places_and_drops_objects():
    scene = house(OBJ)
    k = initial_knowledge(scene)
    assert k.objects() == [] and "Fork|1" in scene  # input untouched
    assert {n.id for n in k.receptacles()} == {n.id for n in scene.receptacles()}
    assert "ParkingArea|Kitchen|1" in k and k.node("Fridge|1").open is False


def test_estimate_places_placeholders_and_falls_back_deterministically():
    k = initial_knowledge(house(OBJ))
    b = initial_belief(k, BREAKFAST, "Bedroom|3")
    assert b.goal_categories == ("Apple", "Plate", "Bread") and needs_estimate(b) == b.goal_categories
    pred = ListPredictor({"Apple": ["Nowhere|9"], "Plate": ["Kitchen|1"]},
                         {"Plate": ["CounterTop|2"]})
    b2, recs = estimate_belief(b, BREAKFAST, pred)
    assert b.bound == () and b2.bound_id("Apple") == "Apple|goal"  # the input belief is unchanged
    apple_room = recs[0]
    assert apple_room.failure == "not_an_option" and apple_room.chosen == "Bathroom|4"  # first room by id
    assert recs[1].failure == "ungrounded"
    plate = [r for r in recs if r.category == "Plate"]
    assert plate[0].failure is None and plate[1].chosen == "CounterTop|2"
    assert b2.scene.parent("Plate|goal") == "CounterTop|2" and "Plate|goal" in b2.predicted
    assert recs[1].chosen == "Sink|1"  # the fallback receptacle skips the bathroom's parking area
    assert needs_estimate(b2) == ()


def test_update_binds_placeholder_and_excludes_searched_places():
    k = initial_knowledge(house(OBJ))
    b = initial_belief(k, BREAKFAST, "Bedroom|3")
    pred = ListPredictor({"Apple": ["Kitchen|1"], "Plate": ["Kitchen|1"], "Bread": ["Kitchen|1"]},
                         {"Apple": ["CounterTop|1"], "Plate": ["CounterTop|1"], "Bread": ["CounterTop|1"]})
    b, _ = estimate_belief(b, BREAKFAST, pred)
    obs = Observation("Kitchen|1", "Kitchen|1",
                      seen=(SeenNode("Plate|1", "Plate", "CounterTop|1", "on"), SeenNode("Fork|1", "Fork", "Plate|1", "on"),
                            SeenNode("Bread|1", "Bread", "CounterTop|2", "on"),
                            SeenNode("Fridge|1", "Fridge", "Kitchen|1", "on", open=False)),
                      searched=("Kitchen|1",))
    up = update_belief(b, obs, BREAKFAST)
    nb = up.belief
    assert nb.bound_id("Plate") == "Plate|1" and nb.bound_id("Bread") == "Bread|1"
    assert "Plate|goal" not in nb.scene and nb.scene.parent("Fork|1") == "Plate|1"
    # the apple was predicted on a searched counter: excluded there, the closed fridge still possible
    assert nb.bound_id("Apple") is None
    ex = effective_excluded(nb, "Apple")
    assert {"CounterTop|1", "CounterTop|2"} <= ex and "Fridge|1" not in ex and "Kitchen|1" not in ex
    assert any(r.startswith("found Plate") for r in up.reasons) and any("Apple not at" in r for r in up.reasons)
    assert {"Plate|1", "Fork|1", "Bread|1"} <= nb.observed
    nb2, recs = estimate_belief(nb, BREAKFAST, pred)
    assert nb2.scene.parent("Apple|goal") == "Fridge|1" and recs[-1].failure == "ungrounded"


def test_object_seen_elsewhere_is_moved_and_triggers_replan():
    scene = house(OBJ)
    b = initial_belief(scene, BREAKFAST, "Kitchen|1")  # oracle-style knowledge
    obs = Observation("LivingRoom|2", "LivingRoom|2", seen=(SeenNode("Bread|1", "Bread", "Sofa|1", "on"),))
    up = update_belief(b, obs, BREAKFAST)
    assert up.belief.scene.parent("Bread|1") == "Sofa|1" and "moved Bread|1" in up.reasons
    assert b.scene.parent("Bread|1") == "CounterTop|2"


def test_whole_house_excluded_leaves_category_unbound():
    k = initial_knowledge(house([]))
    b = initial_belief(k, BREAKFAST, "Bedroom|3")
    for room in ("Kitchen|1", "LivingRoom|2", "Bedroom|3", "Bathroom|4"):
        obs = Observation(room, room, seen=(SeenNode("Fridge|1", "Fridge", "Kitchen|1", "on", open=True),), searched=(room,))
        b = update_belief(b, obs, BREAKFAST).belief
    b, recs = estimate_belief(b, BREAKFAST, ListPredictor({}, {}))
    assert recs == [] and set(needs_estimate(b)) == {"Apple", "Plate", "Bread"}


def test_receptacle_goal_binds_one_instance_preferring_held_children_then_nearest():
    task = Task("t", "t", (GoalRelation("Apple", "on", "CounterTop"), GoalRelation("Bread", "on", "CounterTop")))
    scene = house([("Apple|1", "DiningTable|1"), ("Bread|1", "Sofa|1")])
    b = initial_belief(scene, task, "Kitchen|1")
    goal = bind_goal(b, task, dist)
    assert {g.parent for g in goal} == {"CounterTop|2"}  # nearer to the living room than CounterTop|1
    scene2 = house([("Apple|1", "CounterTop|1"), ("Bread|1", "Sofa|1")])
    b2 = initial_belief(scene2, task, "Kitchen|1")
    assert {g.parent for g in bind_goal(b2, task, dist)} == {"CounterTop|1"}  # already holds the apple
    assert [str(a) for a in edit_actions(b2, bind_goal(b2, task, dist))] == [
        "Pick(Bread|1, Sofa|1)", "Place(Bread|1, CounterTop|1)"]


def test_placeholder_on_its_goal_parent_is_still_visited():
    task = Task("t", "t", (GoalRelation("Kettle", "on", "CounterTop"),))
    b = initial_belief(initial_knowledge(house([])), task, "Bedroom|3")
    b, _ = estimate_belief(b, task, ListPredictor({"Kettle": ["Kitchen|1"]}, {"Kettle": ["CounterTop|2"]}))
    goal = bind_goal(b, task, dist)
    assert goal == (GoalEdge("Kettle|goal", "on", "CounterTop|2"),) and is_placeholder(goal[0].child)
    assert [str(a) for a in edit_actions(b, goal)] == ["Pick(Kettle|goal, CounterTop|2)", "Place(Kettle|goal, CounterTop|2)"]


def _ctx(holding=None):
    known = (KnownNode("Vase|1", "Vase", "DiningTable|1", "on"), KnownNode("Plate|1", "Plate", "CounterTop|1", "on"))
    return RepairContext(holding=holding, parking="ParkingArea|LivingRoom|2", robot_place="DiningTable|1", known=known)


def test_rule_repair_collision_follows_the_papers_example():
    failed = Action("Place", "Plate|1", "DiningTable|1")
    p = rule_repair(MotionException("collision", failed, ("Vase|1",)), _ctx("Plate|1"))
    assert [str(a) for a in p.actions] == [
        "Place(Plate|1, ParkingArea|LivingRoom|2)", "Pick(Vase|1, DiningTable|1)",
        "Place(Vase|1, ParkingArea|LivingRoom|2)", "Pick(Plate|1, ParkingArea|LivingRoom|2)",
        "Place(Plate|1, DiningTable|1)"] and p.failure is None


def test_rule_repair_unstable_with_empty_hand_and_inaccessible():
    failed = Action("Pick", "Plate|1", "CounterTop|1")
    p = rule_repair(MotionException("unstable", failed, ("Vase|1",)), _ctx())
    assert [str(a) for a in p.actions] == ["Pick(Vase|1, DiningTable|1)", "Place(Vase|1, ParkingArea|LivingRoom|2)",
                                           "Pick(Plate|1, CounterTop|1)"]
    q = rule_repair(MotionException("inaccessible", Action("Pick", "Apple|1", "Fridge|1"), ("Fridge|1",)), _ctx())
    assert [str(a) for a in q.actions] == ["Open(Fridge|1)", "Pick(Apple|1, Fridge|1)", "Close(Fridge|1)"]
    assert rule_repair(MotionException("blocked", failed, ("Ghost|1",)), _ctx()).failure == "unknown_object"
    assert rule_repair(MotionException("blocked", failed, ()), _ctx()).failure == "no_object"


def test_fake_world_rejects_invalid_actions():
    w = FakeWorld(house(OBJ), "Kitchen|1")
    r = w.step(Action("Pick", "Apple|1", "Fridge|1"))
    assert r.error and "closed" in r.error and not r.ok
