"""``exact`` against a brute force that shares nothing of the compiled ordering problem: every order
of the edit actions is played by the symbolic simulator (planning/simulate.py) on belief graphs,
walking to each action's place first; the cheapest complete order that reaches the goal is the
reference. Also: the named bounds are lower bounds of the true cost-to-go in every state."""

from __future__ import annotations

import math
import random

import pytest
from test_planning_fixtures import random_instance

from epog_cli.planning.belief import apply_action, location
from epog_cli.planning.edits import constraints, edit_actions, goal_holds
from epog_cli.planning.primitives import Action
from epog_cli.planning.search import build_problem, exact_search
from epog_cli.planning.search.exact import _Bounds, metric_closure
from epog_cli.planning.simulate import check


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


@pytest.mark.parametrize("seed", range(3))
def test_exact_equals_the_simulated_brute_force(seed):
    rng = random.Random(5000 + seed)
    compared = 0
    for _ in range(70):
        b, goal, dist = random_instance(rng, rng.randint(1, 3), metric=rng.random() < 0.7, hold=rng.random() < 0.2,
                                        p_closed=0.35, p_nested=0.4)
        close_after = rng.random() < 0.7
        ref = simulated_optimum(b, goal, dist, close_after)
        got = exact_search(build_problem(b, goal, dist, close_after))
        if ref is None:
            assert got is None
            continue
        compared += 1
        assert got is not None and math.isclose(got.cost, ref, abs_tol=1e-9)
    assert compared >= 60


def test_both_bounds_never_exceed_the_cost_to_go():
    rng = random.Random(77)
    for _ in range(25):
        b, goal, dist = random_instance(rng, rng.randint(2, 4), metric=rng.random() < 0.6, p_closed=0.3, p_nested=0.4)
        p = build_problem(b, goal, dist)
        bounds = _Bounds(p, metric_closure(p))
        # cost-to-go of every reachable state by exhaustive backward induction over valid orders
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
        for (mask, here), rest in memo.items():
            if math.isinf(rest):
                continue
            s = bounds.summary(mask)
            assert bounds.tour_bound(s, here) <= rest + 1e-9
            assert bounds.delivery_bound(s, here) <= rest + 1e-9
