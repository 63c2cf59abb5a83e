"""``exact`` against a brute force that shares nothing of the compiled ordering problem: every order
of the edit actions is played by the symbolic simulator (planning/simulate.py) on belief graphs,
walking to each action's place first; the cheapest complete order that reaches the goal is the
reference. Also: the named bounds (and the parts of the lead-in bound) are lower bounds of the
true cost-to-go in every reachable state, and the assignment solver equals a brute force."""

from __future__ import annotations

import itertools
import math
import random

import pytest
from test_planning_fixtures import random_instance

from epog_cli.planning.belief import Belief, apply_action, location
from epog_cli.planning.edits import GoalEdge, constraints, edit_actions, goal_holds
from epog_cli.planning.primitives import Action
from epog_cli.planning.search import SEARCHES, build_problem, exact_search, run_search
from epog_cli.planning.search.assignment import solve, with_each_column_free
from epog_cli.planning.search.bounds import Bounds, _fill, _raw
from epog_cli.planning.search.exact import metric_closure
from epog_cli.planning.simulate import check
from epog_cli.scene.model import Node, Scene


def simulated_optimum(b, goal, dist, close_after: bool) -> float | None:
    """Return the least travel over all orders of the edit actions that the simulator accepts
    (each action preceded by a Walk to where it happens) and that end with the goal holding."""
    acts = edit_actions(b, goal, close_after)
    before = {a: {p for p, c in constraints(b, acts) if c == a} for a in acts}
    best = [math.inf]

    def rec(belief, done: frozenset, cost: float) -> None:
        if cost >= best[0]:
            return
        if len(done) == len(acts):
            if goal_holds(belief.scene, goal, belief.holding):
                best[0] = cost
            return
        for a in acts:
            if a in done or not before[a] <= done:
                continue
            node = a.target if a.kind == "Place" else a.obj
            there = location(belief, node)
            step, nb = 0.0, belief
            if there != belief.robot_place:
                step, nb = float(dist(belief.robot_place, there)), apply_action(belief, Action("Walk", there))
            if check(nb, a) is None:
                rec(apply_action(nb, a), done | {a}, cost + step)

    rec(b, frozenset(), 0.0)
    return None if math.isinf(best[0]) else best[0]


@pytest.mark.parametrize("rng_seed, instances, objects, p_hold, at_least", [
    *[(5000 + s, 70, (1, 3), 0.2, 60) for s in range(3)],
    # 4-5 objects, where the lead-in assignment has more than one way to go
    *[(6100 + s, 14, (4, 5), 0.3, 10) for s in range(2)],
])
def test_exact_equals_the_simulated_brute_force(rng_seed, instances, objects, p_hold, at_least):
    rng = random.Random(rng_seed)
    compared = 0
    for _ in range(instances):
        b, goal, dist = random_instance(rng, rng.randint(*objects), metric=rng.random() < 0.7,
                                        hold=rng.random() < p_hold, p_closed=0.35, p_nested=0.4)
        close_after = rng.random() < 0.7
        ref = simulated_optimum(b, goal, dist, close_after)
        got = exact_search(build_problem(b, goal, dist, close_after))
        if ref is None:
            assert got is None
            continue
        compared += 1
        assert got is not None and math.isclose(got.cost, ref, abs_tol=1e-9)
    assert compared >= at_least


def _costs_to_go(p) -> dict:
    """Return the exact cost to go of every reachable state (mask, place), by exhaustive
    backward induction over the valid orders (inf where no valid completion exists)."""
    memo: dict = {}

    def togo(mask: int, here: str, hand) -> float:
        key = (mask, here)
        if key not in memo:
            if mask == p.full:
                memo[key] = 0.0
            else:
                memo[key] = min([p.step_cost(here, p.place(i, mask, here))
                                 + togo(mask | 1 << i, p.place(i, mask, here), p.next_hand(i, hand))
                                 for i in range(len(p.actions))
                                 if not mask >> i & 1 and p.applicable(i, mask, hand)] or [math.inf])
        return memo[key]

    togo(0, p.start, p.holding)
    return memo


def test_every_bound_never_exceeds_the_cost_to_go():
    """tour_bound, delivery_bound and each of its parts (the coupled rest when the robot stands
    where the held object was picked, the assignment from any other place) against the exhaustive
    cost to go, in every reachable state — held objects, closed containers, nesting, non-metric."""
    rng = random.Random(77)
    held_states = firsts = 0
    for _ in range(40):
        b, goal, dist = random_instance(rng, rng.randint(2, 5), metric=rng.random() < 0.6, hold=rng.random() < 0.3,
                                        p_closed=0.3, p_nested=0.4)
        p = build_problem(b, goal, dist, close_after=rng.random() < 0.7)
        bounds = Bounds(p, metric_closure(p))
        for (mask, here), rest in _costs_to_go(p).items():
            if math.isinf(rest):
                continue
            s = bounds.summary(mask)
            assert bounds.tour_bound(s, here) <= rest + 1e-9
            assert bounds.delivery_bound(s, here) <= rest + 1e-9
            if s.held is not None:
                held_states += 1
                assert bounds.from_here(mask, here) <= rest + 1e-9
                if s.rest is not None and here in s.held_from:
                    assert s.rest <= rest + 1e-9
            elif s.firsts:
                firsts += 1
                assert min(min(bounds.d[(here, x)] for x in wp) + f for wp, f in s.firsts) <= rest + 1e-9
    assert held_states > 100 and firsts > 100


