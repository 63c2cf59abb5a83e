"""Infeasible tasks end fast and say why; instance choice re-binds after a failed instance; objects
inside object-level containers (nested) are found. On the symbolic test world."""

from __future__ import annotations

from dataclasses import replace

from schema_defaults import planner_config
from test_planning_loop import GOOD, ListPredictor, NoRepair
from test_planning_world import BREAKFAST, FakeWorld, dist, house, judged

from epog_cli.planning.belief import initial_knowledge
from epog_cli.planning.interfaces import RepairProposal
from epog_cli.planning.loop import run_epog
from epog_cli.planning.primitives import MotionException, StepResult, out_of_reach_error
from epog_cli.scene.model import Node
from epog_cli.scene.tasks import GoalRelation, Task

FURNITURE = frozenset({"DiningTable", "Desk", "Sofa", "CounterTop", "Fridge", "Bed", "Sink"})
OBJECTS = [("Apple|1", "Fridge|1"), ("Bread|1", "CounterTop|2"), ("Plate|1", "CounterTop|1")]
DESK_TASK = Task("bedroom_work", "Bedroom", (GoalRelation("Apple", "on", "Desk"),))
ROOMS = ("Kitchen|1", "LivingRoom|2", "Bedroom|3", "Bathroom|4")


def run(scene, task=BREAKFAST, predictor=GOOD, repairer=None, script=None, env=None, furniture=FURNITURE,
        start="Bedroom|3"):
    env = env or FakeWorld(scene, start, script)
    out = run_epog(env, initial_knowledge(scene), task, predictor, repairer or NoRepair(), dist, planner_config(),
                   furniture=furniture)
    return env, judged(env, task, out)


def walked_rooms(env: FakeWorld, start: str = "Bedroom|3") -> set[str]:
    """Return the rooms the robot stood in (its start and every place it acted at)."""
    rooms = {start}
    for a in env.log:
        node = a[a.index("(") + 1:].split(",")[0].rstrip(")")
        if node in env.scene:
            rooms.add(env.scene.room_of(node) or node)
    return rooms


def test_absent_furniture_fails_at_once_walking_nothing():
    scene = house([("Apple|1", "CounterTop|1")])
    scene.remove("Desk|1")
    env, out = run(scene, DESK_TASK)
    assert not out.success and out.failure_reason == "object_not_found"
    assert out.missing_categories == ("Desk",)
    assert out.steps == 0 and out.travel_m == 0.0 and env.log == [] and out.actions == ()


def test_absent_small_object_fails_after_covering_the_house():
    scene = house([("Bread|1", "CounterTop|2"), ("Plate|1", "CounterTop|1")])  # no Apple anywhere
    env, out = run(scene)
    assert not out.success and out.failure_reason == "object_not_found"
    assert out.missing_categories == ("Apple",)
    assert walked_rooms(env) == set(ROOMS)  # every room was searched before giving up
    assert "Open(Fridge|1)" in env.log  # and the closed Fridge too


def test_only_non_pickupable_instances_count_as_missing():
    scene = house(OBJECTS)
    scene.replace_node(replace(scene.node("Apple|1"), pickupable=False))
    env, out = run(scene)
    assert out.failure_reason == "object_not_found" and out.missing_categories == ("Apple",)
    assert not any(a.startswith("Pick(Apple|1") for a in env.log)


class RefusingWorld(FakeWorld):
    """Rejects every Pick of one node as invalid: by default out of the arm's reach (the
    executor's sentence), or with the ``error`` given."""

    def __init__(self, scene, start, refused: str, error: str | None = None) -> None:
        super().__init__(scene, start)
        self.refused = refused
        self.error = error
        self.refusals = 0

    def step(self, action):
        if action.kind == "Pick" and action.obj == self.refused:
            self.refusals += 1
            error = self.error or out_of_reach_error(self.refused, self.scene.parent(self.refused))
            return StepResult(action, None, self.observe(), 0.0, error=error)
        return super().step(action)


def test_invalid_action_rebinds_to_another_known_instance():
    scene = house([("Apple|1", "CounterTop|2"), ("Apple|2", "CounterTop|1"), ("Bread|1", "CounterTop|2"), ("Plate|1", "CounterTop|1")])
    env = RefusingWorld(scene, "Bedroom|3", "Apple|1")
    pred = ListPredictor({"Apple": ["Kitchen|1"], "Bread": ["Kitchen|1"], "Plate": ["Kitchen|1"]},
                         {"Apple": ["Fridge|1"], "Bread": ["CounterTop|2"], "Plate": ["CounterTop|1"]})
    _, out = run(scene, predictor=pred, env=env)
    assert out.success, out
    assert env.refusals == 1  # tried once, then re-bound, never replanned onto it again
    assert env.scene.parent("Apple|2") == "Plate|1"


