"""The global loop (Algorithm 1) and the local planner, on the symbolic test world."""

from __future__ import annotations

import itertools

from dataclasses import dataclass, field, replace

import pytest

from test_planning_world import BREAKFAST, FakeWorld, dist, house, judged

from epog_cli.planning.belief import initial_knowledge
from epog_cli.planning.interfaces import Prediction, RepairProposal
from schema_defaults import planner_config

from epog_cli.planning.loop import run_epog
from epog_cli.planning.primitives import Action, MotionException, out_of_reach_error
from epog_cli.planning.rules import RuleRepairer
from epog_cli.scene.tasks import GoalRelation, Task

OBJECTS = [("Apple|1", "Fridge|1"), ("Bread|1", "CounterTop|2"), ("Plate|1", "CounterTop|1")]


@dataclass
class ListPredictor:
    """Answers from a preference list per category: the first not excluded (a wrong guess first)."""

    rooms: dict
    recs: dict
    calls: list = field(default_factory=list)

    def predict_room(self, category, rooms, excluded):
        self.calls.append(("room", category, tuple(sorted(excluded))))
        for r in self.rooms.get(category, []):
            if r not in excluded:
                return Prediction(r, raw=r)
        return Prediction(None, raw="?", failure="ungrounded")

    def predict_receptacle(self, category, room, receptacles, excluded):
        self.calls.append(("rec", category, tuple(sorted(excluded))))
        for r in self.recs.get(category, []):
            if r not in excluded and r in [o.id for o in receptacles]:
                return Prediction(r, raw=r)
        return Prediction(None, raw="?", failure="ungrounded")


GOOD = ListPredictor({"Apple": ["Kitchen|1"], "Bread": ["Kitchen|1"], "Plate": ["Kitchen|1"]},
                     {"Apple": ["Fridge|1"], "Bread": ["CounterTop|2"], "Plate": ["CounterTop|1"]})


class NoRepair:
    def repair(self, exception, context):
        raise AssertionError("no exception expected")


def _run(scene, task=BREAKFAST, predictor=None, repairer=None, script=None, config=None, start="Bedroom|3"):
    env = FakeWorld(scene, start, script)
    out = run_epog(env, initial_knowledge(scene), task, predictor or GOOD, repairer or NoRepair(), dist,
                   config or planner_config())
    return env, judged(env, task, out)


def test_breakfast_with_good_predictions_succeeds_and_closes_the_fridge():
    env, out = _run(house(OBJECTS), config=planner_config(close_after=True))
    assert out.success and out.failure_reason is None
    assert "Open(Fridge|1)" in out.actions and "Close(Fridge|1)" in out.actions
    assert env.scene.node("Fridge|1").open is False
    assert env.scene.parent("Apple|1") == "Plate|1" and env.scene.parent("Plate|1") == "DiningTable|1"
    assert out.actions == tuple(env.log)
    assert out.exceptions == () and out.steps == len(out.actions) and out.invalid == ()


def test_production_epog_leaves_opened_containers_open():
    """The schema's default (``close_after=False``, what ``epog run`` runs): no Close action."""
    assert planner_config().close_after is False
    env, out = _run(house(OBJECTS))
    _, closing = _run(house(OBJECTS), config=planner_config(close_after=True))
    assert out.success and "Open(Fridge|1)" in out.actions
    assert not any(a.startswith("Close(") for a in out.actions) and env.scene.node("Fridge|1").open is True
    assert out.actions == tuple(a for a in closing.actions if a != "Close(Fridge|1)")


