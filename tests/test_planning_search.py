"""Ordering searches: exact and dfs against brute force on random instances; every plan replayed
by the symbolic simulator; targeted cases (nested carry both ways, containers, hand)."""

from __future__ import annotations

import math
import random

import pytest
from test_planning_fixtures import random_instance

from epog_cli.errors import UserError
from epog_cli.planning.belief import Belief
from epog_cli.planning.edits import GoalEdge, constraints, edit_actions, goal_holds
from epog_cli.planning.primitives import Action
from epog_cli.planning.search import (brute_search, build_problem, dfs_search, exact_search, plan_order,
                                      run_search)
from epog_cli.planning.simulate import InvalidStep, replay
from epog_cli.scene.model import Node, Scene


def _check_plan(b, goal, dist, result):
    trace = replay(b, result.plan, dist)
    assert goal_holds(trace.belief.scene, goal, trace.belief.holding)
    assert math.isclose(trace.travel, result.cost, abs_tol=1e-9)
    walks = [a for a in result.plan if a.kind == "Walk"]
    assert all(w.obj != p.obj for w, p in zip(walks, walks[1:]))  # no empty walks


@pytest.mark.parametrize("seed", range(4))
def test_exact_and_dfs_match_brute_force_on_random_instances(seed):
    rng = random.Random(1000 + seed)
    solved = 0
    for _ in range(60):  # 4 x 60 = 240 instances
        b, goal, dist = random_instance(rng, rng.randint(1, 4), metric=rng.random() < 0.7,
                                        hold=rng.random() < 0.2, p_closed=0.35, p_nested=0.4)
        close_after = rng.random() < 0.7
        p = build_problem(b, goal, dist, close_after)
        ref = brute_search(p)
        ex, df = exact_search(p), dfs_search(p)
        assert ref is not None  # the generator only makes consistent goals
        solved += 1
        assert math.isclose(ex.cost, ref.cost, abs_tol=1e-9)
        assert math.isclose(df.cost, ref.cost, abs_tol=1e-9) and df.optimal
        for r in (ref, ex, df):
            _check_plan(b, goal, dist, r)
    assert solved == 60


def test_capped_dfs_returns_a_valid_plan_no_better_than_exact():
    rng = random.Random(7)
    for _ in range(20):
        b, goal, dist = random_instance(rng, 6, p_closed=0.3)
        p = build_problem(b, goal, dist)
        ex, df = exact_search(p), dfs_search(p, max_expansions=5)
        assert df.cost >= ex.cost - 1e-9 and df.expanded < ex.expanded + 50
        assert df.optimal or df.expanded >= 5
        _check_plan(b, goal, dist, df)


def _line_house(points: dict[str, float], closed: tuple[str, ...] = ()):
    s = Scene.empty("line")
    s.add(Node(id="Room|0", category="Kitchen", kind="room", level=1), None)
    for r in points:
        if r == "Room|0":
            continue
        c = r in closed
        s.add(Node(id=r, category=r.split("|")[0], kind="receptacle", level=2, room="Room|0", supports=True,
                   container=c, open=False if c else None), "Room|0")
    return s, (lambda a, b: abs(points[a] - points[b]))


def _obj(s, oid, parent):
    pn = s.node(parent)
    s.add(Node(id=oid, category=oid.split("|")[0], kind="object", level=pn.level + 1, room="Room|0",
               pickupable=True, supports=True), parent, "in" if pn.container else "on")


BREAKFAST_GOAL = (GoalEdge("Apple|1", "on", "Plate|1"), GoalEdge("Plate|1", "on", "Table|1"))


def test_nested_carry_fruit_first_when_the_plate_is_near_the_fruit():
    s, dist = _line_house({"Room|0": 0, "Counter|1": 1, "Counter|2": 2, "Table|1": 10})
    _obj(s, "Apple|1", "Counter|1")
    _obj(s, "Plate|1", "Counter|2")
    b = Belief(scene=s, robot_place="Room|0")
    r = plan_order(b, BREAKFAST_GOAL, dist)
    order = [str(a) for a in r.order]
    assert order.index("Place(Apple|1, Plate|1)") < order.index("Pick(Plate|1, Counter|2)")
    assert math.isclose(r.cost, 10.0)  # 0 -> 1 -> 2 -> 10: the plate carries the apple
    _check_plan(b, BREAKFAST_GOAL, dist, r)