def test_invalid_action_on_the_only_instance_fails_with_that_reason_not_missing():
    scene = house(OBJECTS)
    env = RefusingWorld(scene, "Bedroom|3", "Apple|1", error="Apple|1 cannot be picked up")
    _, out = run(scene, env=env)
    assert not out.success and out.failure_reason == "invalid_action"
    assert out.missing_categories == ()
    assert env.refusals == 1


def test_the_only_instance_out_of_reach_fails_as_missing_after_covering_the_house():
    """An Apple the arm reaches from no side of its place can never serve: the search goes on for
    another, and with none the category is named missing; the record keeps the executor's why."""
    scene = house(OBJECTS)
    env = RefusingWorld(scene, "Bedroom|3", "Apple|1")
    _, out = run(scene, env=env)
    assert (out.success, out.failure_reason, out.missing_categories) == (False, "object_not_found", ("Apple",))
    assert out.invalid == ("Pick(Apple|1, Fridge|1): Apple|1 is out of reach from every side of Fridge|1",)
    assert env.refusals == 1 and walked_rooms(env) == set(ROOMS)


class FailingRepair:
    """A repair planner that never has an answer (the exception stays unresolved)."""

    def repair(self, exception, context):
        return RepairProposal((), raw="", failure="no_object")


def test_unrepairable_exception_rebinds_to_another_instance():
    scene = house([("Apple|1", "CounterTop|2"), ("Apple|2", "CounterTop|1"), ("Bread|1", "CounterTop|2"), ("Plate|1", "CounterTop|1")])

    def script(world, action):
        if action.kind == "Pick" and action.obj == "Apple|1":
            return MotionException("blocked", action, ("CoffeeMachine|9",))
        return None

    env, out = run(scene, repairer=FailingRepair(), script=script)
    assert out.success
    assert [e["resolved"] for e in out.exceptions] == [False]
    assert env.scene.parent("Apple|2") == "Plate|1"


def boxed_house(depth: int):
    """Return the test house with the Apple inside ``depth`` nested closed Boxes on CounterTop|1."""
    scene = house([("Bread|1", "CounterTop|2"), ("Plate|1", "CounterTop|1")])
    parent = "CounterTop|1"
    for i in range(1, depth + 1):
        pn = scene.node(parent)
        scene.add(Node(id=f"Box|{i}", category="Box", kind="object", level=pn.level + 1, room="Kitchen|1",
                       pickupable=True, supports=True, container=True, open=False), parent,
                  "in" if pn.container else "on")
        parent = f"Box|{i}"
    pn = scene.node(parent)
    scene.add(Node(id="Apple|1", category="Apple", kind="object", level=pn.level + 1, room="Kitchen|1",
                   pickupable=True, supports=True), parent, "in")
    return scene


def test_apple_in_nested_closed_boxes_is_found_by_opening_them():
    for depth in (1, 3):
        env, out = run(boxed_house(depth))
        assert out.success, (depth, out.failure_reason)
        for i in range(1, depth + 1):
            assert f"Open(Box|{i})" in env.log
        assert env.log.index("Open(Box|1)") < env.log.index("Pick(Apple|1, Box|%d)" % depth)
        assert env.scene.parent("Apple|1") == "Plate|1"


def test_exploration_opens_nested_object_containers():
    from epog_cli.methods.exploration import explore_house

    scene = boxed_house(2)
    env = FakeWorld(scene, "Bedroom|3")
    steps = explore_house(env, initial_knowledge(scene), "Bedroom|3", dist)
    seen = {s.id for st in steps for s in st.observation.seen}
    assert "Apple|1" in seen
    assert {"Open(Box|1)", "Open(Box|2)", "Open(Fridge|1)"} <= set(env.log)


def test_non_pickupable_instance_already_on_its_goal_parent_still_serves():
    scene = house([("Plate|1", "CounterTop|1"), ("Bread|1", "CounterTop|2")])
    pn = scene.node("Plate|1")
    scene.add(Node(id="Apple|1", category="Apple", kind="object", level=pn.level + 1, room="Kitchen|1",
                   pickupable=False, supports=True), "Plate|1", "on")
    env, out = run(scene)
    assert out.success and env.scene.parent("Apple|1") == "Plate|1"
    assert env.scene.parent("Plate|1") == "DiningTable|1"