def test_wrong_prediction_is_excluded_then_found():
    pred = ListPredictor({"Apple": ["LivingRoom|2", "Kitchen|1"], "Bread": ["Kitchen|1"], "Plate": ["Kitchen|1"]},
                         {"Apple": ["Sofa|1", "CounterTop|1", "Fridge|1"], "Bread": ["CounterTop|2"],
                          "Plate": ["CounterTop|1"]})
    env, out = _run(house(OBJECTS), predictor=pred)
    assert out.success
    apple = [p for p in out.predictions if p["category"] == "Apple"]
    assert apple[0]["chosen"] == "LivingRoom|2" and apple[1]["chosen"] == "Sofa|1"
    # after the living room was searched it was excluded for the apple, and the kitchen was asked next
    later = [c for c in pred.calls if c[1] == "Apple" and c[0] == "room"][1:]
    assert later and "LivingRoom|2" in later[0][2]
    assert out.replans >= 1


def test_object_missing_from_house_ends_after_search():
    scene = house([("Bread|1", "CounterTop|2"), ("Plate|1", "CounterTop|1")])
    pred = ListPredictor({}, {})  # always ungroundable: deterministic fallback in id order
    env, out = _run(scene, predictor=pred)
    assert not out.success and out.failure_reason == "object_not_found"
    fallbacks = [p for p in out.predictions if p["failure"] == "ungrounded"]
    assert fallbacks and all(p["answer"] is None for p in fallbacks)
    # every room was entered (the robot starts in the bedroom) and the fridge opened before giving up
    walked_rooms = {env.scene.room_of(a[5:-1]) for a in out.actions if a.startswith("Walk(")}
    assert walked_rooms >= {"Kitchen|1", "LivingRoom|2", "Bathroom|4"}
    assert "Open(Fridge|1)" in out.actions


def _collision_on_table(world, action):
    """Placing onto the dining table collides with the Vase while the vase stands there."""
    if action.kind == "Place" and action.target == "DiningTable|1" and world.scene.parent("Vase|1") == "DiningTable|1":
        return MotionException("collision", action, ("Vase|1",))
    return None


def test_collision_is_repaired_by_the_rule_set():
    scene = house(OBJECTS + [("Vase|1", "DiningTable|1")])
    env, out = _run(scene, repairer=RuleRepairer(), script=_collision_on_table)
    assert out.success
    assert [e["type"] for e in out.exceptions] == ["collision"] and out.exceptions[0]["resolved"]
    assert env.scene.parent("Vase|1") == "ParkingArea|LivingRoom|2"
    i = out.actions.index("Place(Plate|1, ParkingArea|LivingRoom|2)")
    assert out.actions[i:i + 5] == ("Place(Plate|1, ParkingArea|LivingRoom|2)", "Pick(Vase|1, DiningTable|1)",
                                    "Place(Vase|1, ParkingArea|LivingRoom|2)", "Pick(Plate|1, ParkingArea|LivingRoom|2)",
                                    "Place(Plate|1, DiningTable|1)")


@dataclass
class Scripted:
    """Returns scripted proposals in order, then an empty failure."""

    proposals: list
    seen: list = field(default_factory=list)

    def repair(self, exception, context):
        self.seen.append((exception, context))
        if not self.proposals:
            return RepairProposal((), failure="no_answer")
        return self.proposals.pop(0)


def test_scripted_repair_list_and_context():
    scene = house(OBJECTS + [("Vase|1", "DiningTable|1")])
    fix = RepairProposal((Action("Place", "Plate|1", "Sofa|1"), Action("Pick", "Vase|1", "DiningTable|1"),
                          Action("Place", "Vase|1", "ParkingArea|LivingRoom|2")))
    rep = Scripted([fix])
    env, out = _run(scene, repairer=rep, script=_collision_on_table)
    assert out.success and out.exceptions[0]["resolved"]
    exc, ctx = rep.seen[0]
    assert ctx.holding == "Plate|1" and ctx.parking == "ParkingArea|LivingRoom|2"
    assert "Vase|1" in {k.id for k in ctx.known}
    # the repair did not retry: the replanned global plan picked the plate up from the sofa again
    assert "Pick(Plate|1, Sofa|1)" in out.actions