def test_nested_carry_plate_first_when_the_fruit_is_near_the_table():
    s, dist = _line_house({"Room|0": 0, "Counter|2": 1, "Counter|1": 9, "Table|1": 10})
    _obj(s, "Apple|1", "Counter|1")
    _obj(s, "Plate|1", "Counter|2")
    b = Belief(scene=s, robot_place="Room|0")
    r = plan_order(b, BREAKFAST_GOAL, dist)
    order = [str(a) for a in r.order]
    assert order.index("Place(Plate|1, Table|1)") < order.index("Pick(Apple|1, Counter|1)")
    assert math.isclose(r.cost, 12.0)  # 0 -> 1 -> 10 -> 9 -> 10 beats 0 -> 9 -> 1 -> 10 (18)
    assert any(a.kind == "Place" and a.target == "Plate|1" for a in r.plan)


def test_closed_container_is_opened_first_and_closed_before_walking_away():
    s, dist = _line_house({"Room|0": 0, "Fridge|1": 5, "Table|1": 10}, closed=("Fridge|1",))
    _obj(s, "Apple|1", "Fridge|1")
    b = Belief(scene=s, robot_place="Room|0")
    goal = (GoalEdge("Apple|1", "on", "Table|1"),)
    acts = edit_actions(b, goal, close_after=True)
    assert set(map(str, acts)) == {"Pick(Apple|1, Fridge|1)", "Place(Apple|1, Table|1)", "Open(Fridge|1)",
                                   "Close(Fridge|1)"}
    cons = {(str(a), str(c)) for a, c in constraints(b, acts)}
    assert ("Open(Fridge|1)", "Pick(Apple|1, Fridge|1)") in cons
    assert ("Pick(Apple|1, Fridge|1)", "Place(Apple|1, Table|1)") in cons  # Pick(x) < Place(x)
    # when the fridge may be closed depends on the state (see the close_after test below)
    assert ("Pick(Apple|1, Fridge|1)", "Close(Fridge|1)") not in cons
    r = plan_order(b, goal, dist)
    assert [str(a) for a in r.plan] == ["Walk(Fridge|1)", "Open(Fridge|1)", "Pick(Apple|1, Fridge|1)",
                                        "Close(Fridge|1)", "Walk(Table|1)", "Place(Apple|1, Table|1)"]
    assert [str(a) for a in edit_actions(b, goal, close_after=False)].count("Close(Fridge|1)") == 0


def test_placing_into_a_closed_container_needs_it_open():
    s, dist = _line_house({"Room|0": 0, "Counter|1": 1, "Fridge|1": 5}, closed=("Fridge|1",))
    _obj(s, "Milk|1", "Counter|1")
    b = Belief(scene=s, robot_place="Room|0")
    goal = (GoalEdge("Milk|1", "in", "Fridge|1"),)
    r = plan_order(b, goal, dist, close_after=False)
    order = [str(a) for a in r.order]
    assert order.index("Open(Fridge|1)") < order.index("Place(Milk|1, Fridge|1)")
    with pytest.raises(InvalidStep, match="closed"):
        replay(b, (Action("Walk", "Counter|1"), Action("Pick", "Milk|1", "Counter|1"), Action("Walk", "Fridge|1"),
                   Action("Place", "Milk|1", "Fridge|1")))


def test_held_object_is_placed_first_and_no_pick_is_planned():
    s, dist = _line_house({"Room|0": 0, "Counter|1": 1, "Table|1": 4})
    _obj(s, "Apple|1", "Counter|1")
    _obj(s, "Cup|1", "Counter|1")
    b = Belief(scene=s, robot_place="Counter|1", holding="Apple|1")
    goal = (GoalEdge("Apple|1", "on", "Table|1"), GoalEdge("Cup|1", "on", "Table|1"))
    r = exact_search(build_problem(b, goal, dist))
    assert r.order[0] == Action("Place", "Apple|1", "Table|1")
    assert not any(a.kind == "Pick" and a.obj == "Apple|1" for a in r.plan)
    _check_plan(b, goal, dist, r)


def test_cyclic_goal_has_no_order():
    s, dist = _line_house({"Room|0": 0, "Counter|1": 1})
    _obj(s, "Plate|1", "Counter|1")
    _obj(s, "Apple|1", "Plate|1")
    b = Belief(scene=s, robot_place="Room|0")
    goal = (GoalEdge("Plate|1", "on", "Apple|1"),)
    p = build_problem(b, goal, dist)
    assert exact_search(p) is None and dfs_search(p) is None and brute_search(p) is None


def test_unknown_search_name_is_a_user_error():
    s, dist = _line_house({"Room|0": 0})
    p = build_problem(Belief(scene=s, robot_place="Room|0"), (), dist)
    assert run_search(p, "exact").plan == ()
    with pytest.raises(UserError, match="did you mean 'exact'"):
        run_search(p, "exakt")