def test_the_assignment_equals_a_brute_force_over_permutations():
    rng = random.Random(3)
    for _ in range(300):
        n = rng.randint(0, 5)
        cost = [[rng.choice([rng.uniform(0, 10), 0.0, float(rng.randint(0, 3))]) for _ in range(n + 1)] for _ in range(n)]
        for r in range(n):
            if rng.random() < 0.5:
                cost[r][r] = 1e6  # a forbidden pair (a Place leading into its own Pick)
        free = with_each_column_free(cost)
        for c in range(n + 1):
            cols = [x for x in range(n + 1) if x != c]
            ref = min(sum(cost[r][q[r]] for r in range(n)) for q in itertools.permutations(cols, n)) if n else 0.0
            assert math.isclose(free[c], ref, abs_tol=1e-7)
        if n:
            total, col, u, v = solve(cost)
            assert math.isclose(total, min(free), abs_tol=1e-7) and len(set(col)) == n
            assert all(u[r] + v[c] <= cost[r][c] + 1e-9 for r in range(n) for c in range(n + 1))
            assert all(x <= 1e-9 for x in v)


def _one_mover_bounds(table_at: float) -> Bounds:
    """Return the bounds of moving Apple|1 from CounterTop|1 (at 1 on a line) to Table|1 (at
    ``table_at``; ``inf``: no way there), the robot in Room|0 (at 0) with an empty hand."""
    s = Scene.empty("one")
    s.add(Node(id="Room|0", category="Kitchen", kind="room", level=1), None)
    for r in ("CounterTop|1", "Table|1"):
        s.add(Node(id=r, category=r.split("|")[0], kind="receptacle", level=2, room="Room|0", supports=True), "Room|0")
    s.add(Node(id="Apple|1", category="Apple", kind="object", level=3, room="Room|0", pickupable=True), "CounterTop|1")
    at = {"Room|0": 0.0, "CounterTop|1": 1.0, "Table|1": table_at}

    def dist(a: str, b: str) -> float:
        return math.inf if math.inf in (at[a], at[b]) else abs(at[a] - at[b])

    p = build_problem(Belief(scene=s, robot_place="Room|0"), (GoalEdge("Apple|1", "on", "Table|1"),), dist)
    return Bounds(p, metric_closure(p))


@pytest.mark.parametrize("table_at", [5.0, math.inf])
def test_one_pending_object_leads_in_with_its_carry_as_the_general_assignment_would_when_finite(table_at):
    """With one object to move its stretch ends the walk: its lead-in is its carry, which is what
    the general assignment gives for a finite carry; for an infinite one (no way to its Place) the
    general path's forbidden-cost fill would give a finite number instead of ``inf`` — why
    ``_lead_ins`` keeps its one-object case."""
    bounds = _one_mover_bounds(table_at)
    arr = bounds.arrangement(0)
    (_, lead), = bounds.summary(0, arr).firsts
    general = with_each_column_free(_fill(_raw(arr, [0], [0])))[0]
    assert lead == arr.carry[0]
    if math.isinf(table_at):
        assert math.isinf(lead) and not math.isinf(general)
        assert math.isinf(bounds.h(0, "Room|0"))
    else:
        assert lead == general == 4.0
        assert bounds.h(0, "Room|0") == 5.0


@pytest.mark.parametrize("name", SEARCHES.names())
def test_every_registered_search_equals_the_simulated_brute_force(name):
    """Each search of the registry (uncapped) finds the least travel, as pyperplan's tests iterate
    its searches: a search added to ``SEARCHES`` is checked here without a test of its own."""
    rng = random.Random(7100)
    compared = 0
    for _ in range(25):
        b, goal, dist = random_instance(rng, rng.randint(1, 3), metric=rng.random() < 0.7,
                                        hold=rng.random() < 0.2, p_closed=0.35, p_nested=0.4)
        close_after = rng.random() < 0.7
        ref = simulated_optimum(b, goal, dist, close_after)
        got = run_search(build_problem(b, goal, dist, close_after), name)
        assert (got is None) == (ref is None)
        if ref is not None:
            compared += 1
            assert math.isclose(got.cost, ref, abs_tol=1e-9)
    assert compared >= 20