def test_garbage_repair_is_a_classified_failure_within_budget():
    scene = house(OBJECTS + [("Vase|1", "DiningTable|1")])
    garbage = RepairProposal((Action("Pick", "Vase|1", "Bed|1"),))
    env, out = _run(scene, repairer=Scripted([garbage] * 50), script=_collision_on_table)
    assert not out.success and out.failure_reason == "unresolved_exception"
    asks = planner_config().repair_asks  # each answer executed as given, failing, and asked again
    assert out.repairs == asks and out.steps < 60
    e = out.exceptions[0]
    assert (e["asks"], e["attempts"], e["failed_attempts"]) == (asks, asks, asks) and not e["resolved"]
    assert all("Pick(Vase|1, Bed|1)" in f and "is not possible" in f for f in e["feedback"])


def test_llm_error_is_reported_as_such():
    scene = house(OBJECTS + [("Vase|1", "DiningTable|1")])
    for failure, reason in (("call_failed", "llm_error"), ("llm_error: timeout", "llm_error"),
                            ("ungrounded", "unresolved_exception")):
        env, out = _run(scene, repairer=Scripted([RepairProposal((), failure=failure)]), script=_collision_on_table)
        assert out.failure_reason == reason and out.exceptions[0]["resolved"] is False


def test_useless_repair_loops_end_on_the_repair_budget():
    scene = house(OBJECTS + [("Vase|1", "DiningTable|1")])
    useless = RepairProposal((Action("Open", "Fridge|1"), Action("Close", "Fridge|1")))
    cfg = planner_config(max_repairs=4, close_after=True)  # the fridge is closed again: Open is valid
    env, out = _run(scene, repairer=Scripted([useless] * 100), script=_collision_on_table, config=cfg)
    assert out.failure_reason == "repair_budget" and out.repairs == 4


def test_nested_exception_recursion_is_depth_limited():
    scene = house(OBJECTS + [("Vase|1", "DiningTable|1")])

    fresh = itertools.count()

    def always(world, action):  # every Place meets another obstacle: a new exception each time
        if action.kind == "Place":
            return MotionException("collision", action, (f"Vase|{next(fresh)}",))
        return None

    class Retry:
        def repair(self, exception, context):
            return RepairProposal((exception.action,))

    cfg = planner_config(repair_depth=2)
    env, out = _run(scene, repairer=Retry(), script=always, config=cfg)
    assert out.failure_reason == "unresolved_exception"
    assert len(out.exceptions) == 3 and not any(e["resolved"] for e in out.exceptions)


def test_oracle_knowledge_needs_no_prediction_and_matches_the_exact_plan_cost():
    from epog_cli.planning.belief import initial_belief
    from epog_cli.planning.edits import bind_goal
    from epog_cli.planning.search import plan_order

    scene = house(OBJECTS, fridge_open=False)
    env, out = _run(scene, predictor=ListPredictor({}, {}), start="Bedroom|3")
    env2 = FakeWorld(scene, "Bedroom|3")
    out2 = judged(env2, BREAKFAST, run_epog(env2, scene, BREAKFAST, ListPredictor({}, {}), NoRepair(), dist,
                                            planner_config()))
    assert out2.success and out2.predictions == () and out2.replans == 0
    b = initial_belief(scene, BREAKFAST, "Bedroom|3")
    plan = plan_order(b, bind_goal(b, BREAKFAST, dist), dist)
    assert abs(out2.travel_m - plan.cost) < 1e-9
    assert out.travel_m >= out2.travel_m - 1e-9  # partial knowledge never beats the oracle here


def test_countertop_goal_binds_nearest_instance_and_placeholder_is_checked():
    tea = Task("tea", "Tea", (GoalRelation("Kettle", "on", "CounterTop"),))
    pred = ListPredictor({"Kettle": ["Kitchen|1"]}, {"Kettle": ["CounterTop|2"]})
    # predicted already on a CounterTop: the robot must still go and look (there is no kettle there)
    scene = house([("Kettle|1", "Sink|1")])
    env, out = _run(scene, task=tea, predictor=pred)
    assert out.success and env.scene.parent("Kettle|1").startswith("CounterTop|")
    assert out.actions[0] == "Walk(CounterTop|2)"  # looked where predicted before searching on
    assert out.actions.index("Pick(Kettle|1, Sink|1)") > out.actions.index("Walk(Sink|1)") > 0