def test_exact_memoises_where_dfs_enumerates():
    rng = random.Random(3)
    b, goal, dist = random_instance(rng, 6, p_closed=0.0, p_nested=0.0)
    goal = tuple(GoalEdge(g.child, "on", "CounterTop|0") if g.parent.startswith("Obj") else g for g in goal)
    p = build_problem(b, goal, dist)
    ex, df = exact_search(p), dfs_search(p)
    assert math.isclose(ex.cost, df.cost, abs_tol=1e-9)
    assert ex.expanded <= df.expanded


def _independent_optimum(b, actions, goal, dist, closed_at_end):
    """Return the cheapest valid order of ``actions`` by trying every permutation in the symbolic
    simulator (a Walk to the acting node's place before each action); shares nothing with the
    compiled ordering problem."""
    from itertools import permutations

    from epog_cli.planning.belief import location

    best = math.inf
    for order in permutations(actions):
        cur, cost, ok = b, 0.0, True
        for a in order:
            node = a.target if a.kind == "Place" else a.obj
            there = location(cur, node)
            plan = ((Action("Walk", there),) if there != cur.robot_place else ()) + (a,)
            try:
                t = replay(cur, plan, dist)
            except InvalidStep:
                ok = False
                break
            cur, cost = t.belief, cost + t.travel
        if ok and goal_holds(cur.scene, goal, cur.holding) and all(cur.scene.node(c).open is False
                                                                     for c in closed_at_end):
            best = min(best, cost)
    return best


def test_close_after_closes_the_fridge_once_the_plate_is_out():
    """Plate in a closed Fridge, Apple on a counter, goal Apple on Plate on Table, Close after use:
    the fridge can be closed as soon as the plate is out (12 m), not only after the Apple is on the
    Plate, which sent the robot back to the fridge (19 m) while the precedence was static."""
    s, dist = _line_house({"Room|0": 0, "Fridge|1": 3, "Counter|1": 9, "Table|1": 10}, closed=("Fridge|1",))
    _obj(s, "Plate|1", "Fridge|1")
    _obj(s, "Apple|1", "Counter|1")
    b = Belief(scene=s, robot_place="Room|0")
    by_hand = [Action("Open", "Fridge|1"), Action("Pick", "Plate|1", "Fridge|1"), Action("Place", "Plate|1", "Table|1"),
               Action("Pick", "Apple|1", "Counter|1"), Action("Place", "Apple|1", "Plate|1"), Action("Close", "Fridge|1")]
    assert set(edit_actions(b, BREAKFAST_GOAL, close_after=True)) == set(by_hand)
    best = _independent_optimum(b, by_hand, BREAKFAST_GOAL, dist, closed_at_end=("Fridge|1",))
    assert math.isclose(best, 12.0)
    p = build_problem(b, BREAKFAST_GOAL, dist, close_after=True)
    for r in (exact_search(p), dfs_search(p), brute_search(p)):
        assert math.isclose(r.cost, best, abs_tol=1e-9)
        _check_plan(b, BREAKFAST_GOAL, dist, r)
        order = [str(a) for a in r.order]
        assert order.index("Close(Fridge|1)") < order.index("Place(Plate|1, Table|1)")
    # the old static rule (everything touching inside the fridge initially precedes its Close) costs 19 m
    static = [(a, Action("Close", "Fridge|1")) for a in by_hand if a.kind != "Close" and a.kind != "Open"
              and (a.obj == "Plate|1" or a.target == "Plate|1")]
    assert _independent_optimum_with(b, by_hand, BREAKFAST_GOAL, dist, static) == pytest.approx(19.0)


def _independent_optimum_with(b, actions, goal, dist, before):
    """Return the cheapest order of ``actions`` (as :func:`_independent_optimum`) that also keeps the
    precedence pairs ``before``."""
    from itertools import permutations

    from epog_cli.planning.belief import location

    best = math.inf
    for order in permutations(actions):
        pos = {a: i for i, a in enumerate(order)}
        if any(pos[x] > pos[y] for x, y in before):
            continue
        cur, cost = b, 0.0
        try:
            for a in order:
                node = a.target if a.kind == "Place" else a.obj
                there = location(cur, node)
                t = replay(cur, ((Action("Walk", there),) if there != cur.robot_place else ()) + (a,), dist)
                cur, cost = t.belief, cost + t.travel
        except InvalidStep:
            continue
        if goal_holds(cur.scene, goal, cur.holding):
            best = min(best, cost)
    return best
