"""Tasks: the shipped task configs (paper Table I), goal check, same-node binding, filter, start room."""

from __future__ import annotations

import itertools
import random

import pytest

from epog_cli.errors import UserError
from epog_cli.scene.assets import assets_of_type
from epog_cli.scene.catalog import load_task, task_names
from epog_cli.scene.model import Box, Node, Scene
from epog_cli.scene.tasks import (GoalRelation, Task, goal_binding, goal_bindings, goal_bindings_fast,
                                  goal_satisfied, passes_filter, start_room)

TABLE_I = {
    "breakfast": ("Breakfast Prep.", 10, {("Apple", "Plate"), ("Bread", "Plate"), ("Fork", "Plate"), ("Plate", "DiningTable")}),
    "bedroom_work": ("Bedroom Work", 10, {("AlarmClock", "Desk"), ("CD", "Desk"), ("Laptop", "Desk"), ("Pencil", "Desk")}),
    "movie_snack": ("Movie and Snack Prep.", 10, {("RemoteControl", "Sofa"), ("Bread", "Plate"), ("Plate", "DiningTable")}),
    "tea_relax": ("Tea Making & Relax.", 10, {("Kettle", "CounterTop"), ("Cup", "DiningTable"), ("RemoteControl", "Sofa")}),
    "bath": ("Bath Prep.", 6, {("SoapBottle", "Faucet"), ("Cloth", "Faucet")}),
}


# ---------------------------------------------------------------------------- shipped configs
def test_task_configs_match_table_i():
    assert task_names() == sorted(TABLE_I)
    for name, (title, count, goals) in TABLE_I.items():
        t = load_task(name)
        assert (t.name, t.title, t.scene_count) == (name, title, count)
        assert {(g.child, g.parent) for g in t.goals} == goals
        assert all(g.relation == "on" for g in t.goals)
        assert t.rooms == ("Kitchen", "LivingRoom", "Bedroom", "Bathroom")


def test_task_categories_are_procthor_object_types():
    for name in TABLE_I:
        t = load_task(name)
        for cat in t.categories() + tuple(c for c, _ in t.placement):
            assert assets_of_type(cat), f"{name}: {cat} is not a ProcTHOR objectType"
        assert set(t.categories()) == {c for c, _ in t.placement} | ({"CounterTop"} if name == "tea_relax" else set())


def test_task_config_composes_through_hydra():
    from epog_cli.config import load_config, to_container

    cfg = to_container(load_config("run", ["task=bath"]))
    assert Task.from_mapping(cfg["task"]) == load_task("bath")


def test_placement_follows_design():
    assert dict(load_task("breakfast").placement) == {
        "Apple": "Kitchen", "Bread": "Kitchen", "Plate": "Kitchen", "Fork": "Kitchen", "DiningTable": "LivingRoom"}
    assert dict(load_task("bath").placement) == {"Faucet": "Bathroom", "SoapBottle": "Bathroom", "Cloth": "Bedroom"}
    assert dict(load_task("bedroom_work").placement)["Laptop"] == "LivingRoom"


def test_bare_yaml_on_is_rejected_with_a_fix():
    with pytest.raises(UserError, match="quoted in YAML"):
        Task.from_mapping({"name": "x", "goals": [{"child": "Apple", "relation": True, "parent": "Plate"}]})


def test_malformed_task_raises_user_error():
    with pytest.raises(UserError, match="malformed"):
        Task.from_mapping({"name": "x"})
    with pytest.raises(UserError, match="unsafe"):
        Task.from_mapping({"name": "x", "goals": [{"child": "Apple; rm", "parent": "Plate"}]})
    with pytest.raises(UserError, match="unknown task"):
        load_task("breakfst")


# ---------------------------------------------------------------------------- hand-built scenes
def _box(x: float = 0.0, y: float = 0.0, z: float = 0.5) -> Box:
    return Box((x, y, z), (0.2, 0.2, 0.2))


def house(types=("Kitchen", "LivingRoom", "Bedroom", "Bathroom")) -> Scene:
    s = Scene.empty("test/house")
    for k, t in enumerate(types):
        s.add(Node(id=f"room|{k}", category=t, kind="room", level=1,
                   polygon=((k * 4.0, 0.0), (k * 4.0 + 4, 0.0), (k * 4.0 + 4, 4.0), (k * 4.0, 4.0))))
    return s


def rec(s: Scene, nid: str, cat: str, room: str) -> str:
    s.add(Node(id=nid, category=cat, kind="receptacle", level=2, room=room, box=_box(), supports=True), room)
    return nid


def obj(s: Scene, nid: str, cat: str, parent: str, relation: str = "on") -> str:
    p = s.node(parent)
    s.add(Node(id=nid, category=cat, kind="object", level=p.level + 1, room=p.room, box=_box(),
               pickupable=True, supports=cat == "Plate"), parent, relation)
    return nid


def breakfast_scene() -> Scene:
    """Kitchen: counter with plate A (apple, bread) and plate B (fork); LivingRoom: dining table."""
    s = house()
    rec(s, "CounterTop|0|0", "CounterTop", "room|0")
    rec(s, "DiningTable|1|0", "DiningTable", "room|1")
    obj(s, "Plate|0|1", "Plate", "CounterTop|0|0")
    obj(s, "Plate|0|2", "Plate", "CounterTop|0|0")
    obj(s, "Apple|0|3", "Apple", "Plate|0|1")
    obj(s, "Bread|0|4", "Bread", "Plate|0|1")
    obj(s, "Fork|0|5", "Fork", "Plate|0|2")
    return s