def test_dfs_search_config_runs_the_same_episode():
    env, out = _run(house(OBJECTS), config=planner_config(search="dfs", max_expansions=1000))
    env2, out2 = _run(house(OBJECTS))
    assert out.success and abs(out.travel_m - out2.travel_m) < 1e-9


# ------------------------------------------------------- every failure reason the loop produces
WRONG_FIRST = ListPredictor({"Apple": ["LivingRoom|2", "Kitchen|1"], "Bread": ["Kitchen|1"], "Plate": ["Kitchen|1"]},
                            {"Apple": ["Sofa|1", "Fridge|1"], "Bread": ["CounterTop|2"], "Plate": ["CounterTop|1"]})


class Rejecting(FakeWorld):
    """Rejects every action ``REJECT = (kind, obj, error)`` names as invalid with that error (the
    robot stays where it is); steps every other action as FakeWorld does."""

    REJECT: tuple[str, str, str]

    def step(self, action):
        kind, obj, error = self.REJECT
        if action.kind == kind and action.obj == obj:
            res = super().step(Action("Walk", self.robot_place))
            return replace(res, action=action, error=error)
        return super().step(action)


class WrongParent(Rejecting):
    """Rejects every Pick of the apple as invalid for another reason than reach (the executor's
    "not on or in" after a mistaken belief)."""

    REJECT = ("Pick", "Apple|1", "Apple|1 is not on or in Fridge|1")


class OutOfReach(Rejecting):
    """Rejects every Pick of the apple as out of the arm's reach (the executor's own sentence)."""

    REJECT = ("Pick", "Apple|1", out_of_reach_error("Apple|1", "Fridge|1"))


class NeverDone(FakeWorld):
    """The true world never confirms the goal (the belief does)."""

    def goal_reached(self, task):
        return False


def test_the_step_budget_ends_the_episode_with_step_limit():
    env, out = _run(house(OBJECTS), config=planner_config(max_steps=3))
    assert (out.success, out.failure_reason, out.steps) == (False, "step_limit", 3)
    assert len(env.log) == 3


def test_the_replan_budget_ends_the_episode_with_replan_budget():
    env, out = _run(house(OBJECTS), predictor=WRONG_FIRST, config=planner_config(max_replans=0))
    assert (out.success, out.failure_reason, out.replans) == (False, "replan_budget", 1)
    env, out = _run(house(OBJECTS), predictor=WRONG_FIRST, config=planner_config(max_replans=60))
    assert out.success and out.replans >= 1


class StuckFridge(Rejecting):
    """Rejects every Open of the fridge as invalid (no goal instance to give up)."""

    REJECT = ("Open", "Fridge|1", "Fridge|1 is stuck")


def test_an_invalid_action_on_the_only_instance_is_tried_once_then_fails_invalid_action():
    for limit in (0, 3):
        env = WrongParent(house(OBJECTS), "Bedroom|3")
        out = judged(env, BREAKFAST, run_epog(env, initial_knowledge(env.scene), BREAKFAST, GOOD, NoRepair(),
                                              dist, planner_config(max_invalid=limit)))
        assert (out.success, out.failure_reason, out.missing_categories) == (False, "invalid_action", ())
        # given up at once (no other Apple to re-bind to, none elsewhere): not retried limit+1 times
        assert out.invalid == ("Pick(Apple|1, Fridge|1): Apple|1 is not on or in Fridge|1",)


