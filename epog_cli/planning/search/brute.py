"""``brute``: enumerate every valid order (the reference for tests; exponential)."""

from __future__ import annotations

from epog_cli.planning.search.problem import OrderingProblem, with_walks
from epog_cli.planning.search.result import SearchResult


def valid_orders(problem: OrderingProblem):
    """Yield (order, cost) for every complete valid order of the problem's actions."""
    n, full = len(problem.actions), problem.full

    def rec(seq: tuple[int, ...], mask: int, here: str, hand: str | None, cost: float):
        if mask == full:
            yield seq, cost
            return
        for i in range(n):
            if mask >> i & 1 or not problem.applicable(i, mask, hand):
                continue
            there = problem.place(i, mask, here)
            yield from rec(seq + (i,), mask | 1 << i, there, problem.next_hand(i, hand),
                           cost + problem.step_cost(here, there))

    yield from rec((), 0, problem.start, problem.holding, 0.0)


def brute_search(problem: OrderingProblem, max_expansions: int | None = None) -> SearchResult | None:
    """Return a minimum-travel plan over all valid orders, or ``None`` if there is none
    (``max_expansions``: the searches' common signature; the reference takes no cap)."""
    best, count = None, 0
    for order, cost in valid_orders(problem):
        count += 1
        if best is None or cost < best[1]:
            best = (order, cost)
    if best is None:
        return None
    return SearchResult(with_walks(problem, best[0])[0], best[1], count)