def test_goal_unsatisfied_then_satisfied():
    task, s = load_task("breakfast"), breakfast_scene()
    assert not goal_satisfied(s, task)  # plates are still on the counter
    s.move("Plate|0|1", "DiningTable|1|0", "on")
    assert not goal_satisfied(s, task)  # the fork is on the other plate
    s.move("Fork|0|5", "Plate|0|1", "on")
    assert goal_satisfied(s, task)
    assert goal_binding(s, task) == {"DiningTable": "DiningTable|1|0", "Plate": "Plate|0|1",
                                     "Apple": "Apple|0|3", "Bread": "Bread|0|4", "Fork": "Fork|0|5"}


def test_same_plate_binding_is_required():
    task, s = load_task("breakfast"), breakfast_scene()
    s.move("Plate|0|1", "DiningTable|1|0", "on")
    s.move("Plate|0|2", "DiningTable|1|0", "on")
    # apple and bread on plate 1, fork on plate 2: each relation holds for *some* plate, not one
    assert all(any(s.parent(c.id) == p.id for c in s.by_category(g.child) for p in s.by_category(g.parent))
               for g in task.goals)
    assert not goal_satisfied(s, task)


def test_goal_needs_direct_parent():
    task, s = load_task("breakfast"), breakfast_scene()
    s.move("Plate|0|1", "DiningTable|1|0", "on")
    obj(s, "Bowl|0|6", "Bowl", "Plate|0|1")
    s.move("Fork|0|5", "Bowl|0|6", "on")  # on a bowl on the plate: not directly on the plate
    assert not goal_satisfied(s, task)


def test_fast_bindings_equal_brute_force_on_random_scenes():
    task = Task("t", "t", (GoalRelation("Apple", "on", "Plate"), GoalRelation("Fork", "on", "Plate"),
                          GoalRelation("Plate", "on", "DiningTable")))
    rng = random.Random(7)
    for trial in range(60):
        s = house()
        hosts = [rec(s, f"DiningTable|1|{k}", "DiningTable", "room|1") for k in range(rng.randint(1, 2))]
        hosts.append(rec(s, "CounterTop|0|0", "CounterTop", "room|0"))
        plates = [obj(s, f"Plate|0|{k}", "Plate", rng.choice(hosts)) for k in range(rng.randint(1, 3))]
        for cat in ("Apple", "Fork"):
            for k in range(rng.randint(1, 2)):
                obj(s, f"{cat}|0|{k}", cat, rng.choice(plates + hosts))
        fast = sorted(tuple(sorted(b.items())) for b in goal_bindings_fast(s, task))
        brute = sorted(tuple(sorted(b.items())) for b in goal_bindings(s, task))
        assert fast == brute, trial
        assert goal_satisfied(s, task) == bool(brute)


# ---------------------------------------------------------------------------- filter, start room
def test_filter_accepts_and_rejects():
    task, s = load_task("breakfast"), breakfast_scene()
    assert passes_filter(s, task)
    s.remove("Fork|0|5")
    assert not passes_filter(s, task)  # no fork in the kitchen
    s2 = breakfast_scene()
    rec(s2, "SideTable|2|0", "SideTable", "room|2")
    s2.move("Apple|0|3", "SideTable|2|0", "on")
    # the moved apple keeps its stale room field; room_of follows the tree
    assert s2.room_of("Apple|0|3") == "room|2"
    assert not passes_filter(s2, task)


def test_filter_needs_exactly_one_room_per_type():
    task = load_task("bath")
    for types in (("Kitchen", "LivingRoom", "Bedroom"), ("Kitchen", "LivingRoom", "Bedroom", "Bathroom", "Bedroom")):
        s = house(types)
        bath = [r.id for r in s.rooms() if r.category == "Bathroom"]
        if bath:
            rec(s, "Sink|3|0", "Sink", bath[0])
            obj(s, "Faucet|3|1", "Faucet", "Sink|3|0")
            obj(s, "SoapBottle|3|2", "SoapBottle", "Sink|3|0")
        assert not passes_filter(s, task)  # and no KeyError on the missing type


def test_start_room_is_first_unnamed_room():
    s = house(("Bathroom", "Kitchen", "Bedroom", "LivingRoom"))  # room|0 Bathroom ... room|3 LivingRoom
    assert start_room(s, load_task("breakfast")) == "room|0"   # names Kitchen, LivingRoom
    assert start_room(s, load_task("bath")) == "room|1"        # names Bathroom, Bedroom
    assert start_room(s, load_task("bedroom_work")) == "room|0"
    every = Task("all", "all", (GoalRelation("Apple", "on", "Plate"),),
                 placement=tuple(itertools.product(("Apple",), ("Kitchen", "LivingRoom", "Bedroom", "Bathroom"))))
    assert start_room(s, every) == "room|0"  # all named: the first room


def test_goal_relation_kind_must_match():
    task = Task("t", "t", (GoalRelation("Apple", "in", "Fridge"),))
    s = house()
    rec(s, "Fridge|0|0", "Fridge", "room|0")
    obj(s, "Apple|0|1", "Apple", "Fridge|0|0", "on")  # on top of the fridge, not in it
    assert not goal_satisfied(s, task)
    s.move("Apple|0|1", "Fridge|0|0", "in")
    assert goal_satisfied(s, task)