def test_the_only_instance_out_of_reach_is_a_missing_category_not_an_invalid_action():
    """Out of the arm's reach from every side is no planner's mistake: the instance could never
    serve, so with no other the category is missing (named), and the executor's sentence stays."""
    env = OutOfReach(house(OBJECTS), "Bedroom|3")
    out = judged(env, BREAKFAST, run_epog(env, initial_knowledge(env.scene), BREAKFAST, GOOD, NoRepair(),
                                          dist, planner_config(max_invalid=0)))
    assert (out.success, out.failure_reason, out.missing_categories) == (False, "object_not_found", ("Apple",))
    assert out.invalid == ("Pick(Apple|1, Fridge|1): Apple|1 is out of reach from every side of Fridge|1",)


def test_repeated_invalid_actions_with_no_instance_to_give_up_end_with_invalid_action():
    for limit in (0, 3):
        env = StuckFridge(house(OBJECTS), "Bedroom|3")
        out = judged(env, BREAKFAST, run_epog(env, initial_knowledge(env.scene), BREAKFAST, GOOD, NoRepair(), dist,
                                              planner_config(max_invalid=limit)))
        assert (out.success, out.failure_reason) == (False, "invalid_action")
        assert out.invalid == ("Open(Fridge|1): Fridge|1 is stuck",) * (limit + 1)


def test_a_goal_with_no_valid_order_ends_with_no_plan():
    cycle = Task("cycle", "Cycle", (GoalRelation("Apple", "on", "Plate"), GoalRelation("Plate", "on", "Apple")))
    env, out = _run(house(OBJECTS), task=cycle)
    assert (out.success, out.failure_reason, out.actions) == (False, "no_plan", ())


def test_a_plan_that_ends_short_of_the_true_goal_is_goal_not_reached():
    env = NeverDone(house(OBJECTS), "Bedroom|3")
    out = run_epog(env, initial_knowledge(env.scene), BREAKFAST, GOOD, NoRepair(), dist, planner_config())
    assert out.failure_reason is None  # the plan ran out: the loop believes it is done
    out = judged(env, BREAKFAST, out)
    assert (out.success, out.failure_reason) == (False, "goal_not_reached")
    assert "Place(Plate|1, DiningTable|1)" in out.actions


def test_every_reason_the_loop_produces_is_a_record_reason():
    """The planner speaks the record's vocabulary: nothing to map, nothing left undeclared."""
    import inspect
    import re

    from epog_cli.methods import base, llm_planner
    from epog_cli.planning import local, loop
    from epog_cli.vocabulary import FAILURE_REASONS

    said = set(re.findall(r'Stop\("(\w+)"', inspect.getsource(loop)))
    said |= set(re.findall(r'return "(\w+)"', inspect.getsource(local)))
    said |= set(re.findall(r'reason = "(\w+)"', inspect.getsource(llm_planner)))
    said |= set(re.findall(r'or "(\w+)"', inspect.getsource(base.judge)))
    assert said == {"step_limit", "repair_budget", "replan_budget", "invalid_action", "no_plan", "attempt_limit",
                    "object_not_found", "goal_not_reached", "unresolved_exception", "llm_error"}
    assert said <= set(FAILURE_REASONS)


def _blocked_bread(world, action):
    """Picking the bread is blocked by the Vase while the vase stands on its counter."""
    if action.kind == "Pick" and action.obj == "Bread|1" and world.scene.parent("Vase|1") == "CounterTop|2":
        return MotionException("blocked", action, ("Vase|1",))
    return None


def test_after_a_repair_the_global_plan_goes_on_unless_the_belief_changed():
    """Algorithm 1: the local planner returns to the global plan's next action. A repair that
    retried the failed action (mid-plan) leaves the rest of the plan valid: no replan beyond the
    obstacle-free run's. A repair that left the plate on the sofa invalidates the rest: the loop replans."""
    scene = house(OBJECTS + [("Vase|1", "CounterTop|2")])
    _, clean = _run(scene, repairer=RuleRepairer())
    _, out = _run(house(OBJECTS + [("Vase|1", "CounterTop|2")]), repairer=RuleRepairer(), script=_blocked_bread)
    assert out.success and out.exceptions[0]["resolved"] and out.exceptions[0]["repaired_by"] == "rules"
    assert out.exceptions[0]["type"] == "blocked" and out.replans == clean.replans
    fix = RepairProposal((Action("Place", "Plate|1", "Sofa|1"), Action("Pick", "Vase|1", "DiningTable|1"),
                          Action("Place", "Vase|1", "ParkingArea|LivingRoom|2")))
    _, base = _run(house(OBJECTS + [("Vase|1", "DiningTable|1")]), repairer=RuleRepairer(), script=_collision_on_table)
    _, moved = _run(house(OBJECTS + [("Vase|1", "DiningTable|1")]), repairer=Scripted([fix]),
                    script=_collision_on_table)
    assert moved.success and moved.replans > base.replans



def _apple_in_the_way(world, action):
    """Placing the Bread onto the Plate collides with the Apple already on it (a real executor's
    verdict where the two fit side by side only in the other order)."""
    if (action.kind == "Place" and action.obj == "Bread|1" and action.target == "Plate|1"
            and world.scene.parent("Apple|1") == "Plate|1"):
        return MotionException("collision", action, ("Apple|1",))
    return None


def _sized(scene, sizes):
    """Return ``scene`` with boxes of the given (width, depth) on the named nodes."""
    from epog_cli.scene.model import Box

    for nid, (w, d) in sizes.items():
        scene.replace_node(replace(scene.node(nid), box=Box((0.0, 0.0, 0.9), (w, d, 0.05))))
    return scene


@pytest.mark.parametrize("plate, reason", [((0.25, 0.25), "unresolved_exception"),  # room for both
                                           ((0.06, 0.06), "object_not_found")])     # has_room: none
def test_a_full_goal_parent_fails_object_not_found_only_when_known_too_small(plate, reason):
    """The only Plate is given up at the first Place that would have to undo a goal. With every
    size known (the oracle's true scene) and room for the Apple beside the Bread
    (``has_room``), the Plate exists and could serve: the episode ends ``unresolved_exception``,
    not ``object_not_found``; too small, the Plate is the missing category. Either way the
    exception says why no repair was asked."""
    scene = _sized(house(OBJECTS), {"Plate|1": plate, "Apple|1": (0.07, 0.07), "Bread|1": (0.18, 0.10)})
    env = FakeWorld(scene, "Bedroom|3", _apple_in_the_way)
    out = judged(env, BREAKFAST, run_epog(env, scene.copy(), BREAKFAST, GOOD, RuleRepairer(), dist,
                                          planner_config()))
    assert not out.success and out.failure_reason == reason
    assert out.missing_categories == (() if reason == "unresolved_exception" else ("Plate",))
    e = out.exceptions[-1]
    assert (e["type"], e["action"], e["objects"], e["resolved"]) == (
        "collision", "Place(Bread|1, Plate|1)", ["Apple|1"], False)
    assert e["repair_failure"] == "no_room" and "Apple|1" in e["repair_note"] and "Plate|1" in e["repair_note"]
    assert e["repaired_by"] is None


def test_what_the_robot_knows_judges_room_only_with_every_size():
    """Without object sizes (EPoG's observations carry none) nothing is disproved."""
    from epog_cli.planning.loop import room_not_disproved

    sizes = {"Plate|1": (0.25, 0.25), "Apple|1": (0.07, 0.07), "Bread|1": (0.18, 0.10)}
    assert room_not_disproved(_sized(house(OBJECTS), sizes), BREAKFAST, "Plate|1")
    assert not room_not_disproved(_sized(house(OBJECTS), {**sizes, "Plate|1": (0.06, 0.06)}), BREAKFAST, "Plate|1")
    assert not room_not_disproved(house(OBJECTS), BREAKFAST, "Plate|1")
    del sizes["Bread|1"]
    assert not room_not_disproved(_sized(house(OBJECTS), sizes), BREAKFAST, "Plate|1")
